"""Property tests: RGeoJSON write/read is the identity (skyroute.field.rgeojson)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from skyroute import RiskField, Unit
from skyroute.field.rgeojson import EXTENT_KEY, FEATURE_ID_KEY, read_rgeojson, write_rgeojson
from skyroute.field.unit import UNIT_KINDS

SETTINGS = settings(
    max_examples=50,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

# -- strategies ----------------------------------------------------------------------

# [m]; any mantissa, incl. -0.0 and subnormals (a modest span keeps field construction fast;
# extreme magnitudes are covered in tests/unit/test_rgeojson.py)
coordinate = st.floats(-1e4, 1e4, allow_nan=False, allow_infinity=False)
position = st.tuples(coordinate, coordinate)
points = position.map(shapely.Point)
lines = st.lists(position, min_size=2, max_size=6, unique=True).map(shapely.LineString)


@st.composite
def polygons(draw: st.DrawFn) -> shapely.Polygon:
    if draw(st.booleans()):
        pts = draw(st.lists(position, min_size=3, max_size=8, unique=True))
        hull = shapely.MultiPoint(pts).convex_hull
        assume(hull.geom_type == "Polygon" and hull.is_valid and hull.area > 0)
        return hull
    x0, y0 = draw(position)
    w = draw(st.floats(1.0, 1e4))
    h = draw(st.floats(1.0, 1e4))
    shell = [(x0, y0), (x0 + w, y0), (x0 + w, y0 + h), (x0, y0 + h), (x0, y0)]
    hx, hy = x0 + 0.25 * w, y0 + 0.25 * h
    hole = [(hx, hy), (hx, hy + 0.5 * h), (hx + 0.5 * w, hy + 0.5 * h), (hx + 0.5 * w, hy), (hx, hy)]
    poly = shapely.Polygon(shell, [hole] if draw(st.booleans()) else [])
    assume(poly.is_valid)
    return poly


@st.composite
def multipolygons(draw: st.DrawFn) -> shapely.MultiPolygon:
    parts = draw(st.lists(polygons(), min_size=1, max_size=3))
    # shift part k by k * 5e4 m in x so that the parts are disjoint
    moved = [shapely.transform(p, lambda c, k=k: c + np.array([k * 5e4, 0.0])) for k, p in enumerate(parts)]
    multi = shapely.MultiPolygon(moved)
    assume(multi.is_valid)
    return multi


multipoints = st.lists(position, min_size=1, max_size=5).map(shapely.MultiPoint)
multilines = st.lists(lines, min_size=1, max_size=3).map(shapely.MultiLineString)
simple = st.one_of(points, lines, polygons(), multipoints, multilines, multipolygons())
collections = st.recursive(
    st.lists(simple, min_size=1, max_size=3).map(shapely.GeometryCollection),
    lambda inner: st.lists(simple | inner, min_size=1, max_size=3).map(shapely.GeometryCollection),
    max_leaves=4,
)


@st.composite
def repulsions(draw: st.DrawFn) -> np.ndarray:
    """Random 2x2 SPD matrices [m^2]: a, c > 0 and b = r sqrt(ac) with |r| < 1."""
    a = draw(st.floats(0.5, 1e4))
    c = draw(st.floats(0.5, 1e4))
    r = draw(st.floats(-0.99, 0.99))
    b = r * math.sqrt(a * c)
    return np.array([[a, b], [b, c]])


json_scalars = (
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text()  # any unicode except lone surrogates
)
json_values = st.recursive(
    json_scalars,
    lambda children: (
        st.lists(children, max_size=3) | st.dictionaries(st.text(max_size=6), children, max_size=3)
    ),
    max_leaves=8,
)
feature_ids = st.text(max_size=8) | st.integers() | st.floats(allow_nan=False, allow_infinity=False)


@st.composite
def properties(draw: st.DrawFn) -> dict[str, Any]:
    props = draw(
        st.dictionaries(st.text(max_size=10).filter(lambda k: k != FEATURE_ID_KEY), json_values, max_size=4)
    )
    if draw(st.booleans()):
        props[FEATURE_ID_KEY] = draw(feature_ids)
    return props


@st.composite
def units(draw: st.DrawFn) -> Unit:
    kind = draw(st.sampled_from(UNIT_KINDS))
    a = draw(repulsions())
    props = draw(properties())
    if kind == "Rectangle":
        (x1, y1), (x2, y2) = draw(position), draw(position)
        assume(x1 != x2 and y1 != y2)
        return Unit.rectangle((x1, y1), (x2, y2), a, properties=props)
    if kind == "Ellipse":  # any invertible shape matrix, not necessarily symmetric
        shape = np.array(draw(st.lists(st.floats(-100.0, 100.0), min_size=4, max_size=4))).reshape(2, 2)
        sv = np.linalg.svd(shape, compute_uv=False)
        assume(sv[-1] > 1e-6 * max(sv[0], 1e-300))
        return Unit.ellipse(draw(position), shape, a, properties=props)
    geometry = {
        "Point": points,
        "LineString": lines,
        "Polygon": polygons(),
        "MultiPoint": multipoints,
        "MultiLineString": multilines,
        "MultiPolygon": multipolygons(),
        "GeometryCollection": collections,
    }[kind]
    return Unit(draw(geometry), a, kind, props)


@st.composite
def fields(draw: st.DrawFn) -> RiskField:
    us = draw(st.lists(units(), min_size=1, max_size=5))
    metadata = draw(
        st.dictionaries(
            st.text(max_size=8).filter(lambda k: k not in ("type", "features", EXTENT_KEY)),
            json_values,
            max_size=3,
        )
    )
    extent = None
    if draw(st.booleans()):
        x0, y0 = draw(position)
        extent = (x0, y0, x0 + draw(st.floats(1.0, 1e5)), y0 + draw(st.floats(1.0, 1e5)))
    return RiskField(us, extent=extent, metadata=metadata)


# -- exact comparison ------------------------------------------------------------------


def _typed(value: Any) -> Any:
    """``value`` with every scalar tagged by type (floats by their bits), for strict equality."""
    if isinstance(value, bool) or value is None:
        return ("b", value)
    if isinstance(value, int):
        return ("i", value)
    if isinstance(value, float):
        return ("f", value.hex())
    if isinstance(value, str):
        return ("s", value)
    if isinstance(value, list | tuple):
        return ("l", [_typed(v) for v in value])
    return ("d", {k: _typed(v) for k, v in value.items()})


def assert_same_field(a: RiskField, b: RiskField) -> None:
    assert len(a) == len(b)
    for u, v in zip(a.units, b.units, strict=True):
        assert u.kind == v.kind
        assert u.geometry.geom_type == v.geometry.geom_type
        assert u.geometry.equals_exact(v.geometry, tolerance=0)
        assert shapely.get_coordinates(u.geometry).tobytes() == shapely.get_coordinates(v.geometry).tobytes()
        assert u.repulsion.tobytes() == v.repulsion.tobytes()
        if u.kind == "Ellipse":
            assert _typed(list(u.center)) == _typed(list(v.center))
            assert u.shape.tobytes() == v.shape.tobytes()
        assert _typed(dict(u.properties)) == _typed(dict(v.properties))
    assert _typed(a.metadata) == _typed(b.metadata)
    assert a.extent == b.extent


# -- properties --------------------------------------------------------------------


@SETTINGS
@given(field=fields())
def test_write_then_read_is_the_identity(tmp_path: Path, field: RiskField) -> None:
    path = tmp_path / "field.rgeojson"
    write_rgeojson(field, path)
    assert_same_field(field, read_rgeojson(path))


@SETTINGS
@given(field=fields())
def test_read_then_write_gives_the_same_document(tmp_path: Path, field: RiskField) -> None:
    first, second = tmp_path / "first.rgeojson", tmp_path / "second.rgeojson"
    write_rgeojson(field, first)
    document = json.loads(first.read_text(encoding="utf-8"))
    write_rgeojson(read_rgeojson(document), second)  # from the parsed dict this time
    assert second.read_text(encoding="utf-8") == first.read_text(encoding="utf-8")
    assert _typed(json.loads(second.read_text(encoding="utf-8"))) == _typed(document)


@SETTINGS
@given(field=fields())
def test_reading_never_changes_the_risk(tmp_path: Path, field: RiskField) -> None:
    path = tmp_path / "field.rgeojson"
    write_rgeojson(field, path)
    again = read_rgeojson(path)
    x0, y0, x1, y1 = field.bounds
    probes = np.array([[x0, y0], [x1, y1], [0.5 * (x0 + x1), 0.5 * (y0 + y1)]])
    assert np.array_equal(field.mahalanobis_sq(probes), again.mahalanobis_sq(probes))
