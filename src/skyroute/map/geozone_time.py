"""The time periods of a zone: ED-269 ``applicability`` / ED-318 ``limitedApplicability``
(date ranges with daily schedules) and the ``start`` / ``end`` of a plain GeoJSON zone.

Times are UTC; a zone without periods is permanent (``()``). Problems go to the zone's
list (:class:`skyroute.map.zone_reader._Zone`), named by where they are in the file.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Mapping
from typing import Any

from skyroute._errors import InvalidInputError
from skyroute.common.geojson import describe
from skyroute.map.geozone import DAYS, DailyPeriod, TimePeriod, parse_time
from skyroute.map.zone_reader import _MISSING, _show, _Zone

__all__: list[str] = []  # internal to skyroute.map (see skyroute.map.geozone_file)


def _datetime(v: Any, where: str, z: _Zone) -> tuple[bool, dt.datetime | None]:
    if v is None or v is _MISSING:
        return True, None
    try:
        return True, parse_time(v, what="date-time")
    except InvalidInputError as exc:
        z.add(where, str(exc))
        return False, None


def _time_of_day(v: Any, where: str, z: _Zone) -> tuple[bool, dt.time | None]:
    if v is None or v is _MISSING:
        return True, None
    if isinstance(v, str):
        text = v.strip()
        if text.endswith(("Z", "z")):
            text = text[:-1]
        if text.startswith("24:00"):
            return True, dt.time(0, 0)
        try:
            t = dt.time.fromisoformat(text)
        except ValueError:
            t = None
        if t is not None:
            off = t.utcoffset()
            if off is not None and off != dt.timedelta(0):
                z.add(where, f"time of day {v!r} has a UTC offset; only UTC times of day are supported")
                return False, None
            return True, t.replace(tzinfo=None)
    z.add(where, f"expected a time of day like '08:00:00Z', got {describe(v)}")
    return False, None


def _days(v: Any, where: str, z: _Zone) -> frozenset[int] | None:
    if v is None or v is _MISSING or v == []:
        return frozenset(range(7))
    if isinstance(v, str):
        v = [v]
    if not isinstance(v, list):
        z.add(where, f"expected an array of week days, got {describe(v)}")
        return None
    out: set[int] = set()
    for k, d in enumerate(v):
        name = d.strip().upper()[:3] if isinstance(d, str) else None
        if name == "ANY":
            out.update(range(7))
        elif name in DAYS:
            out.add(DAYS.index(name))
        else:
            z.add(f"{where}[{k}]", f"unknown week day {_show(d)}; expected one of {', '.join(DAYS)} or ANY")
            return None
    return frozenset(out)


def _daily(items: Any, where: str, z: _Zone) -> tuple[DailyPeriod, ...] | None:
    if items is None or items is _MISSING:
        return ()
    if not isinstance(items, list):
        z.add(where, f"expected an array of daily periods, got {describe(items)}")
        return None
    out = []
    ok = True
    for k, d in enumerate(items):
        w = f"{where}[{k}]"
        if not isinstance(d, Mapping):
            z.add(w, f"expected a daily period object, got {describe(d)}")
            ok = False
            continue
        days = _days(d.get("day", _MISSING), f"{w}.day", z)
        ok_s, start = _time_of_day(d.get("startTime"), f"{w}.startTime", z)
        ok_e, end = _time_of_day(d.get("endTime"), f"{w}.endTime", z)
        s_ev, e_ev = d.get("startEvent"), d.get("endEvent")
        if days is None or not (ok_s and ok_e):
            ok = False
            continue
        empty = d.get("day") in (None, []) and start is None and end is None and not s_ev and not e_ev
        if empty:  # {"day": [], "startTime": null, ...}: no daily restriction (as in published files)
            continue
        out.append(
            DailyPeriod(
                days=days,
                start=start,
                end=end,
                start_event=str(s_ev) if s_ev else None,
                end_event=str(e_ev) if e_ev else None,
            )
        )
    return tuple(out) if ok else None


def _periods(items: Any, where: str, z: _Zone, *, ed269: bool) -> tuple[TimePeriod, ...] | None:
    """Time periods of a zone; () = permanent."""
    if items is None or items is _MISSING:
        return ()
    if isinstance(items, Mapping):
        items = [items]
    if not isinstance(items, list):
        z.add(where, f"expected an array of applicability periods, got {describe(items)}")
        return None
    out = []
    ok = True
    for k, p in enumerate(items):
        w = f"{where}[{k}]"
        if not isinstance(p, Mapping):
            z.add(w, f"expected an applicability object, got {describe(p)}")
            ok = False
            continue
        permanent = p.get("permanent")
        if ed269 and permanent is not None and str(permanent).upper() not in ("YES", "NO"):
            z.add(f"{w}.permanent", f"expected YES or NO, got {_show(permanent)}")
            ok = False
            continue
        ok_s, start = _datetime(p.get("startDateTime"), f"{w}.startDateTime", z)
        ok_e, end = _datetime(p.get("endDateTime"), f"{w}.endDateTime", z)
        key = "dailyPeriod" if "dailyPeriod" in p else "schedule"
        daily = _daily(p.get(key), f"{w}.{key}", z)
        if not (ok_s and ok_e) or daily is None:
            ok = False
            continue
        if str(permanent).upper() == "YES":
            start = end = None  # permanent: the date range does not limit it
        if start is not None and end is not None and end <= start:
            z.add(w, f"ends ({end.isoformat()}) before it starts ({start.isoformat()})")
            ok = False
            continue
        if start is None and end is None and not daily:
            return ()  # one unlimited period: permanent
        out.append(TimePeriod(start=start, end=end, daily=daily))
    return tuple(out) if ok else None


def _geojson_periods(props: Mapping[str, Any], z: _Zone) -> tuple[TimePeriod, ...] | None:
    ok_s, start = _datetime(props.get("start"), "properties.start", z)
    ok_e, end = _datetime(props.get("end"), "properties.end", z)
    if not (ok_s and ok_e):
        return None
    if start is None and end is None:
        return ()
    if start is not None and end is not None and end <= start:
        z.add("properties", f"end ({end.isoformat()}) is not after start ({start.isoformat()})")
        return None
    return (TimePeriod(start=start, end=end),)
