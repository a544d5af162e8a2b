"""Informed RRT* baseline through OMPL (paper Section IV; needs ``skyroute[rrt]``).

Informed RRT* (Gammell, Srinivasa and Barfoot 2014) is RRT* that, once a
solution of cost ``c`` exists, samples only the prolate hyperspheroid of
states that could improve on it. We use OMPL's implementation through its
Python bindings (``pip install ompl``, OMPL 2.x) in a 2-D real vector space
bounded to the map, with

- a state validity checker that rejects states on or inside blocking geometry
  (``shapely.intersects_xy`` on the prepared union of the field's unit
  geometries: exact, no sampling),
- an exact motion validator: a motion is valid when its straight segment does
  not meet that union (``shapely.intersects`` on the segment), so reported
  paths never cross a building, however thin,
- the path-length objective, a wall-clock budget per query and OMPL's RNG
  seeded once per process (``ompl.util.RNG.setSeed``).

References
----------
.. [1] J. D. Gammell, S. S. Srinivasa and T. D. Barfoot, "Informed RRT*:
   Optimal sampling-based path planning focused via direct sampling of an
   admissible ellipsoidal heuristic", IEEE/RSJ IROS 2014, pp. 2997-3004.
.. [2] I. A. Sucan, M. Moll and L. E. Kavraki, "The Open Motion Planning
   Library", IEEE Robotics & Automation Magazine 19(4), 2012.
"""

from __future__ import annotations

import logging
import math
import time
from typing import Any

import numpy as np
import shapely

from skyroute._errors import InvalidInputError, MissingDependencyError
from skyroute.baselines.problem import Problem, Result
from skyroute.field.risk_field import RiskField

__all__ = ["InformedRRTStar", "ompl_available"]

log = logging.getLogger(__name__)

_SEEDED: list[int] = []


def ompl_available() -> bool:
    """Whether the OMPL Python bindings can be imported."""
    try:
        _import_ompl()
    except MissingDependencyError:
        return False
    return True


def _import_ompl() -> tuple[Any, Any, Any]:
    try:
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou
    except ImportError as exc:
        raise MissingDependencyError(
            "ompl", "rrt", "the Informed RRT* baseline (OMPL Python bindings)"
        ) from exc
    return ob, og, ou


class InformedRRTStar:
    """Informed RRT* (OMPL) over the blocking geometry of a risk field.

    Parameters
    ----------
    field
        The risk field (local metric coordinates [m]); its units' geometries
        are the obstacles.
    seed
        Seed of OMPL's random number generator. OMPL seeds its generator once
        per process, so only the first planner built sets it; later seeds are
        ignored (logged).
    range_m
        Maximum edge length [m] of the tree; None keeps OMPL's default (20 %
        of the space's extent).
    goal_bias
        Probability of sampling the goal.

    Raises
    ------
    MissingDependencyError
        If the OMPL bindings are not installed (``skyroute[rrt]``).

    Notes
    -----
    The planner runs for the whole time budget (it is anytime: it keeps
    improving the path) and reports success when an exact solution exists at
    the end. The tree is not simplified or smoothed afterwards, so the path is
    what Informed RRT* itself produced.
    """

    name = "Informed RRT*"

    def __init__(
        self,
        field: RiskField,
        *,
        seed: int = 0,
        range_m: float | None = None,
        goal_bias: float = 0.05,
    ) -> None:
        if not isinstance(field, RiskField):
            raise InvalidInputError(f"field must be a RiskField, got {type(field).__name__}")
        if range_m is not None and not (math.isfinite(range_m) and range_m > 0):
            raise InvalidInputError(f"range_m must be > 0 or None, got {range_m!r}")
        if not (0 <= goal_bias <= 1):
            raise InvalidInputError(f"goal_bias must be in [0, 1], got {goal_bias!r}")
        self._ob, self._og, self._ou = _import_ompl()
        self._ou.setLogLevel(self._ou.LOG_ERROR)
        if not _SEEDED:
            self._ou.RNG.setSeed(int(seed))
            _SEEDED.append(int(seed))
        elif _SEEDED[0] != int(seed):
            log.info("OMPL's RNG was already seeded with %d; seed %d ignored", _SEEDED[0], seed)
        self.field = field
        self.seed = int(seed)
        self.range_m = range_m
        self.goal_bias = float(goal_bias)
        geoms = [u.geometry for u in field.units]
        self._obstacles = shapely.union_all(geoms) if geoms else shapely.GeometryCollection()
        shapely.prepare(self._obstacles)

    # -- exact checks -------------------------------------------------------------
    def state_valid(self, x: float, y: float) -> bool:
        """Whether the point (x, y) [m] is off all blocking geometry (touching is invalid)."""
        return not bool(shapely.intersects_xy(self._obstacles, x, y))

    def segment_valid(self, x0: float, y0: float, x1: float, y1: float) -> bool:
        """Whether the straight segment misses all blocking geometry (exact)."""
        if x0 == x1 and y0 == y1:
            return self.state_valid(x0, y0)
        return not bool(self._obstacles.intersects(shapely.LineString([(x0, y0), (x1, y1)])))

    def _setup(self, problem: Problem) -> tuple[Any, Any]:
        ob, og = self._ob, self._og
        space = ob.RealVectorStateSpace(2)
        bounds = ob.RealVectorBounds(2)
        x0, y0, x1, y1 = problem.extent
        bounds.setLow(0, x0)
        bounds.setLow(1, y0)
        bounds.setHigh(0, x1)
        bounds.setHigh(1, y1)
        space.setBounds(bounds)
        ss = og.SimpleSetup(space)
        ss.setStateValidityChecker(lambda s: self.state_valid(s[0], s[1]))
        si = ss.getSpaceInformation()
        outer = self

        class _ExactMotion(ob.MotionValidator):  # type: ignore[misc, name-defined]
            def checkMotion(self, s1: Any, s2: Any, *rest: Any) -> bool:  # OMPL's method name
                return outer.segment_valid(s1[0], s1[1], s2[0], s2[1])

        validator = _ExactMotion(si)
        si.setMotionValidator(validator)
        start = space.allocState()
        start[0], start[1] = float(problem.start[0]), float(problem.start[1])
        goal = space.allocState()
        goal[0], goal[1] = float(problem.goal[0]), float(problem.goal[1])
        ss.setStartAndGoalStates(start, goal, 0.5 * problem.goal_tolerance_m)
        ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
        planner = og.InformedRRTstar(si)
        if self.range_m is not None:
            planner.setRange(float(self.range_m))
        planner.setGoalBias(self.goal_bias)
        ss.setPlanner(planner)
        # keep the Python-side objects alive for the duration of the solve
        return ss, (space, si, validator, start, goal, planner)

    # -- planning -----------------------------------------------------------------
    def solve(self, problem: Problem, *, time_limit_s: float = 5.0) -> Result:
        """Run Informed RRT* on ``problem`` for ``time_limit_s`` seconds of wall time."""
        if not isinstance(problem, Problem):
            raise InvalidInputError(f"problem must be a Problem, got {type(problem).__name__}")
        if not (isinstance(time_limit_s, int | float) and math.isfinite(time_limit_s) and time_limit_s > 0):
            raise InvalidInputError(f"time_limit_s must be > 0, got {time_limit_s!r}")
        t0 = time.perf_counter()
        s, g = problem.start, problem.goal
        if not (problem.inside(s) and self.state_valid(float(s[0]), float(s[1]))):
            return Result(
                "invalid start", None, time.perf_counter() - t0, 0, "start is blocked or off the map"
            )
        if not (problem.inside(g) and self.state_valid(float(g[0]), float(g[1]))):
            return Result("invalid goal", None, time.perf_counter() - t0, 0, "goal is blocked or off the map")
        ss, keep = self._setup(problem)
        status = ss.solve(float(time_limit_s))
        text = status.asString() if hasattr(status, "asString") else str(status)
        exact = bool(ss.haveExactSolutionPath())
        planner = keep[-1]
        iterations = int(planner.numIterations()) if hasattr(planner, "numIterations") else 0
        if not exact:
            elapsed = time.perf_counter() - t0
            reason = (
                "time budget" if "timeout" in text.lower() or "approximate" in text.lower() else "no solution"
            )
            return Result(reason, None, elapsed, iterations, f"OMPL: {text}")
        path = ss.getSolutionPath()
        way = np.array([(path.getState(i)[0], path.getState(i)[1]) for i in range(path.getStateCount())])
        if np.hypot(*(way[-1] - g)) > 0 and self.segment_valid(
            way[-1, 0], way[-1, 1], float(g[0]), float(g[1])
        ):
            way = np.vstack([way, g])
        elapsed = time.perf_counter() - t0
        info = {"cost_m": float(path.length()), "ompl_status": text}
        return Result("success", way, elapsed, iterations, f"OMPL: {text}", info)

    def __repr__(self) -> str:
        return f"InformedRRTStar(seed={self.seed}, range_m={self.range_m})"
