"""Flight levels in the service (issue 24): a 3D route over the stack a request names.

``POST /v1/maps/{map_id}/routes`` with ``"levels": [30, 60, 90]`` plans over that stack
(:class:`~skyroute.route.level_planner.LevelPlanner`): the route takes off at ``from``, may change
level, lands at ``to``, and is verified exactly in 3D before it is returned. Each map keeps a
:class:`~skyroute.route.level_planner.LevelPlannerCache`: a level's decomposition is built once
whatever stacks ask for it.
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

__all__ = ["MAX_LEVELS", "PlannedRoute3D", "export_levels", "plan_levels"]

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


def _cache(served: Any) -> Any:
    from skyroute.route.level_planner import LevelPlannerCache

    with served._lock:
        cache = served._cache.get("level_planners")
        if cache is None:
            dec = served.decomposition
            cache = LevelPlannerCache(served.geo, min_cell_m=dec.min_cell_m, bound=dec.bound)
            served._cache["level_planners"] = cache
        return cache


def plan_levels(
    served: Any,
    points_lonlat: Sequence[tuple[float, float]],
    *,
    levels: Sequence[float],
    names: Sequence[str] | None = None,
    risk_weight: float = DEFAULT_RISK_WEIGHT,
) -> PlannedRoute3D:
    """Plan a 3D route on a served map (:class:`~skyroute.serve.catalog.ServedMap`) over ``levels`` [m].

    Raises
    ------
    InvalidInputError
        For a bad stack (:class:`~skyroute.map.level.FlightLevels`, at most :data:`MAX_LEVELS`), a
        saved build (levels need the map file), live zones in force (not yet combined with
        levels), vias, or a point off the map or from which no level can be reached.
    NoRouteError
        When no chain of free cells and columns joins the points.
    UnsafeRouteError
        When the route fails the exact 3D check (never returned).
    """
    t0 = time.perf_counter()
    if len(levels) > MAX_LEVELS:
        raise InvalidInputError(f"levels: at most {MAX_LEVELS} levels, got {len(levels)}")
    stack = FlightLevels(tuple(levels))
    if not isinstance(served.geo, CityMap):
        raise InvalidInputError(
            f"map {served.map_id!r} is a saved build of one altitude: levels need the map file "
            "(serve the map itself)"
        )
    if served.view().zones:
        raise InvalidInputError("levels: live zones apply on this map, and levels do not take them yet")
    if len(points_lonlat) != 2:
        raise InvalidInputError("levels: a 3D route goes from 'from' to 'to' (no vias yet)")
    names = list(names) if names is not None else ["from", "to"]
    a, b = (served.to_local(p, n) for p, n in zip(points_lonlat, names, strict=True))
    planner = _cache(served).planner(stack, risk_weight=risk_weight)
    from skyroute.route.checked import checked_level_route

    head = {"name": "skyroute route", "map": served.map_id}
    try:
        checked = checked_level_route(planner, a, b, names=names, refine=True, head=head)
    except InvalidInputError as exc:
        if exc.point is None or exc.detail is None:
            raise
        from skyroute.serve.catalog import PointError

        raise PointError(exc.point, exc.detail, point_index=exc.point_index, reason=exc.reason,
                         xy=exc.xy, obstacle=exc.obstacle) from exc  # fmt: skip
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
    }  # fmt: skip
    return PlannedRoute3D(waypoints_m=w, waypoints_lonlat=lonlat, properties=props)


def export_levels(
    served: Any,
    waypoints_lonlat: Sequence[tuple[float, float]],
    altitudes_m: Sequence[float],
    *,
    levels: Sequence[float],
    properties: dict[str, Any],
) -> PlannedRoute3D:
    """A 3D route the service returned (``POST .../routes`` with ``levels``), checked again for a file.

    ``waypoints_lonlat`` are WGS84 (lon, lat) [degrees], ``altitudes_m`` each waypoint's altitude
    above ground [m] and ``levels`` the stack it was planned over (``properties.flight_levels_m``).
    The waypoints are verified exactly in 3D against that stack's airspace (footprints extruded
    to their height plus the clearance, the map's area) and the route is refused when they fail:
    a file written from the result is the route the page shows, never a new plan.

    Raises
    ------
    InvalidInputError
        For a bad stack, altitudes that do not match the waypoints, or a saved build.
    UnsafeRouteError
        When the waypoints fail the 3D check.
    """
    from skyroute.route.verify3d import verify_route_3d

    stack = FlightLevels(tuple(levels))
    if not isinstance(served.geo, CityMap):
        raise InvalidInputError(f"map {served.map_id!r} is a saved build of one altitude: no 3D routes")
    alt = np.asarray(altitudes_m, dtype=np.float64)
    if alt.shape != (len(waypoints_lonlat),) or not np.isfinite(alt).all() or (alt < 0).any():
        raise InvalidInputError(
            f"properties.altitudes_m must hold one altitude >= 0 [m] per waypoint ({len(waypoints_lonlat)}), "
            f"got {len(alt)}"
        )
    lonlat = np.asarray(waypoints_lonlat, dtype=np.float64)
    way = np.column_stack([np.asarray(served.geo.to_local(lonlat), dtype=np.float64), alt])
    air = _cache(served).planner(stack).airspace
    report = verify_route_3d(way, air)
    report.raise_for_violations(what="the route to export", to_lonlat=served.geo.to_lonlat)
    return PlannedRoute3D(waypoints_m=way, waypoints_lonlat=lonlat, properties=dict(properties))


def _rounded(v: float) -> float | None:
    return round(float(v), 3) if math.isfinite(v) else None
