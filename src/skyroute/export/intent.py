"""A flight's own ASTM F3548-21 operational intent: ``OperationalIntentDetails`` JSON.

The details hold the flight's own volumes (:func:`skyroute.airspace.conflict.own_volumes`:
one Volume4D per leg, its lateral buffer polygon, its altitude band and its ETA window widened
by the buffers) as the standard's data models (``uas_standards.astm.f3548.v21.api``), so the
JSON is what F3548 tools read: outlines as WGS84 ``Polygon`` vertices (lng, lat; no repeated
closing vertex), altitudes ``W84`` in metres (the ground's height above the WGS84 ellipsoid
plus the height above ground), times RFC 3339 in UTC with a ``Z``.

``off_nominal_volumes`` is empty (an Accepted intent has none); ``priority`` is the operator's.
Rounding never shrinks a volume: altitudes are floored/ceiled to the centimetre, times to the
millisecond, and outline vertices are rounded outward-safe: to 1e-7 degree (~1 cm) after growing
each polygon by 2 cm, so rounding never moves an edge inside the flight's buffer.
"""

from __future__ import annotations

import datetime as dt
import json
import math
from typing import Any

import numpy as np
import shapely

from skyroute._errors import InvalidInputError
from skyroute.airspace.conflict import OwnVolumes
from skyroute.common.validate import is_finite_number
from skyroute.map.projection import LocalProjection
from skyroute.route.schedule import format_time

__all__ = ["intent_details", "intent_json"]

_DECIMALS = 7
_GROW_M = 0.02
"""Each outline is grown by 2 cm before its vertices are rounded to 1e-7 degree (<= 1.1 cm)."""


def _api() -> Any:
    from uas_standards.astm.f3548.v21 import api

    return api


def intent_details(
    volumes: OwnVolumes,
    projection: LocalProjection,
    *,
    ground_wgs84_m: float,
    priority: int = 0,
) -> Any:
    """The ``OperationalIntentDetails`` model of a flight's own volumes.

    Parameters
    ----------
    volumes
        The flight's volumes (local metres, altitudes above ground, UTC seconds).
    projection
        The map's local projection (outlines go back to WGS84 lon/lat through it).
    ground_wgs84_m
        Ground height above the WGS84 ellipsoid [m]: F3548 altitudes are W84, so it is required.
    priority
        The intent's priority (F3548 ``Priority``, an integer).

    Raises
    ------
    InvalidInputError
        If ``ground_wgs84_m`` is not a finite number or ``priority`` not an integer.
    """
    if not is_finite_number(ground_wgs84_m):
        raise InvalidInputError(
            "an operational intent needs the ground's height above the WGS84 ellipsoid "
            f"(ground_wgs84_m, CLI --ground-wgs84 M): F3548 altitudes are W84; got {ground_wgs84_m!r}"
        )
    if not (isinstance(priority, int) and not isinstance(priority, bool)):
        raise InvalidInputError(f"priority must be an integer, got {priority!r}")
    api = _api()
    grown = shapely.buffer(volumes.shapes, _GROW_M, quad_segs=2, join_style="mitre")
    out = []
    for k, shape in enumerate(grown):
        ring = np.asarray(shapely.get_coordinates(shapely.get_exterior_ring(shape)))[:-1]
        lonlat = np.round(projection.to_lonlat(ring), _DECIMALS)
        keep = np.r_[True, np.any(np.diff(lonlat, axis=0) != 0, axis=1)]
        lonlat = lonlat[keep]
        if len(lonlat) > 1 and np.all(lonlat[0] == lonlat[-1]):
            lonlat = lonlat[:-1]
        lo, hi = (float(v) + float(ground_wgs84_m) for v in volumes.altitude_m[k])
        t0, t1 = volumes.time_s[k]
        out.append(
            api.Volume4D(
                volume=api.Volume3D(
                    outline_polygon=api.Polygon(
                        vertices=[api.LatLngPoint(lng=float(x), lat=float(y)) for x, y in lonlat]
                    ),
                    altitude_lower=api.Altitude(value=math.floor(lo * 100) / 100, reference="W84", units="M"),
                    altitude_upper=api.Altitude(value=math.ceil(hi * 100) / 100, reference="W84", units="M"),
                ),
                time_start=api.Time(value=_rfc3339(math.floor(t0 * 1000) / 1000), format="RFC3339"),
                time_end=api.Time(value=_rfc3339(math.ceil(t1 * 1000) / 1000), format="RFC3339"),
            )
        )
    return api.OperationalIntentDetails(volumes=out, off_nominal_volumes=[], priority=int(priority))


def _rfc3339(epoch_s: float) -> str:
    """Whole milliseconds (the caller floors starts and ceils ends, so windows never shrink)."""
    return format_time(dt.datetime.fromtimestamp(float(epoch_s), dt.UTC))


def intent_json(details: Any) -> str:
    """``details`` (an ``OperationalIntentDetails``) as JSON text, two-space indented, newline-ended."""
    return json.dumps(details, indent=2, ensure_ascii=False) + "\n"
