"""Exact 3D verification and metrics of a route over flight levels (issue 24).

:func:`verify_route_3d` checks a (K, 3) polyline against the exact solids of its airspace
(:class:`~skyroute.map.solid.Solids`: footprints extruded to their height plus the clearance,
zones as their vertical bands), never against the decompositions it was planned on, and
returns the same :class:`~skyroute.route.verify.RouteVerification` as the 2D check (each
violation's label names the altitude). :func:`evaluate_route_3d` gives the route's metrics:
``length_m`` (horizontal), ``climb_m``, ``descent_m``, ``objective`` and the risk along it, each
level stretch measured in its own level's field.

Coordinates: local metres [m]; altitudes above ground [m].
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.map.level_airspace import LevelAirspace
from skyroute.map.solid import Solids
from skyroute.route.metrics import evaluate_route
from skyroute.route.route3d import Route3D, vertical_profile
from skyroute.route.verify import CLEARANCE_TOLERANCE_M, RouteVerification, Violation, area_geometry

__all__ = ["RouteMetrics3D", "evaluate_route_3d", "verify_route_3d"]

_KIND = {"building": "building", "restriction": "restriction", "zone": "restriction"}


def _xyz(waypoints_xyz: ArrayLike) -> NDArray[np.float64]:
    if isinstance(waypoints_xyz, Route3D):
        return np.asarray(waypoints_xyz.waypoints)
    try:
        w = np.array(waypoints_xyz, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"waypoints_xyz must be a (K, 3) array of numbers, got {waypoints_xyz!r}"
        ) from exc
    if w.ndim != 2 or w.shape[1] != 3 or len(w) < 1 or not np.isfinite(w).all():
        raise InvalidInputError(
            f"waypoints_xyz must be a finite (K, 3) array (x, y, altitude) [m], got {w.shape}"
        )
    return w


def verify_route_3d(
    waypoints_xyz: ArrayLike | Route3D,
    airspace: LevelAirspace | Solids,
    *,
    clearance_m: float | None = None,
    area: shapely.Geometry | None = None,
) -> RouteVerification:
    """Check a 3D route exactly against the solids of its airspace.

    Parameters
    ----------
    waypoints_xyz
        (K, 3) waypoints (x, y, altitude above ground) [m], or a :class:`~skyroute.route.route3d.Route3D`.
    airspace
        A :class:`~skyroute.map.level_airspace.LevelAirspace` (its solids, clearance and map area)
        or bare :class:`~skyroute.map.solid.Solids`.
    clearance_m
        Required clearance [m] (horizontal within the solid's band, vertical above and below it);
        default the airspace's, else 0. Touching a solid is a violation even at 0.
    area
        The area the map covers (polygon, local metres); default the airspace's map area. A
        route leaving it is an ``outside_map`` violation.

    Returns
    -------
    RouteVerification
        Violations (nearest first) and the smallest 3D distance to any solid.

    Examples
    --------
    >>> import numpy as np, shapely
    >>> from skyroute.map.solid import Solids
    >>> hall = Solids(np.array([shapely.box(40, -10, 60, 10)]), [0.0], [40.0], ("building",), ("hall",))
    >>> verify_route_3d([(0, 0, 0), (0, 0, 50), (100, 0, 50), (100, 0, 0)], hall).ok   # over it
    True
    >>> bad = verify_route_3d([(0, 0, 0), (0, 0, 30), (100, 0, 30), (100, 0, 0)], hall)
    >>> bad.ok, bad.violations[0].label
    (False, 'hall at 30.0 m')
    """
    w = _xyz(waypoints_xyz)
    if isinstance(airspace, LevelAirspace):
        solids = airspace.solids
        c = airspace.clearance_m if clearance_m is None else clearance_m
        area = area_geometry(airspace.city) if area is None else area
    elif isinstance(airspace, Solids):
        solids = airspace
        c = 0.0 if clearance_m is None else clearance_m
    else:
        raise InvalidInputError(f"airspace must be a LevelAirspace or Solids, got {type(airspace).__name__}")
    if not (isinstance(c, int | float) and math.isfinite(c) and c >= 0):
        raise InvalidInputError(f"clearance_m must be a finite number >= 0, got {clearance_m!r}")
    violations = []
    for seg, j, (x, y, z), d in solids.segment_hits(w, clearance_m=float(c)):
        violations.append(
            Violation(
                _KIND[solids.kinds[j]], int(j), f"{solids.labels[j]} at {z:.1f} m", (x, y), float(d), int(seg)
            )
        )
    if area is not None:
        tol = CLEARANCE_TOLERANCE_M + 1e-9 * max(1.0, *(abs(v) for v in area.bounds))
        line = (
            shapely.LineString(w[:, :2])
            if len(w) > 1 and np.ptp(w[:, :2], axis=0).any()
            else shapely.Point(w[0, :2])
        )
        if not area.buffer(tol).covers(line):
            d = shapely.distance(shapely.points(w[:, :2]), area)
            k = int(np.argmax(d))
            violations.append(
                Violation(
                    "outside_map",
                    -1,
                    "the map area",
                    (float(w[k, 0]), float(w[k, 1])),
                    float(d[k]),
                    max(0, min(k, len(w) - 2)),
                )
            )
    nearest, label = solids.clearance(w)
    return RouteVerification(tuple(violations), nearest, label, float(c), len(solids))


@dataclasses.dataclass(frozen=True)
class RouteMetrics3D:
    """Metrics of a 3D route (:func:`evaluate_route_3d`).

    Attributes
    ----------
    length_m
        Horizontal length [m].
    climb_m, descent_m
        Metres climbed and descended (take-off and landing included).
    objective
        ``J`` of the route [m]: the search's objective of the waypoints (level flight ``(1 + w r)``
        per metre on the leaves' bounds, vertical legs their climb or descent cost plus risk).
    cost
        The search's optimum ``J`` (>= ``objective``).
    peak_risk, cumulative_risk
        Largest risk along the route and its integral [risk x m], each level stretch in its
        level's field (0 at an open level), each vertical leg at the larger of the fields at its ends.
    min_clearance_m
        Smallest 3D distance to any solid [m] (:meth:`~skyroute.map.solid.Solids.clearance`).
    levels_m
        The levels flown, in order.
    """

    length_m: float
    climb_m: float
    descent_m: float
    objective: float
    cost: float
    peak_risk: float
    cumulative_risk: float
    min_clearance_m: float
    levels_m: tuple[float, ...]

    def properties(self) -> dict[str, Any]:
        """JSON-ready properties of a written route (rounded as the 2D ones)."""
        return {
            "length_m": round(self.length_m, 3),
            "climb_m": round(self.climb_m, 3),
            "descent_m": round(self.descent_m, 3),
            "objective": round(self.objective, 3),
            "peak_risk": round(self.peak_risk, 6),
            "cumulative_risk": round(self.cumulative_risk, 4),
            "min_clearance_m": round(self.min_clearance_m, 3),
            "levels_m": list(self.levels_m),
        }


def _risk_at(airspace: LevelAirspace, k: int, xy: NDArray[np.float64]) -> float:
    f = airspace.fields[k]
    return 0.0 if f is None else float(np.atleast_1d(f.risk(xy.reshape(1, 2)))[0])


def evaluate_route_3d(route: Route3D, airspace: LevelAirspace) -> RouteMetrics3D:
    """Metrics of a :class:`~skyroute.route.route3d.Route3D` planned over ``airspace``.

    See :class:`RouteMetrics3D`.
    """
    if not isinstance(route, Route3D):
        raise InvalidInputError(f"route must be a Route3D, got {type(route).__name__}")
    w = np.asarray(route.waypoints)
    z_levels = np.asarray(airspace.levels.altitudes_m)
    length, climb, descent = vertical_profile(w)
    peak, cum = 0.0, 0.0
    i = 0
    n = len(w)
    while i < n - 1:
        a, b = w[i], w[i + 1]
        if a[2] == b[2]:  # a level stretch: as far as the altitude stays
            j = i + 1
            while (
                j < n - 1 and w[j + 1, 2] == a[2] and not (w[j + 1, 0] == w[j, 0] and w[j + 1, 1] == w[j, 1])
            ):
                j += 1
            k = int(np.flatnonzero(z_levels == a[2])[0]) if (z_levels == a[2]).any() else -1
            f = airspace.fields[k] if k >= 0 else airspace.city.field
            if f is not None:
                m = evaluate_route(w[i : j + 1, :2], f)
                peak, cum = max(peak, m.peak_risk), cum + m.cumulative_risk
            i = j
            continue
        # a vertical leg: the larger of the risks of the fields at its two ends (the map's on the ground)
        ends = []
        for zz in (a[2], b[2]):
            hit = np.flatnonzero(z_levels == zz)
            ends.append(
                _risk_at(airspace, int(hit[0]), a[:2])
                if len(hit)
                else float(np.atleast_1d(airspace.city.field.risk(a[:2].reshape(1, 2)))[0])
            )
        r = max(ends)
        peak, cum = max(peak, r), cum + r * abs(b[2] - a[2])
        i += 1
    clearance, _ = airspace.solids.clearance(w)
    return RouteMetrics3D(
        length_m=length,
        climb_m=climb,
        descent_m=descent,
        objective=route.objective,
        cost=route.cost,
        peak_risk=peak,
        cumulative_risk=cum,
        min_clearance_m=clearance,
        levels_m=route.levels_m,
    )
