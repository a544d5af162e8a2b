"""A deconflicted, checked, timed flight in one call: the Python equivalent of ``skyroute plan --intents``.

:func:`plan_deconflicted` reads others' ASTM F3548 operational intents, indexes them on the
map (:class:`~skyroute.airspace.conflict.IntentIndex`), plans with
:func:`~skyroute.airspace.deconflict.deconflict` on the map's
:class:`~skyroute.airspace.live.LiveAirspace`, then passes the route through the one checked-route
step (:func:`skyroute.route.checked.check_waypoints`: rounded to the written precision,
verified exactly against the map's blocking geometry, measured, timed) and checks the written
route's own volumes against the intents once more. The result carries everything an output
needs: the checked route with its schedule properties, the own volumes (for
:func:`skyroute.export.intent.intent_details`) and the deconfliction outcome.

Coordinates: WGS84 (lon, lat) in, the map's local metres inside; times UTC.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from skyroute._errors import InvalidInputError
from skyroute.airspace.conflict import Buffers, IntentIndex, OwnVolumes, own_volumes
from skyroute.airspace.deconflict import ConflictError, Deconfliction, deconflict
from skyroute.airspace.intent import IntentSet, read_intents
from skyroute.airspace.live import LiveAirspace
from skyroute.map.city_map import CityMap
from skyroute.map.geozone import Zone
from skyroute.route.checked import CheckedRoute, check_waypoints
from skyroute.route.schedule import Schedule

__all__ = ["DeconflictedFlight", "deconfliction_properties", "plan_deconflicted"]


@dataclass(frozen=True, eq=False)
class DeconflictedFlight:
    """A flight planned around others' intents and checked like every route that leaves the library.

    Attributes
    ----------
    checked
        The checked route (:class:`~skyroute.route.checked.CheckedRoute`): its ``timed`` is the
        flight in space and time, its ``properties`` carry the metrics, the schedule
        (``depart``, ``arrive``, ``times``...) and ``deconfliction``.
    volumes
        The checked route's own volumes (what its operational intent publishes).
    deconfliction
        The planner's outcome (strategy, delay, intents avoided, objective).
    """

    checked: CheckedRoute
    volumes: OwnVolumes
    deconfliction: Deconfliction

    @property
    def strategy(self) -> str:
        return self.deconfliction.strategy

    @property
    def delay_s(self) -> float:
        return self.deconfliction.delay_s


def deconfliction_properties(d: Deconfliction, *, priority: int, intents: int) -> dict[str, Any]:
    """The deconfliction outcome every output of a deconflicted route carries (``deconfliction``).

    ``strategy`` (``none``, ``detour``, ``delay``, ``delay+detour``), ``delay_s`` [s] after the
    requested departure, ``avoided`` (intent ids detoured around), ``priority`` (the flight's),
    ``intents`` (how many were given) and ``rounds`` (planning rounds spent).
    """
    return {
        "deconfliction": {
            "strategy": d.strategy,
            "delay_s": round(float(d.delay_s), 3),
            "avoided": list(d.avoided),
            "priority": int(priority),
            "intents": int(intents),
            "rounds": int(d.rounds),
        }
    }


def plan_deconflicted(
    city: CityMap,
    start_lonlat: ArrayLike,
    goal_lonlat: ArrayLike,
    *,
    intents: Any,
    schedule: Schedule,
    priority: int = 0,
    depart_within_s: float = 0.0,
    step_s: float = 60.0,
    buffers: Buffers | None = None,
    ground_wgs84_m: float | None = None,
    zones: Iterable[Zone] = (),
    min_cell_m: float = 4.0,
    snap_m: float | None = None,
    risk_weight: float = 6.0,
    live: LiveAirspace | None = None,
) -> DeconflictedFlight:
    """Plan ``start_lonlat`` -> ``goal_lonlat`` free of others' intents, then check and time it.

    Parameters
    ----------
    city
        The map (from :func:`skyroute.load_city`; its altitude is the cruise altitude above ground).
    start_lonlat, goal_lonlat
        WGS84 (lon, lat) [degrees].
    intents
        Others' operational intents: an :class:`~skyroute.airspace.intent.IntentSet`, or what
        :func:`~skyroute.airspace.intent.read_intents` reads (a path, JSON text, a parsed list).
    schedule
        Requested departure and speeds.
    priority, depart_within_s, step_s, buffers, risk_weight
        As in :func:`~skyroute.airspace.deconflict.deconflict`.
    ground_wgs84_m
        Ground height above the WGS84 ellipsoid [m] (intent altitudes are W84); None: every
        intent volume is taken to span every altitude (conservative).
    zones, min_cell_m
        The live airspace's zones and finest cell [m] (when ``live`` is not given).
    snap_m
        Move an end point inside an obstacle cell to the nearest free cell up to this far [m].
    live
        A live airspace of ``city`` to plan on (its zones apply); default: one built here.

    Returns
    -------
    DeconflictedFlight

    Raises
    ------
    ConflictError
        When no way out within ``depart_within_s`` exists (``conflicts`` names the intents).
    InvalidInputError
        For malformed intents (naming the intent and field) or bad options.
    NoRouteError
        When no route exists even without intents.
    UnsafeRouteError
        When the route fails the exact verification (never expected).

    Examples
    --------
    An intent on the unconstrained route all morning: the route detours around it.

    >>> import skyroute
    >>> from skyroute.route.schedule import Schedule
    >>> city = skyroute.load_city(skyroute.default_map_path(), altitude_m=20.0, radius_m=300.0)
    >>> def intent(lon, lat, half):
    ...     ring = [(lon - half, lat - half / 2), (lon + half, lat - half / 2),
    ...             (lon + half, lat + half / 2), (lon - half, lat + half / 2)]
    ...     when = {"time_start": {"value": "2026-12-22T08:00:00Z", "format": "RFC3339"},
    ...             "time_end": {"value": "2026-12-22T12:00:00Z", "format": "RFC3339"}}
    ...     band = {"altitude_lower": {"value": 0, "reference": "W84", "units": "M"},
    ...             "altitude_upper": {"value": 200, "reference": "W84", "units": "M"}}
    ...     outline = {"outline_polygon": {"vertices": [{"lng": x, "lat": y} for x, y in ring]}}
    ...     return {"reference": {"id": "crane-lift", "state": "Accepted", "version": 1, **when},
    ...             "details": {"priority": 0, "off_nominal_volumes": [],
    ...                         "volumes": [{**when, "volume": {**outline, **band}}]}}
    >>> f = plan_deconflicted(city, (24.9405, 60.1705), (24.9475, 60.1705),
    ...     intents=[intent(24.944158, 60.170745, 0.0001)], schedule=Schedule("2026-12-22T10:00:00Z"),
    ...     ground_wgs84_m=0.0, snap_m=25)
    >>> f.strategy, f.checked.properties["deconfliction"]["avoided"], f.checked.properties["depart"]
    ('detour', ['crane-lift'], '2026-12-22T10:00:00.000Z')

    An intent over the goal, no later departure allowed: no way out, the error names the intent.

    >>> try:
    ...     plan_deconflicted(city, (24.9405, 60.1705), (24.9475, 60.1705),
    ...         intents=[intent(24.9475, 60.1705, 0.0004)], schedule=Schedule("2026-12-22T10:00:00Z"),
    ...         ground_wgs84_m=0.0, snap_m=25)
    ... except ConflictError as exc:
    ...     print(sorted({c.intent_id for c in exc.conflicts}))
    ['crane-lift']
    """
    if not isinstance(city, CityMap) or city.projection is None:
        raise InvalidInputError("city must be a CityMap with a geographic reference (from load_city)")
    if not isinstance(schedule, Schedule):
        raise InvalidInputError(f"schedule must be a Schedule, got {type(schedule).__name__}")
    buffers = Buffers() if buffers is None else buffers
    got = intents if isinstance(intents, IntentSet) else read_intents(intents)
    index = IntentIndex(got, city.projection, ground_wgs84_m=ground_wgs84_m)
    if live is None:
        live = LiveAirspace(
            city, zones=zones, at=schedule.depart, ground_wgs84_m=ground_wgs84_m, min_cell_m=min_cell_m
        )
    start, goal = (
        np.asarray(city.to_local(np.asarray(p, dtype=np.float64)), dtype=np.float64)
        for p in (start_lonlat, goal_lonlat)
    )
    altitude = float(city.altitude_m)
    d = deconflict(
        live,
        start,
        goal,
        index,
        schedule,
        altitude_m=altitude,
        priority=priority,
        depart_within_s=depart_within_s,
        step_s=step_s,
        buffers=buffers,
        risk_weight=risk_weight,
        plan_options={"snap_m": snap_m},
    )
    checked = check_waypoints(
        d.route.waypoints,
        city,
        route=d.route,
        names=("from", "to"),
        zones=live,
        schedule=d.timed.schedule,
        altitude_m=altitude,
        tail=deconfliction_properties(d, priority=priority, intents=len(got)),
    )
    assert checked.timed is not None
    volumes = own_volumes(checked.timed, buffers)
    left = index.conflicts(volumes, priority=priority)
    if left:  # the written (rounded) route: never expected to differ from the planned one
        raise ConflictError(f"the written route meets {left[0].describe()}; refusing it", conflicts=left)
    return DeconflictedFlight(checked=checked, volumes=volumes, deconfliction=d)
