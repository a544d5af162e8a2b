"""What every zone format shares: the problem list of one zone and the readers of its fields.

Used by the ED-269 reader (:mod:`skyroute.map.ed269`), the ED-318 / GeoJSON reader
(:mod:`skyroute.map.ed318`) and the time-period reader (:mod:`skyroute.map.geozone_time`);
:func:`circle_polygon` is public (re-exported by :mod:`skyroute.map.geozone_file`). All shapes
are WGS84 (lon, lat) degrees.
"""

from __future__ import annotations

import contextlib
import math
import numbers
from collections.abc import Mapping
from typing import Any

import shapely

from skyroute._errors import InvalidInputError
from skyroute.common.geojson import Context, describe, parse_geometry
from skyroute.map.geozone import (
    FEET_M,
    RESTRICTIONS,
    UNLIMITED_M,
    VERTICAL_REFERENCES,
    TimePeriod,
    VerticalLimit,
    Volume,
    Zone,
)

__all__ = ["circle_polygon"]

_MISSING: Any = object()
"""A field absent from its object (distinct from an explicit null)."""
_CIRCLE_SEGMENTS = 64
_EARTH_M_PER_DEG = 111_320.0  # metres per degree of latitude (display polygons only)
_RESTRICTION_ALIASES = {"REQ_AUTHORIZATION": "REQ_AUTHORISATION"}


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
