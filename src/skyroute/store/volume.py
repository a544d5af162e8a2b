"""4D volumes as the airspace store keeps them: an outline, a W84 altitude band, a time window.

A :class:`Volume4` is one F3548 / InterUSS ``Volume4D`` (outline polygon or circle in WGS84
lon/lat, altitudes in metres above the WGS84 ellipsoid, times in seconds since the Unix
epoch, UTC), validated on construction. :func:`parse_volumes` reads the JSON form
(``uas_standards...flight_planning.v1.api.Volume4D``, the same shape as F3548's ``Volume4D``)
and collects every problem with the field that holds it, so a caller can reject a plan with
one message. :func:`volumes_meet` is the exact 4D test: closed intervals in altitude and time
(touching counts), outlines meeting within 1 cm (F3548 ``IntersectionMinimumPrecisionCm``).

The exact horizontal test runs in a local equirectangular frame (metres) centred between the
two volumes; within the few kilometres of a city its scale error is far below a centimetre per
metre, and the 1 cm tolerance is added on top.
"""

from __future__ import annotations

import datetime as dt
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import shapely

from skyroute._errors import InvalidInputError

__all__ = ["Volume4", "format_rfc3339", "parse_time", "parse_volumes", "volumes_meet"]

_M_PER_DEG_LAT = 111_320.0  # [m] per degree of latitude (mean; the local frame's y scale)
_PRECISION_M = 0.01  # [m] F3548 IntersectionMinimumPrecisionCm
_MAX_VERTICES = 1000
_BBOX_EPS_DEG = 2e-7  # [deg] > 1 cm: boxes this close may still meet within the precision


def _bbox(outline: Mapping[str, Any]) -> tuple[float, float, float, float]:
    if "circle" in outline:
        lon, lat, r = outline["circle"]
        dlat = r / _M_PER_DEG_LAT * (1 + 1e-6) + 1e-9
        dlon = dlat / max(math.cos(math.radians(lat)), 1e-6)
        return (lon - dlon, lat - dlat, lon + dlon, lat + dlat)
    xs = [p[0] for p in outline["polygon"]]
    ys = [p[1] for p in outline["polygon"]]
    return (min(xs), min(ys), max(xs), max(ys))


@dataclass(frozen=True)
class Volume4:
    """One 4D volume: outline x altitude band x time window.

    Attributes
    ----------
    outline
        ``{"polygon": ((lon, lat), ...)}`` (at least 3 vertices, WGS84 degrees) or
        ``{"circle": (lon, lat, radius_m)}``.
    altitude_w84_m
        Lower and upper altitude [m above the WGS84 ellipsoid], lower <= upper.
    time_s
        Start and end [s since the Unix epoch, UTC], start < end.
    off_nominal
        True for an F3548 ``off_nominal_volumes`` entry.
    bbox
        (min lon, min lat, max lon, max lat) of the outline (computed).
    """

    outline: Mapping[str, Any]
    altitude_w84_m: tuple[float, float]
    time_s: tuple[float, float]
    off_nominal: bool = False
    bbox: tuple[float, float, float, float] = field(init=False)

    def __post_init__(self) -> None:
        problems: list[str] = []
        out = _checked_outline(self.outline, "outline", problems)
        lo, hi = (float(v) for v in self.altitude_w84_m)
        t0, t1 = (float(v) for v in self.time_s)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            problems.append(f"altitude_w84_m: lower <= upper (finite) expected, got {self.altitude_w84_m!r}")
        if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
            problems.append(f"time_s: start < end (finite) expected, got {self.time_s!r}")
        if problems:
            raise InvalidInputError("invalid 4D volume", problems=problems)
        assert out is not None
        object.__setattr__(self, "outline", out)
        object.__setattr__(self, "altitude_w84_m", (lo, hi))
        object.__setattr__(self, "time_s", (t0, t1))
        object.__setattr__(self, "bbox", _bbox(out))

    def outline_json(self) -> str:
        """The outline as compact JSON (how the stores keep it)."""
        return json.dumps(self.outline, separators=(",", ":"))

    def to_f3548(self) -> dict[str, Any]:
        """The volume as F3548 / InterUSS ``Volume4D`` JSON (W84 altitudes, RFC 3339 times)."""
        if "circle" in self.outline:
            lon, lat, r = self.outline["circle"]
            v3: dict[str, Any] = {
                "outline_circle": {"center": {"lng": lon, "lat": lat}, "radius": {"value": r, "units": "M"}}
            }
        else:
            v3 = {"outline_polygon": {"vertices": [{"lng": x, "lat": y} for x, y in self.outline["polygon"]]}}
        lo, hi = self.altitude_w84_m
        v3["altitude_lower"] = {"value": lo, "reference": "W84", "units": "M"}
        v3["altitude_upper"] = {"value": hi, "reference": "W84", "units": "M"}
        return {
            "volume": v3,
            "time_start": {"value": format_rfc3339(self.time_s[0]), "format": "RFC3339"},
            "time_end": {"value": format_rfc3339(self.time_s[1]), "format": "RFC3339"},
        }


def _checked_outline(outline: Any, where: str, problems: list[str]) -> dict[str, Any] | None:
    if not isinstance(outline, Mapping) or len(outline) != 1 or not ({"polygon", "circle"} & set(outline)):
        problems.append(f"{where}: one of 'polygon' or 'circle' expected, got {outline!r}")
        return None
    if "circle" in outline:
        c = outline["circle"]
        ok = isinstance(c, Sequence) and len(c) == 3 and all(_finite(v) for v in c)
        if not ok or not (-180 <= c[0] <= 180 and -90 < c[1] < 90 and c[2] > 0):
            problems.append(f"{where}.circle: (lon, lat, radius_m > 0) expected, got {c!r}")
            return None
        return {"circle": (float(c[0]), float(c[1]), float(c[2]))}
    pts = outline["polygon"]
    if not isinstance(pts, Sequence) or not all(
        isinstance(p, Sequence) and len(p) == 2 and _finite(p[0]) and _finite(p[1]) for p in pts
    ):
        problems.append(f"{where}.polygon: a list of (lon, lat) vertices expected")
        return None
    verts = [(float(x), float(y)) for x, y in pts]
    if len(verts) > 1 and verts[0] == verts[-1]:
        verts = verts[:-1]
    if len(set(verts)) < 3 or len(verts) > _MAX_VERTICES:
        problems.append(
            f"{where}.polygon: 3 to {_MAX_VERTICES} distinct vertices expected, got {len(set(verts))}"
        )
        return None
    if not all(-180 <= x <= 180 and -90 <= y <= 90 for x, y in verts):
        problems.append(f"{where}.polygon: vertices must be lon in [-180, 180], lat in [-90, 90]")
        return None
    if shapely.Polygon(verts).area <= 0:
        problems.append(f"{where}.polygon: the vertices enclose no area")
        return None
    return {"polygon": tuple(verts)}


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def format_rfc3339(t_s: float) -> str:
    """RFC 3339 UTC text of ``t_s`` [s since the epoch], with microseconds and ``Z``."""
    return dt.datetime.fromtimestamp(t_s, dt.UTC).isoformat().replace("+00:00", "Z")


def parse_time(value: Any, where: str, problems: list[str]) -> float:
    """Seconds since the epoch of an F3548 ``Time`` (``{"value": RFC 3339}``); NaN and a problem if bad."""
    text = value.get("value") if isinstance(value, Mapping) else None
    if not isinstance(text, str):
        problems.append(f"{where}: a Time object with an RFC 3339 'value' expected, got {value!r}")
        return math.nan
    fmt = value.get("format", "RFC3339")
    if fmt != "RFC3339":
        problems.append(f"{where}.format: 'RFC3339' expected, got {fmt!r}")
    try:
        t = dt.datetime.fromisoformat(text)
    except ValueError:
        t = None
    if t is None or t.tzinfo is None:
        problems.append(f"{where}.value: an RFC 3339 date-time with a time zone expected, got {text!r}")
        return math.nan
    return t.timestamp()


def _altitude(value: Any, where: str, problems: list[str]) -> float:
    if not isinstance(value, Mapping):
        problems.append(
            f"{where}: an Altitude object (value, reference W84, units M) expected, got {value!r}"
        )
        return math.nan
    v = value.get("value")
    if not _finite(v):
        problems.append(f"{where}.value: a finite number [m] expected, got {v!r}")
        return math.nan
    if value.get("reference", "W84") != "W84":
        problems.append(
            f"{where}.reference: only 'W84' altitudes are supported, got {value.get('reference')!r}"
        )
    if value.get("units", "M") != "M":
        problems.append(f"{where}.units: 'M' expected, got {value.get('units')!r}")
    return float(v)  # type: ignore[arg-type]  # a finite number: checked above


def _outline_of(v3: Mapping[str, Any], where: str, problems: list[str]) -> dict[str, Any] | None:
    poly, circle = v3.get("outline_polygon"), v3.get("outline_circle")
    if (poly is None) == (circle is None):
        problems.append(f"{where}: exactly one of outline_polygon and outline_circle expected")
        return None
    if poly is not None:
        verts = poly.get("vertices") if isinstance(poly, Mapping) else None
        if not isinstance(verts, list) or not all(isinstance(p, Mapping) for p in verts):
            problems.append(f"{where}.outline_polygon.vertices: a list of {{lng, lat}} expected")
            return None
        outline = {"polygon": [(p.get("lng"), p.get("lat")) for p in verts]}
        return _checked_outline(outline, f"{where}.outline_polygon", problems)
    c = circle if isinstance(circle, Mapping) else {}
    center, radius = c.get("center") or {}, c.get("radius") or {}
    if not isinstance(center, Mapping) or not isinstance(radius, Mapping) or radius.get("units", "M") != "M":
        problems.append(f"{where}.outline_circle: center {{lng, lat}} and radius {{value, units M}} expected")
        return None
    return _checked_outline(
        {"circle": (center.get("lng"), center.get("lat"), radius.get("value"))},
        f"{where}.outline_circle",
        problems,
    )


def parse_volumes(
    objs: Any, where: str, problems: list[str], *, off_nominal: bool = False, now_s: float | None = None
) -> list[Volume4]:
    """The :class:`Volume4` of a JSON list of ``Volume4D``; each problem appended with its field.

    Parameters
    ----------
    objs
        The parsed JSON list.
    where
        The field name of the list, for messages (``flight_plan.basic_information.area``).
    problems
        Appended to, one line per problem (field and value).
    off_nominal
        Mark the volumes as off-nominal.
    now_s
        If given, a volume that ended before it [s since the epoch] is a problem.
    """
    if not isinstance(objs, list):
        problems.append(f"{where}: a list of Volume4D expected, got {type(objs).__name__}")
        return []
    out = []
    for i, obj in enumerate(objs):
        at = f"{where}[{i}]"
        v3 = obj.get("volume") if isinstance(obj, Mapping) else None
        if not isinstance(v3, Mapping):
            problems.append(f"{at}.volume: a Volume3D object expected")
            continue
        n = len(problems)
        outline = _outline_of(v3, f"{at}.volume", problems)
        lo = _altitude(v3.get("altitude_lower"), f"{at}.volume.altitude_lower", problems)
        hi = _altitude(v3.get("altitude_upper"), f"{at}.volume.altitude_upper", problems)
        if lo > hi:
            problems.append(f"{at}.volume: altitude_lower ({lo:g} m) is above altitude_upper ({hi:g} m)")
        t0 = parse_time(obj.get("time_start"), f"{at}.time_start", problems)
        t1 = parse_time(obj.get("time_end"), f"{at}.time_end", problems)
        if t1 <= t0:
            problems.append(
                f"{at}: time_end ({format_rfc3339(t1)}) is not after time_start ({format_rfc3339(t0)})"
            )
        if now_s is not None and t1 < now_s:
            problems.append(f"{at}.time_end: {format_rfc3339(t1)} is in the past")
        if len(problems) == n and outline is not None:
            out.append(Volume4(outline, (lo, hi), (t0, t1), off_nominal=off_nominal))
    return out


def _local_shape(v: Volume4, lon0: float, lat0: float) -> tuple[shapely.Geometry, float]:
    """(shape in local metres, radius [m] for a circle's centre point or 0)."""
    kx = _M_PER_DEG_LAT * math.cos(math.radians(lat0))
    if "circle" in v.outline:
        lon, lat, r = v.outline["circle"]
        return shapely.Point((lon - lon0) * kx, (lat - lat0) * _M_PER_DEG_LAT), r
    pts = [((x - lon0) * kx, (y - lat0) * _M_PER_DEG_LAT) for x, y in v.outline["polygon"]]
    return shapely.Polygon(pts), 0.0


def volumes_meet(a: Volume4, b: Volume4) -> bool:
    """Exact 4D test: do ``a`` and ``b`` share a point (closed intervals, outlines within 1 cm)?"""
    if a.time_s[0] > b.time_s[1] or b.time_s[0] > a.time_s[1]:
        return False
    if a.altitude_w84_m[0] > b.altitude_w84_m[1] or b.altitude_w84_m[0] > a.altitude_w84_m[1]:
        return False
    ab, bb = a.bbox, b.bbox
    e = _BBOX_EPS_DEG
    if ab[0] > bb[2] + e or bb[0] > ab[2] + e or ab[1] > bb[3] + e or bb[1] > ab[3] + e:
        return False
    lon0, lat0 = (ab[0] + ab[2] + bb[0] + bb[2]) / 4, (ab[1] + ab[3] + bb[1] + bb[3]) / 4
    (sa, ra), (sb, rb) = _local_shape(a, lon0, lat0), _local_shape(b, lon0, lat0)
    return bool(shapely.distance(sa, sb) <= ra + rb + _PRECISION_M)
