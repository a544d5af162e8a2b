"""The stages of load_city (skyroute.map._load_stage), each on a tiny input of its own.

load_city end to end is tested in test_city.py; here each stage's contract: what it
returns, what it refuses, and that it leaves its input alone.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
import shapely

from skyroute import InvalidInputError, MapDataError
from skyroute._errors import OpenSkyError
from skyroute.map._load_stage import (
    _antimeridian_span,
    _building_units,
    _check_center,
    _choose_center,
    _clip,
    _extent,
    _Heights,
    _heights,
    _kept,
    _metadata,
    _open_sky_error,
    _project,
    _refuse_geographic_options,
    _restriction_units,
    _simplify,
    _validate,
)
from skyroute.map.footprint import BuildingRecords
from skyroute.map.projection import LocalProjection

SOURCE = Path("tiny.geojson")
CENTER = (24.94, 60.17)  # (lon, lat)
PROJ = LocalProjection.from_center(*CENTER)
A = 20.0 * np.eye(2)  # repulsion [m^2]


def _records(tags, *, boxes=None, metadata=None, fmt="geojson"):
    """Records of 20 m squares (local metres, projected back to lon/lat) with the given tags."""
    boxes = boxes or [shapely.box(40.0 * k, 0.0, 40.0 * k + 20.0, 20.0) for k in range(len(tags))]
    lonlat = PROJ.project_geometries(np.array(boxes, dtype=object), inverse=True)
    ids = [f"way/{k}" for k in range(len(tags))]
    return BuildingRecords(lonlat, ids, tags, fmt, metadata=metadata or {})


def _validate_kw(**over):
    kw = dict(
        altitude_m=30.0,
        band_m=None,
        center=None,
        radius_m=None,
        level_height_m=3.5,
        default_height_m=12.0,
        unknown_height="obstacle",
        simplify_m=None,
        clearance_m=0.0,
    )
    kw.update(over)
    return kw


# -- validate -----------------------------------------------------------------------
def test_validate_returns_floats_and_passes_none_through():
    out = _validate(**_validate_kw(altitude_m=30, band_m=2, center=(24, 60), radius_m=500, clearance_m=1))
    assert out == (30.0, 2.0, (24.0, 60.0), 500.0, None, 1.0)
    assert all(type(v) is float for v in (out[0], out[1], out[3], out[5]))


def test_validate_collects_every_problem_in_order():
    with pytest.raises(InvalidInputError) as info:
        _validate(
            **_validate_kw(
                altitude_m=0, band_m=-1, radius_m=float("nan"), clearance_m=-0.5, unknown_height="sometimes"
            )
        )
    problems = info.value.problems
    assert [p.split(" ")[0] for p in problems[:4]] == ["altitude_m", "band_m", "radius_m", "clearance_m"]
    assert len(problems) == 5 and "sometimes" in problems[4]


def test_validate_zero_is_allowed_only_where_documented():
    assert _validate(**_validate_kw(band_m=0.0, clearance_m=0.0))[1] == 0.0
    for name in ("altitude_m", "radius_m", "level_height_m", "default_height_m", "simplify_m"):
        with pytest.raises(InvalidInputError, match=name):
            _validate(**_validate_kw(**{name: 0.0}))


@pytest.mark.parametrize(
    ("center", "expect"),
    [
        (None, None),
        ((24.9, 60.1), (24.9, 60.1)),
        ("24.9,60.1", "must be a (lon, lat) pair"),
        ((24.9, "60"), "pair of numbers"),
        ((60.1, 124.9), "did you swap lat and lon?"),
        ((200.0, 100.0), "lon 200.0 is not in [-180, 180] and lat 100.0"),
    ],
)
def test_check_center(center, expect):
    problems: list[str] = []
    got = _check_center(center, problems)
    if expect is None or isinstance(expect, tuple):
        assert got == expect and problems == []
    else:
        assert got is None and len(problems) == 1 and expect in problems[0]
    if center == (200.0, 100.0):
        assert "swap" not in problems[0]  # neither order would be valid


def test_refuse_geographic_options_names_only_the_given_ones():
    _refuse_geographic_options(SOURCE, center=None, radius_m=None)  # nothing given: fine
    with pytest.raises(InvalidInputError, match=r"is RGeoJSON .*; center, simplify_m cannot be applied"):
        _refuse_geographic_options(SOURCE, center=(1, 2), radius_m=None, simplify_m=0.5)


# -- project ------------------------------------------------------------------------
def test_choose_center_order_given_declared_bounds(caplog):
    bounds = np.array([24.0, 60.0, 25.0, 61.0])
    assert _choose_center((24.5, 60.5), bounds, {"center_lonlat": [0, 0]}, SOURCE) == (24.5, 60.5)
    assert _choose_center(None, bounds, {"center_lonlat": [24.2, 60.3]}, SOURCE) == (24.2, 60.3)
    assert _choose_center(None, bounds, {}, SOURCE) == (24.5, 60.5)
    with caplog.at_level(logging.WARNING, logger="skyroute.map.load"):
        assert _choose_center(None, bounds, {"center_lonlat": [24.2, 95.0]}, SOURCE) == (24.5, 60.5)
    assert "ignoring invalid center_lonlat" in caplog.text


def test_choose_center_refuses_a_swapped_center_outside_the_data():
    bounds = np.array([24.0, 60.0, 25.0, 61.0])
    with pytest.raises(InvalidInputError, match=r"did you swap lat and lon\?.*try \(24.5, 60.5\)"):
        _choose_center((60.5, 24.5), bounds, {}, SOURCE)
    far = (10.0, 50.0)  # outside, but not a swap either: the caller's choice
    assert _choose_center(far, bounds, {}, SOURCE) == far


def test_antimeridian_span_and_the_centre_on_the_short_side():
    fiji = np.array([shapely.box(179.5, -17.0, 179.9, -16.5), shapely.box(-179.9, -17.0, -179.6, -16.5)])
    span = _antimeridian_span(fiji)
    assert span == pytest.approx((179.5, 180.4))
    lon, lat = _choose_center(None, shapely.total_bounds(fiji), {}, SOURCE, span)
    assert lon == pytest.approx(179.95) and lat == pytest.approx(-16.75)
    assert _antimeridian_span(np.array([shapely.box(24.0, 60.0, 25.0, 61.0)])) is None
    world = np.array([shapely.box(-170.0, 0.0, -10.0, 1.0), shapely.box(10.0, 0.0, 170.0, 1.0)])
    assert _antimeridian_span(world) is None  # wide either way: not an antimeridian crossing


def test_project_centres_the_local_frame():
    records = _records([{}, {}])
    lonlat, projection, geoms = _project(records, None, SOURCE)
    assert projection.center == pytest.approx(lonlat)
    assert len(geoms) == 2 and geoms[0].area == pytest.approx(400.0, rel=1e-3)
    x0, y0, x1, y1 = shapely.total_bounds(geoms)
    assert (x0 + x1) / 2 == pytest.approx(0.0, abs=1e-3) and (y0 + y1) / 2 == pytest.approx(0.0, abs=1e-3)


# -- clip and keep ------------------------------------------------------------------
def test_clip_cuts_drops_and_leaves_the_input_alone():
    boxes = [shapely.box(-5, -5, 5, 5), shapely.box(95, -5, 105, 5), shapely.box(300, 0, 310, 10), None]
    geoms = np.array(boxes, dtype=object)
    before = geoms.copy()
    out, clipped = _clip(geoms, 100.0)
    assert (geoms == before).all()  # the caller's array is not changed
    assert out[0].equals(geoms[0]) and out[2] is None and out[3] is None
    assert 0 < out[1].area < geoms[1].area
    assert clipped.tolist() == [False, True, False, False]
    same, none_cut = _clip(geoms, None)
    assert same is geoms and not none_cut.any()


def test_kept_indices_and_the_empty_area_message():
    records = _records([{}, {}, {}])
    assert _kept(
        np.array([None, shapely.box(0, 0, 1, 1), shapely.box(2, 2, 3, 3)]),
        records,
        SOURCE,
        radius=None,
        lonlat=CENTER,
    ).tolist() == [1, 2]
    with pytest.raises(MapDataError, match=r"none of the 3 buildings in tiny\.geojson lie within 50 m of"):
        _kept(np.array([None, None, None]), records, SOURCE, radius=50.0, lonlat=CENTER)
    with pytest.raises(MapDataError, match=r"lie with a usable footprint; the data covers lon 24\.94"):
        _kept(np.array([None, None, None]), records, SOURCE, radius=None, lonlat=CENTER)


# -- heights ------------------------------------------------------------------------
ALL = [0, 1, 2, 3]
TAGS = [{"height": 30.0}, {"building:levels": 4}, {"min_height": 15.0}, {"height": 20.0, "min_height": 25.0}]


@pytest.mark.parametrize(
    ("policy", "assumed", "tops", "sources", "index"),
    [
        ("obstacle", None, [30.0, 14.0, np.inf, 20.0], ["tagged", "levels", "obstacle", "tagged"], ALL),
        ("assume", 9.0, [30.0, 14.0, 9.0, 20.0], ["tagged", "levels", "default", "tagged"], ALL),
        ("ignore", None, [30.0, 14.0, 20.0], ["tagged", "levels", "tagged"], [0, 1, 3]),
    ],
)
def test_heights_by_policy(policy, assumed, tops, sources, index):
    records = _records(TAGS)
    h = _heights(records, np.arange(4), SOURCE, level_height_m=3.5, policy=policy, assumed_m=assumed)
    assert h.index.tolist() == index
    assert h.tops.tolist() == tops
    assert h.source.tolist() == sources
    assert h.bottoms[-1] == 0.0  # a bottom above its top is the ground
    if policy != "ignore":  # so is the bottom of an unknown height at or above the top it was given
        assert h.bottoms[2] == (15.0 if policy == "obstacle" else 0.0)
    assert h.unknown == 1 and h.ignored == (1 if policy == "ignore" else 0)


def test_heights_ignore_warns_and_refuses_an_area_with_no_height_left(caplog):
    records = _records([{}, {"height": 10.0}, {}])
    with caplog.at_level(logging.WARNING, logger="skyroute.map.load"):
        h = _heights(records, np.array([0, 1]), SOURCE, level_height_m=3.5, policy="ignore", assumed_m=None)
    assert h.index.tolist() == [1] and "1 buildings without a usable height were dropped" in caplog.text
    with pytest.raises(MapDataError, match=r"all 2 buildings in the area of tiny\.geojson have unknown"):
        _heights(records, np.array([0, 2]), SOURCE, level_height_m=3.5, policy="ignore", assumed_m=None)


# -- simplify and units -------------------------------------------------------------
def test_simplify_counts_the_footprints_that_lost_vertices():
    t = np.linspace(0, 2 * np.pi, 80, endpoint=False)
    round_ = shapely.Polygon(np.column_stack([10 * np.cos(t), 10 * np.sin(t)]))
    geoms = np.array([round_, shapely.box(0, 0, 5, 5)], dtype=object)
    out, fewer = _simplify(geoms, 1.0)
    assert fewer == 1 and shapely.covers(shapely.buffer(out[0], 1e-9), round_)


def _units(tops, bottoms, *, altitude_m=30.0, band_m=None, clearance_m=0.0):
    n = len(tops)
    records = _records([{"name": f"b{k}"} for k in range(n)])
    heights = _Heights(
        np.arange(n),
        np.array(tops, float),
        np.array(bottoms, float),
        np.array(["tagged"] * n, dtype="<U8"),
        0,
        0,
    )
    footprints = np.array([shapely.box(40.0 * k, 0, 40.0 * k + 20, 20) for k in range(n)], dtype=object)
    return _building_units(
        records,
        heights,
        footprints,
        np.zeros(n, dtype=bool),
        altitude_m=altitude_m,
        band_m=band_m,
        clearance_m=clearance_m,
        repulsion=A,
    )


def test_building_units_block_by_the_flight_band():
    # tall, short, bridge above the altitude, bridge above the band's top, infinite top
    table, units, tallest = _units([50.0, 20.0, 60.0, 60.0, np.inf], [0.0, 0.0, 32.0, 40.0, 0.0], band_m=5.0)
    assert table.blocking.tolist() == [True, False, True, False, True]
    assert [u.properties["osm_id"] for u in units] == ["way/0", "way/2", "way/4"]
    assert units[0].properties == {
        "osm_id": "way/0",
        "name": "b0",
        "height": 50.0,
        "bottom": 0.0,
        "height_source": "tagged",
    }
    assert units[2].properties["height"] is None  # an infinite top has no height
    assert tallest == (60.0, "way/2")  # the first of the finite tallest


def test_building_units_grow_by_clearance_and_keep_the_exact_table():
    table, units, _ = _units([50.0], [0.0], clearance_m=2.0)
    assert units[0].geometry.area > 24 * 24 - 5 and table.footprints[0].area == pytest.approx(400.0)
    assert _units([np.inf], [0.0])[2] is None  # no finite height: no tallest


def test_restriction_units_keep_exact_shapes_and_grow_by_clearance():
    zone = PROJ.project_geometries(shapely.box(0, 0, 100, 100), inverse=True)
    feature = {"type": "Feature", "properties": {"name": "z"}, "geometry": shapely.geometry.mapping(zone)}
    doc = {"type": "FeatureCollection", "features": [feature]}
    assert _restriction_units(None, PROJ, A, clearance_m=3.0) == ([], ())
    plain, exact = _restriction_units(doc, PROJ, A, clearance_m=0.0)
    grown, exact3 = _restriction_units(doc, PROJ, A, clearance_m=3.0)
    assert exact[0].area == pytest.approx(1e4, rel=1e-3) and exact3[0].equals(exact[0])
    assert plain[0].geometry.equals(exact[0]) and grown[0].geometry.area > 106**2 - 50
    assert grown[0].properties["restriction"] is True


# -- extent, open sky, metadata -----------------------------------------------------
def test_extent_from_radius_or_bounds_never_thinner_than_a_metre():
    fp = np.array([shapely.box(0, 0, 10, 5), shapely.box(20, 1, 30, 8)], dtype=object)
    assert _extent(fp, 250.0) == (-250.0, -250.0, 250.0, 250.0)
    assert _extent(fp, None) == (0.0, 0.0, 30.0, 8.0)
    line = np.array([shapely.LineString([(0, 0), (10, 0)])], dtype=object)
    assert _extent(line, None) == (-1.0, -1.0, 11.0, 1.0)


def test_open_sky_error_names_the_tallest_and_carries_the_area():
    err = _open_sky_error(SOURCE, PROJ, (-5.0, -5.0, 5.0, 5.0), 5.0, 80.0, 3, (42.0, "way/7"))
    assert isinstance(err, OpenSkyError)
    said = "no building reaches altitude 80 m in the area: the tallest of the 3 buildings is 42 m (way/7)"
    assert said in str(err)
    assert err.area["tallest_id"] == "way/7" and err.area["extent"] == (-5.0, -5.0, 5.0, 5.0)
    none = _open_sky_error(SOURCE, PROJ, (0.0, 0.0, 1.0, 1.0), None, 80.0, 3, None)
    assert "no building has a height" in str(none) and none.area["tallest_m"] is None


@pytest.mark.parametrize(
    ("fmt", "declared", "expect"),
    [
        ("geojson", {}, None),
        ("osm-xml", {}, "© OpenStreetMap contributors, ODbL 1.0"),
        ("osm-xml", {"attribution": "mine"}, "mine"),
    ],
)
def test_metadata_attribution(fmt, declared, expect):
    records = _records([{}], metadata={"name": "Tiny", **declared}, fmt=fmt)
    meta = _metadata(
        records,
        SOURCE,
        fmt,
        PROJ,
        CENTER,
        altitude_m=30.0,
        band_m=None,
        radius_m=None,
        clearance_m=1.0,
        unknown_height="obstacle",
    )
    assert meta["attribution"] == expect and meta["name"] == "Tiny" and meta["format"] == fmt
    assert meta["center_lonlat"] == list(CENTER) and meta["projection"] == PROJ.to_dict()
