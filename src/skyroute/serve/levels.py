"""Flight levels in the service (issue 24): a 3D route over the stack a request or its map names.

``POST /v1/maps/{map_id}/routes`` with ``"levels": [30, 60, 90]`` plans over that stack
(:class:`~skyroute.route.level_planner.LevelPlanner`), and so does every request without
``levels`` on a map served with levels (``skyroute serve MAP --levels 30,60,90``,
:attr:`skyroute.serve.catalog.ServedMap.levels`): the route takes off at ``from``, may change
level, lands at ``to``, and is verified exactly in 3D before it is returned. Each map keeps a
:class:`~skyroute.route.level_planner.LevelPlannerCache`: a level's decomposition is built once
whatever stacks ask for it. :func:`verify_levels_route` checks a 3D route sent back for export.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

import skyroute
from skyroute._errors import InvalidInputError
from skyroute.graph.cost import DEFAULT_RISK_WEIGHT
from skyroute.map.city_map import CityMap
from skyroute.map.level import FlightLevels

__all__ = ["MAX_LEVELS", "PlannedRoute3D", "level_planner", "plan_levels", "verify_levels_route"]

MAX_LEVELS = 8
"""Most levels a request may name (each new level is a decomposition of the map)."""

_DECIMALS = 8  # (lon, lat) as written, about 1 mm


@dataclass(frozen=True, eq=False)
class PlannedRoute3D:
    """A verified 3D route: waypoints (x, y, altitude) [m], their (lon, lat) and the properties."""

    waypoints_m: NDArray[np.float64]
    waypoints_lonlat: NDArray[np.float64]
    properties: dict[str, Any]

    @property
    def altitudes_m(self) -> NDArray[np.float64]:
        return self.waypoints_m[:, 2]

    def feature(self) -> dict[str, Any]:
        """RFC 7946 Feature: a LineString of [lon, lat]; ``properties.altitudes_m`` per waypoint."""
        from skyroute.export.route3d import route3d_geojson

        props = dict(self.properties)
        name = str(props.pop("name", "skyroute route"))
        return route3d_geojson(self.waypoints_lonlat, self.altitudes_m, properties=props, name=name)

    def document(self, fmt: str) -> str:
        """The route as a ``plan``, ``kml`` or ``gpx`` document (per-waypoint altitudes)."""
        from skyroute.export.route3d import route3d_document

        props = dict(self.properties)
        name = str(props.pop("name", "skyroute route"))
        return route3d_document(fmt, self.waypoints_lonlat, self.altitudes_m, properties=props, name=name)


def level_planner(served: Any, levels: FlightLevels, *, risk_weight: float = DEFAULT_RISK_WEIGHT) -> Any:
    """The :class:`~skyroute.route.level_planner.LevelPlanner` of ``levels`` on a served map (cached)."""
    return served.level_planners().planner(levels, risk_weight=risk_weight)


def verify_levels_route(served: Any, waypoints_xyz: NDArray[np.float64]) -> Any:
    """Check a 3D route (x, y, altitude above ground) [m] exactly against the served map's solids.

    The same check as a planned 3D route's (:func:`~skyroute.route.verify3d.verify_route_3d`: every
    building extruded to its height, the restrictions, the map's clearance and area); returns its
    :class:`~skyroute.route.verify.RouteVerification`; live zones in force count, in their bands.
    """
    from skyroute.route.verify import area_geometry
    from skyroute.route.verify3d import verify_route_3d

    return verify_route_3d(
        waypoints_xyz,
        served.level_solids(),
        clearance_m=float(served.geo.clearance_m),
        area=area_geometry(served.geo),
    )


def plan_levels(
    served: Any,
    points_lonlat: Sequence[tuple[float, float]],
    *,
    levels: Sequence[float] | None = None,
    names: Sequence[str] | None = None,
    risk_weight: float = DEFAULT_RISK_WEIGHT,
    schedule: Any = None,
    intents: Any = None,
    priority: int = 0,
    depart_within_s: float = 0.0,
    ground_wgs84_m: float | None = None,
) -> PlannedRoute3D:
    """Plan a 3D route on a served map (:class:`~skyroute.serve.catalog.ServedMap`) over ``levels`` [m].

    ``levels`` None: the map's own levels (:attr:`~skyroute.serve.catalog.ServedMap.levels`).
    Given a :class:`~skyroute.route.schedule.Schedule` the route is timed (a time per waypoint,
    climb and descent rates on the vertical legs); given ``intents`` (others' F3548 operational
    intents, as :func:`~skyroute.airspace.intent.read_intents` reads them) it is deconflicted
    (:func:`~skyroute.airspace.level_deconflict.deconflict_levels`: level change, detour, later
    departure within ``depart_within_s`` [s]; ``ground_wgs84_m`` converts their W84 altitudes),
    then checked on the airspace without intents and its own volumes checked once more.

    Raises
    ------
    ConflictError
        When no way out within ``depart_within_s`` exists (``conflicts`` names the intents).
    InvalidInputError
        For malformed intents (naming the intent and field), a bad stack
        (:class:`~skyroute.map.level.FlightLevels`, at most :data:`MAX_LEVELS`), a saved build
        (levels need the map file), vias, or a point off the map or from which no level can be
        reached. Live zones of the map apply at the levels their bands cover.
    NoRouteError
        When no chain of free cells and columns joins the points.
    UnsafeRouteError
        When the route fails the exact 3D check (never returned).
    """
    t0 = time.perf_counter()
    if levels is None:
        if served.levels is None:
            raise InvalidInputError(f"levels: map {served.map_id!r} has no flight levels; name them")
        stack = served.levels
    else:
        if len(levels) > MAX_LEVELS:
            raise InvalidInputError(f"levels: at most {MAX_LEVELS} levels, got {len(levels)}")
        try:
            clearance = float(getattr(served.geo, "clearance_m", 0.0) or 0.0)
            stack = FlightLevels(tuple(levels)).check_clearance(clearance)
        except InvalidInputError as exc:
            raise InvalidInputError(f"levels: {exc}") from exc
    if not isinstance(served.geo, CityMap):
        raise InvalidInputError(
            f"map {served.map_id!r} is a saved build of one altitude: levels need the map file "
            "(serve the map itself)"
        )
    if len(points_lonlat) != 2:
        raise InvalidInputError("levels: a 3D route goes from 'from' to 'to' (no vias yet)")
    names = list(names) if names is not None else ["from", "to"]
    a, b = (served.to_local(p, n) for p, n in zip(points_lonlat, names, strict=True))
    index = None
    if intents is not None:  # malformed intents: one error naming the intent and field, before planning
        from skyroute.airspace.conflict import IntentIndex
        from skyroute.airspace.intent import IntentSet, read_intents

        got = intents if isinstance(intents, IntentSet) else read_intents(intents, name="intents")
        index = IntentIndex(got, served.geo.projection, ground_wgs84_m=ground_wgs84_m)
    planner = level_planner(served, stack, risk_weight=risk_weight)

    head = {"name": "skyroute route", "map": served.map_id}
    try:
        checked = _checked(planner, a, b, names, head, schedule, index, priority, depart_within_s)
    except InvalidInputError as exc:
        if exc.point is None or exc.detail is None:
            raise
        from skyroute.serve.catalog import PointError

        raise PointError(
            exc.point,
            exc.detail,
            point_index=exc.point_index,
            reason=exc.reason,
            xy=exc.xy,
            obstacle=exc.obstacle,
        ) from exc
    report, route, w = checked.report, checked.route, checked.waypoints_m
    lonlat = checked.waypoints_lonlat
    props = {
        **checked.properties, "flight_levels_m": list(stack.altitudes_m),
        "verified_clearance_m": _rounded(report.min_clearance_m), "required_clearance_m": report.clearance_m,
        "planning_time_s": round(time.perf_counter() - t0, 6), "search_time_s": round(route.search_s, 6),
        "waypoints": len(w), "risk_weight": float(risk_weight),
        "climb_cost": round(planner.vertical.climb_cost, 6),
        "descent_cost": round(planner.vertical.descent_cost, 6),
        "verified": True, "planner": f"skyroute {skyroute.__version__}",
        "zones_applied": sorted({z for zs in planner.airspace.zones_applied for z in zs}),
    }  # fmt: skip
    return PlannedRoute3D(waypoints_m=w, waypoints_lonlat=lonlat, properties=props)


def _rounded(v: float) -> float | None:
    return round(float(v), 3) if math.isfinite(v) else None


def _checked(
    planner: Any,
    a: Any,
    b: Any,
    names: Sequence[str],
    head: dict[str, Any],
    schedule: Any,
    index: Any,
    priority: int,
    depart_within_s: float,
) -> Any:
    """The one checked-route step of the 3D route; deconflicted first when ``index`` is given."""
    from skyroute.route.checked import check_level_route, checked_level_route

    if index is None:
        return checked_level_route(planner, a, b, names=names, refine=True, head=head, schedule=schedule)
    from skyroute.airspace.conflict import Buffers, own_volumes
    from skyroute.airspace.deconflict import ConflictError
    from skyroute.airspace.flight import deconfliction_properties
    from skyroute.airspace.level_deconflict import deconflict_levels
    from skyroute.route.schedule import Schedule

    schedule = schedule if schedule is not None else Schedule.now()
    d = deconflict_levels(
        planner, a, b, index, schedule, priority=priority, depart_within_s=depart_within_s, refine=True
    )
    tail = deconfliction_properties(d, priority=priority, intents=len(index.intents))
    checked = check_level_route(
        d.route, planner.airspace, names=names, head=head, tail=tail, schedule=d.timed.schedule
    )
    left = index.conflicts(own_volumes(checked.timed, Buffers()), priority=priority)
    if left:  # the written (rounded) route: never expected to differ from the planned one
        raise ConflictError(f"the written route meets {left[0].describe()}; refusing it", conflicts=left)
    return checked
