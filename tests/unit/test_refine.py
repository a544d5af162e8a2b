"""Tests of continuous route refinement (skyroute.route.refine)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from skyroute import Planner, RiskField, Unit, decompose, evaluate_route, route_collides, synthetic_city
from skyroute.route.refine import RefineOptions, refine_path, risk_gradient, route_objective
from skyroute.route.smoothing import segments_free


def _pillar_scene():
    # a pillar next to the straight line from start to goal: the planner's leaf path passes
    # it on the side the coarse leaves allow, refinement pushes the route away from it
    field = RiskField([Unit(shapely.box(45.0, 48.0, 55.0, 58.0), 20.0)], extent=(0.0, 0.0, 100.0, 100.0))
    dec = decompose(field, min_cell_m=1.0, split_risk=0.01)
    return field, dec


def test_the_fallback_gradient_matches_the_analytic_one_of_a_point_unit():
    a = 30.0
    field = RiskField([Unit(shapely.Point(0.0, 0.0), a)])
    xy = np.array([[3.0, 4.0], [-2.0, 1.5], [7.0, -6.0]])
    r = np.asarray(field.risk(xy))
    expected = -2.0 * xy / a * r[:, None]  # grad exp(-|x|^2 / a)
    np.testing.assert_allclose(risk_gradient(field, xy), expected, rtol=1e-5, atol=1e-10)


def test_refinement_lowers_j_and_cumulative_risk_and_keeps_the_route_free():
    field, dec = _pillar_scene()
    planner = Planner(dec, risk_weight=6.0)
    route = planner.plan((5.0, 50.0), (95.0, 52.0))
    out = refine_path(dec, route.waypoints, field, risk_weight=6.0)
    j_in = route_objective(route.waypoints, field, risk_weight=6.0)
    j_out = route_objective(out, field, risk_weight=6.0)
    assert j_out < j_in
    assert evaluate_route(out, field).cumulative_risk < evaluate_route(route.waypoints, field).cumulative_risk
    assert np.array_equal(out[0], route.waypoints[0]) and np.array_equal(out[-1], route.waypoints[-1])
    assert segments_free(dec, out).all()
    assert not route_collides(out, field)


def test_the_planner_refines_when_given_the_field():
    field, dec = _pillar_scene()
    plain = Planner(dec, risk_weight=6.0).plan((5.0, 50.0), (95.0, 52.0))
    refined_planner = Planner(dec, risk_weight=6.0, field=field)
    assert refined_planner.refine
    refined = refined_planner.plan((5.0, 50.0), (95.0, 52.0))
    assert refined.refined and not plain.refined
    j = lambda w: route_objective(w, field, risk_weight=6.0)  # noqa: E731
    assert j(refined.waypoints) < j(plain.waypoints)
    assert (
        Planner(dec, risk_weight=6.0, field=field, refine=False).plan((5.0, 50.0), (95.0, 52.0)).refined
        is False
    )


def test_a_route_through_open_air_is_left_alone():
    field, dec = _pillar_scene()
    w = np.array([[2.0, 2.0], [98.0, 3.0]])  # far from the pillar: risk ~ 0 all along
    out = refine_path(dec, w, field, risk_weight=6.0)
    np.testing.assert_array_equal(out, w)


def test_refinement_with_zero_iterations_returns_the_input():
    field, dec = _pillar_scene()
    route = Planner(dec).plan((5.0, 50.0), (95.0, 52.0))
    out = refine_path(dec, route.waypoints, field, risk_weight=6.0, options=RefineOptions(iterations=0))
    np.testing.assert_array_equal(out, route.waypoints)


def test_a_custom_gradient_is_used():
    field, dec = _pillar_scene()
    route = Planner(dec).plan((5.0, 50.0), (95.0, 52.0))
    calls = []

    def grad(f, xy):
        calls.append(len(xy))
        return risk_gradient(f, xy)

    refine_path(dec, route.waypoints, field, risk_weight=6.0, gradient=grad)
    assert calls


def test_refinement_on_a_synthetic_city_never_collides():
    field = synthetic_city(size_m=400.0, n_buildings=25, seed=4)
    dec = decompose(field, min_cell_m=2.0)
    planner = Planner(dec, field=field)
    rng = np.random.default_rng(1)
    pts = rng.uniform(10, 390, (40, 2))
    pts = pts[np.asarray(field.risk(pts)) < 0.2][:12]
    for a, b in zip(pts[0::2], pts[1::2], strict=False):
        route = planner.plan(a, b)
        assert not route_collides(route.waypoints, field)
        assert segments_free(dec, route.waypoints).all()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"iterations": -1}, "iterations"),
        ({"iterations": 1.5}, "iterations"),
        ({"sample_m": 0.0}, "sample_m"),
        ({"sample_m": math.nan}, "sample_m"),
        ({"insert_m": -1.0}, "insert_m"),
        ({"insert_risk": 0.0}, "insert_risk"),
    ],
)
def test_bad_options_are_rejected(kwargs, match):
    from skyroute import InvalidInputError

    with pytest.raises(InvalidInputError, match=match):
        RefineOptions(**kwargs)
