"""Plain GeoJSON (RFC 7946) maps: a risk field with repulsion given by the caller.

Every geometry of a FeatureCollection, a single Feature or a bare geometry
becomes one :class:`~skyroute.field.unit.Unit`. The repulsion matrix comes from
the ``repulsion`` argument, or per feature from a named property. Coordinates
are used **as given**: this reader does not project. RFC 7946 files are
WGS84 (lon, lat) degrees, so project them to a local metric CRS [m] first (or
read them with the map module that does) -- a field in degrees has the wrong
distances.

Geometry-level ``repulsion`` members, an RGeoJSON extension, are ignored here
(logged at debug level); :func:`skyroute.io.rgeojson.read_rgeojson` reads them.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.field.risk_field import RiskField
from skyroute.field.unit import Unit
from skyroute.io._geojson_parse import (
    GEOJSON_TYPES,
    Context,
    load_document,
    make_field,
    make_unit,
    matrix_problem,
    parse_features,
    parse_matrix,
)

__all__ = ["read_geojson"]

log = logging.getLogger(__name__)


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
        instead of repairing them (see :func:`skyroute.io.rgeojson.read_rgeojson`).

    Returns
    -------
    RiskField
        One unit per feature, in order; the kind is the geometry type. Feature
        ``id`` s go to the property ``"skyroute:id"`` and a FeatureCollection's
        other top-level members to :attr:`RiskField.metadata`, as in
        :func:`~skyroute.io.rgeojson.read_rgeojson`, so that
        :func:`~skyroute.io.rgeojson.write_rgeojson` keeps them.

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
    >>> from skyroute.io.geojson import read_geojson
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
