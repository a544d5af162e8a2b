"""M-APF: the modified artificial potential field baseline (paper Section IV).

A robot descends the sum of an attractive potential toward the goal and a
repulsive potential around obstacles, in fixed steps. The repulsive term is
the *modified* one of Rostami et al. and Bounini et al.: it is multiplied by a
power of the distance to the goal, so it vanishes at the goal and a goal close
to an obstacle stays reachable (the "goal non-reachable with obstacles nearby"
problem of the classic APF). Distances to obstacles are the risk field's
Mahalanobis distances ``d~``, so the repulsion is anisotropic in the same way
as the field.

References
----------
.. [1] S. M. H. Rostami, A. K. Sangaiah, J. Wang and X. Liu, "Obstacle
   avoidance of mobile robots using modified artificial potential field
   algorithm", EURASIP Journal on Wireless Communications and Networking,
   2019:70, 2019. doi:10.1186/s13638-019-1396-2
.. [2] F. Bounini, D. Gingras, H. Pollart and D. Gruyer, "Modified artificial
   potential field method for online path planning applications", 2017 IEEE
   Intelligent Vehicles Symposium (IV), pp. 180-185, 2017.
   doi:10.1109/IVS.2017.7995717
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np
import shapely
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.baselines.problem import Problem, Result
from skyroute.field.risk_field import RiskField
from skyroute.route.metrics import route_collides

__all__ = ["MAPF"]

log = logging.getLogger(__name__)


def _positive(name: str, value: float) -> float:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise InvalidInputError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


class MAPF:
    """Modified artificial potential field planner over a risk field.

    Parameters
    ----------
    field
        The risk field (local metric coordinates [m]).
    step_m
        Fixed step length of the descent [m].
    k_att
        Gain of the attractive potential.
    d_star_m
        The attractive potential is quadratic within ``d_star_m`` of the goal
        and conic (constant pull) beyond [m]; also the length scale of the
        distance-to-goal factor.
    eta
        Gain of the repulsive potential.
    influence_risk
        Obstacles act where the field risk is above this level, that is within
        Mahalanobis distance ``rho0 = sqrt(ln(1 / influence_risk))``.
    goal_power
        Exponent ``n`` of the distance-to-goal factor ``(rho_g / d_star)^n``.
    window_steps
        Progress window: the descent fails when the distance to the goal has
        not improved by ``progress_m`` within this many steps.
    progress_m
        Required improvement over the window [m].
    stall_radius_m
        A stalled window whose points all lie within this radius of their
        centroid is a "local minimum"; a wider one is an "oscillation" [m].
    max_steps
        Iteration budget.

    Notes
    -----
    With ``rho`` the Mahalanobis distance to the closest unit (``rho^2 =
    xbar^T A^-1 xbar``, ``xbar`` the unit's repulsion vector), ``rho_g =
    |x - goal|`` and ``f = (rho_g / d_star)^n``, the potentials are

    - ``U_att = k_att rho_g^2 / 2`` for ``rho_g <= d_star``, else
      ``k_att d_star (rho_g - d_star / 2)``;
    - ``U_rep = eta (1/rho - 1/rho0)^2 f / 2`` for ``rho <= rho0``, else 0.

    The negative gradient of ``U_rep`` has the two parts of [1]_ and [2]_: one
    away from the obstacle along ``grad rho = A^-1 xbar / rho`` and one toward
    the goal, ``-(n / 2) eta (1/rho - 1/rho0)^2 f / rho_g * grad rho_g``. Each
    step moves ``step_m`` along the total force. The descent fails on a local
    minimum or an oscillation (no progress over the window), on leaving the
    map, on entering an obstacle, or when ``max_steps`` or the time budget run
    out. A path that reached the goal is checked exactly against the unit
    geometry; a touching path is reported as ``"collision"``, never as success.

    Examples
    --------
    >>> import shapely
    >>> from skyroute import RiskField, Unit
    >>> from skyroute.baselines import Problem
    >>> field = RiskField([Unit(shapely.box(40, 3, 50, 13), 20.0)])
    >>> res = MAPF(field).solve(Problem((0, 0), (100, 0), (-20, -50, 120, 50)), time_limit_s=120.0)
    >>> res.status, bool(abs(res.waypoints[-1] - (100, 0)).max() < 1e-9)
    ('success', True)

    A building right across the way traps the plain descent:

    >>> wall = RiskField([Unit(shapely.box(40, -5, 50, 5), 20.0)])
    >>> MAPF(wall).solve(Problem((0, 0), (100, 0), (-20, -50, 120, 50)), time_limit_s=120.0).status
    'local minimum'
    """

    name = "M-APF"

    def __init__(
        self,
        field: RiskField,
        *,
        step_m: float = 0.5,
        k_att: float = 1.0,
        d_star_m: float = 20.0,
        eta: float = 1.0,
        influence_risk: float = 0.05,
        goal_power: float = 2.0,
        window_steps: int = 200,
        progress_m: float = 1.0,
        stall_radius_m: float = 5.0,
        max_steps: int = 20_000,
    ) -> None:
        if not isinstance(field, RiskField):
            raise InvalidInputError(f"field must be a RiskField, got {type(field).__name__}")
        self.field = field
        self.step_m = _positive("step_m", step_m)
        self.k_att = _positive("k_att", k_att)
        self.d_star_m = _positive("d_star_m", d_star_m)
        self.eta = _positive("eta", eta)
        if not (isinstance(influence_risk, int | float) and 0 < influence_risk < 1):
            raise InvalidInputError(f"influence_risk must be in (0, 1), got {influence_risk!r}")
        self.influence_risk = float(influence_risk)
        self.rho0 = math.sqrt(math.log(1.0 / influence_risk))
        self.goal_power = _positive("goal_power", goal_power)
        for name, value in (("window_steps", window_steps), ("max_steps", max_steps)):
            if not (isinstance(value, int) and value > 0):
                raise InvalidInputError(f"{name} must be an integer > 0, got {value!r}")
        self.window_steps = int(window_steps)
        self.max_steps = int(max_steps)
        self.progress_m = _positive("progress_m", progress_m)
        self.stall_radius_m = _positive("stall_radius_m", stall_radius_m)
        geoms = [u.geometry for u in field.units]
        self._tree = shapely.STRtree(geoms)
        # Euclidean radius beyond which a unit's Mahalanobis distance exceeds rho0
        lam = max((float(np.linalg.eigvalsh(u.repulsion).max()) for u in field.units), default=0.0)
        self._reach_m = self.rho0 * math.sqrt(lam) * (1 + 1e-9) + 1e-9
        self._ainv = (
            np.array([u.inverse_repulsion for u in field.units], dtype=np.float64)
            if len(field)
            else np.zeros((0, 2, 2))
        )

    # -- forces -----------------------------------------------------------------
    def force(self, xy: NDArray[np.float64], goal: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
        """Total force (negative potential gradient) at ``xy`` [m] and the Mahalanobis distance there."""
        diff = goal - xy
        rho_g = float(math.hypot(diff[0], diff[1]))
        # quadratic well near the goal, constant pull (conic) beyond d_star
        f_att = self.k_att * diff if rho_g <= self.d_star_m else self.k_att * self.d_star_m * diff / rho_g
        if not len(self.field):
            return f_att, math.inf
        # cheap pre-filter: no unit geometry within the largest Euclidean influence
        # radius means no unit acts (rho >= rho0 everywhere there)
        near = self._tree.query(
            shapely.Point(float(xy[0]), float(xy[1])), predicate="dwithin", distance=self._reach_m
        )
        if not len(near) or float(self.field.risk(xy)) < self.influence_risk:
            return f_att, math.inf
        xbar = np.asarray(self.field.repulsion(xy), dtype=np.float64)
        unit = int(self.field.nearest_unit(xy))
        ainv = self._ainv[unit]
        g = ainv @ xbar
        rho = math.sqrt(max(float(xbar @ g), 0.0))
        if rho == 0.0:
            return f_att, 0.0
        if rho >= self.rho0:
            return f_att, rho
        grad_rho = g / rho
        n = self.goal_power
        f = (rho_g / self.d_star_m) ** n
        gap = 1.0 / rho - 1.0 / self.rho0
        f_rep1 = self.eta * gap * f / (rho * rho) * grad_rho
        f_rep2 = np.zeros(2)
        if rho_g > 0:
            f_rep2 = 0.5 * n * self.eta * gap * gap * f / rho_g * diff / rho_g
        return f_att + f_rep1 + f_rep2, rho

    # -- planning ---------------------------------------------------------------
    def solve(self, problem: Problem, *, time_limit_s: float = 5.0) -> Result:
        """Descend from ``problem.start`` toward ``problem.goal`` within ``time_limit_s`` [s]."""
        if not isinstance(problem, Problem):
            raise InvalidInputError(f"problem must be a Problem, got {type(problem).__name__}")
        _positive("time_limit_s", time_limit_s)
        t0 = time.perf_counter()
        goal = np.asarray(problem.goal, dtype=np.float64)
        x = np.array(problem.start, dtype=np.float64)
        path = [x.copy()]
        best = float(np.hypot(*(goal - x)))
        best_at = 0
        reach = max(self.step_m, min(problem.goal_tolerance_m, self.step_m))

        def done(status: str, message: str, steps: int, ok_path: bool = False) -> Result:
            way = np.array(path) if ok_path else None
            elapsed = time.perf_counter() - t0
            if status != "success":
                log.debug("M-APF failed (%s) after %d steps: %s", status, steps, message)
            return Result(status, way, elapsed, steps, message, {"best_goal_distance_m": best})

        for it in range(1, self.max_steps + 1):
            dist = float(np.hypot(*(goal - x)))
            if dist <= reach:
                path.append(goal.copy())
                if route_collides(np.array(path), self.field):
                    return done("collision", "the path touches an obstacle", it)
                return done("success", "goal reached", it, ok_path=True)
            force, rho = self.force(x, goal)
            if rho == 0.0:
                return done("collision", f"entered an obstacle at {x.tolist()!r}", it)
            norm = float(np.hypot(*force))
            if not math.isfinite(norm) or norm < 1e-12:
                return done("local minimum", f"zero force at {x.tolist()!r}", it)
            x = x + self.step_m * force / norm
            path.append(x.copy())
            if not problem.inside(x):
                return done("left map", f"left the map at {x.tolist()!r}", it)
            d_new = float(np.hypot(*(goal - x)))
            if d_new < best - self.progress_m:
                best, best_at = d_new, it
            elif it - best_at >= self.window_steps:
                recent = np.array(path[-self.window_steps :])
                spread = float(np.hypot(*(recent - recent.mean(axis=0)).T).max())
                if spread <= self.stall_radius_m:
                    return done("local minimum", f"stalled within {spread:.2f} m of {x.tolist()!r}", it)
                return done("oscillation", f"no progress over {self.window_steps} steps", it)
            if it % 64 == 0 and time.perf_counter() - t0 > time_limit_s:
                return done("time budget", f"time budget {time_limit_s} s spent", it)
        return done("iteration budget", f"{self.max_steps} steps spent", self.max_steps)

    def __repr__(self) -> str:
        return f"MAPF(step_m={self.step_m}, rho0={self.rho0:.3f}, n={self.goal_power})"
