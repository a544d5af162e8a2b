"""Plain GeoJSON (RFC 7946) maps: a risk field with repulsion given by the caller.

Every geometry of a FeatureCollection, a single Feature or a bare geometry
becomes one :class:`~skyroute.field.unit.Unit`. The repulsion matrix comes from
the ``repulsion`` argument, or per feature from a named property. Coordinates
are used **as given**: this reader does not project. RFC 7946 files are
WGS84 (lon, lat) degrees, so project them to a local metric CRS [m] first (or
read them with the map module that does) -- a field in degrees has the wrong
distances.

Geometry-level ``repulsion`` members, an RGeoJSON extension, are ignored here
(logged at debug level); :func:`skyroute.field.rgeojson.read_rgeojson` reads them.
"""

from __future__ import annotations

import logging
import math
import os
import struct
from collections.abc import Mapping
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.geojson import (
    GEOJSON_TYPES,
    Context,
    NonFinite,
    describe,
    load_document,
    parse_features,
    shorten,
)
from skyroute.common.validate import is_number
from skyroute.field.risk_field import RiskField
from skyroute.field.unit import Unit, validate_repulsion, validate_shape

__all__ = ["make_field", "make_unit", "matrix_problem", "parse_matrix", "read_geojson"]

log = logging.getLogger(__name__)
MAX_REPULSION = 1e15
"""Largest repulsion matrix entry magnitude accepted [m^2]."""


def read_geojson(
    path_or_dict: str | os.PathLike[str] | Mapping[str, Any],
    *,
    repulsion: ArrayLike = 20.0,
    repulsion_property: str | None = None,
    strict: bool = False,
) -> RiskField:
    """Read plain GeoJSON into a risk field, one unit per feature.

    Parameters
    ----------
    path_or_dict
        Path of a UTF-8 GeoJSON file, or the parsed document as a mapping (not
        modified): a FeatureCollection, a Feature or a bare geometry. The
        coordinates are taken **as given** and must already be in the local
        metric CRS [m] the field is planned in; nothing is projected.
    repulsion
        Repulsion matrix ``A`` [m^2] of every unit: a positive number ``a``
        (meaning ``a I``) or a 2x2 symmetric positive-definite matrix. The
        default ``20`` is the paper's value for buildings (the 0.2-risk contour
        lies about 5.7 m from a facade).
    repulsion_property
        Name of a feature property holding that feature's repulsion (a number
        or a 2x2 matrix). Features where it is missing or null use
        ``repulsion``. The property stays in the unit's properties.
    strict
        Reject unclosed rings and invalid (e.g. self-intersecting) polygons
        instead of repairing them (see :func:`skyroute.field.rgeojson.read_rgeojson`).

    Returns
    -------
    RiskField
        One unit per feature, in order; the kind is the geometry type. Feature
        ``id`` s go to the property ``"skyroute:id"`` and a FeatureCollection's
        other top-level members to :attr:`RiskField.metadata`, as in
        :func:`~skyroute.field.rgeojson.read_rgeojson`, so that
        :func:`~skyroute.field.rgeojson.write_rgeojson` keeps them.

    Raises
    ------
    InvalidInputError
        If ``repulsion`` or ``repulsion_property`` is invalid (raised before
        reading), or if the input cannot be read or is malformed. The message
        starts with the file name (``"<dict>"`` for a mapping) and lists every
        problem with its location, e.g. ``features[2].properties.A: repulsion
        must be positive definite, got [[1.0, 2.0], [2.0, 1.0]]``.

    Examples
    --------
    >>> from skyroute.field.geojson import read_geojson
    >>> square = {"type": "Polygon", "coordinates": [[[0, 0], [4, 0], [4, 4], [0, 4], [0, 0]]]}
    >>> field = read_geojson(square, repulsion=[[30.0, 0.0], [0.0, 10.0]])
    >>> field.units[0].kind, field.units[0].repulsion.tolist()
    ('Polygon', [[30.0, 0.0], [0.0, 10.0]])
    """
    default = _check_arguments(repulsion, repulsion_property, strict)
    doc, source = load_document(path_or_dict, "GeoJSON")
    ctx = Context(
        source=source,
        fmt="GeoJSON",
        strict=strict,
        log=log,
        geometry_types=GEOJSON_TYPES,
        read_repulsion=False,
    )
    units: list[Unit] = []
    metadata: dict[str, Any] = {}
    extent = None
    try:
        features, metadata, extent = parse_features(doc, ctx, allow_single=True)
        for f in features:
            a = default
            if repulsion_property is not None:
                value = f.properties.get(repulsion_property)
                if value is not None:
                    prop_path = f"{f.path}.properties" if f.path else "properties"
                    found = parse_matrix(value, f"{prop_path}.{repulsion_property}", ctx, allow_scalar=True)
                    if found is None:
                        continue
                    a = found
            unit = make_unit(f.node.geometry, a, f.node.kind, f.properties, None, f.node.path, ctx)
            if unit is not None:
                units.append(unit)
    except RecursionError:
        ctx.add("", "input is nested too deeply (or circular)")
    return make_field(units, metadata, extent, ctx)


def _check_arguments(repulsion: Any, repulsion_property: Any, strict: Any) -> NDArray[np.float64]:
    problems = []
    default, problem = matrix_problem(repulsion, what="repulsion", allow_scalar=True)
    if default is None:
        problems.append(problem)
    if repulsion_property is not None and not isinstance(repulsion_property, str):
        problems.append(f"repulsion_property must be a property name or None, got {repulsion_property!r}")
    if not isinstance(strict, bool):
        problems.append(f"strict must be True or False, got {strict!r}")
    if problems:
        raise InvalidInputError("; ".join(problems))
    assert default is not None
    return default


# -- repulsion matrices and units (shared with the RGeoJSON reader) ------------------
def matrix_problem(value: Any, *, what: str, allow_scalar: bool) -> tuple[NDArray[np.float64] | None, str]:
    """Validate a repulsion matrix: ``(matrix, "")`` or ``(None, problem)``."""
    form = "a positive number or a 2x2 matrix" if allow_scalar else "a 2x2 matrix [[a, b], [b, c]]"
    if allow_scalar and is_number(value):
        entries: list[Any] = [value]
    elif isinstance(value, NonFinite):
        return None, f"{what} must be finite, got {value.literal}"
    elif (
        isinstance(value, list | tuple)
        and len(value) == 2
        and all(isinstance(row, list | tuple) and len(row) == 2 for row in value)
    ):
        entries = [value[0][0], value[0][1], value[1][0], value[1][1]]
    else:
        return None, f"{what} must be {form} of numbers, got {describe(value)}"
    floats: list[float] = []
    for e in entries:
        if isinstance(e, NonFinite):
            return None, f"{what} must be finite, got {shorten(value)}"
        if not is_number(e):
            return None, f"{what} must be {form} of numbers, got {shorten(value)}"
        try:
            x = float(e)
        except (OverflowError, ValueError, TypeError):
            x = math.inf
        if not math.isfinite(x):
            return None, f"{what} must be finite, got {shorten(value)}"
        if abs(x) > MAX_REPULSION:
            return None, f"{what} entries must be at most {MAX_REPULSION:g} m^2, got {shorten(value)}"
        floats.append(x)
    given: Any = floats[0] if len(floats) == 1 else [floats[:2], floats[2:]]
    try:
        return validate_repulsion(given, what=what), ""
    except InvalidInputError as exc:
        return None, str(exc)


def parse_matrix(
    value: Any, path: str, ctx: Context, *, allow_scalar: bool = False
) -> NDArray[np.float64] | None:
    """A validated repulsion matrix, or None with the problem added at ``path``."""
    key = None
    if type(value) is list and len(value) == 2:  # fast path: maps reuse a few matrices
        r0, r1 = value
        if type(r0) is list and type(r1) is list and len(r0) == 2 and len(r1) == 2:
            entries = (*r0, *r1)
            if all(type(e) is float or type(e) is int for e in entries):
                try:
                    key = struct.pack("<4d", *entries)
                except (OverflowError, struct.error):  # an integer too large for a float
                    key = None
                hit = ctx._matrices.get(key) if key is not None else None
                if hit is not None:
                    return hit
    arr, problem = matrix_problem(value, what="repulsion", allow_scalar=allow_scalar)
    if arr is None:
        ctx.add(path, problem)
    elif key is not None:
        ctx._matrices[key] = arr
    return arr


def make_field(
    units: list[Unit],
    metadata: dict[str, Any],
    extent: tuple[float, float, float, float] | None,
    ctx: Context,
) -> RiskField:
    """The RiskField of a read, or raise the collected problems."""
    if ctx.problems:
        raise ctx.fail()
    try:
        return RiskField(units, extent=extent, metadata=metadata)
    except InvalidInputError as exc:
        ctx.add("", str(exc))
        raise ctx.fail() from exc


def make_unit(
    geometry: shapely.Geometry,
    repulsion: NDArray[np.float64],
    kind: str,
    properties: dict[str, Any],
    corners: tuple[tuple[float, float], tuple[float, float]] | None,
    path: str,
    ctx: Context,
    *,
    shape: Any = None,
) -> Unit | None:
    """A Unit, or None with the problem added (Unit validation is the last word).

    For an Ellipse, ``geometry`` is its centre (a Point) and ``shape`` the raw
    ``shape`` member of the geometry object.
    """
    try:
        if kind == "Rectangle" and corners is not None:
            return Unit.rectangle(corners[0], corners[1], repulsion, properties=properties)
        if kind == "Ellipse":
            try:
                s = validate_shape(shape)
            except InvalidInputError as exc:
                ctx.add(f"{path}.shape" if path else "shape", str(exc))
                return None
            x, y = geometry.coords[0][:2]
            return Unit.ellipse((x, y), s, repulsion, properties=properties)
        return Unit(geometry, repulsion, kind, properties)
    except InvalidInputError as exc:
        ctx.add(path, str(exc))
        return None
