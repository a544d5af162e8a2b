"""Tests of skyroute.route.metrics: the Route value object, evaluate_route and route_collides."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from skyroute import InvalidInputError, RiskField, Route, Unit, evaluate_route, route_collides

BUILDING = shapely.box(0.0, 0.0, 10.0, 10.0)


def _field(a: float) -> RiskField:
    return RiskField([Unit(BUILDING, a)])


# -- evaluate_route: analytic cases ----------------------------------------------------


@pytest.mark.parametrize(("a", "d"), [(20.0, 2.5), (20.0, 5.0), (4.0, 1.0), (80.0, 3.75)])
def test_a_path_along_a_facade(a, d):
    field = _field(a)
    r0 = math.exp(-(d**2) / a)
    # the middle part, straight along the top facade at distance d: constant risk
    mid = evaluate_route([(2.0, 10.0 + d), (8.0, 10.0 + d)], field)
    assert mid.peak_risk == pytest.approx(r0, rel=1e-12)
    assert mid.cumulative_risk == pytest.approx(6.0 * r0, rel=1e-12)
    assert mid.length_m == 6.0
    assert mid.min_clearance_m == pytest.approx(d, rel=1e-12)
    # the whole facade plus 5 m beyond each corner, where the corner is the closest point:
    # int_0^5 exp(-(t^2 + d^2) / a) dt = exp(-d^2/a) sqrt(pi a) / 2 erf(5 / sqrt a), twice
    full = evaluate_route([(-5.0, 10.0 + d), (15.0, 10.0 + d)], field)
    ends = math.sqrt(math.pi * a) * math.erf(5.0 / math.sqrt(a))
    assert full.cumulative_risk == pytest.approx(r0 * (10.0 + ends), rel=1e-3)
    assert full.peak_risk == pytest.approx(r0, rel=1e-12)
    assert full.length_m == 20.0
    assert full.min_clearance_m == pytest.approx(d, rel=1e-12)
    # a finer step converges on the analytic value
    fine = evaluate_route([(-5.0, 10.0 + d), (15.0, 10.0 + d)], field, step_m=0.01)
    assert fine.cumulative_risk == pytest.approx(r0 * (10.0 + ends), rel=1e-6)


def test_a_polyline_around_a_corner():
    a, d = 20.0, 3.0
    field = _field(a)
    path = [(2.0, 10.0 + d), (10.0 + d, 10.0 + d), (10.0 + d, 2.0)]
    m = evaluate_route(path, field, step_m=0.05)
    assert m.length_m == pytest.approx(2 * (8.0 + d))
    assert m.min_clearance_m == pytest.approx(d)
    r0 = math.exp(-(d**2) / a)
    # straight parts at distance d over [2, 10] on each side; the corner square part at
    # distance sqrt(d^2 + t^2): int_0^d exp(-(d^2 + t^2)/a) dt = r0 sqrt(pi a)/2 erf(d/sqrt a)
    expected = r0 * (2 * 8.0 + math.sqrt(math.pi * a) * math.erf(d / math.sqrt(a)))
    assert m.cumulative_risk == pytest.approx(expected, rel=1e-4)
    assert m.peak_risk == pytest.approx(r0, rel=1e-12)


def test_metrics_of_a_path_through_the_building_and_of_a_point():
    field = _field(20.0)
    m = evaluate_route([(-5.0, 5.0), (15.0, 5.0)], field)
    assert m.peak_risk == 1.0 and m.min_clearance_m == 0.0
    one = evaluate_route([(13.0, 5.0)], field)
    assert one.length_m == 0.0 and one.cumulative_risk == 0.0
    assert one.peak_risk == pytest.approx(math.exp(-9.0 / 20.0))
    assert one.min_clearance_m == pytest.approx(3.0)
    same = evaluate_route([(13.0, 5.0), (13.0, 5.0)], field)
    assert same.length_m == 0.0 and same.peak_risk == pytest.approx(one.peak_risk)


@pytest.mark.parametrize("step", [0.0, -1.0, math.nan, math.inf, "1"])
def test_evaluate_route_rejects_a_bad_step(step):
    with pytest.raises(InvalidInputError, match="step_m"):
        evaluate_route([(0, 20), (10, 20)], _field(20.0), step_m=step)


@pytest.mark.parametrize("bad", [[], [[1.0]], [[1, 2, 3]], [[0, 0], [math.nan, 1]], "path"])
def test_bad_waypoints_are_rejected(bad):
    with pytest.raises(InvalidInputError, match="waypoints"):
        evaluate_route(bad, _field(20.0))
    with pytest.raises(InvalidInputError, match="waypoints"):
        route_collides(bad, _field(20.0))


# -- route_collides ------------------------------------------------------------------


@pytest.fixture(scope="module")
def mixed_field() -> RiskField:
    ring = shapely.Polygon([(50, 0), (70, 0), (70, 20), (50, 20)], [[(55, 5), (65, 5), (65, 15), (55, 15)]])
    return RiskField(
        [
            Unit(BUILDING, 20.0),
            Unit(shapely.LineString([(20.0, 0.0), (20.0, 10.0)]), 20.0),
            Unit(shapely.Point(30.0, 30.0), 20.0),
            Unit(ring, 20.0),
            Unit(shapely.MultiPolygon([shapely.box(80, 0, 82, 2), shapely.box(85, 0, 87, 2)]), 9.0),
        ]
    )


@pytest.mark.parametrize(
    ("path", "hit"),
    [
        # polygon: along the top facade, ending on an edge, through a corner only
        ([(-5.0, 10.0), (15.0, 10.0)], True),
        ([(5.0, 20.0), (5.0, 10.0)], True),
        ([(12.0, 8.0), (8.0, 12.0)], True),
        ([(5.0, 5.0), (5.0, 6.0)], True),  # entirely inside
        ([(-5.0, 10.0 + 1e-6), (15.0, 10.0 + 1e-6)], False),
        ([(5.0, 20.0), (5.0, 10.0 + 1e-6)], False),
        ([(12.0, 8.0 + 1e-6), (8.0 + 1e-6, 12.0)], False),
        # line unit: crossing it, ending on it, touching an end, passing beside it
        ([(15.0, 5.0), (25.0, 5.0)], True),
        ([(15.0, 5.0), (20.0, 5.0)], True),
        ([(20.0, 12.0), (20.0, 10.0)], True),
        ([(20.0 - 1e-6, -5.0), (20.0 - 1e-6, 15.0)], False),
        ([(15.0, 10.0 + 1e-6), (25.0, 10.0 + 1e-6)], False),
        # point unit: through it, ending at it, beside it
        ([(25.0, 25.0), (35.0, 35.0)], True),
        ([(25.0, 30.0), (30.0, 30.0)], True),
        ([(25.0, 30.0 + 1e-6), (35.0, 30.0 + 1e-6)], False),
        ([(30.0 + 1e-6, 25.0), (30.0 + 1e-6, 35.0)], False),
        # a courtyard: inside the hole is free, touching its wall is not
        ([(57.0, 7.0), (63.0, 13.0)], False),
        ([(57.0, 7.0), (65.0, 7.0)], True),
        ([(60.0, 10.0), (60.0, 30.0)], True),
        # multipolygon: between its parts is free
        ([(83.0, -1.0), (84.0, 3.0)], False),
        ([(83.0, 1.0), (86.0, 1.0)], True),
        # a multi-segment path whose second leg touches the building
        ([(-5.0, 20.0), (-5.0, 12.0), (0.0, 10.0)], True),
        ([(-5.0, 20.0), (-5.0, 12.0), (-1e-6, 10.0)], False),
    ],
)
def test_route_collides(mixed_field, path, hit):
    assert route_collides(path, mixed_field) is hit
    assert route_collides(np.array(path)[::-1], mixed_field) is hit


def test_route_collides_with_a_single_point(mixed_field):
    assert route_collides([(5.0, 10.0)], mixed_field) is True
    assert route_collides([(30.0, 30.0)], mixed_field) is True
    assert route_collides([(40.0, 40.0)], mixed_field) is False


# -- Route ---------------------------------------------------------------------------


def _route(**kw):
    base = dict(
        waypoints=np.array([[0.0, 0.0], [3.0, 4.0]]),
        length_m=5.0,
        cost=7.0,
        cells=np.array([1, 2]),
        smoothed=True,
    )
    base.update(kw)
    return Route(**base)


def test_route_is_frozen_and_read_only():
    w = np.array([[0.0, 0.0], [3.0, 4.0]])
    r = _route(waypoints=w, search_s=0.25, smooth_s=0.5)
    assert r.time_s == 0.75
    with pytest.raises(ValueError, match="read-only"):
        r.waypoints[0, 0] = 1.0
    with pytest.raises(AttributeError):
        r.cost = 1.0  # type: ignore[misc]
    w[0, 0] = 9.0  # the caller's array is not the route's
    assert r.waypoints[0, 0] == 0.0


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"waypoints": np.array([[0.0, 0.0]])}, "at least 2"),
        ({"waypoints": np.zeros((2, 3))}, "shape"),
        ({"waypoints": [[0, 0], [math.inf, 0]]}, "finite"),
        ({"length_m": -1.0}, "length_m"),
        ({"length_m": math.nan}, "length_m"),
    ],
)
def test_route_validates(kw, match):
    with pytest.raises(InvalidInputError, match=match):
        _route(**kw)


# -- cumulative risk: accuracy of the integral -----------------------------------------


def test_cumulative_risk_of_the_authors_case_is_sqrt_pi_erf_1() -> None:
    field = RiskField([Unit(shapely.Point(50.0, 50.0), 1.0)])
    m = evaluate_route([(49.0, 50.0), (51.0, 50.0)], field)
    exact = math.sqrt(math.pi) * math.erf(1.0)  # 1.49364...
    assert m.cumulative_risk == pytest.approx(exact, rel=1e-6)
    assert round(m.cumulative_risk, 5) == 1.49365 or round(m.cumulative_risk, 5) == 1.49364


@pytest.mark.parametrize("step_m", [0.25, 1.0, 10.0])
def test_cumulative_risk_does_not_depend_on_the_peak_sampling_step(step_m: float) -> None:
    a = 7.0
    field = RiskField([Unit(shapely.Point(0.0, 0.0), a)], tolerance=0.0)
    # passes the point at 1.5 m: integral exp(-(s^2 + 1.5^2) / a) ds over s in [-20, 35]
    m = evaluate_route([(-20.0, 1.5), (35.0, 1.5)], field, step_m=step_m)
    exact = (
        math.exp(-2.25 / a)
        * math.sqrt(math.pi * a)
        / 2
        * (math.erf(35 / math.sqrt(a)) + math.erf(20 / math.sqrt(a)))
    )
    assert m.cumulative_risk == pytest.approx(exact, rel=1e-6)


def test_cumulative_risk_across_a_building_with_a_plateau_and_corners() -> None:
    a = 20.0
    field = RiskField([Unit(shapely.box(0.0, 0.0, 10.0, 10.0), a)], tolerance=0.0)
    # straight through the middle: 10 m at risk 1 plus two Gaussian shoulders of 40 m
    m = evaluate_route([(-40.0, 5.0), (50.0, 5.0)], field)
    shoulder = math.sqrt(math.pi * a) / 2 * math.erf(40 / math.sqrt(a))
    assert m.cumulative_risk == pytest.approx(10.0 + 2 * shoulder, rel=1e-6)
    # a bent route past two corners (the field has kinks there): against a very fine trapezoid
    path = [(-30.0, -8.0), (12.0, -3.0), (14.0, 14.0), (-6.0, 25.0)]
    fine = _trapezoid(field, path, step_m=0.0005)
    assert evaluate_route(path, field).cumulative_risk == pytest.approx(fine, rel=2e-6)


def test_cumulative_risk_is_accurate_on_a_mixed_field_and_many_segments() -> None:
    units = [
        Unit(shapely.Point(5.0, 5.0), [[9.0, 2.0], [2.0, 3.0]]),
        Unit(shapely.LineString([(20, 0), (25, 12), (18, 20)]), 4.0),
        Unit.ellipse((40.0, 10.0), [[6.0, 1.0], [0.0, 2.0]], 5.0),
        Unit(shapely.Polygon([(50, 0), (60, 2), (58, 12), (51, 9)]), [[12.0, -3.0], [-3.0, 6.0]]),
    ]
    field = RiskField(units, tolerance=0.0)
    rng = np.random.default_rng(5)
    path = np.column_stack([np.linspace(-5.0, 70.0, 23), rng.uniform(-4.0, 24.0, 23)])
    fine = _trapezoid(field, path, step_m=0.0005)
    assert evaluate_route(path, field).cumulative_risk == pytest.approx(fine, rel=1e-5)


def test_peak_risk_is_never_below_the_uniform_samples() -> None:
    field = RiskField([Unit(shapely.Point(0.0, 0.3), 0.5)])
    m = evaluate_route([(-10.0, 0.0), (10.0, 0.0)], field, step_m=0.25)
    assert m.peak_risk >= math.exp(-0.09 / 0.5) * (1 - 1e-3)
    assert m.peak_risk <= math.exp(-0.09 / 0.5) + 1e-15


def _trapezoid(field: RiskField, path, *, step_m: float) -> float:
    w = np.asarray(path, dtype=float)
    total = 0.0
    for p, q in zip(w[:-1], w[1:], strict=True):
        n = max(1, math.ceil(float(np.hypot(*(q - p))) / step_m))
        pts = p + np.linspace(0.0, 1.0, n + 1)[:, None] * (q - p)
        r = np.asarray(field.risk(pts))
        total += float(np.sum(0.5 * (r[:-1] + r[1:]))) * float(np.hypot(*(q - p))) / n
    return total


def test_length_above_each_zone_bound_matches_the_analytic_chord():
    # a point unit with A = a I: R > b within radius sqrt(a ln(1/b)); a line at offset d
    # crosses that disc along a chord of length 2 sqrt(a ln(1/b) - d^2)
    a, d = 20.0, 3.0
    field = RiskField([Unit(shapely.Point(0.0, 0.0), a)])
    m = evaluate_route([(-30.0, d), (30.0, d)], field, step_m=0.05)
    assert m.zone_bounds == (0.8, 0.6, 0.4, 0.2)
    for b, got in zip(m.zone_bounds, m.length_above_m, strict=True):
        expect = 2.0 * math.sqrt(max(0.0, a * math.log(1.0 / b) - d * d))
        assert got == pytest.approx(expect, abs=2e-3)
        assert m.length_above(b) == got
    with pytest.raises(InvalidInputError, match="zone bounds"):
        m.length_above(0.5)
    custom = evaluate_route([(-30.0, d), (30.0, d)], field, zone_bounds=(0.1,))
    assert custom.length_above_m[0] == pytest.approx(2.0 * math.sqrt(a * math.log(10.0) - d * d), abs=0.05)


def test_clearance_is_the_distance_to_the_nearest_footprint():
    from skyroute.route.metrics import route_clearance

    field = RiskField([Unit(shapely.box(0, 0, 10, 10), 20.0), Unit(shapely.box(30, 0, 40, 10), 20.0)])
    w = [(15.0, -5.0), (15.0, 20.0)]
    assert route_clearance(w, field) == pytest.approx(5.0)
    assert evaluate_route(w, field).min_clearance_m == pytest.approx(5.0)
    assert route_clearance([(5.0, -5.0), (5.0, 20.0)], field) == 0.0  # crosses a building
