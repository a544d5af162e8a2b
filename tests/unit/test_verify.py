"""Exact route verification (skyroute.route.verify)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

import skyroute
from skyroute import InvalidInputError, RiskField, Unit, UnsafeRouteError
from skyroute.route.verify import VIOLATION_KINDS, Violation, obstacle_geometries, verify_route


@pytest.fixture(scope="module")
def hall() -> RiskField:
    """One 10 m x 10 m building (x 10..20, y -5..5) in a 100 m x 100 m extent."""
    unit = Unit(shapely.box(10, -5, 20, 5), 20.0, properties={"name": "Hall", "osm_id": "way/7"})
    return RiskField([unit], extent=(-50.0, -50.0, 50.0, 50.0))


def test_route_through_a_building_is_reported_with_where_and_what(hall):
    report = verify_route([(0, 0), (30, 0), (30, 20)], hall)
    assert not report.ok and not bool(report)
    (v,) = report.violations
    assert v.kind == "building" and v.index == 0 and v.distance_m == 0.0
    assert v.label == "building way/7 (Hall)"
    assert v.segment == 0
    assert hall[0].geometry.covers(shapely.Point(v.location_xy))
    assert report.min_clearance_m == 0.0 and report.nearest == "building way/7 (Hall)"
    with pytest.raises(UnsafeRouteError, match=r"enters building way/7 \(Hall\)") as info:
        report.raise_for_violations()
    assert info.value.report is report


def test_clear_route_reports_exact_clearance(hall):
    report = verify_route([(0, 10), (15, 8), (30, 10)], hall)
    assert report.ok and report.violations == ()
    line = shapely.LineString([(0, 10), (15, 8), (30, 10)])
    assert report.min_clearance_m == pytest.approx(line.distance(hall[0].geometry), abs=1e-12)
    assert report.min_clearance_m == pytest.approx(3.0)
    report.raise_for_violations()  # no error
    assert "minimum clearance 3.00 m" in report.message()


def test_required_clearance(hall):
    route = [(0, 10), (30, 10)]  # 5 m above the roofline y = 5
    assert verify_route(route, hall, clearance_m=4.9).ok
    assert verify_route(route, hall, clearance_m=5.0).ok  # exactly at the margin is allowed
    report = verify_route(route, hall, clearance_m=5.5)
    (v,) = report.violations
    assert v.distance_m == pytest.approx(5.0) and v.kind == "building"
    assert "passes 5.00 m from building way/7 (Hall)" in report.message()
    assert report.clearance_m == 5.5


def test_touching_a_wall_is_a_violation_even_without_clearance(hall):
    report = verify_route([(0, 5), (30, 5)], hall)  # along the roofline
    assert not report.ok and report.violations[0].distance_m == 0.0


def test_extra_restrictions_are_checked(hall):
    zone = shapely.Polygon([(-20, -20), (-10, -20), (-10, -10)])
    route = [(-30, -15), (0, -15)]
    assert verify_route(route, hall).ok
    report = verify_route(route, hall, restrictions=[zone])
    (v,) = report.violations
    assert v.kind == "restriction" and v.label == "no-fly restriction #0" and v.index == 1
    named = Unit(zone, 20.0, properties={"name": "Airport"})
    report = verify_route(route, hall, restrictions=RiskField([named]))
    assert report.violations[0].label == "no-fly restriction #0 (Airport)"
    assert report.obstacles == 2
    with pytest.raises(InvalidInputError, match=r"restrictions\[0\]"):
        verify_route(route, hall, restrictions=["not a geometry"])


def test_restriction_units_of_a_field_are_restrictions():
    field = RiskField(
        [Unit(shapely.box(0, 0, 10, 10), 20.0, properties={"restriction": True, "name": "Stadium"})],
        extent=(-20.0, -20.0, 30.0, 30.0),
    )
    (v,) = verify_route([(-5, 5), (15, 5)], field).violations
    assert v.kind == "restriction" and "Stadium" in v.label


def test_leaving_the_map_area_is_a_violation(hall):
    report = verify_route([(0, 10), (60, 10)], hall)
    (v,) = report.violations
    assert v.kind == "outside_map" and v.distance_m == pytest.approx(10.0)
    assert verify_route([(0, 10), (60, 10)], hall, check_area=False).ok


def test_a_single_point_route(hall):
    assert verify_route([(15, 0)], hall).violations[0].kind == "building"
    assert verify_route([(0, 0), (0, 0)], hall).ok


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"clearance_m": -1.0}, "clearance_m must be a finite number >= 0"),
        ({"clearance_m": math.nan}, "clearance_m must be a finite number >= 0"),
        ({"clearance_m": math.inf}, "clearance_m must be a finite number >= 0"),
        ({"clearance_m": "1"}, "clearance_m must be a number"),
        ({"clearance_m": True}, "clearance_m must be a number"),
    ],
)
def test_bad_clearance_is_refused(hall, kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        verify_route([(0, 10), (30, 10)], hall, **kwargs)


@pytest.mark.parametrize("waypoints", [[(0, math.nan), (1, 1)], [(0, 1, 2)], "abc", [[math.inf, 0]]])
def test_bad_waypoints_are_refused(hall, waypoints):
    with pytest.raises(InvalidInputError, match="waypoints_xy"):
        verify_route(waypoints, hall)


def test_not_a_map_is_refused():
    with pytest.raises(InvalidInputError, match="needs a CityMap"):
        verify_route([(0, 0), (1, 1)], object())


def test_violation_kind_is_validated():
    with pytest.raises(InvalidInputError, match="kind"):
        Violation("wall", 0, "x", (0.0, 0.0), 0.0, 0)
    assert "outside_map" in VIOLATION_KINDS


def test_city_map_is_checked_against_its_exact_footprints_not_its_field(city_map):
    """A field that lost a building (a bug, a tampered file) does not fool the check."""
    geoms, kinds, labels = obstacle_geometries(city_map)
    assert len(geoms) == int(city_map.buildings.blocking.sum()) and set(kinds) == {"building"}
    target = geoms[0]
    p = np.array(shapely.get_coordinates(target.point_on_surface())[0])
    route = [p, p + np.array([0.5, 0.5])]
    first_unit = city_map.field[0]
    stripped = dataclasses.replace(
        city_map, field=city_map.field.replace(units=list(city_map.field.units[1:]))
    )
    assert first_unit.geometry.equals(target)
    report = verify_route(route, stripped, check_area=False)
    assert not report.ok and report.violations[0].label == labels[0]


def test_clearance_of_a_city_defaults_to_its_margin(city_map):
    grown = dataclasses.replace(city_map, clearance_m=3.0)
    assert verify_route([(0.0, 0.0), (1.0, 0.0)], grown).clearance_m == 3.0
    assert verify_route([(0.0, 0.0), (1.0, 0.0)], grown, clearance_m=0.5).clearance_m == 0.5


def test_planned_routes_pass_and_a_tampered_decomposition_is_caught():
    field = skyroute.synthetic_city(n_buildings=30, size_m=400, seed=3)
    dec = skyroute.decompose(field, min_cell_m=2.0)
    planner = skyroute.Planner(dec)
    rng = np.random.default_rng(0)
    checked = 0
    while checked < 10:
        a, b = rng.uniform(5, 395, (2, 2))
        if field.risk(a) > 0.3 or field.risk(b) > 0.3:
            continue
        try:
            route = planner.plan(a, b)
        except skyroute.NoRouteError:
            continue
        assert verify_route(route.waypoints, field).ok
        checked += 1
    # the attack of issue 10: zones edited to "safe" make the planner fly straight through
    tampered = dataclasses.replace(dec, zones=np.full(len(dec), dec.safest_zone, dtype=dec.zones.dtype))
    route = skyroute.Planner(tampered, cost="paper").plan((5.0, 5.0), (395.0, 395.0))
    report = verify_route(route.waypoints, field)
    assert not report.ok and all(v.kind == "obstacle" for v in report.violations)


_coord = st.floats(-40, 40, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(
    pts=st.lists(st.tuples(_coord, _coord), min_size=2, max_size=6),
    clearance=st.floats(0, 10, allow_nan=False),
)
def test_verdict_matches_shapely_distance(hall, pts, clearance):
    report = verify_route(pts, hall, clearance_m=clearance, check_area=False)
    w = np.array(pts)
    geom = shapely.LineString(w) if np.ptp(w, axis=0).any() else shapely.Point(w[0])
    d = geom.distance(hall[0].geometry)
    assert report.min_clearance_m == pytest.approx(d, abs=1e-9)
    expected_bad = d <= 0.0 or d < clearance - 1e-6
    assert report.ok is (not expected_bad)


@pytest.fixture(scope="module")
def city_map() -> skyroute.CityMap:
    return skyroute.load_city(skyroute.default_map_path(), altitude_m=20.0, radius_m=300.0)


def test_one_clearance_definition_for_metrics_and_verification(tmp_path):
    """evaluate_route, route_clearance and verify_route measure the same distance to the same
    obstacles; given the field of a map grown by its clearance, the distance is to the grown
    geometry, about the margin less."""
    from skyroute import decompose, evaluate_route, load_city
    from skyroute.demo import delivery_points
    from skyroute.map import default_map_path
    from skyroute.map.repair import clearance_buffer_m
    from skyroute.route.metrics import route_clearance
    from skyroute.route.verify import nearest_obstacle

    city = load_city(default_map_path(), altitude_m=20.0, radius_m=300.0, clearance_m=2.0)
    planner = skyroute.Planner(decompose(city.field, min_cell_m=3.0), field=city.field)
    depot, customers = delivery_points(city, 1, seed=5, min_separation_m=150.0)
    route = planner.plan(depot, customers[0])
    exact = verify_route(route.waypoints, city)
    assert exact.ok
    m = evaluate_route(route.waypoints, city)
    assert m.min_clearance_m == exact.min_clearance_m == route_clearance(route.waypoints, city)
    assert nearest_obstacle(route.waypoints, city) == (exact.min_clearance_m, exact.nearest)
    grown = evaluate_route(route.waypoints, city.field).min_clearance_m
    assert grown == route_clearance(route.waypoints, city.field)
    # footprints are grown by clearance_buffer_m(2) (a little over 2 m: round joins circumscribe)
    assert 2.0 - 1e-6 <= exact.min_clearance_m - grown <= clearance_buffer_m(2.0) + 1e-6
    assert m.peak_risk == evaluate_route(route.waypoints, city.field).peak_risk
    with pytest.raises(InvalidInputError, match="field must be a RiskField or a map"):
        evaluate_route(route.waypoints, object())
