"""Plain GeoJSON reading (skyroute.field.geojson)."""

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

import skyroute.field.geojson as geojson_module
from skyroute import InvalidInputError, RiskField
from skyroute.field.geojson import read_geojson
from skyroute.field.rgeojson import FEATURE_ID_KEY

GOOD = Path(__file__).resolve().parents[1] / "data" / "good"
SQUARE = [[[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0], [0.0, 0.0]]]


def _polygon(coords: Any = SQUARE) -> dict[str, Any]:
    return {"type": "Polygon", "coordinates": coords}


def _feature(geometry: Any, properties: Any = None, **extra: Any) -> dict[str, Any]:
    return {"type": "Feature", **extra, "properties": properties, "geometry": geometry}


def _fc(*features: Any, **members: Any) -> dict[str, Any]:
    return {"type": "FeatureCollection", **members, "features": list(features)}


# -- top-level forms --------------------------------------------------------------


def test_feature_collection() -> None:
    field = read_geojson(GOOD / "buildings.geojson")
    assert len(field) == 3
    assert [u.kind for u in field.units] == ["Polygon"] * 3
    assert all(u.repulsion.tolist() == [[20.0, 0.0], [0.0, 20.0]] for u in field.units)
    assert field.metadata == {"name": "three buildings (already in local metres)"}
    assert [u.properties[FEATURE_ID_KEY] for u in field.units] == ["way/1", "way/2", "way/3"]
    assert field.units[0].properties["height"] == 55


def test_single_feature_and_bare_geometry() -> None:
    field = read_geojson(_feature(_polygon(), {"name": "a"}, id=4))
    assert dict(field.units[0].properties) == {"name": "a", FEATURE_ID_KEY: 4}
    assert field.metadata == {}
    bare = read_geojson({"type": "MultiPoint", "coordinates": [[0, 0], [3, 4]]})
    assert bare.units[0].kind == "MultiPoint"
    assert dict(bare.units[0].properties) == {}


def test_every_rfc7946_geometry_type() -> None:
    geometries = [
        {"type": "Point", "coordinates": [1, 2]},
        {"type": "LineString", "coordinates": [[0, 0], [1, 1]]},
        _polygon(),
        {"type": "MultiPoint", "coordinates": [[0, 0]]},
        {"type": "MultiLineString", "coordinates": [[[0, 0], [1, 1]], [[2, 2], [3, 2]]]},
        {"type": "MultiPolygon", "coordinates": [SQUARE]},
        {"type": "GeometryCollection", "geometries": [{"type": "Point", "coordinates": [0, 0]}, _polygon()]},
    ]
    field = read_geojson(_fc(*(_feature(g) for g in geometries)))
    assert [u.kind for u in field.units] == [g["type"] for g in geometries]


def test_coordinates_are_taken_as_given() -> None:
    lonlat = [[[-97.745, 30.264], [-97.744, 30.264], [-97.744, 30.265], [-97.745, 30.264]]]
    field = read_geojson(_polygon(lonlat))
    assert shapely.get_coordinates(field.units[0].geometry).tolist() == lonlat[0]


# -- repulsion --------------------------------------------------------------------


def test_scalar_and_matrix_repulsion() -> None:
    assert read_geojson(_polygon(), repulsion=7).units[0].repulsion.tolist() == [[7.0, 0.0], [0.0, 7.0]]
    m = [[30.0, 5.0], [5.0, 10.0]]
    assert read_geojson(_polygon(), repulsion=m).units[0].repulsion.tolist() == m


@pytest.mark.parametrize(
    ("repulsion", "message"),
    [
        (-1.0, "positive definite"),
        (0, "positive definite"),
        (math.nan, "finite"),
        (True, "positive number or a 2x2 matrix"),
        ("20", "positive number or a 2x2 matrix"),
        ([[1, 2], [2, 1]], "positive definite"),
        ([[1, 2], [0, 1]], "symmetric"),
        ([1, 2, 3], "positive number or a 2x2 matrix"),
    ],
)
def test_invalid_repulsion_argument_is_rejected_before_reading(repulsion: Any, message: str) -> None:
    with pytest.raises(InvalidInputError, match=message):
        read_geojson("does/not/exist.geojson", repulsion=repulsion)


def test_invalid_option_types() -> None:
    with pytest.raises(InvalidInputError, match="repulsion_property must be"):
        read_geojson(_polygon(), repulsion_property=3)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="strict must be True or False"):
        read_geojson(_polygon(), strict=1)  # type: ignore[arg-type]


def test_repulsion_from_a_property() -> None:
    field = read_geojson(GOOD / "buildings.geojson", repulsion=9.0, repulsion_property="A")
    assert [u.repulsion.tolist() for u in field.units] == [
        [[40.0, 0.0], [0.0, 40.0]],
        [[30.0, 5.0], [5.0, 10.0]],
        [[9.0, 0.0], [0.0, 9.0]],  # no property: the argument
    ]
    assert field.units[0].properties["A"] == 40  # the property is kept


def test_null_repulsion_property_uses_the_argument() -> None:
    field = read_geojson(_feature(_polygon(), {"A": None}), repulsion=3.0, repulsion_property="A")
    assert field.units[0].repulsion.tolist() == [[3.0, 0.0], [0.0, 3.0]]


def test_bad_repulsion_properties_are_all_reported() -> None:
    doc = _fc(
        _feature(_polygon(), {"A": -5}),
        _feature(_polygon(), {"A": [[1, 2], [3, 4]]}),
        _feature(_polygon(), {"A": "big"}),
        _feature(_polygon(), {"A": 10}),
    )
    with pytest.raises(InvalidInputError) as info:
        read_geojson(doc, repulsion_property="A")
    assert [p.split(":")[0] for p in info.value.problems] == [
        "features[0].properties.A",
        "features[1].properties.A",
        "features[2].properties.A",
    ]
    assert "positive definite" in info.value.problems[0]
    assert "symmetric" in info.value.problems[1]


def test_geometry_level_repulsion_is_ignored(caplog: pytest.LogCaptureFixture) -> None:
    geometry = {**_polygon(), "repulsion": [[1.0, 0.0], [0.0, 1.0]]}
    with caplog.at_level(logging.DEBUG, logger="skyroute.field.geojson"):
        field = read_geojson(_feature(geometry), repulsion=5.0)
    assert field.units[0].repulsion.tolist() == [[5.0, 0.0], [0.0, 5.0]]
    assert any("read_rgeojson" in r.getMessage() for r in caplog.records)
    # even a malformed one: it is not read at all
    read_geojson(_feature({**_polygon(), "repulsion": "nonsense"}))


# -- bad input ----------------------------------------------------------------------


def test_rectangle_is_not_plain_geojson() -> None:
    doc = _feature({"type": "Rectangle", "coordinates": [[0, 0], [1, 1]]})
    with pytest.raises(InvalidInputError, match="use read_rgeojson"):
        read_geojson(doc)


def test_problem_paths_for_single_feature_and_bare_geometry() -> None:
    with pytest.raises(InvalidInputError) as info:
        read_geojson(_feature(_polygon([[[0, 0], [1, 0], [0, 0]]])))
    assert info.value.problems == ("geometry.coordinates: ring 0 has fewer than 3 distinct points",)
    with pytest.raises(InvalidInputError) as info:
        read_geojson({"type": "LineString", "coordinates": [[0, 0], [1, "x"]]})
    assert info.value.problems[0].startswith("coordinates[1][1]: expected a number")
    with pytest.raises(InvalidInputError) as info:
        read_geojson({"type": "Point"})
    assert info.value.problems[0].startswith("coordinates: missing")


def test_message_starts_with_the_file_name(tmp_path: Path) -> None:
    path = tmp_path / "m.geojson"
    path.write_text(
        '{"type": "Feature", "properties": {}, "geometry": {"type": "Point", "coordinates": [0, NaN]}}'
    )
    with pytest.raises(InvalidInputError) as info:
        read_geojson(path)
    assert str(info.value).startswith(f"{path}: invalid GeoJSON (1 problem)")
    assert "geometry.coordinates[1]: NaN is not allowed" in str(info.value)


def test_self_intersection_is_repaired_or_rejected(caplog: pytest.LogCaptureFixture) -> None:
    bow = _fc(_feature(_polygon([[[0, 0], [2, 2], [2, 0], [0, 2], [0, 0]]])))
    with caplog.at_level(logging.WARNING, logger="skyroute.field.geojson"):
        field = read_geojson(bow)
    assert field.units[0].kind == "MultiPolygon"
    assert [r.levelno for r in caplog.records] == [logging.WARNING]
    assert "features[0].geometry" in caplog.records[0].getMessage()
    with pytest.raises(InvalidInputError, match="strict=True rejects it"):
        read_geojson(bow, strict=True)


def test_unreadable_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "x.geojson"
    path.write_text("{}")

    def refuse(self: Path) -> bytes:
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(Path, "read_bytes", refuse)
    with pytest.raises(InvalidInputError, match="permission denied") as info:
        read_geojson(path)
    assert str(info.value).startswith(str(path))


def test_input_dict_is_not_mutated() -> None:
    doc = _fc(_feature(_polygon([[[0, 0], [10, 0], [10, 10], [0, 10]]]), {"A": [[2, 0], [0, 2]]}))
    before = copy.deepcopy(doc)
    read_geojson(doc, repulsion_property="A")
    assert doc == before


def test_docstring_examples_run() -> None:
    result = doctest.testmod(geojson_module)
    assert result.attempted > 0
    assert result.failed == 0


# -- malformed structures: only InvalidInputError may escape ----------------------------

MALFORMED: list[Any] = [
    None,
    [],
    "",
    {"type": "Feature"},
    {"type": "Feature", "geometry": None},
    {"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [1, 0]]]}},
    {"type": "Point", "coordinates": []},
    {"type": "Point", "coordinates": [0, 0, "z"]},
    {"type": "Point", "coordinates": [float("inf"), 0]},
    {"type": "GeometryCollection"},
    {"type": "GeometryCollection", "geometries": [{"type": "Feature"}]},
    {"type": "MultiPolygon", "coordinates": [[[[0, 0], [1, 1]]]]},
    {"type": "Topology"},
    _fc(_feature(_polygon(), {"A": {"a": 1}})),
    _fc(_feature(_polygon(), "props")),
]


@pytest.mark.parametrize("doc", MALFORMED, ids=range(len(MALFORMED)))
def test_malformed_structures_raise_only_invalid_input(doc: Any) -> None:
    with pytest.raises(InvalidInputError):
        read_geojson(doc, repulsion_property="A")


JSON_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats()
    | st.text(max_size=6)
    | st.sampled_from(["Feature", "FeatureCollection", "Point", "LineString", "Polygon"]),
    lambda children: (
        st.lists(children, max_size=4)
        | st.dictionaries(
            st.sampled_from(["type", "features", "geometry", "coordinates", "properties", "A"])
            | st.text(max_size=3),
            children,
            max_size=4,
        )
    ),
    max_leaves=20,
)
GEOMETRY_LIKE = st.fixed_dictionaries(
    {
        "type": st.sampled_from(
            ["Point", "LineString", "Polygon", "MultiPoint", "MultiLineString", "MultiPolygon"]
        ),
        "coordinates": st.recursive(
            st.floats(-100, 100) | st.integers(-5, 5) | st.none() | st.text(max_size=2),
            lambda c: st.lists(c, max_size=5),
            max_leaves=25,
        ),
    }
)


@settings(max_examples=60, deadline=None)
@given(doc=JSON_VALUES.filter(lambda v: not isinstance(v, str)) | GEOMETRY_LIKE)
def test_fuzz_random_values(doc: Any) -> None:
    try:
        result = read_geojson(doc, repulsion_property="A")
    except InvalidInputError:
        return
    assert isinstance(result, RiskField)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(doc=JSON_VALUES | GEOMETRY_LIKE)
def test_fuzz_files(tmp_path: Path, doc: Any) -> None:
    path = tmp_path / "fuzz.geojson"
    path.write_text(json.dumps(doc))
    try:
        result = read_geojson(path)
    except InvalidInputError as exc:
        assert str(exc).startswith(str(path))
        return
    assert isinstance(result, RiskField)
