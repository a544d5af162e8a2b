"""load_city's safety settings: the unknown-height policy and the clearance margin."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely

from skyroute import InvalidInputError, Planner, decompose, load_city, verify_route
from skyroute.map.height import DEFAULT_UNKNOWN_HEIGHT, parse_unknown_height
from skyroute.map.projection import LocalProjection
from skyroute.map.repair import clearance_buffer_m, grow_by_clearance

CENTER = (24.94, 60.17)  # (lon, lat)
PROJ = LocalProjection.from_center(*CENTER)

# the height values issue 10 found silently turned into 12 m, plus a few more
IMPLAUSIBLE = [
    "tall",
    -50,
    1e308,
    1500,
    "NaN",
    math.nan,
    math.inf,
    -math.inf,
    "-5",
    "",
    True,
    [30],
    {"v": 1},
    0,
]


def _feature(i: int, box: shapely.Polygon, props: dict) -> dict:
    ring = shapely.get_coordinates(PROJ.project_geometries(box, inverse=True).exterior).tolist()
    return {
        "type": "Feature",
        "properties": {"osm_id": f"way/{i}", **props},
        "geometry": {"type": "Polygon", "coordinates": [ring]},
    }


def _map(path: Path, props: list[dict]) -> Path:
    feats = [_feature(i, shapely.box(-200 + 40 * i, -10, -180 + 40 * i, 10), p) for i, p in enumerate(props)]
    feats.append(_feature(99, shapely.box(-20, 100, 20, 140), {"height": 30.0}))  # one known building
    doc = {"type": "FeatureCollection", "center_lonlat": list(CENTER), "features": feats}
    path.write_text(json.dumps(doc), encoding="utf-8")  # json writes NaN / Infinity tokens
    return path


@pytest.fixture(scope="module")
def bad_heights(tmp_path_factory) -> Path:
    return _map(tmp_path_factory.mktemp("h") / "heights.geojson", [{"height": v} for v in IMPLAUSIBLE])


def test_default_policy_is_obstacle():
    assert DEFAULT_UNKNOWN_HEIGHT == "obstacle"
    assert parse_unknown_height(DEFAULT_UNKNOWN_HEIGHT) == ("obstacle", None)


def test_implausible_heights_are_unknown_and_block_by_default(bad_heights):
    city = load_city(bad_heights, altitude_m=200.0)
    b = city.buildings
    unknown = np.array([i != "way/99" for i in b.ids])
    assert unknown.sum() == len(IMPLAUSIBLE)
    assert (b.height_source[unknown] == "obstacle").all() and np.isinf(b.heights[unknown]).all()
    assert b.blocking[unknown].all()  # they block even at 200 m
    assert not b.blocking[~unknown].any()  # the 30 m building does not
    s = city.summary()
    assert s["unknown_heights"] == len(IMPLAUSIBLE) and s["unknown_height"] == "obstacle"
    assert "14 without a usable height treated as obstacles" in city.summary_text()


def test_assume_policy_uses_the_given_height_never_12(bad_heights):
    city = load_city(bad_heights, altitude_m=20.0, unknown_height="assume:25")
    b = city.buildings
    unknown = np.array([i != "way/99" for i in b.ids])
    assert (b.heights[unknown] == 25.0).all() and (b.height_source[unknown] == "default").all()
    assert b.blocking.all()
    assert city.summary()["unknown_height"] == "assume:25" and city.summary()["default_height_m"] == 25.0
    low = load_city(bad_heights, altitude_m=20.0, unknown_height="assume:5")
    assert int(low.buildings.blocking.sum()) == 1


@pytest.mark.parametrize(
    "value", ["assume:", "assume:x", "assume:-1", "assume:0", "assume:nan", "assume:inf", "assume:2000",
              "Obstacle", "skip", None, 12.0],
)  # fmt: skip
def test_bad_policies_are_refused(value):
    with pytest.raises(InvalidInputError, match="unknown"):
        parse_unknown_height(value)


def test_bad_policy_in_load_city_names_it(bad_heights):
    with pytest.raises(InvalidInputError, match="assume:M"):
        load_city(bad_heights, altitude_m=20.0, unknown_height="assume:-3")


def test_embedded_map_counts(tmp_path):
    from skyroute import default_map_path

    safe = load_city(default_map_path(), altitude_m=20.0, radius_m=500.0)
    old = load_city(default_map_path(), altitude_m=20.0, radius_m=500.0, unknown_height="assume:12")
    assert safe.summary()["unknown_heights"] == old.summary()["unknown_heights"] > 0
    assert safe.summary()["blocking"] == old.summary()["blocking"] + safe.summary()["unknown_heights"]


# -- clearance ---------------------------------------------------------------------


def test_grown_geometry_covers_the_true_offset():
    square = shapely.box(0, 0, 10, 10)
    for c in (0.5, 1.0, 3.0):
        grown = grow_by_clearance(square, c)
        exact_corner = shapely.Point(10, 10).buffer(c, quad_segs=256)
        assert grown.covers(exact_corner) and grown.covers(shapely.Point(0, 0).buffer(c, quad_segs=256))
        # and it is not much bigger than needed
        assert grown.hausdorff_distance(square) <= clearance_buffer_m(c) + 1e-9
    assert grow_by_clearance(square, 0.0) is square


def test_clearance_grows_the_field_not_the_footprints(bad_heights):
    plain = load_city(bad_heights, altitude_m=20.0, unknown_height="assume:25")
    grown = load_city(bad_heights, altitude_m=20.0, unknown_height="assume:25", clearance_m=2.0)
    assert grown.clearance_m == 2.0 and plain.clearance_m == 0.0
    for a, b in zip(plain.buildings.footprints, grown.buildings.footprints, strict=True):
        assert a.equals(b)  # the exact footprints are kept
    for u_plain, u_grown in zip(plain.field, grown.field, strict=True):
        assert u_grown.geometry.covers(u_plain.geometry.buffer(2.0, quad_segs=64))
    assert "grown by 2 m" in grown.summary_text() and grown.summary()["clearance_m"] == 2.0
    for bad in (-1.0, math.nan, math.inf, "1"):
        with pytest.raises(InvalidInputError, match="clearance_m"):
            load_city(bad_heights, altitude_m=20.0, clearance_m=bad)


def test_routes_keep_the_clearance_exactly(bad_heights):
    """The only way is a 6 m gap between two blocks: 2 m clearance fits, 3.5 m closes it."""
    path = bad_heights.parent / "gap.geojson"
    feats = [_feature(0, shapely.box(-60, -50, -3, 50), {"height": 40.0}),
             _feature(1, shapely.box(3, -50, 60, 50), {"height": 40.0})]  # fmt: skip
    doc = {"type": "FeatureCollection", "center_lonlat": list(CENTER), "features": feats}
    path.write_text(json.dumps(doc), encoding="utf-8")
    city = load_city(path, altitude_m=20.0, clearance_m=2.0)
    route = Planner(decompose(city.field, min_cell_m=0.25)).plan((0.0, -45.0), (0.0, 45.0))
    report = verify_route(route.waypoints, city)
    assert report.ok and report.clearance_m == 2.0 and 2.0 <= report.min_clearance_m <= 3.0
    plain = verify_route(route.waypoints, city, clearance_m=0.0)
    assert plain.min_clearance_m == report.min_clearance_m
    wide = load_city(path, altitude_m=20.0, clearance_m=3.5)
    with pytest.raises(InvalidInputError, match="obstacle cell"):  # the grown blocks meet: no way through
        Planner(decompose(wide.field, min_cell_m=0.25)).plan((0.0, -45.0), (0.0, 45.0))
    (v, *_) = verify_route([(0.0, -45.0), (0.0, 45.0)], wide).violations
    assert v.kind == "building" and v.distance_m == pytest.approx(3.0)


def test_restrictions_are_grown_and_kept_exact(bad_heights):
    zone = PROJ.project_geometries(shapely.box(100, 100, 150, 150), inverse=True)
    ring = shapely.get_coordinates(zone.exterior).tolist()
    feature = {"type": "Feature", "properties": {"name": "Stadium"},
               "geometry": {"type": "Polygon", "coordinates": [ring]}}  # fmt: skip
    fc = {"type": "FeatureCollection", "features": [feature]}
    city = load_city(bad_heights, altitude_m=20.0, restrictions=fc, clearance_m=5.0)
    (exact,) = city.restriction_footprints
    unit = next(u for u in city.field if u.properties.get("restriction"))
    assert unit.geometry.covers(exact.buffer(5.0, quad_segs=64)) and exact.area == pytest.approx(
        2500, rel=1e-3
    )
    report = verify_route([(90.0, 125.0), (97.0, 125.0)], city)  # 3 m from the zone
    assert [v.kind for v in report.violations] == ["restriction"] and "Stadium" in report.violations[0].label
