"""One checked-route step: plan -> round to the written precision -> verify -> metrics -> properties.

Every entry point that hands a route out (``skyroute plan``, the service, a
batch worker, the demo, the offline HTML map) goes through here, so a route
that leaves the library is always the one that was verified and measured:

1. plan through the points (start, vias..., goal) with :meth:`skyroute.Planner.plan_via`;
2. round the waypoints' (lon, lat) to the written precision (:data:`LONLAT_DECIMALS`,
   about 1 mm) and project them back to local metres: these are the waypoints
   verified, measured and written;
3. check them against the caller's live zones, when it has some, and verify them
   exactly against the blocking geometry (:func:`skyroute.route.verify.verify_route`:
   blocking footprints, no-fly restrictions, the clearance, the map's area);
4. evaluate their metrics (:func:`skyroute.evaluate_route`);
5. assemble the properties every output carries.

A route's new dimensions (flight levels, times) are added here, once: given a
:class:`~skyroute.route.schedule.Schedule` (and the cruise altitude), the step times the
checked waypoints (:class:`~skyroute.route.schedule.TimedRoute`, take-off and landing
legs included) and every output carries :func:`schedule_properties`.

Errors say which point, leg, building or zone as attributes (see
:class:`skyroute.InvalidInputError` and :class:`skyroute.NoRouteError`); the
points are named by ``names`` (default ``"from"``, ``"via.0"``, ..., ``"to"``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError, NoRouteError
from skyroute.route.metrics import RouteMetrics, evaluate_route
from skyroute.route.planner import Planner, point_name
from skyroute.route.route import Route
from skyroute.route.schedule import Schedule, TimedRoute, format_time
from skyroute.route.verify import RouteVerification, verify_route

__all__ = [
    "LONLAT_DECIMALS",
    "CheckedRoute",
    "check_level_route",
    "check_waypoints",
    "checked_level_route",
    "checked_route",
    "metric_properties",
    "schedule_properties",
]

LONLAT_DECIMALS = 8
"""Decimals of the written (lon, lat) [degrees] (1e-8 degrees is about 1 mm): the rounded
waypoints, projected back to local metres, are the ones verified and measured."""

Tail = Mapping[str, Any] | Callable[["CheckedRoute"], Mapping[str, Any]]
"""Properties after the metrics: a mapping, or a callable of the checked route (without them yet)."""


@dataclass(frozen=True, eq=False)
class CheckedRoute:
    """A route as it leaves the library: planned, rounded, verified and measured.

    Attributes
    ----------
    route : Route or None
        The route as planned (legs joined; ``waypoints`` before rounding); None
        for waypoints checked with :func:`check_waypoints`.
    waypoints_m : ndarray, shape (K, 2)
        The waypoints verified and measured, in the map's local metres [m]: the
        written (rounded) (lon, lat) projected back, or the planned ones when the
        map has no geographic reference or no rounding was asked for.
    waypoints_lonlat : ndarray, shape (K, 2), or None
        The same waypoints as written, WGS84 (lon, lat) [degrees]; None without a
        geographic reference.
    report : RouteVerification
        The exact verification of ``waypoints_m`` (``report.ok`` unless the step was
        asked not to refuse a failing route).
    metrics : RouteMetrics
        Length, risk and clearance of ``waypoints_m``.
    properties : dict
        What every output carries: the caller's leading facts, then
        :func:`metric_properties`, then the caller's trailing facts.
    names : tuple of str
        The points' names (start, vias..., goal); empty for :func:`check_waypoints`.
    zone_check : object or None
        The live zones' check of ``waypoints_m`` (``check_route`` of the ``zones``
        given), None without zones.
    timed : TimedRoute or None
        ``waypoints_m`` in space and time when a schedule was given: for a route at one
        altitude with a take-off at the first waypoint and a landing at the last (both vertical
        legs to the cruise altitude), for a 3D route (:func:`check_level_route`) its (K, 3)
        waypoints as they are (they start and end on the ground).
    """

    route: Route | None
    waypoints_m: NDArray[np.float64]
    waypoints_lonlat: NDArray[np.float64] | None
    report: RouteVerification
    metrics: RouteMetrics
    properties: dict[str, Any]
    names: tuple[str, ...] = ()
    zone_check: Any = None
    timed: TimedRoute | None = None

    def __post_init__(self) -> None:
        w = self.waypoints_m
        # (K, 3) for a 3D route over flight levels (x, y, altitude above ground), issue 24
        if not isinstance(w, np.ndarray) or w.ndim != 2 or w.shape[1] not in (2, 3) or len(w) < 1:
            raise InvalidInputError(f"waypoints_m must be a (K, 2) or (K, 3) array [m], got {np.shape(w)}")
        ll = self.waypoints_lonlat
        if ll is not None and np.shape(ll) != (len(w), 2):
            raise InvalidInputError(
                f"waypoints_lonlat must be ({len(w)}, 2) like waypoints_m, got {np.shape(ll)}"
            )

    @property
    def ok(self) -> bool:
        """Whether the route passed the exact verification."""
        return bool(self.report.ok)


def metric_properties(metrics: RouteMetrics) -> dict[str, Any]:
    """The metrics every route output carries, rounded as written.

    ``length_m`` [m] to 1 mm, ``peak_risk`` to 1e-6, ``cumulative_risk`` [m] to 1e-4,
    ``min_clearance_m`` [m] to 1 mm (None when not finite: nothing to clear).
    """
    clear = metrics.min_clearance_m
    return {
        "length_m": round(metrics.length_m, 3),
        "peak_risk": round(metrics.peak_risk, 6),
        "cumulative_risk": round(metrics.cumulative_risk, 4),
        "min_clearance_m": round(clear, 3) if math.isfinite(clear) else None,
    }


def schedule_properties(timed: TimedRoute, *, ground_points: bool = False) -> dict[str, Any]:
    """The schedule every timed route output carries (times RFC 3339, UTC, to the millisecond).

    ``depart`` is the take-off from the ground at the first waypoint and ``arrive`` the
    touch-down at the last one; ``times`` holds one ETA per written waypoint: for a route at one
    altitude (whose written waypoints are the cruise ones) the first after the climb and the last
    before the descent; with ``ground_points`` (a 3D route over flight levels, whose written
    waypoints start and end on the ground) one per timed waypoint, ``times[0]`` = ``depart``.
    ``duration_s`` [s] is take-off to touch-down; ``speed_m_s``, ``climb_m_s``, ``descent_m_s``
    are the schedule's speeds [m/s]. A flight at altitude 0 has no vertical legs: ``times[0]`` is
    ``depart``, ``times[-1]`` ``arrive``.
    """
    times = [format_time(t) for t in timed.times]
    vertical = len(timed.waypoints) >= 2 and timed.waypoints[0, 2] == 0 and timed.waypoints[1, 2] > 0
    cruise = times[1:-1] if vertical and not ground_points else times
    s = timed.schedule
    return {
        "depart": times[0],
        "arrive": times[-1],
        "times": cruise,
        "duration_s": round(timed.duration_s, 3),
        "speed_m_s": s.speed_m_s,
        "climb_m_s": s.climb_m_s,
        "descent_m_s": s.descent_m_s,
    }


def checked_route(
    planner: Planner,
    points: Sequence[ArrayLike],
    *,
    against: Any,
    geo: Any = None,
    names: Sequence[str] | None = None,
    smooth: bool = True,
    snap_m: float | None = None,
    refine: bool | None = None,
    suboptimality: float = 0.0,
    decimals: int | None = LONLAT_DECIMALS,
    zones: Any = None,
    verify: Callable[[NDArray[np.float64]], RouteVerification] | None = None,
    what: str = "the planned route",
    metrics_map: Any = None,
    metrics_step_m: float = 0.25,
    head: Mapping[str, Any] | None = None,
    tail: Tail | None = None,
    schedule: Schedule | None = None,
    altitude_m: float | None = None,
) -> CheckedRoute:
    """Plan through ``points``, round, verify, measure and describe the route.

    Parameters
    ----------
    planner
        The planner (its decomposition is in the map's local metres).
    points
        Start, vias..., goal: (x, y) [m] in the planner's local metres.
    against
        What the route is verified against: a CityMap or saved build (its exact
        blocking geometry), as :func:`~skyroute.route.verify.verify_route` takes it.
    geo
        The geographic reference for rounding (``to_lonlat`` / ``to_local``);
        default ``against`` when it has one (a ``projection``), else no rounding.
    names
        The points' names in errors and :attr:`CheckedRoute.names`; default
        ``"from"``, ``"via.0"``, ..., ``"to"`` (:func:`~skyroute.route.planner.point_name`).
    smooth, snap_m, refine, suboptimality
        Planning options (:meth:`skyroute.Planner.plan_via`).
    decimals
        Decimals of the written (lon, lat) [degrees]; None writes them unrounded.
    zones
        Live zones (an object with ``check_route(waypoints)``, e.g.
        :class:`skyroute.airspace.LiveAirspace`) the route must clear; None: none.
    verify
        The exact verification of the rounded waypoints [m], if not
        ``verify_route(waypoints, against)``; it may raise its own error for a failing route.
    what
        How a refused route is named in the error message.
    metrics_map
        What the metrics are evaluated against (default ``against``).
    metrics_step_m
        Sampling step [m] of the peak risk (:func:`skyroute.evaluate_route`).
    head, tail
        Properties before and after :func:`metric_properties`; ``tail`` may be a
        callable of the checked route (its ``properties`` still empty).
    schedule, altitude_m
        When a :class:`~skyroute.route.schedule.Schedule` is given, the checked waypoints
        are timed as flown at ``altitude_m`` [m above ground] (required with it) and the
        properties carry :func:`schedule_properties` after the metrics.

    Returns
    -------
    CheckedRoute

    Raises
    ------
    InvalidInputError
        For a bad point: ``point`` is its name in ``names``, ``point_index`` its index.
    NoRouteError
        When no route joins two consecutive points (``leg``, ``from_point``, ``to_point``),
        or the route fails the live zones' check.
    UnsafeRouteError
        When the route fails the exact verification (``report`` says where); or the
        error ``verify`` raises.

    Examples
    --------
    A 40 m x 30 m room (local metres, no geographic reference: no rounding) with a pillar:

    >>> import shapely, skyroute
    >>> pillar = skyroute.Unit(shapely.box(18, 12, 22, 18), 4.0)
    >>> room = skyroute.RiskField([pillar], extent=(0.0, 0.0, 40.0, 30.0))
    >>> planner = skyroute.Planner(skyroute.decompose(room, min_cell_m=0.5))
    >>> c = checked_route(planner, [(5.0, 5.0), (35.0, 25.0)], against=room)
    >>> c.ok, c.names, c.waypoints_lonlat is None
    (True, ('from', 'to'), True)

    A goal inside the pillar: the error names it.

    >>> try:
    ...     checked_route(planner, [(5.0, 5.0), (20.0, 15.0)], against=room)
    ... except skyroute.InvalidInputError as exc:
    ...     print(exc.point, exc.point_index, exc.reason)
    to 1 obstacle
    """
    names = _names(names, len(points))
    try:
        route = planner.plan_via(
            points, smooth=smooth, snap_m=snap_m, refine=refine, suboptimality=suboptimality
        )
    except InvalidInputError as exc:
        if exc.point_index is not None:
            exc.point = names[exc.point_index]
        raise
    except NoRouteError as exc:
        if exc.leg is not None:
            exc.from_point, exc.to_point = names[exc.leg], names[exc.leg + 1]
        raise
    return check_waypoints(
        route.waypoints,
        against,
        route=route,
        names=names,
        geo=geo,
        decimals=decimals,
        zones=zones,
        verify=verify,
        what=what,
        metrics_map=metrics_map,
        metrics_step_m=metrics_step_m,
        head=head,
        tail=tail,
        schedule=schedule,
        altitude_m=altitude_m,
    )


def check_waypoints(
    waypoints_m: ArrayLike,
    against: Any,
    *,
    route: Route | None = None,
    names: Sequence[str] = (),
    geo: Any = None,
    decimals: int | None = LONLAT_DECIMALS,
    zones: Any = None,
    verify: Callable[[NDArray[np.float64]], RouteVerification] | None = None,
    refuse: bool = True,
    what: str = "the planned route",
    metrics_map: Any = None,
    metrics_step_m: float = 0.25,
    head: Mapping[str, Any] | None = None,
    tail: Tail | None = None,
    schedule: Schedule | None = None,
    altitude_m: float | None = None,
) -> CheckedRoute:
    """The checked-route step after planning: round, verify, measure, describe given waypoints.

    ``waypoints_m`` is (K, 2) [m] in the local metres of ``against``; the other
    parameters are those of :func:`checked_route`. With ``refuse=False`` a route
    that fails the verification is returned (``ok`` False) instead of raised: for
    drawing someone else's route and flagging it.
    """
    way = np.asarray(waypoints_m, dtype=np.float64)
    if way.ndim != 2 or way.shape[1] != 2 or len(way) < 1 or not np.isfinite(way).all():
        raise InvalidInputError(f"waypoints_m must be finite (K, 2) [m], got shape {way.shape}")
    if schedule is not None and altitude_m is None:
        raise InvalidInputError(
            "a schedule needs altitude_m (the cruise altitude above ground [m]) to time the route"
        )
    if geo is None and getattr(against, "projection", None) is not None:
        geo = against
    lonlat = None
    if geo is not None:
        # what is written is what is verified: (lon, lat) rounded to the written precision and
        # projected back, so "24.939999999999998" never reaches a file
        lonlat = np.asarray(geo.to_lonlat(way), dtype=np.float64)
        if decimals is not None:
            lonlat = np.round(lonlat, decimals)
            way = np.asarray(geo.to_local(lonlat), dtype=np.float64)
    zone_check = None
    if zones is not None:  # the exact zone check; the planner never enters a zone-0 cell: a safety net
        zone_check = zones.check_route(way)
        if not zone_check.clear:
            raise NoRouteError(f"the planned route fails the zone check, refusing it: {zone_check.summary()}")
    # the exact safety check against the map's footprints and restrictions
    report = verify(way) if verify is not None else verify_route(way, against)
    if refuse:
        report.raise_for_violations(what=what, to_lonlat=None if geo is None else geo.to_lonlat)
    # risk from the field; clearance to the exact obstacles
    metrics = evaluate_route(way, against if metrics_map is None else metrics_map, step_m=metrics_step_m)
    timed = None if schedule is None else TimedRoute.of(way, schedule, altitude_m=altitude_m)
    checked = CheckedRoute(
        route=route,
        waypoints_m=way,
        waypoints_lonlat=lonlat,
        report=report,
        metrics=metrics,
        properties={},
        names=tuple(names),
        zone_check=zone_check,
        timed=timed,
    )
    props = {**(head or {}), **metric_properties(metrics)}
    if timed is not None:
        props.update(schedule_properties(timed))
    if tail is not None:
        props.update(tail(checked) if callable(tail) else tail)
    return dataclasses.replace(checked, properties=props)


def _names(names: Sequence[str] | None, count: int) -> list[str]:
    if count < 2:
        raise InvalidInputError(f"a route needs at least 2 points, got {count}")
    if names is None:
        return [point_name(i, count) for i in range(count)]
    out = [str(n) for n in names]
    if len(out) != count:
        raise InvalidInputError(f"names must name each of the {count} points, got {len(out)} names")
    return out


def checked_level_route(
    planner: Any,
    start: ArrayLike,
    goal: ArrayLike,
    *,
    names: Sequence[str] | None = None,
    smooth: bool = True,
    refine: bool = False,
    decimals: int | None = LONLAT_DECIMALS,
    what: str = "the planned route",
    head: Mapping[str, Any] | None = None,
    tail: Tail | None = None,
    schedule: Schedule | None = None,
) -> CheckedRoute:
    """The checked-route step of a 3D route over flight levels (issue 24).

    Plan with a :class:`~skyroute.route.level_planner.LevelPlanner` from the ground at ``start`` to
    the ground at ``goal`` ((x, y) [m]), then :func:`check_level_route`: round the (lon, lat) to
    the written precision and project them back (altitudes kept), verify them exactly in 3D
    (:func:`~skyroute.route.verify3d.verify_route_3d`: footprints extruded to their height plus
    the clearance, zones as their bands, the map's area), measure them
    (:func:`~skyroute.route.verify3d.evaluate_route_3d`) and describe them. The result's
    ``waypoints_m`` are (K, 3) (x, y, altitude above ground) [m], ``route`` the
    :class:`~skyroute.route.route3d.Route3D` as verified, ``metrics`` a
    :class:`~skyroute.route.verify3d.RouteMetrics3D`; its properties carry ``length_m``
    (horizontal), ``climb_m``, ``descent_m``, ``objective``, ``levels_m`` and the risk. Given a
    :class:`~skyroute.route.schedule.Schedule`, the checked waypoints are timed (cruise speed on
    the horizontal legs, climb and descent rates on the vertical ones: take-off, level changes,
    landing) and the properties carry :func:`schedule_properties` (one time per written waypoint,
    the ground points included).

    Raises
    ------
    InvalidInputError, NoRouteError
        As :meth:`~skyroute.route.level_planner.LevelPlanner.plan`; ``point_index`` names the
        point (0 the start, 1 the goal).
    UnsafeRouteError
        When the rounded route fails the exact 3D check (never returned).
    """
    labels = _names(names, 2)
    try:
        route = planner.plan(start, goal, smooth=smooth, refine=refine)
    except InvalidInputError as exc:
        if exc.point_index is not None:  # the caller's name for the point
            exc.point = labels[exc.point_index]
        raise
    except NoRouteError as exc:
        exc.from_point, exc.to_point = labels[0], labels[1]
        raise
    return check_level_route(
        route,
        planner.airspace,
        names=labels,
        decimals=decimals,
        what=what,
        head=head,
        tail=tail,
        schedule=schedule,
    )


def check_level_route(
    route: Any,
    airspace: Any,
    *,
    names: Sequence[str] = ("from", "to"),
    decimals: int | None = LONLAT_DECIMALS,
    what: str = "the planned route",
    head: Mapping[str, Any] | None = None,
    tail: Tail | None = None,
    schedule: Schedule | None = None,
) -> CheckedRoute:
    """The checked-route step after planning a 3D route: round, verify in 3D, measure, time, describe.

    ``route`` is a :class:`~skyroute.route.route3d.Route3D` over ``airspace`` (a
    :class:`~skyroute.map.level_airspace.LevelAirspace`: what it is verified and measured
    against, whatever the route was planned around); the other parameters are those of
    :func:`checked_level_route`.
    """
    from skyroute.route.verify3d import evaluate_route_3d, verify_route_3d

    geo = airspace.city if getattr(airspace.city, "projection", None) is not None else None
    way = np.asarray(route.waypoints, dtype=np.float64)
    lonlat = None
    if geo is not None:
        lonlat = np.asarray(geo.to_lonlat(way[:, :2]), dtype=np.float64)
        if decimals is not None:
            lonlat = np.round(lonlat, decimals)
            way = np.column_stack([np.asarray(geo.to_local(lonlat), dtype=np.float64), way[:, 2]])
    report = verify_route_3d(way, airspace)
    report.raise_for_violations(what=what, to_lonlat=None if geo is None else geo.to_lonlat)
    checked_route3d = dataclasses.replace(route, waypoints=way)
    metrics = evaluate_route_3d(checked_route3d, airspace)
    timed = None if schedule is None else TimedRoute.of(way, schedule)
    checked = CheckedRoute(
        route=checked_route3d,
        waypoints_m=way,
        waypoints_lonlat=lonlat,
        report=report,  # type: ignore[arg-type]
        metrics=metrics,
        properties={},
        names=tuple(names),
        timed=timed,  # type: ignore[arg-type]
    )
    props = {**(head or {}), **metrics.properties(), "search_cost": round(route.cost, 3)}
    if timed is not None:
        props.update(schedule_properties(timed, ground_points=True))
    if tail is not None:
        props.update(tail(checked) if callable(tail) else tail)
    return dataclasses.replace(checked, properties=props)
