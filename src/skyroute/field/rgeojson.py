"""RGeoJSON: GeoJSON whose geometries carry their repulsion matrix (paper Section II).

RGeoJSON is the map format of the paper authors' tools. A file is a GeoJSON
FeatureCollection in the field's **local metric coordinates [m]** (not lon/lat)
in which every geometry object has a ``repulsion`` member, the unit's 2x2
symmetric positive-definite matrix ``A`` [m^2]::

    {"type": "FeatureCollection", "name": "campus",
     "features": [
       {"type": "Feature", "id": 7, "properties": {"height_m": 42},
        "geometry": {"type": "Polygon",
                     "coordinates": [[[0, 0], [10, 0], [10, 8], [0, 8], [0, 0]]],
                     "repulsion": [[20, 0], [0, 20]]}},
       {"type": "Feature", "properties": {},
        "geometry": {"type": "Rectangle", "coordinates": [[20, 0], [30, 5]],
                     "repulsion": [[30, 5], [5, 10]]}}]}

Geometry types: the seven of RFC 7946 (Point, LineString, Polygon, MultiPoint,
MultiLineString, MultiPolygon, GeometryCollection) plus the two of the paper
authors' dialect:

- ``Rectangle``: ``coordinates`` are two opposite corners ``[[x1, y1], [x2, y2]]``
  of an axis-aligned box, in either order;
- ``Ellipse``: ``coordinates`` are its centre ``[cx, cy]`` and a ``shape``
  member beside ``repulsion`` holds the 2x2 matrix ``S`` [m] of the filled region
  ``||S^-1 (x - c)|| <= 1`` (see :meth:`Unit.ellipse <skyroute.field.unit.Unit.ellipse>`)::

      {"type": "Ellipse", "coordinates": [20, 75], "shape": [[8, 0], [0, 4]],
       "repulsion": [[16, 0], [0, 16]]}

Also from that dialect, and accepted here only (plain GeoJSON stays strict): a
Polygon written as a single ring with two levels of arrays, ``[[x, y], ...]``,
is read as its outer ring (logged once per file), and ``"crs": null`` is kept
as metadata like any other top-level member. The sub-geometries of a
GeometryCollection may omit ``repulsion``: the collection's own applies (if
the collection has none, each sub-geometry must have one).

Mapping to :class:`~skyroute.field.risk_field.RiskField`:

- every feature becomes one :class:`~skyroute.field.unit.Unit`, in file order
  (kind = geometry type; a Rectangle becomes :meth:`Unit.rectangle
  <skyroute.field.unit.Unit.rectangle>`); a GeometryCollection whose
  sub-geometries have different matrices, or that holds an Ellipse, becomes one
  unit per sub-geometry (the field is the same: a collection's risk is that of
  its closest part);
- the feature's ``properties`` become the unit's properties, and its ``id``
  the property :data:`FEATURE_ID_KEY` (``"skyroute:id"``);
- the top-level members other than ``type`` and ``features`` (``name``,
  ``crs``, any metadata) become :attr:`RiskField.metadata`, except
  :data:`EXTENT_KEY` (``"skyroute:extent"``, [xmin, ymin, xmax, ymax] [m]),
  which carries :attr:`RiskField.extent`.

:func:`write_rgeojson` inverts this exactly: coordinates and matrices are
written with ``repr`` precision, so floats come back bit-identical. It writes
what the authors' tools read: standard nesting (a Polygon always has three
levels of arrays) and Rectangle and Ellipse geometries as such.

What a read-then-write does not keep verbatim (the parsed JSON is otherwise
equal): integer coordinates and matrix entries come back as floats (equal
values); a Rectangle's corners are written as ``[[xmin, ymin], [xmax, ymax]]``;
a single-ring Polygon with two levels of arrays is written with three;
a Rectangle inside a GeometryCollection is written as a Polygon; a collection's
matrix is written on the collection, not repeated on its parts;
``"properties": null`` is written as ``{}``; feature members other than ``id``,
``properties`` and ``geometry`` (e.g. ``bbox``) are dropped; and the repairs
listed under :func:`read_rgeojson` apply. Coordinates must lie within
+-1e12 m and matrix entries within +-1e15 m^2.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Mapping
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.atomic import atomic_write_text
from skyroute.common.geojson import (
    EXTENT_KEY,
    FEATURE_ID_KEY,
    RGEOJSON_TYPES,
    Context,
    FeatureInput,
    GeometryNode,
    check_feature_id,
    check_json_value,
    load_document,
    parse_features,
)
from skyroute.field.geojson import make_field, make_unit, parse_matrix
from skyroute.field.risk_field import RiskField
from skyroute.field.unit import Unit

__all__ = ["EXTENT_KEY", "FEATURE_ID_KEY", "read_rgeojson", "write_rgeojson"]

log = logging.getLogger(__name__)


# -- reading -----------------------------------------------------------------------


def read_rgeojson(
    path_or_dict: str | os.PathLike[str] | Mapping[str, Any], *, strict: bool = False
) -> RiskField:
    """Read an RGeoJSON FeatureCollection into a risk field.

    Parameters
    ----------
    path_or_dict
        Path of a UTF-8 RGeoJSON file, or the parsed document as a mapping (not
        modified). Coordinates are in the field's local metric CRS [m]; repulsion
        matrices in [m^2]. Nothing is projected.
    strict
        Reject input that would otherwise be repaired: unclosed rings and invalid
        (e.g. self-intersecting) polygons. By default unclosed rings are closed
        and invalid polygons are repaired with :func:`shapely.make_valid`
        (keeping their polygonal part, logged as a warning that names the
        feature). Consecutive duplicate vertices are always dropped, and
        positions keep only x and y.

    Returns
    -------
    RiskField
        One unit per feature, in order (see the module docstring for the
        mapping of ids, top-level members and the extent).

    Raises
    ------
    InvalidInputError
        If the file cannot be read or holds anything malformed. The message
        starts with the file name (``"<dict>"`` for a mapping) and lists every
        problem found, each with its location, e.g.
        ``features[3].geometry.coordinates: ring 0 has fewer than 3 distinct points``.

    See Also
    --------
    write_rgeojson : the inverse.
    skyroute.field.geojson.read_geojson : plain GeoJSON with one repulsion for all.

    Notes
    -----
    The risk of a unit is ``exp(-xbar^T A^-1 xbar)`` (paper Section II; the
    paper's ``exp(+...)`` is a typo, see NOTES.md). ``NaN`` and ``Infinity``
    literals, which Python's :mod:`json` accepts, are rejected.

    Examples
    --------
    >>> from skyroute.field.rgeojson import read_rgeojson
    >>> doc = {
    ...     "type": "FeatureCollection",
    ...     "name": "yard",
    ...     "features": [
    ...         {"type": "Feature", "id": "shed", "properties": {"height_m": 30},
    ...          "geometry": {"type": "Rectangle", "coordinates": [[0, 0], [10, 20]],
    ...                       "repulsion": [[20, 0], [0, 20]]}},
    ...     ],
    ... }
    >>> field = read_rgeojson(doc)
    >>> field.units[0].kind, field.units[0].geometry.bounds
    ('Rectangle', (0.0, 0.0, 10.0, 20.0))
    >>> dict(field.units[0].properties), field.metadata
    ({'height_m': 30, 'skyroute:id': 'shed'}, {'name': 'yard'})
    >>> float(field.risk([5.0, 5.0]))  # inside the shed
    1.0

    An empty map is not a field; every problem is reported at once:

    >>> read_rgeojson({"type": "FeatureCollection", "features": []})
    Traceback (most recent call last):
        ...
    skyroute._errors.InvalidInputError: <dict>: invalid RGeoJSON (1 problem)
      - features: no features (a risk field needs at least one unit)
    """
    if not isinstance(strict, bool):
        raise InvalidInputError(f"strict must be True or False, got {strict!r}")
    doc, source = load_document(path_or_dict, "RGeoJSON")
    ctx = Context(
        source=source,
        fmt="RGeoJSON",
        strict=strict,
        log=log,
        geometry_types=RGEOJSON_TYPES,
        read_repulsion=True,
        repulsion_parser=parse_matrix,
        single_ring_polygons=True,
    )
    units: list[Unit] = []
    metadata: dict[str, Any] = {}
    extent = None
    try:
        features, metadata, extent = parse_features(doc, ctx, allow_single=False)
        for feature in features:
            units.extend(_feature_units(feature, ctx))
    except RecursionError:
        ctx.add("", "input is nested too deeply (or circular)")
    return make_field(units, metadata, extent, ctx)


def _feature_units(feature: FeatureInput, ctx: Context) -> list[Unit]:
    pieces = _resolve(feature.node, None, ctx)
    if pieces is None:
        return []
    if len(pieces) > 1:
        ctx.log.debug(
            "%s: %s: GeometryCollection with differing repulsion matrices read as %d units",
            ctx.source,
            feature.node.path,
            len(pieces),
        )
    units = []
    for node, repulsion in pieces:
        unit = make_unit(
            node.geometry,
            repulsion,
            node.kind,
            feature.properties,
            node.corners,
            node.path,
            ctx,
            shape=node.shape,
        )
        if unit is not None:
            units.append(unit)
    return units


def _resolve(
    node: GeometryNode,
    inherited: NDArray[np.float64] | None,
    ctx: Context,
) -> list[tuple[GeometryNode, NDArray[np.float64]]] | None:
    """(geometry node, repulsion) pieces of ``node``: one, unless a collection must be split."""
    own = node.repulsion if node.repulsion is not None else inherited
    if node.kind != "GeometryCollection":
        if own is None:  # parse_geometry reports missing matrices; defensive
            ctx.add(node.path, "repulsion missing")
            return None
        return [(node, own)]
    results = [_resolve(child, own, ctx) for child in node.children]
    if any(r is None for r in results):
        return None
    pieces = [p for r in results if r is not None for p in r]
    # one unit for the collection when its parts share one matrix and none is an Ellipse
    # (an Ellipse is not a shapely geometry: it must be its own unit; the field is the same)
    if all(r is not None and len(r) == 1 for r in results) and all(
        np.array_equal(pieces[0][1], a) and n.kind != "Ellipse" for n, a in pieces
    ):
        return [(node, pieces[0][1])]
    return pieces


# -- writing -----------------------------------------------------------------------


def write_rgeojson(field: RiskField, path: str | os.PathLike[str]) -> None:
    """Write a risk field as an RGeoJSON FeatureCollection, atomically.

    Parameters
    ----------
    field
        The field. Its unit geometries are in local metric coordinates [m] and
        are written as they are (x and y only); repulsion matrices [m^2] go on
        each geometry.
    path
        The file to write (UTF-8). It is replaced only once the whole document is
        written, so a failure never leaves a truncated file.

    Raises
    ------
    InvalidInputError
        If the field holds something RGeoJSON cannot represent: properties or
        metadata that are not JSON values (NaN, sets, non-string keys, ...), a
        metadata key ``type``, ``features`` or :data:`EXTENT_KEY`, a
        :data:`FEATURE_ID_KEY` property that is not a string or number, empty
        sub-geometries, or a Rectangle unit whose geometry is not an
        axis-aligned box. Every problem is listed; nothing is written.
    OSError
        If the file cannot be written.

    Notes
    -----
    One feature per unit, in order; a unit's :data:`FEATURE_ID_KEY` property
    becomes the feature ``id``; metadata become top-level members and the
    field's extent the :data:`EXTENT_KEY` member. A Rectangle is written as its
    corners ``[[xmin, ymin], [xmax, ymax]]``. :func:`read_rgeojson` of the file
    gives back equal units (coordinates bit-identical) and equal metadata, as
    long as polygons are valid and lines/rings have no consecutive duplicate
    vertices (the reader repairs those).
    """
    if not isinstance(field, RiskField):
        raise InvalidInputError(f"field must be a RiskField, got {type(field).__name__}")
    target = os.fspath(path)
    problems: list[str] = []
    metadata = field.metadata
    for key in ("type", "features", EXTENT_KEY):
        if key in metadata:
            problems.append(f"metadata[{key!r}]: reserved name, cannot be a top-level member")
            metadata.pop(key)
    head_meta, _ = check_json_value(metadata, "metadata", problems)
    head: dict[str, Any] = {"type": "FeatureCollection", **(head_meta or {})}
    if field.extent is not None:
        head[EXTENT_KEY] = list(field.extent)
    texts = [_dumps(head, "metadata", problems)]
    for i, unit in enumerate(field.units):
        feature = _feature_json(unit, f"units[{i}]", problems)
        if feature is not None:
            texts.append(_dumps(feature, f"units[{i}]", problems))
    if problems:
        n = len(problems)
        raise InvalidInputError(
            f"{target}: cannot write RGeoJSON ({n} problem{'s' if n != 1 else ''})",
            problems=problems,
        )
    # one feature per line: readable, diffable, still one JSON document
    text = texts[0][:-1] + ', "features": [\n' + ",\n".join(texts[1:]) + "\n]}\n"
    atomic_write_text(target, text)
    log.debug("wrote %d features to %s", len(field.units), target)


def _dumps(obj: Any, where: str, problems: list[str]) -> str:
    try:
        text = json.dumps(obj, ensure_ascii=False, allow_nan=False)
    except (TypeError, ValueError, RecursionError) as exc:
        problems.append(f"{where}: cannot be written as JSON ({exc})")
        return "{}"
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:  # lone surrogates: keep them as \\u escapes
        text = json.dumps(obj, ensure_ascii=True, allow_nan=False)
    return text


def _feature_json(unit: Unit, where: str, problems: list[str]) -> dict[str, Any] | None:
    n_before = len(problems)
    props = dict(unit.properties)
    fid = props.pop(FEATURE_ID_KEY, _NO_ID)
    if fid is not _NO_ID:
        why = check_feature_id(fid)
        if why:
            problems.append(f"{where}.properties[{FEATURE_ID_KEY!r}] (the feature id): {why}")
    props_json, _ = check_json_value(props, f"{where}.properties", problems)
    if unit.kind == "Ellipse":
        assert unit.center is not None and unit.shape is not None
        geometry: dict[str, Any] | None = {
            "type": "Ellipse",
            "coordinates": [float(unit.center[0]), float(unit.center[1])],
            "shape": np.asarray(unit.shape, dtype=np.float64).tolist(),
        }
    else:
        geometry = _geometry_json(unit.geometry, f"{where}.geometry", problems, unit.kind)
    if len(problems) > n_before or geometry is None:
        return None
    geometry["repulsion"] = np.asarray(unit.repulsion, dtype=np.float64).tolist()
    out: dict[str, Any] = {"type": "Feature"}
    if fid is not _NO_ID:
        out["id"] = fid
    out["properties"] = props_json
    out["geometry"] = geometry
    return out


_NO_ID: Any = object()


def _xy(geom: shapely.Geometry) -> list[list[float]]:
    coords: list[list[float]] = shapely.get_coordinates(geom).tolist()
    return coords


def _geometry_json(
    geom: shapely.Geometry, where: str, problems: list[str], kind: str = ""
) -> dict[str, Any] | None:
    gtype = geom.geom_type
    if geom.is_empty:
        problems.append(f"{where}: empty {gtype} cannot be written")
        return None
    if kind == "Rectangle":
        xmin, ymin, xmax, ymax = geom.bounds
        box = shapely.box(xmin, ymin, xmax, ymax)
        if not geom.equals_exact(box, 0.0):
            if gtype != "Polygon" or len(geom.interiors) or not shapely.equals(geom, box):
                problems.append(f"{where}: a Rectangle unit's geometry must be an axis-aligned box")
                return None
            log.debug("%s: Rectangle vertex order is normalised on writing", where)
        return {"type": "Rectangle", "coordinates": [[xmin, ymin], [xmax, ymax]]}
    parts = list(geom.geoms) if hasattr(geom, "geoms") else [geom]
    if any(p.is_empty for p in parts):
        problems.append(f"{where}: {gtype} with an empty part cannot be written")
        return None
    if gtype == "Point":
        return {"type": "Point", "coordinates": _xy(geom)[0]}
    if gtype in ("LineString", "LinearRing"):
        return {"type": "LineString", "coordinates": _xy(geom)}
    if gtype == "Polygon":
        return {"type": "Polygon", "coordinates": _rings(geom)}
    if gtype == "MultiPoint":
        return {"type": "MultiPoint", "coordinates": [_xy(p)[0] for p in parts]}
    if gtype == "MultiLineString":
        return {"type": "MultiLineString", "coordinates": [_xy(p) for p in parts]}
    if gtype == "MultiPolygon":
        return {"type": "MultiPolygon", "coordinates": [_rings(p) for p in parts]}
    if gtype == "GeometryCollection":
        subs = [_geometry_json(p, f"{where}.geometries[{k}]", problems) for k, p in enumerate(parts)]
        if any(s is None for s in subs):
            return None
        return {"type": "GeometryCollection", "geometries": subs}
    problems.append(f"{where}: geometry type {gtype!r} cannot be written")
    return None


def _rings(poly: shapely.Polygon) -> list[list[list[float]]]:
    return [_xy(poly.exterior), *(_xy(r) for r in poly.interiors)]
