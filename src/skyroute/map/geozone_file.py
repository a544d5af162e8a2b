"""Readers of zone files: plain GeoJSON no-fly areas, EUROCAE ED-269 and ED-318.

:func:`read_zone_file` detects the format from the content:

- **ED-269** (JSON): an object with a ``UASZoneList`` array (or, as some
  published files do, a ``features`` array of ED-269 zones instead of GeoJSON
  Features). Each zone has ``identifier``, ``restriction``, ``applicability``
  and a ``geometry`` array of volumes (``uomDimensions``, ``lowerLimit`` /
  ``upperLimit`` with their vertical references, ``horizontalProjection``
  Polygon or ``Circle`` with ``center`` [lon, lat] and ``radius`` in
  ``uomDimensions``).
- **ED-318** (GeoJSON): a FeatureCollection whose geometries carry a ``layer``
  (``upper``, ``upperReference``, ``lower``, ``lowerReference``, ``uom``,
  metres by default) and whose properties hold ``identifier``, ``type``
  (``PROHIBITED``, ``REQ_AUTHORIZATION``, ...), ``variant``, ``reason``,
  ``zoneAuthority`` and ``limitedApplicability``. A circle is a Point geometry
  with ``extent: {"subType": "Circle", "radius": r}``.
- **GeoJSON** no-fly areas: Polygon / MultiPolygon features, or circles as a
  Point with a ``radius_m`` property; optional ``lower_m`` / ``upper_m``
  (above ground), ``start`` / ``end`` (ISO 8601), ``restriction`` (default
  ``PROHIBITED``), ``name``, ``id`` and ``repulsion``.

Quirks of real files that are accepted: a UTF-8 byte-order mark, limits given as
strings (``"0"``), null limits (lower: the ground; upper: unlimited), upper
limits of 99999 (unlimited), both ``REQ_AUTHORISATION`` and
``REQ_AUTHORIZATION``, ``dailyPeriod`` or ``schedule``, the ``features``
wrapper. Everything else that is wrong is collected and raised once as an
:class:`~skyroute._errors.InvalidInputError` naming each zone (identifier or
index) and the reason; a bad zone never silently disappears.

All shapes are WGS84 (lon, lat) degrees. The geometry parsing is the project's
one GeoJSON parser (:mod:`skyroute.common.geojson`).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import logging
import math
import numbers
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import shapely

from skyroute._errors import InvalidInputError
from skyroute.common.geojson import Context, describe, load_document, parse_features, parse_geometry
from skyroute.field.unit import validate_repulsion
from skyroute.map.geozone import (
    DAYS,
    FEET_M,
    RESTRICTIONS,
    UNLIMITED_M,
    VERTICAL_REFERENCES,
    DailyPeriod,
    TimePeriod,
    VerticalLimit,
    Volume,
    Zone,
    parse_time,
)

__all__ = ["ZONE_FORMATS", "ZoneFile", "circle_polygon", "read_zone_file", "read_zones"]

log = logging.getLogger(__name__)

ZONE_FORMATS = ("geojson", "ed269", "ed318")

_MISSING: Any = object()
_CIRCLE_SEGMENTS = 64
_EARTH_M_PER_DEG = 111_320.0  # metres per degree of latitude (display polygons only)
_RESTRICTION_ALIASES = {"REQ_AUTHORIZATION": "REQ_AUTHORISATION"}
_ZONE_KEYS_318 = ("identifier", "type")
_ZONE_TYPES = ("Point", "Polygon", "MultiPolygon")
_STATIC_TYPES = ("Point", "LineString", "Polygon", "MultiPoint", "MultiLineString", "MultiPolygon")


@dataclass(frozen=True)
class ZoneFile:
    """The zones of one file, with its detected format (one of :data:`ZONE_FORMATS`)."""

    zones: tuple[Zone, ...]
    format: str
    source: str
    metadata: Mapping[str, Any]

    def __len__(self) -> int:
        return len(self.zones)


def circle_polygon(
    lon: float, lat: float, radius_m: float, *, segments: int = _CIRCLE_SEGMENTS
) -> shapely.Polygon:
    """A polygon (lon, lat) that contains the circle of ``radius_m`` [m] around (lon, lat).

    For display and overlap tests only: planning projects the exact centre and
    builds the circle in metres (:mod:`skyroute.map.restriction`). The polygon is
    circumscribed (its edges touch the circle) on a local equirectangular scale,
    enlarged by 1 % to cover the scale's error over a zone's size.
    """
    r = radius_m / math.cos(math.pi / segments) * 1.01
    k = math.cos(math.radians(lat))
    pts = []
    for i in range(segments):
        a = 2 * math.pi * i / segments
        pts.append(
            (
                lon + r * math.cos(a) / (_EARTH_M_PER_DEG * max(k, 1e-6)),
                lat + r * math.sin(a) / _EARTH_M_PER_DEG,
            )
        )
    return shapely.Polygon(pts)


# -- small field readers ----------------------------------------------------------


class _Zone:
    """Problems of one zone, prefixed by its identifier (or index)."""

    def __init__(self, ctx: Context, path: str, label: str, *, static: bool = False) -> None:
        self.ctx = ctx
        self.path = path
        self.label = label
        self.static = static
        self.n0 = len(ctx.problems)

    def add(self, sub: str, message: str) -> None:
        where = f"{self.path}.{sub}" if sub else self.path
        if self.static:
            self.ctx.problems.append(f"{self.label}: {where}: {message}")
        else:
            self.ctx.problems.append(f"zone {self.label} ({where}): {message}")

    @property
    def ok(self) -> bool:
        return len(self.ctx.problems) == self.n0


def _show(v: Any) -> str:
    return repr(v) if isinstance(v, str) else describe(v)


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _limit_value(v: Any, where: str, z: _Zone, *, scale: float) -> tuple[bool, float | None]:
    """(ok, metres or None) of a vertical limit given as a number, a numeric string or null."""
    if v is None:
        return True, None
    x: float | None = None
    if _is_number(v):
        x = float(v)
    elif isinstance(v, str):
        try:
            x = float(v.strip())
        except ValueError:
            x = None
    if x is None or not math.isfinite(x):
        z.add(where, f"expected a number of {'feet' if scale != 1.0 else 'metres'}, got {describe(v)}")
        return False, None
    if x >= UNLIMITED_M:
        return True, None
    return True, x * scale


def _units(v: Any, where: str, z: _Zone, *, default: str | None) -> float | None:
    if v is None or v is _MISSING:
        if default is None:
            z.add(where, "missing (the unit of the limits: M or FT)")
            return None
        v = default
    if isinstance(v, str) and v.strip().upper() in ("M", "FT"):
        return 1.0 if v.strip().upper() == "M" else FEET_M
    z.add(where, f"unknown unit {_show(v)}; expected M (metres) or FT (feet)")
    return None


def _reference(v: Any, where: str, z: _Zone, *, limit: float | None) -> str | None:
    if v is None or v is _MISSING:
        if limit is None or limit == 0.0:
            return "AGL"  # the ground or unlimited: the reference does not matter
        z.add(where, f"missing (expected one of {', '.join(VERTICAL_REFERENCES)})")
        return None
    if isinstance(v, str) and v.strip().upper() in VERTICAL_REFERENCES:
        return v.strip().upper()
    if isinstance(v, str) and v.strip().upper() in ("SFC", "GND"):
        return "AGL"
    z.add(where, f"unknown vertical reference {_show(v)}; expected one of {', '.join(VERTICAL_REFERENCES)}")
    return None


def _restriction(v: Any, where: str, z: _Zone) -> str | None:
    if isinstance(v, str):
        r = _RESTRICTION_ALIASES.get(v.strip().upper(), v.strip().upper())
        if r in RESTRICTIONS:
            return r
    if v is _MISSING or v is None:
        z.add(where, f"missing (expected one of {', '.join(RESTRICTIONS)})")
    else:
        z.add(where, f"unknown restriction {_show(v)}; expected one of {', '.join(RESTRICTIONS)}")
    return None


def _text(v: Any) -> str | None:
    """A plain string, or the English (else first) text of an ED-318 [{text, lang}] array."""
    if v is None or v is _MISSING:
        return None
    if isinstance(v, str):
        return v
    if isinstance(v, list) and v and all(isinstance(t, Mapping) for t in v):
        for t in v:
            if str(t.get("lang", "")).lower().startswith("en") and isinstance(t.get("text"), str):
                return str(t["text"])
        first = v[0].get("text")
        return first if isinstance(first, str) else None
    return str(v)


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
                days=days, start=start, end=end,
                start_event=str(s_ev) if s_ev else None, end_event=str(e_ev) if e_ev else None,
            )
        )  # fmt: skip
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


def _band(
    lower: Any,
    lower_ref: Any,
    upper: Any,
    upper_ref: Any,
    where: str,
    z: _Zone,
    *,
    scale: float,
    names: tuple[str, ...],
) -> tuple[VerticalLimit, VerticalLimit] | None:
    ok_l, lo = _limit_value(lower, f"{where}{names[0]}", z, scale=scale)
    ok_u, hi = _limit_value(upper, f"{where}{names[2]}", z, scale=scale)
    if not (ok_l and ok_u):
        return None
    rl = _reference(lower_ref, f"{where}{names[1]}", z, limit=lo)
    ru = _reference(upper_ref, f"{where}{names[3]}", z, limit=hi)
    if rl is None or ru is None:
        return None
    if lo is not None and hi is not None and rl == ru and hi < lo:
        z.add(where.rstrip(".") or "layer", f"upper limit {hi:g} m is below the lower limit {lo:g} m")
        return None
    return VerticalLimit(lo, rl), VerticalLimit(hi, ru)


def _lonlat_ok(geom: shapely.Geometry, where: str, z: _Zone) -> bool:
    b = geom.bounds
    if not (-180 <= b[0] <= b[2] <= 180 and -90 <= b[1] <= b[3] <= 90):
        z.add(where, f"coordinates {tuple(round(v, 6) for v in b)} are not (lon, lat) degrees")
        return False
    return True


def _circle(
    center: Any, radius: Any, where: str, z: _Zone, *, scale: float
) -> tuple[float, float, float] | None:
    ok = True
    lonlat = None
    if (
        isinstance(center, list | tuple)
        and len(center) >= 2
        and all(_is_number(c) and math.isfinite(float(c)) for c in center[:2])
    ):
        lonlat = (float(center[0]), float(center[1]))
        if not (-180 <= lonlat[0] <= 180 and -90 <= lonlat[1] <= 90):
            z.add(f"{where}.center", f"{describe(center)} is not [lon, lat] degrees")
            ok = False
    else:
        z.add(f"{where}.center", f"expected [lon, lat], got {describe(center)}")
        ok = False
    r = None
    if isinstance(radius, str):
        with contextlib.suppress(ValueError):
            radius = float(radius)
    if _is_number(radius) and math.isfinite(float(radius)) and float(radius) > 0:
        r = float(radius) * scale
    else:
        got = "nothing (radius_m missing)" if radius is _MISSING else describe(radius)
        z.add(f"{where}.radius", f"a circle needs a radius > 0 [m], got {got}")
        ok = False
    if not ok or lonlat is None or r is None:
        return None
    return (lonlat[0], lonlat[1], r)


def _polygonal(node_geom: shapely.Geometry, where: str, z: _Zone) -> bool:
    if node_geom.geom_type not in ("Polygon", "MultiPolygon"):
        z.add(where, f"a zone needs a Polygon, MultiPolygon or circle, got {node_geom.geom_type}")
        return False
    return _lonlat_ok(node_geom, where, z)


def _geometry(obj: Any, where: str, z: _Zone, ctx: Context) -> shapely.Geometry | None:
    """A (Multi)Polygon through the shared GeoJSON parser; its problems are relabelled to the zone."""
    n0 = len(ctx.problems)
    node = parse_geometry(obj, where, ctx)
    if len(ctx.problems) > n0:
        ctx.problems[n0:] = [f"zone {z.label} ({p}".replace(": ", "): ", 1) for p in ctx.problems[n0:]]
    if node is None:
        return None
    return node.geometry if _polygonal(node.geometry, where, z) else None


def _finish(
    z: _Zone,
    identifier: str | None,
    restriction: str | None,
    volumes: list[Volume],
    periods: tuple[TimePeriod, ...] | None,
    extra: dict[str, Any],
    seen: dict[str, str],
    out: list[Zone],
) -> None:
    if identifier is not None:
        if identifier in seen:
            z.add("identifier", f"duplicate identifier {identifier!r} (also at {seen[identifier]})")
        else:
            seen[identifier] = z.path
    if not z.ok or identifier is None or restriction is None or periods is None or not volumes:
        return
    try:
        out.append(Zone(identifier, restriction, tuple(volumes), periods, **extra))
    except InvalidInputError as exc:
        z.add("", str(exc))


def _identifier(v: Any, z: _Zone, *, fallback: str | None) -> str | None:
    if isinstance(v, str) and v.strip():
        return v.strip()
    if _is_number(v) and not isinstance(v, float):
        return str(v)
    if v is _MISSING or v is None:
        if fallback is not None:
            return fallback
        z.add("identifier", "missing (every zone needs an identifier)")
    else:
        z.add("identifier", f"expected a string, got {describe(v)}")
    return None


# -- ED-269 -------------------------------------------------------------------


def _read_ed269(items: Sequence[Any], key: str, ctx: Context) -> list[Zone]:
    out: list[Zone] = []
    seen: dict[str, str] = {}
    for i, raw in enumerate(items):
        path = f"{key}[{i}]"
        label = (
            repr(raw.get("identifier"))
            if isinstance(raw, Mapping) and isinstance(raw.get("identifier"), str)
            else f"#{i}"
        )
        z = _Zone(ctx, path, label)
        if not isinstance(raw, Mapping):
            z.add("", f"expected a zone object, got {describe(raw)}")
            continue
        ident = _identifier(raw.get("identifier", _MISSING), z, fallback=None)
        restriction = _restriction(raw.get("restriction", _MISSING), "restriction", z)
        periods = _periods(raw.get("applicability"), "applicability", z, ed269=True)
        geoms = raw.get("geometry", _MISSING)
        volumes: list[Volume] = []
        if not isinstance(geoms, list) or not geoms:
            z.add(
                "geometry",
                "expected a non-empty array of volumes, got "
                + (describe(geoms) if geoms is not _MISSING else "nothing"),
            )
        else:
            for k, g in enumerate(geoms):
                w = f"geometry[{k}]"
                if not isinstance(g, Mapping):
                    z.add(w, f"expected a volume object, got {describe(g)}")
                    continue
                scale = _units(g.get("uomDimensions", _MISSING), f"{w}.uomDimensions", z, default=None)
                if scale is None:
                    continue
                band = _band(
                    g.get("lowerLimit"), g.get("lowerVerticalReference", _MISSING),
                    g.get("upperLimit"), g.get("upperVerticalReference", _MISSING),
                    f"{w}.", z, scale=scale,
                    names=("lowerLimit", "lowerVerticalReference", "upperLimit", "upperVerticalReference"),
                )  # fmt: skip
                hp = g.get("horizontalProjection", _MISSING)
                hw = f"{w}.horizontalProjection"
                shape: shapely.Geometry | None = None
                circle = None
                if isinstance(hp, Mapping) and hp.get("type") == "Circle":
                    c = _circle(hp.get("center", _MISSING), hp.get("radius", _MISSING), hw, z, scale=scale)
                    if isinstance(c, tuple):
                        circle = c
                        shape = circle_polygon(*c)
                elif hp is _MISSING:
                    z.add(hw, "missing (a volume needs a horizontal projection)")
                else:
                    shape = _geometry(hp, f"{path}.{hw}", z, ctx)
                if band is not None and shape is not None:
                    volumes.append(Volume(shape, band[0], band[1], circle))
        extra = {
            "name": _text(raw.get("name")),
            "message": _text(raw.get("message")),
            "country": _text(raw.get("country")),
            "kind": _text(raw.get("type")),
            "reasons": tuple(str(r) for r in raw.get("reason") or () if isinstance(raw.get("reason"), list)),
            "source": f"{ctx.source} {path}",
            "properties": {k: v for k, v in raw.items() if k not in ("geometry", "applicability")},
        }
        _finish(z, ident, restriction, volumes, periods, extra, seen, out)
    return out


# -- ED-318 and plain GeoJSON ---------------------------------------------------------


def _read_features(doc: Mapping[str, Any], ctx: Context, *, ed318: bool, static: bool = False) -> list[Zone]:
    raw_features = doc.get("features")
    if isinstance(raw_features, list) and not raw_features:
        return []
    n0 = len(ctx.problems)
    features, _, _ = parse_features(doc, ctx, allow_single=not ed318)
    if static:  # name the feature first, as load_city's restriction messages always did
        for k in range(n0, len(ctx.problems)):
            m = re.match(r"features\[(\d+)\]", ctx.problems[k])
            if m:
                ctx.problems[k] = f"feature {m.group(1)}: {ctx.problems[k]}"
    parsed = {f.index: f for f in features}
    out: list[Zone] = []
    seen: dict[str, str] = {}
    n = len(raw_features) if isinstance(raw_features, list) else len(features)
    for i in range(n):
        path = f"features[{i}]" if isinstance(raw_features, list) else "top level"
        raw = raw_features[i] if isinstance(raw_features, list) else doc
        props = raw.get("properties") if isinstance(raw, Mapping) else None
        props = props if isinstance(props, Mapping) else {}
        fid = raw.get("id", _MISSING) if isinstance(raw, Mapping) else _MISSING
        ident_raw = props.get("identifier", props.get("id", fid)) if ed318 else props.get("id", fid)
        label = repr(ident_raw) if isinstance(ident_raw, str) else f"feature {i}"
        z = _Zone(ctx, path, f"feature {i}" if static else label, static=static)
        f = parsed.get(i)
        if f is None:  # the shared parser reported why
            continue
        if ed318:
            ident = _identifier(ident_raw, z, fallback=None)
            restriction = _restriction(props.get("type", _MISSING), "properties.type", z)
            periods = _periods(
                props.get("limitedApplicability"), "properties.limitedApplicability", z, ed269=False
            )
            geom_raw = raw["geometry"]
            layer = geom_raw.get("layer") if isinstance(geom_raw, Mapping) else None
            if layer is None:
                band = (VerticalLimit(None), VerticalLimit(None))
            elif not isinstance(layer, Mapping):
                z.add("geometry.layer", f"expected a layer object, got {describe(layer)}")
                band = None
            else:
                scale = _units(layer.get("uom", _MISSING), "geometry.layer.uom", z, default="m")
                band = None if scale is None else _band(
                    layer.get("lower"), layer.get("lowerReference", _MISSING),
                    layer.get("upper"), layer.get("upperReference", _MISSING),
                    "geometry.layer.", z, scale=scale,
                    names=("lower", "lowerReference", "upper", "upperReference"),
                )  # fmt: skip
            ext = geom_raw.get("extent") if isinstance(geom_raw, Mapping) else None
            radius = (
                ext.get("radius", _MISSING) if isinstance(ext, Mapping) else props.get("radius_m", _MISSING)
            )
            extra: dict[str, Any] = {
                "name": _text(props.get("name")),
                "message": _text(props.get("message")),
                "country": _text(props.get("country")),
                "kind": _text(props.get("variant")),
                "reasons": tuple(
                    str(r) for r in props.get("reason") or () if isinstance(props.get("reason"), list)
                ),
            }
        elif static:  # load_city restrictions: every feature is an obstacle, always
            ident = f"feature-{i}"
            restriction, periods = "PROHIBITED", ()
            band = (VerticalLimit(None), VerticalLimit(None))
            radius = props.get("radius_m", _MISSING)
            extra = {
                "name": _text(props.get("name")),
                "repulsion": _repulsion(props, f"feature {i} repulsion", z),
            }
        else:
            ident = _identifier(ident_raw, z, fallback=f"feature-{i}")
            restriction = _restriction(props.get("restriction", "PROHIBITED"), "properties.restriction", z)
            periods = _geojson_periods(props, z)
            band = _band(
                props.get("lower_m"), "AGL", props.get("upper_m"), "AGL", "properties.", z, scale=1.0,
                names=("lower_m", "", "upper_m", ""),
            )  # fmt: skip
            radius = props.get("radius_m", _MISSING)
            what = f"zone {label} ({path}.properties.repulsion)"
            extra = {"name": _text(props.get("name")), "repulsion": _repulsion(props, what, z)}
        geom = f.node.geometry
        circle = None
        shape: shapely.Geometry | None = None
        if geom.geom_type == "Point" and not (static and radius is _MISSING):
            c = _circle([geom.x, geom.y], radius, "geometry", z, scale=1.0)
            if isinstance(c, tuple):
                circle = c
                shape = circle_polygon(*c)
        elif static:
            shape = geom if _lonlat_ok(geom, "geometry", z) else None
        elif _polygonal(geom, "geometry", z):
            shape = geom
        volumes = [Volume(shape, band[0], band[1], circle)] if shape is not None and band is not None else []
        extra["source"] = f"{ctx.source} {path}"
        extra["properties"] = dict(props)
        _finish(z, ident, restriction, volumes, periods, extra, {} if static else seen, out)
    return out


def _repulsion(props: Mapping[str, Any], what: str, z: _Zone) -> Any:
    """The validated ``repulsion`` property (2x2 [m^2]), or None if absent or bad (problem added)."""
    value = props.get("repulsion")
    if value is None:
        return None
    try:
        return validate_repulsion(value, what=what)
    except InvalidInputError as exc:
        z.ctx.problems.append(str(exc))
        z.n0 -= 1  # the zone is bad even though the problem carries no zone prefix
        return None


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


# -- entry points -----------------------------------------------------------------


def _sniff(doc: Any) -> str | None:
    if not isinstance(doc, Mapping):
        return "ed269" if isinstance(doc, list) else None
    if "UASZoneList" in doc:
        return "ed269"
    feats = doc.get("features")
    if isinstance(feats, list):
        first = next((f for f in feats if isinstance(f, Mapping)), None)
        if (
            first is not None
            and first.get("type") != "Feature"
            and "geometry" in first
            and (isinstance(first.get("geometry"), list) or "restriction" in first)
        ):
            return "ed269"  # the `features` wrapper some published ED-269 files use
        for f in feats:
            if not isinstance(f, Mapping):
                continue
            g = f.get("geometry")
            p = f.get("properties")
            if (isinstance(g, Mapping) and "layer" in g) or (
                isinstance(p, Mapping) and all(k in p for k in _ZONE_KEYS_318) and "restriction" not in p
            ):
                return "ed318"
    return "geojson"


def read_zone_file(
    source: str | os.PathLike[str] | Mapping[str, Any], *, format: str | None = None, static: bool = False
) -> ZoneFile:
    """Read every zone of a GeoJSON, ED-269 or ED-318 document.

    Parameters
    ----------
    source
        A file path, or an already parsed JSON mapping.
    format
        One of :data:`ZONE_FORMATS`; default: detected from the content.
    static
        Read a plain GeoJSON file as :func:`skyroute.load_city`'s ``restrictions``:
        every feature is a PROHIBITED zone in force at all times and heights (its
        time and band properties are not read), any geometry but a
        GeometryCollection is accepted (lines and points are obstacles without
        area; a Point with ``radius_m`` is a circle), and problems are named
        ``feature <index>``.

    Returns
    -------
    ZoneFile
        The zones (in file order), the format and the source name.

    Raises
    ------
    InvalidInputError
        If the file cannot be read, or any zone is malformed: every problem is
        listed, each with the zone's identifier (or index), where in the file, and why.

    Examples
    --------
    >>> doc = {"type": "FeatureCollection", "features": [{"type": "Feature",
    ...     "properties": {"id": "fire-1", "radius_m": 200, "upper_m": 120},
    ...     "geometry": {"type": "Point", "coordinates": [103.85, 1.29]}}]}
    >>> zf = read_zone_file(doc)
    >>> zf.format, zf.zones[0].identifier, zf.zones[0].restriction
    ('geojson', 'fire-1', 'PROHIBITED')
    >>> read_zone_file({"UASZoneList": [{"identifier": "X1", "restriction": "BANNED"}]})
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: <dict>: invalid zone file (2 problems)
      - zone 'X1' (UASZoneList[0].restriction): unknown restriction 'BANNED'; ...
      - zone 'X1' (UASZoneList[0].geometry): expected a non-empty array of volumes, got nothing
    """
    doc, name = load_document(source, "restrictions file" if static else "zone file")
    if static and format not in (None, "geojson"):
        raise InvalidInputError(f"static restrictions are plain GeoJSON, got format={format!r}")
    fmt = "geojson" if static else format if format is not None else _sniff(doc)
    ctx = Context(
        source=name, fmt="zone file", strict=False, log=log,
        geometry_types=_STATIC_TYPES if static else _ZONE_TYPES, read_repulsion=False,
    )  # fmt: skip
    if fmt not in ZONE_FORMATS:
        if format is not None:
            raise InvalidInputError(f"format must be one of {ZONE_FORMATS}, got {format!r}")
        raise InvalidInputError(
            f"{name}: not a zone file (expected a GeoJSON FeatureCollection, an ED-269 UASZoneList "
            f"or an ED-318 FeatureCollection), got {describe(doc)}"
        )
    metadata: dict[str, Any] = {}
    if fmt == "ed269":
        if isinstance(doc, list):
            items, key = doc, "top level"
        else:
            key = "UASZoneList" if "UASZoneList" in doc else "features"
            items = doc.get(key)
            metadata = {k: v for k, v in doc.items() if k != key}
        if not isinstance(items, list):
            ctx.add(key, f"expected an array of zones, got {describe(items)}")
            zones: list[Zone] = []
        else:
            zones = _read_ed269(items, key, ctx)
    else:
        if not isinstance(doc, Mapping):
            ctx.add("", f"expected a GeoJSON object, got {describe(doc)}")
            zones = []
        else:
            zones = _read_features(doc, ctx, ed318=fmt == "ed318", static=static)
            metadata = {k: v for k, v in doc.items() if k not in ("features", "type")}
    if ctx.problems:
        if static:  # in feature order
            ctx.problems.sort(key=lambda p: int(m.group(1)) if (m := re.match(r"feature (\d+)", p)) else -1)
        raise ctx.fail()
    log.info("%s: %d zones (%s)", name, len(zones), fmt)
    return ZoneFile(tuple(zones), fmt, name, metadata)


def read_zones(
    source: str | os.PathLike[str] | Mapping[str, Any], *, format: str | None = None
) -> tuple[Zone, ...]:
    """The zones of a file (see :func:`read_zone_file`)."""
    return read_zone_file(source, format=format).zones
