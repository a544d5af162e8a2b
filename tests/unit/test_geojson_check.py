"""The GeoJSON checks (skyroute.common.geojson_check) and their re-export from skyroute.common.geojson."""

from __future__ import annotations

import logging

import pytest

import skyroute.common.geojson as geojson
import skyroute.common.geojson_check as check
from skyroute import InvalidInputError


def test_every_check_is_still_importable_from_geojson():
    for name in check.__all__:
        assert name in geojson.__all__, name
        assert getattr(geojson, name) is getattr(check, name), name


def test_describe_and_shorten():
    assert check.describe(None) == "null"
    assert check.describe(True) == "a boolean (true)"
    assert check.describe([]) == "an empty array"
    assert check.describe(check.NonFinite("NaN")) == "NaN"
    assert check.describe([1, check.NonFinite("Infinity")]) == "an array ([1, Infinity])"
    assert check.shorten("x" * 100, 10) == '"xxxxxx...'


def test_check_json_value_copies_and_collects_problems():
    value = {"a": [1, 2.5, {"b": None}], "c": (1,)}
    copy, ok = check.check_json_value(value, "properties", [])
    assert ok and copy == {"a": [1, 2.5, {"b": None}], "c": [1]} and copy["a"] is not value["a"]
    loop: list = []
    loop.append(loop)
    problems: list[str] = []
    assert check.check_json_value({"x": float("nan"), "y": loop, 3: 1}, "p", problems) == (None, False)
    assert problems == [
        "p: object key 3 is not a string",
        "p.x: nan is not allowed (JSON numbers must be finite)",
        "p.y[0]: circular reference",
    ]


def test_check_feature_id():
    assert check.check_feature_id("a") is None and check.check_feature_id(3) is None
    assert "finite" in check.check_feature_id(float("inf"))
    assert check.check_feature_id(True) == "must be a string or a number, got a boolean (true)"


def test_context_collects_then_fails_once():
    ctx = check.Context("f.geojson", "GeoJSON", False, logging.getLogger("t"), ("Point",), False)
    ctx.add("", "not an object")
    ctx.add("features[2]", "bad")
    err = ctx.fail()
    assert isinstance(err, InvalidInputError)
    assert str(err).startswith("f.geojson: invalid GeoJSON (2 problems)")
    assert list(err.problems) == ["top level: not an object", "features[2]: bad"]


@pytest.mark.parametrize(
    ("value", "problem"),
    [
        (1e13, "10000000000000.0 is out of range (|coordinate| <= 1e+12 m)"),
        ("1", 'expected a number, got a string ("1")'),
        ([1], "expected a number, got an array ([1]) (wrong nesting?)"),
    ],
)
def test_coordinate_numbers_are_checked(value, problem):
    ctx = check.Context("f", "GeoJSON", False, logging.getLogger("t"), ("Point",), False)
    assert check._number(value, "coordinates[0]", ctx) is None
    assert ctx.problems == [f"coordinates[0]: {problem}"]
