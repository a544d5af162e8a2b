"""RGeoJSON reading and writing (skyroute.field.rgeojson)."""

from __future__ import annotations

import copy
import doctest
import json
import logging
import math
from pathlib import Path
from typing import Any

import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import skyroute.field.rgeojson as rgeojson_module
from skyroute import InvalidInputError, RiskField, Unit
from skyroute.field.geojson import read_geojson
from skyroute.field.rgeojson import EXTENT_KEY, FEATURE_ID_KEY, read_rgeojson, write_rgeojson

DATA = Path(__file__).resolve().parents[1] / "data"
BAD = DATA / "bad"
GOOD = DATA / "good"
A = [[20.0, 0.0], [0.0, 20.0]]
SQUARE = [[[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0], [0.0, 0.0]]]

# One file per defect: file name -> (substring the message must contain, reader options).
# Files ending in .geojson are read with read_geojson, the others with read_rgeojson.
BAD_CASES: dict[str, tuple[str, dict[str, Any]]] = {
    "json_syntax_error.rgeojson": ("JSON syntax error at line 4, column 2", {}),
    "empty_file.rgeojson": ("JSON syntax error at line 1, column 1", {}),
    "not_utf8.rgeojson": ("not valid UTF-8 text (byte 40, line 1", {}),
    "top_level_array.rgeojson": ("top level: expected a JSON object (a FeatureCollection)", {}),
    "wrong_top_level_type.rgeojson": ('type: expected a FeatureCollection, got a string ("Feature")', {}),
    "missing_features.rgeojson": ("features: missing", {}),
    "features_not_a_list.rgeojson": ("features: expected an array of Features, got an object", {}),
    "no_features.rgeojson": ("features: no features", {}),
    "feature_not_an_object.rgeojson": (
        'features[1]: expected a Feature object, got a string ("building")',
        {},
    ),
    "feature_id_not_scalar.rgeojson": ("features[0].id: must be a string or a number", {}),
    "properties_not_an_object.rgeojson": ("features[0].properties: expected an object or null", {}),
    "null_geometry.rgeojson": ("features[0].geometry: geometry is null", {}),
    "unknown_geometry_type.rgeojson": ("features[0].geometry.type: unknown geometry type 'Circle'", {}),
    "missing_coordinates.rgeojson": ("features[0].geometry.coordinates: missing", {}),
    "empty_coordinates.rgeojson": ("features[0].geometry.coordinates: coordinates are empty", {}),
    "coordinates_wrong_nesting.rgeojson": (
        "coordinates: wrong nesting: a Polygon needs 3 levels of arrays, [[[x, y], ...], ...] "
        "(an array of rings), got 4",
        {},
    ),
    # the authors' single-ring Polygon (two levels) is RGeoJSON dialect only
    "polygon_single_ring_in_plain_geojson.geojson": (
        "features[0].geometry.coordinates: wrong nesting: a Polygon needs 3 levels",
        {},
    ),
    "ellipse_in_plain_geojson.geojson": ("Ellipse is an RGeoJSON extension: use read_rgeojson", {}),
    "ellipse_shape_missing.rgeojson": (
        "features[0].geometry.shape: missing (an Ellipse needs a 2x2 'shape' matrix S [m])",
        {},
    ),
    "ellipse_shape_singular.rgeojson": (
        "features[0].geometry.shape: shape must be an invertible matrix (a non-degenerate ellipse)",
        {},
    ),
    "ellipse_centre_wrong_nesting.rgeojson": (
        "features[0].geometry.coordinates: wrong nesting: an Ellipse needs 1 level of arrays, [cx, cy]",
        {},
    ),
    "position_too_short.rgeojson": ("coordinates[1]: a position needs at least 2 numbers", {}),
    "coordinate_is_string.rgeojson": ('coordinates[1]: expected a number, got a string ("12.5")', {}),
    "coordinate_is_boolean.rgeojson": ("coordinates[0]: expected a number, got a boolean (true)", {}),
    "coordinate_nan.rgeojson": ("coordinates[0]: NaN is not allowed", {}),
    "coordinate_infinity.rgeojson": ("coordinates[1][0]: -Infinity is not allowed", {}),
    "linestring_one_distinct_point.rgeojson": ("needs at least 2 distinct points, got 1", {}),
    "ring_too_few_points.rgeojson": (
        "features[0].geometry.coordinates: ring 0 has fewer than 3 distinct points",
        {},
    ),
    "polygon_without_area.rgeojson": ("features[0].geometry: polygon has no area", {}),
    "self_intersecting_polygon.rgeojson": (
        "features[1].geometry: polygon is not valid (Self-intersection",
        {"strict": True},
    ),
    "rectangle_equal_corners.rgeojson": ("Rectangle corners must differ in x and in y", {}),
    "repulsion_missing.rgeojson": ("features[0].geometry: repulsion missing", {}),
    "collection_without_repulsion.rgeojson": (
        "features[0].geometry.geometries[1]: repulsion missing",
        {},
    ),
    "repulsion_not_2x2.rgeojson": ("repulsion must be a 2x2 matrix", {}),
    "repulsion_not_symmetric.rgeojson": ("repulsion must be symmetric", {}),
    "repulsion_not_positive_definite.rgeojson": ("repulsion must be positive definite", {}),
    "repulsion_not_finite.rgeojson": ("repulsion must be finite, got [[Infinity, 0]", {}),
    "rectangle_in_plain_geojson.geojson": ("Rectangle is an RGeoJSON extension", {}),
    "plain_geojson_wrong_top_level_type.geojson": ('got a string ("Topology")', {}),
}


def _reader(name: str):
    return read_geojson if name.endswith(".geojson") else read_rgeojson


def _fc(*features: Any, **members: Any) -> dict[str, Any]:
    return {"type": "FeatureCollection", **members, "features": list(features)}


def _feature(geometry: Any, properties: Any = None, **extra: Any) -> dict[str, Any]:
    return {"type": "Feature", **extra, "properties": properties or {}, "geometry": geometry}


def _polygon(coords: Any = SQUARE, repulsion: Any = A) -> dict[str, Any]:
    g: dict[str, Any] = {"type": "Polygon", "coordinates": coords}
    if repulsion is not None:
        g["repulsion"] = repulsion
    return g


def _point(x: float = 0.0, y: float = 0.0, repulsion: Any = A) -> dict[str, Any]:
    g: dict[str, Any] = {"type": "Point", "coordinates": [x, y]}
    if repulsion is not None:
        g["repulsion"] = repulsion
    return g


def _same_units(a: RiskField, b: RiskField) -> None:
    assert len(a) == len(b)
    for u, v in zip(a.units, b.units, strict=True):
        assert u.kind == v.kind
        assert u.geometry.geom_type == v.geometry.geom_type
        assert u.geometry.equals_exact(v.geometry, tolerance=0)
        cu, cv = shapely.get_coordinates(u.geometry), shapely.get_coordinates(v.geometry)
        assert cu.tobytes() == cv.tobytes()
        assert u.repulsion.tobytes() == v.repulsion.tobytes()
        assert dict(u.properties) == dict(v.properties)


# -- the bad-input corpus ----------------------------------------------------------


def test_corpus_is_complete() -> None:
    files = sorted(p.name for p in BAD.iterdir() if p.is_file())
    assert files == sorted(BAD_CASES)
    assert len(BAD_CASES) >= 15


@pytest.mark.parametrize("name", sorted(BAD_CASES))
def test_bad_file_is_rejected_with_its_defect(name: str) -> None:
    substring, options = BAD_CASES[name]
    path = BAD / name
    with pytest.raises(InvalidInputError) as info:
        _reader(name)(path, **options)
    message = str(info.value)
    assert message.startswith(str(path))
    assert substring in message
    assert info.value.problems, "the problems are listed"


def test_self_intersecting_polygon_is_repaired_with_a_warning(
    caplog: pytest.LogCaptureFixture,
) -> None:
    with caplog.at_level(logging.WARNING, logger="skyroute"):
        field = read_rgeojson(BAD / "self_intersecting_polygon.rgeojson")
    assert field.units[1].kind == "MultiPolygon"
    assert field.units[1].geometry.is_valid
    assert field.units[1].geometry.area == pytest.approx(50.0)
    assert dict(field.units[1].properties) == {"name": "bow tie"}
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1
    assert "features[1].geometry" in warnings[0].getMessage()
    assert "make_valid" in warnings[0].getMessage()


def test_hole_crossing_shell_is_repaired_to_polygonal_part(caplog: pytest.LogCaptureFixture) -> None:
    hole = [[5.0, 5.0], [15.0, 5.0], [15.0, 8.0], [5.0, 8.0], [5.0, 5.0]]
    doc = _fc(_feature(_point()), _feature(_polygon([SQUARE[0], hole])))
    with caplog.at_level(logging.WARNING):
        field = read_rgeojson(doc)
    assert field.units[1].geometry.geom_type in ("Polygon", "MultiPolygon")
    assert field.units[1].geometry.is_valid
    assert any("features[1].geometry" in r.getMessage() for r in caplog.records)
    with pytest.raises(InvalidInputError, match=r"features\[1\]\.geometry: polygon is not valid"):
        read_rgeojson(doc, strict=True)


def test_missing_file_directory_and_unreadable(tmp_path: Path) -> None:
    missing = tmp_path / "nope.rgeojson"
    with pytest.raises(InvalidInputError, match="file not found") as info:
        read_rgeojson(missing)
    assert str(info.value).startswith(str(missing))
    with pytest.raises(InvalidInputError, match="is a directory"):
        read_rgeojson(tmp_path)
    with pytest.raises(InvalidInputError, match="embedded null"):
        read_rgeojson("bad\0name.rgeojson")


@pytest.mark.parametrize(
    ("error", "message"),
    [
        (PermissionError(13, "Permission denied"), "permission denied"),
        (OSError(5, "Input/output error"), "file is unreadable"),
    ],
)
def test_unreadable_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, error: OSError, message: str
) -> None:
    path = tmp_path / "locked.rgeojson"
    path.write_text("{}")

    def refuse(self: Path) -> bytes:
        raise error

    monkeypatch.setattr(Path, "read_bytes", refuse)
    with pytest.raises(InvalidInputError, match=message) as info:
        read_rgeojson(path)
    assert str(info.value).startswith(str(path))


def test_dict_source_is_named_dict() -> None:
    with pytest.raises(InvalidInputError) as info:
        read_rgeojson({"type": "FeatureCollection"})
    assert str(info.value).startswith("<dict>: invalid RGeoJSON")
    with pytest.raises(InvalidInputError, match="expected a JSON object"):
        read_rgeojson([1, 2])  # type: ignore[arg-type]


def test_all_problems_are_collected_with_feature_indices() -> None:
    doc = _fc(
        _feature(_point()),
        _feature(_polygon([[[0, 0], [1, 1], [0, 0]]])),
        _feature(_polygon(repulsion=[[1, 2], [3, 4]])),
        "not a feature",
        _feature({"type": "LineString", "coordinates": [[0, "a"], [True, math.nan]]}),
        _feature(None),
        _feature({"type": "Rectangle", "coordinates": [[1, 1], [1, 1]], "repulsion": A}),
        {"geometry": _point()},
    )
    with pytest.raises(InvalidInputError) as info:
        read_rgeojson(doc)
    problems = info.value.problems
    expected = [
        "features[1].geometry.coordinates: ring 0 has fewer than 3 distinct points",
        "features[2].geometry: repulsion must be symmetric",
        "features[3]: expected a Feature object",
        "features[4].geometry: repulsion missing",
        "features[4].geometry.coordinates[0][1]: expected a number",
        "features[4].geometry.coordinates[1][0]: expected a number, got a boolean",
        "features[4].geometry.coordinates[1][1]: nan is not allowed",
        "features[5].geometry: geometry is null",
        "features[6].geometry.coordinates: Rectangle corners must differ",
        'features[7].type: missing (expected "Feature")',
    ]
    assert len(problems) == len(expected)
    for problem, start in zip(problems, expected, strict=True):
        assert problem.startswith(start), (problem, start)
    assert str(info.value).startswith("<dict>: invalid RGeoJSON (10 problems)")


def test_repulsion_in_properties_gets_a_hint() -> None:
    doc = _fc(_feature({"type": "Point", "coordinates": [0, 0]}, {"repulsion": A}))
    with pytest.raises(InvalidInputError, match="belongs on the geometry"):
        read_rgeojson(doc)


def test_scalar_repulsion_is_not_a_2x2_matrix() -> None:
    with pytest.raises(InvalidInputError, match="repulsion must be a 2x2 matrix"):
        read_rgeojson(_fc(_feature(_point(repulsion=20))))


def test_nan_and_infinity_are_rejected_everywhere(tmp_path: Path) -> None:
    text = (
        '{"type": "FeatureCollection", "score": NaN, "features": [{"type": "Feature", '
        '"id": Infinity, "properties": {"h": [1, -Infinity]}, '
        '"geometry": {"type": "Point", "coordinates": [1e999, 0], "repulsion": [[NaN, 0], [0, 1]]}}]}'
    )
    path = tmp_path / "nan.rgeojson"
    path.write_text(text)
    with pytest.raises(InvalidInputError) as info:
        read_rgeojson(path)
    problems = "\n".join(info.value.problems)
    assert "score: NaN is not allowed" in problems
    assert "features[0].id: must be a string or a number, got Infinity" in problems
    assert "features[0].properties.h[1]: -Infinity is not allowed" in problems
    assert "features[0].geometry.coordinates[0]: inf is not allowed" in problems
    assert "features[0].geometry: repulsion must be finite" in problems


def test_dict_input_is_not_mutated() -> None:
    doc = _fc(
        _feature(_polygon([[[0, 0], [10, 0], [10, 0], [10, 10], [0, 10]]]), {"tags": {"a": [1]}}, id=3),
        name="x",
    )
    before = copy.deepcopy(doc)
    field = read_rgeojson(doc)
    assert doc == before
    field.units[0].properties["tags"]["a"].append(2)
    assert doc == before


# -- repairs ---------------------------------------------------------------------


def test_unclosed_rings_are_closed_and_duplicates_dropped(caplog: pytest.LogCaptureFixture) -> None:
    ring = [[0, 0], [10, 0], [10, 0], [10, 10], [0, 10], [0, 10]]
    with caplog.at_level(logging.DEBUG, logger="skyroute"):
        field = read_rgeojson(_fc(_feature(_polygon([ring]))))
    coords = shapely.get_coordinates(field.units[0].geometry).tolist()
    assert coords == [[0, 0], [10, 0], [10, 10], [0, 10], [0, 0]]
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]
    with pytest.raises(InvalidInputError, match="ring 0 is not closed"):
        read_rgeojson(_fc(_feature(_polygon([ring]))), strict=True)


def test_duplicate_vertices_of_lines_are_dropped() -> None:
    line = {"type": "LineString", "coordinates": [[0, 0], [0, 0], [5, 5], [5, 5]], "repulsion": A}
    field = read_rgeojson(_fc(_feature(line)), strict=True)
    assert shapely.get_coordinates(field.units[0].geometry).tolist() == [[0, 0], [5, 5]]


def test_z_values_are_dropped() -> None:
    field = read_rgeojson(_fc(_feature({"type": "Point", "coordinates": [1, 2, 3], "repulsion": A})))
    assert not field.units[0].geometry.has_z
    assert field.units[0].geometry.coords[0] == (1.0, 2.0)


# -- geometry kinds -----------------------------------------------------------------


def test_rectangle_maps_to_unit_rectangle_and_writes_its_corners(tmp_path: Path) -> None:
    field = read_rgeojson(
        _fc(_feature({"type": "Rectangle", "coordinates": [[30, 40], [10, 20]], "repulsion": A}))
    )
    unit = field.units[0]
    reference = Unit.rectangle((30, 40), (10, 20), A)
    assert unit.kind == "Rectangle"
    assert unit.geometry.equals_exact(reference.geometry, tolerance=0)
    out = tmp_path / "r.rgeojson"
    write_rgeojson(field, out)
    geometry = json.loads(out.read_text())["features"][0]["geometry"]
    assert geometry == {"type": "Rectangle", "coordinates": [[10, 20], [30, 40]], "repulsion": A}


def test_geometry_collection_repulsion_applies_to_parts() -> None:
    gc = {
        "type": "GeometryCollection",
        "repulsion": [[9.0, 1.0], [1.0, 9.0]],
        "geometries": [_point(repulsion=None), _polygon(repulsion=None)],
    }
    field = read_rgeojson(_fc(_feature(gc)))
    assert len(field) == 1
    assert field.units[0].kind == "GeometryCollection"
    assert field.units[0].repulsion.tolist() == [[9.0, 1.0], [1.0, 9.0]]


def test_geometry_collection_without_own_repulsion_uses_its_parts() -> None:
    same = {"type": "GeometryCollection", "geometries": [_point(0, 0), _point(5, 5)]}
    field = read_rgeojson(_fc(_feature(same, {"k": 1}, id="g")))
    assert [u.kind for u in field.units] == ["GeometryCollection"]
    assert field.units[0].repulsion.tolist() == A
    # parts with different matrices: one unit per part (the field is unchanged)
    other = [[5.0, 0.0], [0.0, 5.0]]
    mixed = {"type": "GeometryCollection", "geometries": [_point(0, 0), _point(5, 5, repulsion=other)]}
    field = read_rgeojson(_fc(_feature(mixed, {"k": 1}, id="g")))
    assert [u.kind for u in field.units] == ["Point", "Point"]
    assert [u.repulsion.tolist() for u in field.units] == [A, other]
    assert all(dict(u.properties) == {"k": 1, FEATURE_ID_KEY: "g"} for u in field.units)


def test_nested_geometry_collections() -> None:
    inner = {"type": "GeometryCollection", "geometries": [_point(1, 1, repulsion=None)]}
    outer = {
        "type": "GeometryCollection",
        "repulsion": A,
        "geometries": [inner, _point(2, 2, repulsion=None)],
    }
    field = read_rgeojson(_fc(_feature(outer)))
    assert field.units[0].geometry.geoms[0].geom_type == "GeometryCollection"


def test_every_geometry_kind_reads(tmp_path: Path) -> None:
    field = read_rgeojson(GOOD / "all_kinds.rgeojson")
    assert [u.kind for u in field.units] == [
        "Point",
        "LineString",
        "Polygon",
        "Rectangle",
        "MultiPoint",
        "MultiLineString",
        "MultiPolygon",
        "GeometryCollection",
    ]
    assert field.extent == (-50.0, -50.0, 250.0, 150.0)
    assert field.metadata["name"] == "all kinds"
    assert field.metadata["crs"]["properties"]["name"] == "local metric, metres"
    assert EXTENT_KEY not in field.metadata
    assert field.units[0].properties[FEATURE_ID_KEY] == 1
    assert field.units[1].properties[FEATURE_ID_KEY] == "wire-7"
    assert FEATURE_ID_KEY not in field.units[2].properties
    assert field.units[0].geometry.coords[0] == (12.345678901234567, -3.0000000000000004)
    assert len(field.units[2].geometry.interiors) == 1
    assert field.units[1].repulsion.tolist() == [[30.5, 4.25], [4.25, 10.0]]


# -- round trips --------------------------------------------------------------------


def test_read_then_write_gives_an_equal_document(tmp_path: Path) -> None:
    source = GOOD / "all_kinds.rgeojson"
    out = tmp_path / "out.rgeojson"
    write_rgeojson(read_rgeojson(source), out)
    assert json.loads(out.read_text(encoding="utf-8")) == json.loads(source.read_text(encoding="utf-8"))


def test_write_then_read_gives_the_same_field(tmp_path: Path) -> None:
    field = read_rgeojson(GOOD / "all_kinds.rgeojson")
    out = tmp_path / "out.rgeojson"
    write_rgeojson(field, out)
    again = read_rgeojson(out)
    _same_units(field, again)
    assert again.metadata == field.metadata
    assert again.extent == field.extent


def test_written_file_is_readable_utf8_with_one_feature_per_line(tmp_path: Path) -> None:
    field = read_rgeojson(GOOD / "all_kinds.rgeojson")
    out = tmp_path / "out.rgeojson"
    write_rgeojson(field, out)
    text = out.read_text(encoding="utf-8")
    assert "Überlandleitung" in text
    assert len(text.splitlines()) == len(field) + 2
    assert not list(tmp_path.glob(".*.tmp")), "no temporary file left behind"


def test_fields_built_in_code_round_trip(tmp_path: Path) -> None:
    units = [
        Unit(shapely.Point(0.1, 0.2), 3.0, properties={"s": "ünï", FEATURE_ID_KEY: 5}),
        Unit.rectangle((0, 0), (1e-300, 2.5), [[2.0, 0.5], [0.5, 1.0]]),
        Unit(shapely.GeometryCollection([shapely.Point(1, 1), shapely.box(2, 2, 3, 3)]), 4.0),
        Unit(shapely.MultiPoint([(0, 0), (0, 0)]), 1.0, properties={"lone": "\ud800"}),
    ]
    field = RiskField(units, extent=(-1.0, -1.0, 5.0, 5.0), metadata={"name": "code", "n": None})
    out = tmp_path / "f.rgeojson"
    write_rgeojson(field, out)
    again = read_rgeojson(out)
    _same_units(field, again)
    assert again.metadata == {"name": "code", "n": None}
    assert again.extent == (-1.0, -1.0, 5.0, 5.0)
    assert json.loads(out.read_text())["features"][0]["id"] == 5


def test_extreme_floats_round_trip_bit_identical(tmp_path: Path) -> None:
    values = [5e-324, -0.0, 1e11, -1e-300, 0.1 + 0.2, 2.0**-1074 * 3, 999999999999.9999]
    line = shapely.LineString([(x, values[i - 1]) for i, x in enumerate(values)])
    field = RiskField([Unit(line, [[1e-3, 0.0], [0.0, 1e15]])], tolerance=0.5)
    out = tmp_path / "x.rgeojson"
    write_rgeojson(field, out)
    _same_units(field, read_rgeojson(out))


def test_field_from_plain_geojson_writes(tmp_path: Path) -> None:
    field = read_geojson(GOOD / "buildings.geojson", repulsion_property="A")
    out = tmp_path / "b.rgeojson"
    write_rgeojson(field, out)
    doc = json.loads(out.read_text())
    assert [f["id"] for f in doc["features"]] == ["way/1", "way/2", "way/3"]
    assert doc["features"][1]["geometry"]["repulsion"] == [[30, 5], [5, 10]]
    _same_units(field, read_rgeojson(out))


# -- writer errors ------------------------------------------------------------------


def test_writer_rejects_what_rgeojson_cannot_hold(tmp_path: Path) -> None:
    units = [
        Unit(shapely.Point(0, 0), 1.0, properties={"bad": {1, 2}}),
        Unit(shapely.Point(1, 0), 1.0, properties={"nan": math.nan}),
        Unit(shapely.Point(2, 0), 1.0, properties={FEATURE_ID_KEY: [1]}),
        Unit(shapely.Polygon([(0, 0), (1, 0), (0, 1)]), 1.0, kind="Rectangle"),
        Unit(shapely.GeometryCollection([shapely.Point(0, 0), shapely.Point()]), 1.0),
        Unit(shapely.Point(3, 0), 1.0, properties={2: "int key"}),
    ]
    field = RiskField(units, metadata={"type": "Topology", "ok": [math.inf]})
    out = tmp_path / "x.rgeojson"
    out.write_text("previous content")
    with pytest.raises(InvalidInputError) as info:
        write_rgeojson(field, out)
    assert str(info.value).startswith(f"{out}: cannot write RGeoJSON")
    problems = "\n".join(info.value.problems)
    for expected in [
        "metadata['type']: reserved name",
        "metadata.ok[0]: inf is not allowed",
        "units[0].properties.bad: a set",
        "units[1].properties.nan: nan is not allowed",
        "units[2].properties['skyroute:id'] (the feature id): must be a string or a number",
        "units[3].geometry: a Rectangle unit's geometry must be an axis-aligned box",
        "units[4].geometry: GeometryCollection with an empty part",
        "units[5].properties: object key 2 is not a string",
    ]:
        assert expected in problems
    assert out.read_text() == "previous content"
    with pytest.raises(InvalidInputError, match="field must be a RiskField"):
        write_rgeojson([units[0]], out)  # type: ignore[arg-type]


def test_reserved_property_name_is_rejected_on_reading() -> None:
    with pytest.raises(
        InvalidInputError, match=r"features\[0\]\.properties\[\"skyroute:id\"\]: this property"
    ):
        read_rgeojson(_fc(_feature(_point(), {FEATURE_ID_KEY: 1})))


def test_bad_extent_member() -> None:
    with pytest.raises(InvalidInputError, match="skyroute:extent: expected"):
        read_rgeojson(_fc(_feature(_point()), **{EXTENT_KEY: [0, 0, -1, 1]}))


def test_library_never_prints(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    field = read_rgeojson(GOOD / "all_kinds.rgeojson")
    write_rgeojson(field, tmp_path / "o.rgeojson")
    with pytest.raises(InvalidInputError):
        read_rgeojson(BAD / "self_intersecting_polygon.rgeojson", strict=True)
    read_rgeojson(BAD / "self_intersecting_polygon.rgeojson")
    assert capsys.readouterr() == ("", "")


def test_strict_must_be_a_boolean() -> None:
    with pytest.raises(InvalidInputError, match="strict must be True or False"):
        read_rgeojson(GOOD / "all_kinds.rgeojson", strict="yes")  # type: ignore[arg-type]


def test_docstring_examples_run() -> None:
    result = doctest.testmod(rgeojson_module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0
    assert result.failed == 0


# -- malformed structures: only InvalidInputError may escape ----------------------------


def _valid_document() -> dict[str, Any]:
    return json.loads((GOOD / "all_kinds.rgeojson").read_text(encoding="utf-8"))


MALFORMED: list[Any] = [
    None,
    0,
    1.5,
    True,
    [],
    [None],
    {},
    {"type": None},
    {"type": ["FeatureCollection"]},
    {"type": "FeatureCollection", "features": None},
    {"type": "FeatureCollection", "features": "abc"},
    {"type": "FeatureCollection", "features": [None, 1, "x", [], {}]},
    _fc({"type": "Feature"}),
    _fc({"type": "Feature", "geometry": []}),
    _fc({"type": "Feature", "geometry": {"type": {}}}),
    _fc({"type": "Feature", "geometry": {"type": "Point"}}),
    _fc(_feature({"type": "Point", "coordinates": None, "repulsion": A})),
    _fc(_feature({"type": "Point", "coordinates": {}, "repulsion": A})),
    _fc(_feature({"type": "Point", "coordinates": [[]], "repulsion": A})),
    _fc(_feature({"type": "Point", "coordinates": [1], "repulsion": A})),
    _fc(_feature({"type": "Point", "coordinates": [10**400, 0], "repulsion": A})),
    _fc(_feature({"type": "Point", "coordinates": [1, 2], "repulsion": [[10**400, 0], [0, 1]]})),
    _fc(_feature({"type": "Point", "coordinates": [1, 2], "repulsion": [[1, 0], [0]]})),
    _fc(_feature({"type": "Point", "coordinates": [1, 2], "repulsion": [["1", 0], [0, 1]]})),
    _fc(_feature({"type": "Point", "coordinates": [1, 2], "repulsion": [[True, 0], [0, True]]})),
    _fc(_feature({"type": "Point", "coordinates": [1, 2], "repulsion": "20"})),
    _fc(_feature({"type": "Point", "coordinates": [1, 2], "repulsion": None})),
    _fc(_feature({"type": "LineString", "coordinates": [[[0, 0]]], "repulsion": A})),
    _fc(_feature({"type": "LineString", "coordinates": [0, 0], "repulsion": A})),
    _fc(_feature({"type": "Polygon", "coordinates": [[]], "repulsion": A})),
    _fc(_feature({"type": "Polygon", "coordinates": [[[]]], "repulsion": A})),
    _fc(_feature({"type": "Polygon", "coordinates": [[None]], "repulsion": A})),
    _fc(_feature({"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, 1]], 5], "repulsion": A})),
    _fc(_feature({"type": "MultiPolygon", "coordinates": [[]], "repulsion": A})),
    _fc(_feature({"type": "MultiPolygon", "coordinates": [SQUARE, 5], "repulsion": A})),
    _fc(_feature({"type": "MultiPolygon", "coordinates": SQUARE, "repulsion": A})),
    _fc(_feature({"type": "MultiLineString", "coordinates": [[]], "repulsion": A})),
    _fc(_feature({"type": "MultiPoint", "coordinates": [[]], "repulsion": A})),
    _fc(_feature({"type": "Rectangle", "coordinates": [[0, 0]], "repulsion": A})),
    _fc(_feature({"type": "Rectangle", "coordinates": [[0, 0], [1, 1], [2, 2]], "repulsion": A})),
    _fc(_feature({"type": "Rectangle", "coordinates": [0, 0, 1, 1], "repulsion": A})),
    _fc(_feature({"type": "GeometryCollection", "geometries": None, "repulsion": A})),
    _fc(_feature({"type": "GeometryCollection", "geometries": [], "repulsion": A})),
    _fc(_feature({"type": "GeometryCollection", "geometries": [None, 5], "repulsion": A})),
    _fc(_feature({"type": "GeometryCollection", "repulsion": A})),
    _fc(_feature(_point(), properties=5)),
    _fc(_feature(_point(), {1: "non-string key"})),
    _fc(_feature(_point(), {"x": object()})),
    _fc(_feature(_point(), {"x": float("nan")})),
    _fc(_feature(_point()), **{EXTENT_KEY: "all"}),
    _fc(_feature(_point()), **{EXTENT_KEY: [0, 0, 1, 10**400]}),
    {1: "non-string member", **_fc(_feature(_point()))},
    {"type": "Feature", "geometry": _point()},
]


def _circular() -> dict[str, Any]:
    props: dict[str, Any] = {}
    props["self"] = props
    gc: dict[str, Any] = {"type": "GeometryCollection", "repulsion": A}
    gc["geometries"] = [gc]
    return _fc(_feature(_point(), props), _feature(gc))


def _deep() -> dict[str, Any]:
    value: Any = 0
    for _ in range(5000):
        value = [value]
    gc: dict[str, Any] = _point()
    for _ in range(200):
        gc = {"type": "GeometryCollection", "geometries": [gc], "repulsion": A}
    return _fc(_feature(_point(), {"deep": value}), _feature(gc))


@pytest.mark.parametrize("doc", [*MALFORMED, _circular(), _deep()], ids=range(len(MALFORMED) + 2))
def test_malformed_structures_raise_only_invalid_input(doc: Any) -> None:
    with pytest.raises(InvalidInputError):
        read_rgeojson(doc)


def test_deeply_nested_json_file(tmp_path: Path) -> None:
    path = tmp_path / "deep.rgeojson"
    path.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(InvalidInputError, match="nesting is too deep"):
        read_rgeojson(path)
    path.write_text('{"type": "FeatureCollection", "features": [], "n": ' + "9" * 5000 + "}")
    with pytest.raises(InvalidInputError, match="out of range"):
        read_rgeojson(path)


JSON_SCALARS = (
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats()
    | st.text(max_size=8)
    | st.sampled_from(["Feature", "FeatureCollection", "Point", "Polygon", "Rectangle", "GeometryCollection"])
)
JSON_VALUES = st.recursive(
    JSON_SCALARS,
    lambda children: (
        st.lists(children, max_size=4)
        | st.dictionaries(
            st.sampled_from(
                ["type", "features", "geometry", "coordinates", "repulsion", "geometries", "properties", "id"]
            )
            | st.text(max_size=4),
            children,
            max_size=4,
        )
    ),
    max_leaves=20,
)


def _paths(value: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix]
    if isinstance(value, dict):
        for k, v in value.items():
            out.extend(_paths(v, (*prefix, k)))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            out.extend(_paths(v, (*prefix, i)))
    return out


def _replace(doc: Any, path: tuple[Any, ...], new: Any, delete: bool) -> Any:
    if not path:
        return new
    doc = copy.deepcopy(doc)
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    if delete:
        del parent[path[-1]]
    else:
        parent[path[-1]] = new
    return doc


VALID_PATHS = _paths(_valid_document())


@settings(max_examples=60, deadline=None)
@given(doc=JSON_VALUES.filter(lambda v: not isinstance(v, str)))
def test_fuzz_random_values(doc: Any) -> None:
    try:
        result = read_rgeojson(doc)
    except InvalidInputError:
        return
    assert isinstance(result, RiskField)


@settings(max_examples=60, deadline=None)
@given(
    path=st.sampled_from(VALID_PATHS),
    new=JSON_VALUES | st.sampled_from([math.nan, math.inf, -0.0, 1e308, 10**400]),
    delete=st.booleans(),
)
def test_fuzz_mutated_documents(path: tuple[Any, ...], new: Any, delete: bool) -> None:
    doc = _replace(_valid_document(), path, new, delete and bool(path))
    for reader in (read_rgeojson, read_geojson):
        try:
            result = reader(doc)
        except InvalidInputError:
            continue
        assert isinstance(result, RiskField)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=64) | JSON_VALUES.map(lambda v: json.dumps(v).encode()))
def test_fuzz_file_contents(tmp_path: Path, data: bytes) -> None:
    path = tmp_path / "fuzz.rgeojson"
    path.write_bytes(data)
    for reader in (read_rgeojson, read_geojson):
        try:
            result = reader(path)
        except InvalidInputError as exc:
            assert str(exc).startswith(str(path))
            continue
        assert isinstance(result, RiskField)


def test_anisotropic_matrix_values_are_kept_exactly() -> None:
    m = [[0.1 + 0.2, 1 / 3], [1 / 3, 7.000000000000001]]
    field = read_rgeojson(_fc(_feature(_point(repulsion=m))))
    assert field.units[0].repulsion.tolist() == m
    assert not field.units[0].repulsion.flags.writeable
