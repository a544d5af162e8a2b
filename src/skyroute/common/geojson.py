"""Shared loading, validation and repair of GeoJSON and RGeoJSON documents.

The public readers live in :mod:`skyroute.field.rgeojson` and
:mod:`skyroute.field.geojson`; this module holds what they share. Every check adds
a problem (``"<path>: <what is wrong>"``, where ``<path>`` locates the value in
the document, e.g. ``features[3].geometry.coordinates``) to a :class:`Context`
instead of raising, so that a reader can report all the problems of one input
at once (STYLE.md, "Errors").

Repairs (the input is still accepted):

- a ring whose last position differs from its first is closed (rejected with
  ``strict=True``), logged at debug level;
- consecutive duplicate vertices of rings and line strings are dropped, logged
  at debug level;
- positions with more than two numbers keep only x and y (the field is planar),
  logged at debug level;
- an invalid polygon (self-intersecting ring, hole crossing the shell, ...) is
  repaired with :func:`shapely.make_valid`, keeping only its polygonal part,
  with a logged warning naming the feature (rejected with ``strict=True``).

Dialect (RGeoJSON only, ``Context.single_ring_polygons``): a Polygon written as
one ring with two levels of arrays, ``[[x, y], ...]``, as the paper authors'
files do, is read as that outer ring, logged once per input at info level.
Plain GeoJSON stays strict (RFC 7946: three levels).

The checks it uses (the problem :class:`Context`, descriptions of values, JSON value and
coordinate checks) are in :mod:`skyroute.common.geojson_check`; every public name there is
importable from here too.
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.errors import ShapelyError

from skyroute._errors import InvalidInputError
from skyroute.common.geojson_check import (
    MAX_COORDINATE,
    Context,
    NonFinite,
    _array_of,
    _drop_repeats,
    _join,
    _key_path,
    _position,
    _positions,
    check_feature_id,
    check_json_value,
    describe,
    shorten,
)
from skyroute.common.validate import is_number

__all__ = [
    "EXTENT_KEY",
    "FEATURE_ID_KEY",
    "GEOJSON_TYPES",
    "MAX_COORDINATE",
    "RGEOJSON_TYPES",
    "Context",
    "FeatureInput",
    "GeometryNode",
    "NonFinite",
    "check_feature_id",
    "check_json_value",
    "describe",
    "load_document",
    "parse_features",
    "parse_geometry",
    "shorten",
]

FEATURE_ID_KEY = "skyroute:id"
"""Unit property that holds the feature's ``id`` (a Unit has no id field)."""

EXTENT_KEY = "skyroute:extent"
"""Top-level member that holds :attr:`RiskField.extent` as [xmin, ymin, xmax, ymax]."""

GEOJSON_TYPES = (
    "Point",
    "LineString",
    "Polygon",
    "MultiPoint",
    "MultiLineString",
    "MultiPolygon",
    "GeometryCollection",
)
RGEOJSON_TYPES = (*GEOJSON_TYPES, "Rectangle", "Ellipse")
_EXTENSION_TYPES = ("Rectangle", "Ellipse")

_MISSING: Any = object()
_MAX_GEOMETRY_DEPTH = 64  # nested GeometryCollections


# -- loading -----------------------------------------------------------------------


def load_document(path_or_dict: Any, fmt: str) -> tuple[Any, str]:
    """Return ``(document, source name)``; raise :class:`InvalidInputError` if unreadable.

    A mapping is used as it is (named ``"<dict>"``); a ``str`` or path-like is
    read as a UTF-8 JSON file (named by its path). Any other value is returned as
    the document, for the caller to report as a wrong top-level type.
    """
    if isinstance(path_or_dict, Mapping):
        return path_or_dict, "<dict>"
    if not isinstance(path_or_dict, str | os.PathLike):
        return path_or_dict, f"<{type(path_or_dict).__name__}>"
    try:
        source = os.fsdecode(path_or_dict)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"<path>: invalid path {path_or_dict!r} ({exc})") from exc

    def fail(problem: str, exc: BaseException) -> InvalidInputError:
        err = InvalidInputError(f"{source}: cannot read {fmt}", problems=[problem])
        err.__cause__ = exc
        return err

    try:
        data = Path(source).read_bytes()
    except FileNotFoundError as exc:
        raise fail("file not found", exc) from exc
    except IsADirectoryError as exc:
        raise fail("is a directory, not a file", exc) from exc
    except PermissionError as exc:
        raise fail("permission denied", exc) from exc
    except (OSError, ValueError) as exc:
        raise fail(f"file is unreadable ({exc})", exc) from exc
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise fail(f"not valid UTF-8 text (byte {exc.start}, line {line}: {exc.reason})", exc) from exc
    try:
        doc = json.loads(text, parse_constant=NonFinite)
    except json.JSONDecodeError as exc:
        raise fail(f"JSON syntax error at line {exc.lineno}, column {exc.colno}: {exc.msg}", exc) from exc
    except RecursionError as exc:
        raise fail("JSON nesting is too deep", exc) from exc
    except ValueError as exc:  # e.g. an integer literal with more than 4300 digits
        raise fail(f"JSON value out of range ({exc})", exc) from exc
    return doc, source


# -- geometries --------------------------------------------------------------------


@dataclass
class GeometryNode:
    """A parsed geometry object: its shapely geometry and RGeoJSON extras."""

    geometry: shapely.Geometry
    kind: str  # geometry type, or "Rectangle"
    path: str
    repulsion: NDArray[np.float64] | None = None  # its own `repulsion` member
    children: list[GeometryNode] = field(default_factory=list)  # GeometryCollection
    corners: tuple[tuple[float, float], tuple[float, float]] | None = None  # Rectangle
    shape: Any = None  # Ellipse: its raw `shape` member (validated by the field layer)


def _line(v: Any, path: str, ctx: Context) -> shapely.LineString | None:
    pts = _positions(v, path, ctx, "a LineString")
    if pts is None:
        return None
    kept = _drop_repeats(pts)
    if len(kept) < 2:
        ctx.add(path, f"a LineString needs at least 2 distinct points, got {len(kept)}")
        return None
    if len(kept) < len(pts):
        ctx.note_once("repeat", "consecutive duplicate vertices dropped (first at %s)", path)
    return shapely.LineString(kept)


def _polygon(v: Any, path: str, ctx: Context) -> shapely.Polygon | None:
    rings = _array_of(v, path, ctx, "rings")
    if rings is None:
        return None
    shells: list[list[tuple[float, float]]] = []
    ok = True
    for k, ring in enumerate(rings):
        rpath = f"{path}[{k}]"
        if isinstance(ring, list | tuple) and not ring:
            ctx.add(path, f"ring {k} is empty")
            ok = False
            continue
        pts = _positions(ring, rpath, ctx, f"ring {k}")
        if pts is None:
            ok = False
            continue
        if pts[0] != pts[-1]:
            if ctx.strict:
                ctx.add(path, f"ring {k} is not closed (its first and last positions differ)")
                ok = False
                continue
            ctx.note_once("close", "unclosed rings closed (first at %s, ring %d)", path, k)
            pts = [*pts, pts[0]]
        kept = _drop_repeats(pts)
        if len(set(kept[:-1])) < 3:
            ctx.add(path, f"ring {k} has fewer than 3 distinct points")
            ok = False
            continue
        if len(kept) < len(pts):
            ctx.note_once("repeat", "consecutive duplicate vertices dropped (first at %s)", rpath)
        shells.append(kept)
    if not ok:
        return None
    return shapely.Polygon(shells[0], shells[1:])


def _polygonal_part(geom: shapely.Geometry) -> list[shapely.Polygon]:
    out: list[shapely.Polygon] = []
    stack = [geom]
    while stack:
        g = stack.pop()
        if g.geom_type == "Polygon":
            if not g.is_empty:
                out.append(g)
        elif g.geom_type in ("MultiPolygon", "GeometryCollection"):
            stack.extend(reversed(list(g.geoms)))
    return out


def _ensure_valid(geom: shapely.Geometry, path: str, ctx: Context) -> shapely.Geometry | None:
    """``geom`` if valid, else its make_valid repair (polygonal part), or None (problem added)."""
    if shapely.is_valid(geom):
        return geom
    reason = shapely.is_valid_reason(geom)
    if ctx.strict:
        ctx.add(path, f"polygon is not valid ({reason}); strict=True rejects it")
        return None
    polys = _polygonal_part(shapely.make_valid(geom))
    if not polys:
        ctx.add(path, f"polygon has no area ({reason})")
        return None
    if geom.geom_type == "Polygon" and len(polys) == 1:
        repaired: shapely.Geometry = polys[0]
    else:
        repaired = shapely.MultiPolygon(polys)
    ctx.log.warning(
        "%s: %s: invalid polygon (%s) repaired with shapely.make_valid, keeping its polygonal part (%s)",
        ctx.source,
        path,
        reason,
        repaired.geom_type,
    )
    return repaired


_NESTING = {
    "Point": (1, "[x, y]"),
    "MultiPoint": (2, "[[x, y], ...]"),
    "LineString": (2, "[[x, y], ...]"),
    "Rectangle": (2, "[[x1, y1], [x2, y2]]"),
    "Ellipse": (1, "[cx, cy] (its centre)"),
    "Polygon": (3, "[[[x, y], ...], ...] (an array of rings)"),
    "MultiLineString": (3, "[[[x, y], ...], ...] (an array of LineStrings)"),
    "MultiPolygon": (4, "[[[[x, y], ...], ...], ...] (an array of Polygons)"),
}


def _nesting(v: Any) -> int | None:
    """Depth of arrays along the first elements, or None if it ends in an empty array."""
    depth = 0
    while isinstance(v, list | tuple):
        if not v:
            return None
        depth += 1
        v = v[0]
    return depth


def _build(gtype: str, coords: Any, path: str, ctx: Context) -> tuple[shapely.Geometry | None, Any]:
    """Geometry of a non-collection type from its ``coordinates`` (problems added on failure)."""
    cpath = _join(path, "coordinates")
    if isinstance(coords, list | tuple) and not coords:
        ctx.add(cpath, "coordinates are empty (empty geometries are not supported)")
        return None, None
    expected, form = _NESTING[gtype]
    depth = _nesting(coords)
    if gtype == "Polygon" and depth == 2 and ctx.single_ring_polygons:
        ctx.note_once(
            "single-ring",
            "Polygon coordinates with two levels of arrays read as a single outer ring "
            "(the paper authors' dialect; first at %s)",
            cpath,
            level=logging.INFO,
        )
        coords = [coords]
        depth = 3
    if depth is not None and depth not in (0, expected):
        ctx.add(
            cpath,
            f"wrong nesting: {'an' if gtype[0] in 'AEIOU' else 'a'} {gtype} needs {expected} "
            f"level{'s' if expected > 1 else ''} of arrays, {form}, got {depth}",
        )
        return None, None
    if gtype in ("Point", "Ellipse"):
        if isinstance(coords, list | tuple) and not coords:
            ctx.add(cpath, "coordinates are empty (empty geometries are not supported)")
            return None, None
        p = _position(coords, cpath, ctx)
        return (shapely.Point(p) if p is not None else None), None
    if gtype == "MultiPoint":
        pts = _positions(coords, cpath, ctx, "a MultiPoint")
        return (shapely.MultiPoint(pts) if pts is not None else None), None
    if gtype == "LineString":
        return _line(coords, cpath, ctx), None
    if gtype == "MultiLineString":
        lines_in = _array_of(coords, cpath, ctx, "LineStrings")
        if lines_in is None:
            return None, None
        lines = [_line(c, f"{cpath}[{k}]", ctx) for k, c in enumerate(lines_in)]
        if any(ln is None for ln in lines):
            return None, None
        return shapely.MultiLineString(lines), None
    if gtype == "Polygon":
        poly = _polygon(coords, cpath, ctx)
        return (_ensure_valid(poly, path, ctx) if poly is not None else None), None
    if gtype == "MultiPolygon":
        polys_in = _array_of(coords, cpath, ctx, "Polygons")
        if polys_in is None:
            return None, None
        polys = [_polygon(c, f"{cpath}[{k}]", ctx) for k, c in enumerate(polys_in)]
        if any(p is None for p in polys):
            return None, None
        multi = _ensure_valid(shapely.MultiPolygon(polys), path, ctx)
        return multi, None
    # Rectangle: two opposite corners
    shape_ok = isinstance(coords, list | tuple) and len(coords) == 2
    if not shape_ok:
        if isinstance(coords, list | tuple) and not coords:
            ctx.add(cpath, "coordinates are empty (empty geometries are not supported)")
        else:
            ctx.add(
                cpath,
                f"a Rectangle needs two opposite corners [[x1, y1], [x2, y2]], got {describe(coords)}",
            )
        return None, None
    c1 = _position(coords[0], f"{cpath}[0]", ctx)
    c2 = _position(coords[1], f"{cpath}[1]", ctx)
    if c1 is None or c2 is None:
        return None, None
    if c1[0] == c2[0] or c1[1] == c2[1]:
        ctx.add(
            cpath,
            f"Rectangle corners must differ in x and in y, got {list(c1)!r} and {list(c2)!r}",
        )
        return None, None
    box = shapely.box(min(c1[0], c2[0]), min(c1[1], c2[1]), max(c1[0], c2[0]), max(c1[1], c2[1]))
    return box, (c1, c2)


def parse_geometry(
    obj: Any,
    path: str,
    ctx: Context,
    *,
    depth: int = 0,
    inherited: bool = False,
    hint: str = "",
) -> GeometryNode | None:
    """Parse one geometry object at ``path``; None (with problems added) if it is unusable.

    When reading repulsion (RGeoJSON), a geometry other than a collection needs
    its own ``repulsion`` unless ``inherited`` (an enclosing collection has one);
    ``hint`` is appended to the "repulsion missing" problem.
    """
    where = path or "top level"
    if obj is None:
        ctx.add(path, "geometry is null (features without a geometry are not supported)")
        return None
    if not isinstance(obj, Mapping):
        ctx.add(path, f"expected a geometry object, got {describe(obj)}")
        return None
    gtype = obj.get("type", _MISSING)
    tpath = _join(path, "type")
    if gtype is _MISSING:
        ctx.add(tpath, "missing (a geometry needs a 'type')")
        return None
    if not isinstance(gtype, str):
        ctx.add(tpath, f"expected a geometry type name, got {describe(gtype)}")
        return None
    if gtype not in ctx.geometry_types:
        hint = ""
        if gtype in _EXTENSION_TYPES:
            hint = f" ({gtype} is an RGeoJSON extension: use read_rgeojson)"
        elif gtype in ("Feature", "FeatureCollection"):
            hint = f" (a {gtype} is not a geometry)"
        ctx.add(
            tpath,
            f"unknown geometry type {gtype!r}{hint}; expected one of {', '.join(ctx.geometry_types)}",
        )
        return None
    ok = True
    own: NDArray[np.float64] | None = None
    if ctx.read_repulsion and "repulsion" not in obj and not inherited and gtype != "GeometryCollection":
        if depth == 0:
            why = "an RGeoJSON geometry carries a 2x2 'repulsion' matrix [m^2]"
        else:
            why = "neither this geometry nor its GeometryCollection has a 'repulsion' matrix"
        ctx.add(path, f"repulsion missing ({why}{hint})")
        ok = False
    if "repulsion" in obj:
        if ctx.read_repulsion:
            if ctx.repulsion_parser is None:
                raise TypeError("Context.read_repulsion needs a repulsion_parser")
            own = ctx.repulsion_parser(obj["repulsion"], path, ctx)
            ok = own is not None
        else:
            ctx.note_once(
                "ignored-repulsion",
                "geometry-level 'repulsion' members ignored by read_geojson "
                "(read_rgeojson reads them), first at %s",
                where,
            )
    try:
        if gtype == "GeometryCollection":
            subs = obj.get("geometries", _MISSING)
            gpath = _join(path, "geometries")
            if subs is _MISSING:
                ctx.add(gpath, "missing (a GeometryCollection needs a 'geometries' array)")
                return None
            if not isinstance(subs, list | tuple):
                ctx.add(gpath, f"expected an array of geometries, got {describe(subs)}")
                return None
            if not subs:
                ctx.add(gpath, "empty (empty geometries are not supported)")
                return None
            if depth >= _MAX_GEOMETRY_DEPTH:
                ctx.add(gpath, f"GeometryCollections nested more than {_MAX_GEOMETRY_DEPTH} deep")
                return None
            children = [
                parse_geometry(
                    g,
                    f"{gpath}[{k}]",
                    ctx,
                    depth=depth + 1,
                    inherited=inherited or "repulsion" in obj,
                    hint=hint,
                )
                for k, g in enumerate(subs)
            ]
            if not ok or any(c is None for c in children):
                return None
            kids = [c for c in children if c is not None]
            gc = shapely.GeometryCollection([c.geometry for c in kids])
            return GeometryNode(gc, gtype, path, own, kids)
        coords = obj.get("coordinates", _MISSING)
        if coords is _MISSING:
            ctx.add(_join(path, "coordinates"), f"missing (a {gtype} needs 'coordinates')")
            return None
        shape = None
        if gtype == "Ellipse":
            shape = obj.get("shape", _MISSING)
            if shape is _MISSING:
                ctx.add(_join(path, "shape"), "missing (an Ellipse needs a 2x2 'shape' matrix S [m])")
                ok = False
        geom, corners = _build(gtype, coords, path, ctx)
    except (ShapelyError, ValueError, TypeError) as exc:  # GEOS refusing what passed our checks
        ctx.add(path, f"cannot build the geometry ({exc})")
        return None
    if geom is None or not ok:
        return None
    kind = gtype if gtype in _EXTENSION_TYPES else geom.geom_type
    return GeometryNode(geom, kind, path, own, [], corners, shape)


# -- features and the collection ---------------------------------------------------


@dataclass
class FeatureInput:
    """What the readers need of one feature."""

    index: int
    path: str
    node: GeometryNode
    properties: dict[str, Any]  # a copy, with FEATURE_ID_KEY added when the feature has an id


def _feature(obj: Any, index: int, path: str, ctx: Context) -> FeatureInput | None:
    if not isinstance(obj, Mapping):
        ctx.add(path, f"expected a Feature object, got {describe(obj)}")
        return None
    ok = True
    ftype = obj.get("type", _MISSING)
    if ftype is _MISSING:
        ctx.add(_join(path, "type"), 'missing (expected "Feature")')
        ok = False
    elif ftype != "Feature":
        ctx.add(_join(path, "type"), f'expected "Feature", got {describe(ftype)}')
        ok = False
    foreign = [k for k in obj if k not in ("type", "id", "properties", "geometry")]
    if foreign:
        ctx.note_once(
            "foreign",
            "feature members other than id, properties and geometry are not kept (first at %s: %s)",
            path,
            ", ".join(map(repr, foreign)),
        )
    fid = obj.get("id", _MISSING)
    if fid is not _MISSING:
        why = check_feature_id(fid)
        if why:
            ctx.add(_join(path, "id"), why)
            ok = False
    raw = obj.get("properties", None)
    ppath = _join(path, "properties")
    props: dict[str, Any] = {}
    if raw is not None:
        if not isinstance(raw, Mapping):
            ctx.add(ppath, f"expected an object or null, got {describe(raw)}")
            ok = False
        else:
            copied, good = check_json_value(raw, ppath, ctx.problems)
            if not good:
                ok = False
            else:
                props = copied
                if FEATURE_ID_KEY in props:
                    ctx.add(
                        _key_path(ppath, FEATURE_ID_KEY),
                        "this property name is reserved for the feature id",
                    )
                    ok = False
    geom = obj.get("geometry", _MISSING)
    gpath = _join(path, "geometry")
    node: GeometryNode | None = None
    if geom is _MISSING:
        ctx.add(gpath, "missing (a Feature needs a 'geometry')")
    else:
        hint = ""
        if "repulsion" in props:
            hint = "; it belongs on the geometry, not in the properties"
        node = parse_geometry(geom, gpath, ctx, hint=hint)
    if node is None or not ok:
        return None
    if fid is not _MISSING:
        props[FEATURE_ID_KEY] = fid
    return FeatureInput(index, path, node, props)


def _extent(value: Any, ctx: Context) -> tuple[float, float, float, float] | None:
    if (
        isinstance(value, list | tuple)
        and len(value) == 4
        and all(is_number(v) and isinstance(v, int | float) for v in value)
    ):
        try:
            ext = tuple(float(v) for v in value)
        except OverflowError:
            ext = (math.inf,) * 4
        if all(map(math.isfinite, ext)) and ext[0] < ext[2] and ext[1] < ext[3]:
            return ext  # type: ignore[return-value]
    ctx.add(
        EXTENT_KEY,
        f"expected [xmin, ymin, xmax, ymax] with xmin < xmax and ymin < ymax, got {describe(value)}",
    )
    return None


def parse_features(
    doc: Any, ctx: Context, *, allow_single: bool
) -> tuple[list[FeatureInput], dict[str, Any], tuple[float, float, float, float] | None]:
    """Features, top-level metadata and extent of a document (problems added to ``ctx``).

    With ``allow_single`` a lone Feature or bare geometry is accepted too (plain
    GeoJSON); otherwise the document must be a FeatureCollection.
    """
    expected = "a FeatureCollection, a Feature or a geometry" if allow_single else "a FeatureCollection"
    if not isinstance(doc, Mapping):
        ctx.add("", f"expected a JSON object ({expected}), got {describe(doc)}")
        return [], {}, None
    dtype = doc.get("type", _MISSING)
    if dtype is _MISSING:
        ctx.add("type", f"missing (expected {expected})")
        return [], {}, None
    if allow_single and dtype == "Feature":
        f = _feature(doc, 0, "", ctx)
        return ([f] if f is not None else []), {}, None
    if allow_single and isinstance(dtype, str) and dtype in ctx.geometry_types:
        node = parse_geometry(doc, "", ctx)
        return ([FeatureInput(0, "", node, {})] if node is not None else []), {}, None
    if dtype != "FeatureCollection":
        ctx.add("type", f"expected {expected}, got {describe(dtype)}")
        return [], {}, None
    metadata: dict[str, Any] = {}
    extent = None
    for key, value in doc.items():
        if key in ("type", "features"):
            continue
        if not isinstance(key, str):
            ctx.add("", f"member name {key!r} is not a string")
            continue
        if key == EXTENT_KEY:
            extent = _extent(value, ctx)
            continue
        copied, good = check_json_value(value, _key_path("", key), ctx.problems)
        if good:
            metadata[key] = copied
    raw = doc.get("features", _MISSING)
    if raw is _MISSING:
        ctx.add("features", "missing (a FeatureCollection needs a 'features' array)")
        return [], metadata, extent
    if not isinstance(raw, list | tuple):
        ctx.add("features", f"expected an array of Features, got {describe(raw)}")
        return [], metadata, extent
    if not raw:
        ctx.add("features", "no features (a risk field needs at least one unit)")
        return [], metadata, extent
    features = []
    for i, obj in enumerate(raw):
        f = _feature(obj, i, f"features[{i}]", ctx)
        if f is not None:
            features.append(f)
    return features, metadata, extent
