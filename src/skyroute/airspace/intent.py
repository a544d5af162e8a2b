"""Others' ASTM F3548-21 operational intents, as a USS receives them.

An operational intent (``OperationalIntent``: ``reference`` + ``details``) is a set of 4D
volumes: an outline (polygon or circle, WGS84 lon/lat), an altitude band (metres above the
WGS84 ellipsoid, ``W84``) and a time window (RFC 3339, UTC). :func:`read_intents` reads a JSON
array of them (a file, text or the parsed list) into an :class:`IntentSet`: the intents and all
their volumes as flat arrays, indexed in 4D (:class:`~skyroute.airspace.conflict.IntentIndex`).

Which volumes count (ASTM F3548-21, ``OperationalIntentDetails``): an ``Accepted`` or
``Activated`` intent occupies its ``volumes``; a ``Nonconforming`` one its ``volumes`` and its
``off_nominal_volumes``; a ``Contingent`` one its ``off_nominal_volumes`` (it has no nominal ones).
Any other state is refused: skyroute does not guess what an unknown state occupies.

Field names, enumerations and units are those of the standard's own data models, the
``uas-standards`` package (:mod:`uas_standards.astm.f3548.v21.api`). Thousands of intents are
read from the JSON directly (``ImplicitDict.parse`` costs ~3.7 ms per intent, 37 s for 10,000:
docs/intents.md); :meth:`IntentSet.model` gives any intent as the standard's model, and
``tests/unit/test_intent.py`` checks that both readings agree on random intents.
"""

from __future__ import annotations

import datetime as dt
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError, MissingDependencyError

__all__ = [
    "COUNTED_VOLUMES",
    "STATES",
    "Intent",
    "IntentSet",
    "intents_from_models",
    "merge",
    "read_intents",
]


def _f3548() -> Any:
    try:
        from uas_standards.astm.f3548.v21 import api
    except ImportError as exc:  # pragma: no cover - a core dependency
        raise MissingDependencyError(
            "operational intents need the 'uas-standards' package: pip install 'uas-standards>=4.4'"
        ) from exc
    return api


STATES: tuple[str, ...] = tuple(s.value for s in _f3548().OperationalIntentState)
"""The F3548 operational intent states (``OperationalIntentState``)."""

COUNTED_VOLUMES: Mapping[str, tuple[str, ...]] = {
    "Accepted": ("volumes",),
    "Activated": ("volumes",),
    "Nonconforming": ("volumes", "off_nominal_volumes"),
    "Contingent": ("off_nominal_volumes",),
}
"""Which members of ``details`` occupy airspace, by state (ASTM F3548-21)."""

_MAX_BYTES = 512 * 1024 * 1024
_REAL = (float, int)
_CIRCLE_QUAD_SEGS = 16


@dataclass(frozen=True)
class Intent:
    """One operational intent's reference fields (its volumes live in :class:`IntentSet`).

    Attributes
    ----------
    id, manager, state, priority, version, ovn, uss_base_url
        As in F3548 (``reference.*`` and ``details.priority``; a missing priority is 0).
    index
        Its position in the array read (for messages).
    """

    id: str
    manager: str
    state: str
    priority: int
    version: int
    index: int
    ovn: str | None = None
    uss_base_url: str | None = None

    def label(self) -> str:
        return f"intent {self.index} ({self.id})"


def _is_map(value: Any) -> bool:
    return type(value) is dict or isinstance(value, Mapping)  # JSON objects are dicts: the fast test first


def _time(value: Any, where: str, problems: list[str]) -> float:
    """Seconds since the epoch of an F3548 ``Time`` ({"value": RFC 3339, "format": "RFC3339"})."""
    if not _is_map(value) or not isinstance(value.get("value"), str):
        problems.append(f"{where}: must be a Time object with an RFC 3339 'value', got {value!r}")
        return math.nan
    fmt = value.get("format", "RFC3339")
    if fmt != "RFC3339":
        problems.append(f"{where}.format: must be 'RFC3339', got {fmt!r}")
    text = value["value"]
    try:
        t = dt.datetime.fromisoformat(text.replace("z", "Z"))
    except ValueError:
        t = None
    if t is None or t.tzinfo is None:
        problems.append(f"{where}.value: not an RFC 3339 date-time with a time zone: {text!r}")
        return math.nan
    return t.timestamp()


def _altitude(value: Any, where: str, problems: list[str]) -> float:
    if not _is_map(value):
        problems.append(f"{where}: must be an Altitude object (value, reference W84, units M), got {value!r}")
        return math.nan
    v = value.get("value")
    if not (isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)):
        problems.append(f"{where}.value: must be a finite number [m], got {v!r}")
        return math.nan
    ref, units = value.get("reference", "W84"), value.get("units", "M")
    if ref != "W84":
        problems.append(f"{where}.reference: F3548 altitudes are 'W84', got {ref!r}")
    if units != "M":
        problems.append(f"{where}.units: F3548 altitudes are in 'M', got {units!r}")
    return float(v)


def _lonlat(p: Any, where: str, problems: list[str]) -> tuple[float, float] | None:
    if not _is_map(p):
        problems.append(f"{where}: must be a LatLngPoint {{lng, lat}}, got {p!r}")
        return None
    lng, lat = p.get("lng"), p.get("lat")
    ok = all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in (lng, lat))
    if not ok or not (-180 <= lng <= 180 and -90 <= lat <= 90):  # type: ignore[operator]
        problems.append(f"{where}: lng/lat must be finite degrees in range, got {p!r}")
        return None
    return float(lng), float(lat)  # type: ignore[arg-type]


def _outline(vol3: Mapping[str, Any], where: str, problems: list[str]) -> tuple[Any, Any]:
    """(polygon vertices (n, 2) lon/lat, circle (lon, lat, radius_m)) of a Volume3D; one is None."""
    poly, circ = vol3.get("outline_polygon"), vol3.get("outline_circle")
    if (poly is None) == (circ is None):
        problems.append(f"{where}: exactly one of outline_polygon and outline_circle must be given")
        return None, None
    if poly is not None:
        verts = poly.get("vertices") if _is_map(poly) else None
        if not isinstance(verts, list) or len(verts) < 3:
            n = len(verts) if isinstance(verts, list) else verts
            problems.append(
                f"{where}.outline_polygon.vertices: a polygon needs at least 3 vertices, got {n!r}"
            )
            return None, None
        try:  # the fast path: well-formed vertices, checked as one array
            # (ranges and finiteness are checked for all outlines at once: _check_outlines)
            arr = np.array([(p["lng"], p["lat"]) for p in verts], dtype=np.float64)
            good = all(type(p["lng"]) in _REAL and type(p["lat"]) in _REAL for p in verts)
        except (TypeError, KeyError, ValueError):
            good = False
        if good:
            return arr, None
        pts = [_lonlat(p, f"{where}.outline_polygon.vertices[{k}]", problems) for k, p in enumerate(verts)]
        if any(p is None for p in pts):
            return None, None
        return np.asarray(pts, dtype=np.float64), None
    center = circ.get("center") if _is_map(circ) else None
    radius = circ.get("radius") if _is_map(circ) else None
    c = _lonlat(center, f"{where}.outline_circle.center", problems)
    r = radius.get("value") if _is_map(radius) else None
    units = radius.get("units", "M") if _is_map(radius) else None
    if not (isinstance(r, int | float) and not isinstance(r, bool) and math.isfinite(r) and r > 0):
        problems.append(f"{where}.outline_circle.radius.value: must be a number > 0 [m], got {r!r}")
        return None, None
    if units != "M":
        problems.append(f"{where}.outline_circle.radius.units: must be 'M', got {units!r}")
    if c is None:
        return None, None
    return None, (c[0], c[1], float(r))


class _Volumes:
    """Columns being collected while reading (one row per counted Volume4D)."""

    def __init__(self) -> None:
        self.intent: list[int] = []
        self.off_nominal: list[bool] = []
        self.polygons: list[NDArray[np.float64] | None] = []
        self.circles: list[tuple[float, float, float] | None] = []
        self.alt: list[tuple[float, float]] = []
        self.time: list[tuple[float, float]] = []
        self.where: list[str] = []


_BIG = 1e300
"""Altitudes beyond this [m] are not finite for the fast path (the checked path says why)."""


def _instant(text: Any) -> float | None:
    """Seconds since the epoch of an RFC 3339 date-time with a time zone, else None."""
    if type(text) is not str:
        return None
    try:
        t = dt.datetime.fromisoformat(text.replace("z", "Z"))
    except ValueError:
        return None
    return None if t.tzinfo is None else t.timestamp()


def _well_formed(v4: Any) -> tuple[Any, float, float, float, float] | None:
    """(Volume3D, lower, upper, start, end) of a well-formed Volume4D, read without building any
    message; None when anything needs a look (then :func:`_read_volume` checks it field by field)."""
    try:
        vol3 = v4["volume"]
        a, b = vol3["altitude_lower"], vol3["altitude_upper"]
        lo, hi = a["value"], b["value"]
        if type(lo) not in _REAL or type(hi) not in _REAL or not (-_BIG < lo <= hi < _BIG):
            return None
        if a.get("reference", "W84") != "W84" or b.get("reference", "W84") != "W84":
            return None
        if a.get("units", "M") != "M" or b.get("units", "M") != "M":
            return None
        s, e = v4["time_start"], v4["time_end"]
        if s.get("format", "RFC3339") != "RFC3339" or e.get("format", "RFC3339") != "RFC3339":
            return None
        t0, t1 = _instant(s["value"]), _instant(e["value"])
    except (TypeError, KeyError, AttributeError):
        return None
    if t0 is None or t1 is None or not t1 > t0 or not _is_map(vol3):
        return None
    return vol3, float(lo), float(hi), t0, t1


def _read_volume(
    v4: Any, where: str, problems: list[str]
) -> tuple[Any, Any, float, float, float, float] | None:
    n0 = len(problems)
    fast = _well_formed(v4)
    if fast is not None:  # the common case: only the outline is left to read
        vol3, lo, hi, t0, t1 = fast
        poly, circ = _outline(vol3, f"{where}.volume", problems)
        return None if len(problems) > n0 else (poly, circ, lo, hi, t0, t1)
    if not _is_map(v4) or not _is_map(v4.get("volume")):
        problems.append(f"{where}: must be a Volume4D with a 'volume' object")
        return None
    vol3 = v4["volume"]
    poly, circ = _outline(vol3, f"{where}.volume", problems)
    lo = _altitude(vol3.get("altitude_lower"), f"{where}.volume.altitude_lower", problems)
    hi = _altitude(vol3.get("altitude_upper"), f"{where}.volume.altitude_upper", problems)
    if lo == lo and hi == hi and lo > hi:
        problems.append(f"{where}.volume: altitude_lower {lo:g} m is above altitude_upper {hi:g} m")
    t0 = _time(v4.get("time_start"), f"{where}.time_start", problems)
    t1 = _time(v4.get("time_end"), f"{where}.time_end", problems)
    if t0 == t0 and t1 == t1 and t1 <= t0:
        problems.append(f"{where}: time_end is not after time_start")
    if len(problems) > n0:
        return None
    return poly, circ, lo, hi, t0, t1


def _read_intent(i: int, obj: Any, problems: list[str], cols: _Volumes) -> Intent | None:
    n0 = len(problems)
    ref = obj.get("reference") if _is_map(obj) else None
    details = obj.get("details") if _is_map(obj) else None
    ident = ref.get("id") if _is_map(ref) else None
    label = f"intent {i}" + (f" ({ident})" if isinstance(ident, str) else "")
    if not _is_map(ref) or not _is_map(details):
        problems.append(f"{label}: must be an OperationalIntent with 'reference' and 'details' objects")
        return None
    if not isinstance(ident, str) or not ident:
        problems.append(f"{label}: reference.id must be a non-empty string, got {ident!r}")
    state = ref.get("state")
    if state not in STATES:
        problems.append(f"{label}: reference.state must be one of {', '.join(STATES)}, got {state!r}")
    priority = details.get("priority", 0)
    if priority is None:
        priority = 0
    if not (isinstance(priority, int) and not isinstance(priority, bool)):
        problems.append(f"{label}: details.priority must be an integer, got {priority!r}")
    version = ref.get("version", 0)
    if not (isinstance(version, int) and not isinstance(version, bool)):
        problems.append(f"{label}: reference.version must be an integer, got {version!r}")
    rows = []
    if state in COUNTED_VOLUMES:
        for member in COUNTED_VOLUMES[state]:
            vols = details.get(member) or []
            if not isinstance(vols, list):
                problems.append(f"{label}: details.{member} must be a list, got {vols!r}")
                continue
            for k, v4 in enumerate(vols):
                row = _read_volume(v4, f"{label}: details.{member}[{k}]", problems)
                if row is not None:
                    rows.append((member == "off_nominal_volumes", f"{label}: details.{member}[{k}]", row))
        if not rows and len(problems) == n0:
            need = " or ".join(f"details.{m}" for m in COUNTED_VOLUMES[state])
            problems.append(f"{label}: a {state} intent needs at least one volume in {need}")
    if len(problems) > n0:
        return None
    for off, where, (poly, circ, lo, hi, t0, t1) in rows:
        cols.where.append(where)
        cols.intent.append(i)
        cols.off_nominal.append(off)
        cols.polygons.append(poly)
        cols.circles.append(circ)
        cols.alt.append((lo, hi))
        cols.time.append((t0, t1))
    return Intent(
        id=ident,  # type: ignore[arg-type]
        manager=str(ref.get("manager", "")),
        state=state,  # type: ignore[arg-type]
        priority=int(priority),
        version=int(version),
        index=i,
        ovn=ref.get("ovn") if isinstance(ref.get("ovn"), str) else None,
        uss_base_url=ref.get("uss_base_url") if isinstance(ref.get("uss_base_url"), str) else None,
    )


@dataclass(frozen=True, eq=False)
class IntentSet:
    """Operational intents and their counted volumes, as flat arrays (struct of arrays).

    Attributes
    ----------
    intents
        One :class:`Intent` per intent read, in order.
    volume_intent
        (V,) index into :attr:`intents` of each volume.
    off_nominal
        (V,) True for an ``off_nominal_volumes`` entry.
    outlines
        (V,) shapely Polygons (WGS84 lon/lat; a circle as a 64-gon containing it, for display and
        the coarse index: exact tests use :attr:`circles`).
    circles
        (V, 3) lon, lat, radius [m] of circle outlines; NaN rows for polygons.
    altitude_w84
        (V, 2) lower and upper altitude [m above the WGS84 ellipsoid].
    time_s
        (V, 2) start and end [s since the Unix epoch, UTC].
    source
        Where they were read (for messages).
    raw
        The JSON objects as read, for :meth:`model`.
    """

    intents: tuple[Intent, ...]
    volume_intent: NDArray[np.int64]
    off_nominal: NDArray[np.bool_]
    outlines: NDArray[np.object_]
    circles: NDArray[np.float64]
    altitude_w84: NDArray[np.float64]
    time_s: NDArray[np.float64]
    source: str = "<intents>"
    raw: tuple[Any, ...] = ()

    def __post_init__(self) -> None:
        for name in ("volume_intent", "off_nominal", "outlines", "circles", "altitude_w84", "time_s"):
            getattr(self, name).setflags(write=False)

    def __len__(self) -> int:
        return len(self.intents)

    @property
    def n_volumes(self) -> int:
        return len(self.volume_intent)

    @property
    def priority(self) -> NDArray[np.int64]:
        """(V,) priority of each volume's intent."""
        p = np.array([it.priority for it in self.intents], dtype=np.int64)
        return p[self.volume_intent] if len(p) else np.zeros(0, dtype=np.int64)

    def by_id(self, identifier: str) -> Intent:
        for it in self.intents:
            if it.id == identifier:
                return it
        raise KeyError(identifier)

    def model(self, index: int) -> Any:
        """Intent ``index`` as the standard's model (``uas_standards...api.OperationalIntent``)."""
        from implicitdict import ImplicitDict

        return ImplicitDict.parse(self.raw[index], _f3548().OperationalIntent)

    @classmethod
    def empty(cls) -> IntentSet:
        return _assemble([], _Volumes(), "<no intents>", ())

    def __repr__(self) -> str:
        return f"IntentSet({len(self.intents)} intents, {self.n_volumes} volumes, from {self.source})"


def _circle_polygon(lon: float, lat: float, radius_m: float) -> shapely.Polygon:
    """A 64-gon that contains the circle (vertices pushed out by 1/cos(pi/n)), in lon/lat."""
    n = 4 * _CIRCLE_QUAD_SEGS
    r = radius_m / math.cos(math.pi / n)
    a = np.linspace(0, 2 * math.pi, n, endpoint=False)
    m_per_deg_lat = 111_132.954
    m_per_deg_lon = m_per_deg_lat * max(math.cos(math.radians(lat)), 1e-6)
    # a little margin on the degree scale (it varies by < 1 % across a few km)
    r *= 1.01
    return shapely.Polygon(np.c_[lon + r * np.cos(a) / m_per_deg_lon, lat + r * np.sin(a) / m_per_deg_lat])


def _polygons(cols: _Volumes) -> NDArray[np.object_]:
    """Every polygon outline at once (vectorised); circles' rows are None."""
    out = np.full(len(cols.intent), None, dtype=object)
    rows = [k for k, p in enumerate(cols.polygons) if p is not None]
    if rows:
        parts = [cols.polygons[k] for k in rows]
        coords = np.concatenate(parts)
        ring = np.repeat(np.arange(len(parts)), [len(p) for p in parts])
        out[rows] = shapely.polygons(shapely.linearrings(coords, indices=ring))
    return out


def _checked_outlines(cols: _Volumes, problems: list[str]) -> NDArray[np.object_]:
    """The polygon outlines, built once their vertices are in range; problems for those with no
    area or with crossing edges (all polygons at once)."""
    is_poly = np.array([p is not None for p in cols.polygons], dtype=bool)
    if not is_poly.any():
        return np.full(len(cols.intent), None, dtype=object)
    parts = [cols.polygons[k] for k in np.flatnonzero(is_poly)]
    coords = np.concatenate(parts)
    ok = np.isfinite(coords).all(axis=1) & (np.abs(coords[:, 0]) <= 180) & (np.abs(coords[:, 1]) <= 90)
    starts = np.concatenate([[0], np.cumsum([len(p) for p in parts])[:-1]])
    bad = np.flatnonzero(~np.logical_and.reduceat(ok, starts))
    for j in bad:
        k = np.flatnonzero(is_poly)[j]
        problems.append(
            f"{cols.where[k]}.volume.outline_polygon: vertices must be finite lng/lat degrees in range"
        )
    if len(bad):
        return np.full(len(cols.intent), None, dtype=object)
    outlines = _polygons(cols)
    area = shapely.area(outlines[is_poly])
    valid = shapely.is_valid(outlines[is_poly])
    for k, a, ok in zip(np.flatnonzero(is_poly), area, valid, strict=True):
        if not a > 0:
            problems.append(f"{cols.where[k]}.volume.outline_polygon: the vertices enclose no area")
        elif not ok:
            problems.append(
                f"{cols.where[k]}.volume.outline_polygon: edges cross (F3548: edges may not cross)"
            )
    return outlines


def _assemble(
    intents: list[Intent], cols: _Volumes, source: str, raw: tuple[Any, ...], outlines: Any = None
) -> IntentSet:
    outlines = _polygons(cols) if outlines is None else outlines
    circles = np.full((len(cols.intent), 3), np.nan)
    for k, circ in enumerate(cols.circles):
        if circ is not None:
            circles[k] = circ
            outlines[k] = _circle_polygon(*circ)
    return IntentSet(
        intents=tuple(intents),
        volume_intent=np.asarray(cols.intent, dtype=np.int64),
        off_nominal=np.asarray(cols.off_nominal, dtype=bool),
        outlines=outlines,
        circles=circles,
        altitude_w84=np.asarray(cols.alt, dtype=np.float64).reshape(-1, 2),
        time_s=np.asarray(cols.time, dtype=np.float64).reshape(-1, 2),
        source=source,
        raw=raw,
    )


def _load(source: Any) -> tuple[Any, str]:
    if isinstance(source, str | Path) and not (isinstance(source, str) and source.lstrip()[:1] in ("[", "{")):
        path = Path(source)
        try:
            size = path.stat().st_size
            if size > _MAX_BYTES:
                raise InvalidInputError(f"{path}: {size} bytes of intents is more than the 512 MiB limit")
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise InvalidInputError(f"{path}: cannot read the intents file: {exc.strerror or exc}") from None
        except UnicodeDecodeError:
            raise InvalidInputError(f"{path}: the intents file is not UTF-8 text") from None
        name = str(path)
    elif isinstance(source, str):
        text, name = source, "<intents JSON>"
    else:
        return source, "<intents>"
    try:
        return json.loads(text), name
    except json.JSONDecodeError as exc:
        raise InvalidInputError(
            f"{name}: not JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})"
        ) from None


def _intent_number(problem: str) -> int:
    head = problem.split(" ", 2)
    return int(head[1]) if len(head) > 1 and head[1].rstrip(":").isdigit() else -1


def read_intents(source: Any, *, name: str | None = None) -> IntentSet:
    """Read F3548 operational intents: a JSON array of ``OperationalIntent`` objects.

    Parameters
    ----------
    source
        A path to a JSON file, JSON text (starting with ``[`` or ``{``), or the parsed list.
        An object with an ``operational_intents`` member (as a query answer) is read too.
    name
        What to call the source in messages (default: the path).

    Returns
    -------
    IntentSet
        The intents and their counted volumes (WGS84 lon/lat, W84 metres, UTC seconds).

    Raises
    ------
    InvalidInputError
        Naming the source, the intent (index and id) and the field of every problem: not
        JSON, not an array, an unknown state, a polygon with fewer than 3 vertices, an
        altitude_lower above altitude_upper, a time_end not after time_start, no volumes.
        ``problems`` lists them all; the message starts with the first.

    Examples
    --------
    >>> s = read_intents('[]')
    >>> len(s), s.n_volumes
    (0, 0)
    >>> read_intents('{"a": 1}')
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: <intents JSON>: must be a JSON array of F3548 OperationalIntent ...
    """
    data, where = _load(source)
    where = name or where
    if _is_map(data) and isinstance(data.get("operational_intents"), list):
        data = data["operational_intents"]
    if not isinstance(data, list):
        kind = "an object" if _is_map(data) else type(data).__name__
        raise InvalidInputError(
            f"{where}: must be a JSON array of F3548 OperationalIntent objects, got {kind}"
        )
    problems: list[str] = []
    cols = _Volumes()
    intents = [_read_intent(i, obj, problems, cols) for i, obj in enumerate(data)]
    seen: dict[str, int] = {}
    for it in intents:
        if it is not None:
            if it.id in seen:
                problems.append(f"{it.label()}: reference.id repeats intent {seen[it.id]}")
            seen.setdefault(it.id, it.index)
    outlines = _checked_outlines(cols, problems)
    if problems:
        problems.sort(key=_intent_number)
        more = f" (and {len(problems) - 1} more problems)" if len(problems) > 1 else ""
        err = InvalidInputError(f"{where}: {problems[0]}{more}")  # one line; all of them in .problems
        err.problems = tuple(problems)
        raise err
    return _assemble([it for it in intents if it is not None], cols, where, tuple(data), outlines)


def intents_from_models(models: Iterable[Any], *, name: str = "<intents>") -> IntentSet:
    """An :class:`IntentSet` from ``uas-standards`` ``OperationalIntent`` models (or plain dicts)."""
    return read_intents([json.loads(json.dumps(m)) for m in models], name=name)


def merge(sets: Sequence[IntentSet]) -> IntentSet:
    """One set holding every intent of ``sets`` (indices renumbered in order)."""
    raw: list[Any] = [r for s in sets for r in s.raw]
    return read_intents(raw, name=" + ".join(s.source for s in sets) or "<intents>")
