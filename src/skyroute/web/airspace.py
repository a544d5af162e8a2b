"""The planned route's own 4D volumes as the web planner draws them (issue 25).

A route the service returns is timed (``depart``, ``times``); its operational intent is a set of
4D volumes that wholly contain the flight: one per leg, the leg buffered laterally, vertically
and in time (:func:`skyroute.airspace.conflict.own_volumes`, the default
:class:`~skyroute.airspace.conflict.Buffers` the deconfliction uses). :func:`route_volumes` gives
them as plain JSON in WGS84 (lon, lat), altitudes above ground [m] and RFC 3339 times, so the
page can draw them under its time slider; others' intents reach the page as F3548 JSON and are
drawn by ``static/airspace.js`` itself.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike

from skyroute._errors import InvalidInputError
from skyroute.airspace.conflict import Buffers, own_volumes
from skyroute.route.schedule import Schedule, TimedRoute, format_time
from skyroute.web.layers import LONLAT_DECIMALS

__all__ = ["route_schedule", "route_volumes"]


def route_schedule(properties: Mapping[str, Any]) -> Schedule:
    """The :class:`~skyroute.route.schedule.Schedule` a route's properties describe.

    ``depart`` (RFC 3339) and the speeds ``speed_m_s``, ``climb_m_s``, ``descent_m_s`` [m/s], as
    :func:`skyroute.route.checked.schedule_properties` writes them (a speed that is missing takes
    its default).

    Raises
    ------
    InvalidInputError
        When ``depart`` is missing or not an RFC 3339 time.

    Examples
    --------
    >>> route_schedule({"depart": "2026-12-22T10:00:00Z", "speed_m_s": 12.0}).speed_m_s
    12.0
    >>> route_schedule({"times": []})
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: the route has no departure time (properties.depart)
    """
    if not isinstance(properties.get("depart"), str):
        raise InvalidInputError("the route has no departure time (properties.depart)")
    speeds = {k: properties[k] for k in ("speed_m_s", "climb_m_s", "descent_m_s") if properties.get(k)}
    return Schedule(properties["depart"], **speeds)


def route_volumes(
    waypoints_m: ArrayLike,
    schedule: Schedule,
    *,
    to_lonlat: Callable[[Any], Any],
    altitude_m: float | None = None,
    buffers: Buffers | None = None,
) -> list[dict[str, Any]]:
    """The route's own volumes, one per leg: ``{"leg", "outline", "altitude_m", "start", "end"}``.

    Parameters
    ----------
    waypoints_m
        (K, 2) waypoints [m] in the map's local metres, flown at ``altitude_m`` with a take-off
        and a landing, or (K, 3) with each waypoint's altitude above ground [m].
    schedule
        The flight's departure and speeds.
    to_lonlat
        The map's local metres -> WGS84 (lon, lat) [degrees].
    altitude_m
        Cruise altitude above ground [m] of 2D waypoints.
    buffers
        Lateral, vertical [m] and time [s] buffers (default: those of the deconfliction).

    Returns
    -------
    list of dict
        ``outline``: the volume's ring as [lon, lat] pairs (closed); ``altitude_m``: [lower,
        upper] above ground [m]; ``start``, ``end``: RFC 3339 (UTC); ``leg``: the index of the
        route leg it contains (0 is the take-off of a 2D route).

    Examples
    --------
    >>> from skyroute.map.projection import LocalProjection
    >>> proj = LocalProjection.from_center(24.94, 60.17)
    >>> vols = route_volumes([[0.0, 0.0], [100.0, 0.0]], Schedule("2026-12-22T10:00:00Z"),
    ...                      to_lonlat=proj.to_lonlat, altitude_m=30.0)
    >>> [v["leg"] for v in vols], vols[1]["altitude_m"], vols[0]["start"]
    ([0, 1, 2], [20.0, 40.0], '2026-12-22T09:59:30.000Z')
    """
    timed = TimedRoute.of(waypoints_m, schedule, altitude_m=altitude_m)
    vols = own_volumes(timed, Buffers() if buffers is None else buffers)
    if not len(vols.shapes):
        return []
    # every ring projected in one call and rounded once (a call per ring cost most of the time)
    xy, owner = shapely.get_coordinates(shapely.get_exterior_ring(vols.shapes), return_index=True)
    lonlat = np.round(
        np.asarray(to_lonlat(np.asarray(xy, dtype=np.float64)), dtype=np.float64), LONLAT_DECIMALS
    )
    rings = np.split(lonlat, np.flatnonzero(np.diff(owner)) + 1)
    bands = np.round(np.asarray(vols.altitude_m, dtype=np.float64), 2).tolist()
    return [
        {
            "leg": int(leg),
            "outline": ring.tolist(),
            "altitude_m": band,
            "start": format_time(dt.datetime.fromtimestamp(float(window[0]), dt.UTC)),
            "end": format_time(dt.datetime.fromtimestamp(float(window[1]), dt.UTC)),
        }
        for ring, band, window, leg in zip(rings, bands, vols.time_s, vols.leg, strict=True)
    ]
