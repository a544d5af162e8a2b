"""What the web page needs beside a planned route: the points as used, the risk along it, plain errors.

:func:`route_points` says where each point of a request ended up (a point the
planner moved out of a building, ``snap_m``, is returned with how far and which
way it moved, so the page moves its marker); :func:`risk_profile` gives the risk
of each leg of the route's polyline and where its clearance is smallest, so the
page colours the line and marks that place; :func:`user_message` turns a
planning failure into a sentence naming the point the user placed (A, B, via 1)
with what to do, without local metres or search internals.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from typing import Any

import numpy as np

from skyroute._errors import NoRouteError
from skyroute.route.verify import point_clearances, segment_clearances

__all__ = [
    "CLEARANCE_WARNING_M",
    "RISK_WARNING",
    "point_label",
    "risk_profile",
    "route_points",
    "user_message",
]

RISK_WARNING = 0.6
"""Peak risk at or above which the page draws a route in its warning style (the 0.6 zone bound)."""
CLEARANCE_WARNING_M = 5.0
"""Smallest clearance [m] to a building below which the page draws a route in its warning style."""

_COMPASS = ("east", "north-east", "north", "north-west", "west", "south-west", "south", "south-east")
_SAMPLE_STEP_M = 1.0  # [m] spacing of the risk samples along each leg
_MAX_SAMPLES = 4000  # risk samples per route at most


def point_label(field_name: str) -> str:
    """The page's name of a request point: ``from`` -> A, ``to`` -> B, ``via.0`` -> via 1."""
    name = field_name.rsplit(".", 2)[-2:] if "via." in field_name else [field_name.rsplit(".", 1)[-1]]
    if name[0] == "via":
        return f"via {int(name[1]) + 1}"
    return {"from": "A", "to": "B"}.get(name[0], name[0])


def _direction(dx: float, dy: float) -> str:
    k = int(round(math.degrees(math.atan2(dy, dx)) / 45.0)) % 8
    return _COMPASS[k]


def route_points(
    requested_lonlat: Sequence[Sequence[float]],
    names: Sequence[str],
    route_lonlat: np.ndarray,
    route_m: np.ndarray,
    to_local: Any,
) -> list[dict[str, Any]]:
    """Each request point (A, vias, B) with the point the route uses and how it moved.

    ``requested_lonlat`` and the route's waypoints are WGS84 (lon, lat) [degrees];
    ``route_m`` is the route in local metres and ``to_local`` projects (lon, lat)
    to them. A via is matched to the route's nearest waypoint.
    """
    out = []
    req_m = np.asarray(to_local(np.asarray(requested_lonlat, dtype=np.float64)), dtype=np.float64)
    last = len(names) - 1
    for i, (ll, xy, name) in enumerate(zip(requested_lonlat, req_m, names, strict=True)):
        if i == 0:
            k = 0
        elif i == last:
            k = len(route_m) - 1
        else:
            k = int(np.argmin(np.hypot(*(route_m - xy).T)))
        dx, dy = (route_m[k] - xy).tolist()
        moved = math.hypot(dx, dy)
        entry = {
            "field": name,
            "label": point_label(name),
            "requested": [float(ll[0]), float(ll[1])],
            "used": [float(v) for v in route_lonlat[k]],
            "moved_m": round(moved, 1),
            "moved_toward": _direction(dx, dy) if moved >= 0.5 else None,
        }
        out.append(entry)
    return out


def risk_profile(route_m: np.ndarray, field: Any, metrics_map: Any, to_lonlat: Any) -> dict[str, Any]:
    """Peak risk of each leg of the polyline and the place of the smallest clearance.

    ``route_m`` is (K, 2) [m]; ``field`` has ``risk(xy)``; ``metrics_map`` is what
    the clearance is measured to (the map's exact obstacles,
    :func:`skyroute.route.verify.nearest_obstacle`). Returns
    ``{"segment_peak_risk": [K - 1 floats], "min_clearance_lonlat": [lon, lat] | None,
    "min_clearance_segment": int | None, "risk_warning": ..., "clearance_warning_m": ...}``.
    """
    route_m = np.asarray(route_m, dtype=np.float64)
    seg = np.diff(route_m, axis=0)
    lens = np.hypot(seg[:, 0], seg[:, 1])
    total = float(lens.sum())
    step = max(_SAMPLE_STEP_M, total / _MAX_SAMPLES)
    # every leg's samples in one array: leg i has n_i = max(2, ceil(len_i / step) + 1) points at
    # t = k / (n_i - 1) (np.linspace's values, the last exactly 1), one field evaluation for all
    counts = np.maximum(2, np.ceil(lens / step).astype(np.int64) + 1)
    leg = np.repeat(np.arange(len(seg)), counts)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]]) if len(seg) else np.empty(0, dtype=np.int64)
    k = np.arange(len(leg)) - np.repeat(first, counts)
    t = k * np.repeat(1.0 / (counts - 1), counts)
    t[first + counts - 1] = 1.0
    pts = route_m[:-1][leg] + t[:, None] * seg[leg]
    risk = np.asarray(field.risk(pts), dtype=np.float64).reshape(-1) if len(pts) else np.empty(0)
    peaks = [round(float(v), 4) for v in np.maximum.reduceat(risk, first)] if len(seg) else []
    # the leg nearest an obstacle (the first of equals), then its nearest sample (every stride-th)
    clear = segment_clearances(route_m[:-1], route_m[:-1] + seg, metrics_map)  # as (p, p + d) were
    best: tuple[float, int | None, Any] = (math.inf, None, None)
    if len(seg) and float(np.min(clear)) < math.inf:
        i = int(np.argmin(clear))
        mine = pts[first[i] : first[i] + counts[i]]
        stride = max(1, len(mine) // 24)
        j = int(np.argmin(point_clearances(mine[::stride], metrics_map))) * stride
        best = (float(clear[i]), i, mine[j])
    at = None
    if best[2] is not None:
        at = [round(float(v), 8) for v in np.asarray(to_lonlat(best[2]), dtype=np.float64)]
    return {
        "segment_peak_risk": peaks,
        "min_clearance_lonlat": at,
        "min_clearance_segment": best[1],
        "risk_warning": RISK_WARNING,
        "clearance_warning_m": CLEARANCE_WARNING_M,
    }


_INSIDE = re.compile(r"(inside|within the [0-9.]+ m clearance of) (?P<what>[^;:]+)")


def user_message(exc: Exception, field_name: str | None, names: Sequence[str], altitude_m: float) -> str:
    """A planning failure in the user's words: which point, what is wrong, what to do.

    ``field_name`` is the request point the failure is about (None when it is not
    known); ``names`` the request's point names in order; ``altitude_m`` the
    flight altitude [m] (NaN when unknown).
    """
    at = f" at {altitude_m:g} m" if math.isfinite(altitude_m) else ""
    if isinstance(exc, NoRouteError):
        which = getattr(exc, "point", None) or getattr(exc, "field", None)
        if which is not None:
            who = point_label(str(which))
            return f"no way out of the enclosed space around {who}{at} (a walled courtyard?): move {who}"
        labels = [point_label(n) for n in names]
        pair = f"{labels[0]} and {labels[-1]}" if len(labels) == 2 else "the points"
        return (
            f"no way joins {pair}{at}: one of them is in a walled courtyard or an enclosed space; "
            "move it into open air"
        )
    who = point_label(field_name) if field_name else "a point"
    text = str(getattr(exc, "message", None) or exc)
    if "outside the map" in text:
        swap = text.find("; did you swap them?")  # the coordinates swapped back are on the map: say so
        hint = text[swap + 2 :] if swap >= 0 else "place it inside the map's area"
        return f"{who} is outside the map: {hint}"
    if "no free cell" in text:
        return f"{who} is inside a building and no open air is near enough: move {who} or raise 'snap'"
    if "obstacle cell" in text:
        return (
            f"{who} is inside a building: move it into open air, or set 'snap' to move it out automatically"
        )
    m = _INSIDE.search(text)
    if m:
        what = m.group("what").strip()
        if m.group(1) == "inside":
            if "restriction" in what or "zone" in what:  # snapping moves points out of buildings only
                return f"{who} is inside {what}: move it out of the zone"
            hint = "move it into open air, or set 'snap' to move it out automatically"
            return f"{who} is inside {what}: {hint}"
        return f"{who} is too close to {what}{at}: move it a little further away"
    return f"{who}: {text}"
