"""Height tag parsing and building heights: table-driven."""

from __future__ import annotations

import math

import pytest

from skyroute.map.height import BuildingHeight, building_height, parse_height, parse_levels

FT = 0.3048

HEIGHTS = [
    # (tag value, metres or None)
    ("45", 45.0),
    ("45 m", 45.0),
    ("45m", 45.0),
    ("45 M", 45.0),
    ("45 metres", 45.0),
    ("45 meters", 45.0),
    ("45.5", 45.5),
    ("12,5", 12.5),
    ("12,5 m", 12.5),
    (" 30 ", 30.0),
    ("30 m.", 30.0),
    (".5", 0.5),
    ("150 ft", 150 * FT),
    ("150ft", 150 * FT),
    ("150 feet", 150 * FT),
    ("150'", 150 * FT),
    ("10'6\"", 10 * FT + 6 * 0.0254),
    ("10' 6\"", 10 * FT + 6 * 0.0254),
    ("45;50", 50.0),
    ("50;45", 50.0),
    ("45 m;50 m", 50.0),
    ("45;garbage", 45.0),
    ("45\u00a0m", 45.0),
    (45, 45.0),
    (45.5, 45.5),
    # unknown
    ("garbage", None),
    ("tall", None),
    ("", None),
    ("   ", None),
    ("-5", None),
    ("0", None),
    ("0 m", None),
    ("2000", None),  # taller than any building
    ("nan", None),
    ("inf", None),
    ("1e3", None),
    ("45-50", None),
    ("5,5,5", None),
    ("45 km", None),
    ("~45", None),
    (None, None),
    (True, None),
    (float("nan"), None),
    (float("inf"), None),
    (-3.0, None),
    (0.0, None),
    ([45], None),
]


@pytest.mark.parametrize("value, expected", HEIGHTS)
def test_parse_height(value, expected):
    got = parse_height(value)
    if expected is None:
        assert got is None
    else:
        assert got == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("value, expected", [("0", 0.0), (0, 0.0), ("0 m", 0.0), ("-1", None)])
def test_parse_height_allow_zero(value, expected):
    assert parse_height(value, allow_zero=True) == expected


LEVELS = [
    ("8", 8.0),
    ("8.5", 8.5),
    ("2,5", 2.5),
    ("+3", 3.0),
    ("3;4", 4.0),
    (" 12 ", 12.0),
    (7, 7.0),
    (7.0, 7.0),
    ("0", None),
    ("-1", None),
    ("many", None),
    ("5 levels", None),
    ("400", None),
    (None, None),
    (False, None),
    (float("nan"), None),
]


@pytest.mark.parametrize("value, expected", LEVELS)
def test_parse_levels(value, expected):
    assert parse_levels(value) == expected


def test_parse_levels_allow_zero():
    assert parse_levels("0", allow_zero=True) == 0.0
    assert parse_levels("-2", allow_zero=True) is None


BUILDINGS = [
    # (tags, level height, expected top, bottom, source)
    ({"height": "45 m"}, 3.5, 45.0, 0.0, "tagged"),
    ({"height": 45.0, "height_tag": "40"}, 3.5, 45.0, 0.0, "tagged"),  # numeric wins
    ({"height": None, "height_tag": "40 m"}, 3.5, 40.0, 0.0, "tagged"),  # shared-file layout
    ({"height": "garbage", "building:levels": "4"}, 3.5, 14.0, 0.0, "levels"),
    ({"height": 0.0, "height_tag": "0", "building:levels": 3.0}, 3.5, 10.5, 0.0, "levels"),
    ({"building:levels": "4"}, 3.0, 12.0, 0.0, "levels"),
    ({"building:levels": "4", "roof:height": "3"}, 3.5, 17.0, 0.0, "levels"),
    ({"building:levels": "4", "roof:levels": "1"}, 3.5, 17.5, 0.0, "levels"),
    ({"building:levels": "4", "roof:height": "2", "roof:levels": "1"}, 3.5, 16.0, 0.0, "levels"),
    ({"height": "30", "roof:height": "5"}, 3.5, 30.0, 0.0, "tagged"),  # height includes the roof
    ({"height": "30", "min_height": "10"}, 3.5, 30.0, 10.0, "tagged"),
    ({"height": "30", "building:min_level": "2"}, 3.5, 30.0, 7.0, "tagged"),
    ({"height": "30", "min_height": "12", "building:min_level": "2"}, 3.5, 30.0, 12.0, "tagged"),
    ({"building:levels": "10", "building:min_level": "8"}, 3.5, 35.0, 28.0, "levels"),
    ({"height": "10", "min_height": "20"}, 3.5, 10.0, 0.0, "tagged"),  # inconsistent bottom
    ({"building": "yes"}, 3.5, None, 0.0, "unknown"),
    ({"building": "yes", "min_height": "5"}, 3.5, None, 5.0, "unknown"),
    ({"height": "tall", "building:levels": "many"}, 3.5, None, 0.0, "unknown"),
    ({}, 3.5, None, 0.0, "unknown"),
]


@pytest.mark.parametrize("tags, level_m, top, bottom, source", BUILDINGS)
def test_building_height(tags, level_m, top, bottom, source):
    got = building_height(tags, level_height_m=level_m)
    assert isinstance(got, BuildingHeight)
    assert got.source == source
    assert got.bottom_m == pytest.approx(bottom)
    if top is None:
        assert got.top_m is None
    else:
        assert got.top_m is not None and math.isclose(got.top_m, top)
