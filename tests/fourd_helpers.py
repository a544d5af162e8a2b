"""An independent 4D conflict test: a flight against others' intents, from raw data only.

Nothing here uses skyroute's schedule, own-volume, intent-reader or index code: the flight's times
come from its waypoints and speeds, each leg's occupied volume is built here (a shapely buffer
of the leg, its altitude band, its time window, each widened by the buffers), and each intent
volume is read straight from the F3548 JSON (polygon vertices or circle, W84 altitudes minus the
ground's, RFC 3339 times; off-nominal volumes of Nonconforming and Contingent intents count).
Shared by the deconfliction tests and ``benchmarks/bench_intents.py``.
"""

from __future__ import annotations

import datetime as dt

import numpy as np
import shapely

_COUNTED = {"Accepted", "Activated", "Nonconforming", "Contingent"}


def leg_times(waypoints_xyz, *, speed, climb, descent):  # type: ignore[no-untyped-def]
    """Seconds after departure at each waypoint: each leg the slower of its horizontal and vertical times."""
    w = np.asarray(waypoints_xyz, dtype=float)
    out = [0.0]
    for a, b in zip(w[:-1], w[1:], strict=True):
        horizontal = float(np.hypot(b[0] - a[0], b[1] - a[1])) / speed
        dz = float(b[2] - a[2])
        vertical = dz / climb if dz > 0 else -dz / descent
        out.append(out[-1] + max(horizontal, vertical))
    return out


def _seconds(t: dict) -> float:
    return dt.datetime.fromisoformat(str(t["value"]).replace("Z", "+00:00")).timestamp()


def intent_volumes(objs, to_local, *, ground_m):  # type: ignore[no-untyped-def]
    """(id, priority, shapely outline [m], lower, upper [m above ground], t0, t1 [s]) per counted volume."""
    out = []
    for obj in objs:
        state = obj["reference"]["state"]
        if state not in _COUNTED:
            continue
        details = obj["details"]
        vols = list(details.get("volumes") or [])
        if state in ("Nonconforming", "Contingent"):
            vols += list(details.get("off_nominal_volumes") or [])
        for v in vols:
            geo = v["volume"]
            if geo.get("outline_polygon"):
                ring = [(p["lng"], p["lat"]) for p in geo["outline_polygon"]["vertices"]]
                shape = shapely.Polygon(to_local(np.array(ring)))
            else:
                c = geo["outline_circle"]
                x, y = to_local(np.array([c["center"]["lng"], c["center"]["lat"]]))
                shape = shapely.Point(float(x), float(y)).buffer(float(c["radius"]["value"]), quad_segs=64)
            lo = geo.get("altitude_lower", {}).get("value", -1e9) - ground_m
            hi = geo.get("altitude_upper", {}).get("value", 1e9) - ground_m
            out.append(
                (
                    obj["reference"]["id"],
                    int(details.get("priority", 0)),
                    shape,
                    lo,
                    hi,
                    _seconds(v["time_start"]),
                    _seconds(v["time_end"]),
                )
            )
    return out


def independent_hits(  # type: ignore[no-untyped-def]
    waypoints_xyz,
    depart_s,
    objs,
    to_local,
    *,
    priority,
    ground_m=0.0,
    lateral_m,
    vertical_m,
    time_s,
    speed,
    climb,
    descent,
):
    """Every (intent id, leg) whose volume of equal or higher priority meets the flight's leg in 4D.

    ``waypoints_xyz`` (K, 3) local metres, z above ground (take-off and landing legs included);
    ``depart_s`` the departure [s since the epoch]; a leg occupies its segment buffered by
    ``lateral_m``, its altitudes widened by ``vertical_m`` and its time window by ``time_s``.
    """
    w = np.asarray(waypoints_xyz, dtype=float)
    times = [depart_s + s for s in leg_times(w, speed=speed, climb=climb, descent=descent)]
    vols = [v for v in intent_volumes(objs, to_local, ground_m=ground_m) if v[1] >= priority]
    hits = []
    for k in range(len(w) - 1):
        a, b = w[k], w[k + 1]
        if a[0] == b[0] and a[1] == b[1]:
            leg = shapely.Point(a[0], a[1]).buffer(lateral_m)
        else:
            leg = shapely.LineString([a[:2], b[:2]]).buffer(lateral_m)
        z0, z1 = min(a[2], b[2]) - vertical_m, max(a[2], b[2]) + vertical_m
        t0, t1 = times[k] - time_s, times[k + 1] + time_s
        for ident, _, shape, lo, hi, w0, w1 in vols:
            if t0 <= w1 and w0 <= t1 and z0 <= hi and lo <= z1 and leg.intersects(shape):
                hits.append((ident, k))
    return hits


def flight_hits(d, objs, to_local, *, priority, buffers, altitude_m=None, ground_m=0.0):  # type: ignore[no-untyped-def]
    """:func:`independent_hits` of a deconfliction result: its route as flown, its schedule.

    A 2D route (K, 2) is flown at ``altitude_m`` with a vertical take-off at its first waypoint
    and a vertical landing at its last (built here); a 3D route's waypoints are used as they are.
    """
    w = np.asarray(d.route.waypoints, dtype=float)
    if w.shape[1] == 2:
        cruise = np.column_stack([w, np.full(len(w), float(altitude_m))])
        w = np.vstack([[w[0, 0], w[0, 1], 0.0], cruise, [w[-1, 0], w[-1, 1], 0.0]])
    s = d.timed.schedule
    return independent_hits(
        w,
        s.depart.timestamp(),
        objs,
        to_local,
        priority=priority,
        ground_m=ground_m,
        lateral_m=buffers.lateral_m,
        vertical_m=buffers.vertical_m,
        time_s=buffers.time_s,
        speed=s.speed_m_s,
        climb=s.climb_m_s,
        descent=s.descent_m_s,
    )
