"""Tests of the graph's cost models (skyroute.graph.cost): the objective J and the paper's scale."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from skyroute import InvalidInputError, Planner, RiskField, Unit, decompose
from skyroute.graph.cost import DEFAULT_RISK_WEIGHT, objective_scale
from skyroute.route.smoothing import transition_points


@pytest.fixture(scope="module")
def dec():
    field = RiskField(
        [Unit(shapely.box(20, 20, 30, 45), 20.0), Unit(shapely.Point(70, 60), 30.0)],
        extent=(0.0, 0.0, 100.0, 100.0),
    )
    return decompose(field, min_cell_m=1.0, split_risk=0.01)


def _edges(planner):
    g = planner.graph.tocoo()
    return g.row, g.col, g.data


def test_objective_weights_are_leaf_lengths_times_one_plus_w_r(dec):
    w = 6.0
    planner = Planner(dec, risk_weight=w)
    assert planner.cost == "objective" and planner.risk_weight == w
    np.testing.assert_allclose(planner.scale, 1.0 + w * dec.max_risk)
    np.testing.assert_allclose(objective_scale(dec, risk_weight=w), planner.scale)
    rows, cols, weights = _edges(planner)
    p = np.array(
        [transition_points(dec, np.array([a, b]))[0] for a, b in zip(rows[:500], cols[:500], strict=True)]
    )
    expect = (
        np.hypot(*(dec.centers[rows[:500]] - p).T) * planner.scale[rows[:500]]
        + np.hypot(*(p - dec.centers[cols[:500]]).T) * planner.scale[cols[:500]]
    )
    np.testing.assert_allclose(weights[:500], expect, rtol=1e-12)
    # symmetric, and never below the centre distance (so the Euclidean heuristic is admissible)
    g = planner.graph
    assert abs(g - g.T).max() < 1e-9
    dist = np.hypot(*(dec.centers[rows] - dec.centers[cols]).T)
    assert (weights >= dist * (1 - 1e-12)).all()


def test_the_default_risk_weight_is_documented_value(dec):
    assert Planner(dec).risk_weight == DEFAULT_RISK_WEIGHT


def test_zero_risk_weight_is_the_plain_length(dec):
    planner = Planner(dec, risk_weight=0.0)
    np.testing.assert_allclose(planner.scale, 1.0)
    route = planner.plan((5.0, 5.0), (95.0, 5.0), smooth=False)
    # the leaf path's cost is its length through the shared-edge midpoints, from the start
    # leaf's centre to the goal leaf's: at least their distance, and equal to the walked length
    c = dec.centers[route.cells]
    assert route.cost >= float(np.hypot(*(c[-1] - c[0]))) - 1e-9
    mids = transition_points(dec, route.cells)
    hops = np.vstack([c[:1], np.column_stack([mids, c[1:]]).reshape(-1, 2)])
    assert route.cost == pytest.approx(float(np.hypot(*np.diff(hops, axis=0).T).sum()), rel=1e-12)


def test_a_larger_risk_weight_gives_a_safer_route(dec):
    from skyroute import evaluate_route

    field = RiskField([Unit(shapely.Point(50, 50), 60.0)], extent=(0.0, 0.0, 100.0, 100.0))
    d = decompose(field, min_cell_m=1.0, split_risk=0.01)
    risks = []
    for w in (0.0, 5.0, 50.0):
        route = Planner(d, risk_weight=w).plan((5.0, 52.0), (95.0, 48.0))
        risks.append(evaluate_route(route.waypoints, field).cumulative_risk)
    assert risks[0] > risks[1] > risks[2]


def test_paper_cost_keeps_the_zone_scale(dec):
    planner = Planner(dec, cost="paper")
    rows, cols, w = _edges(planner)
    dist = np.hypot(*(dec.centers[rows] - dec.centers[cols]).T)
    np.testing.assert_allclose(w, (1.0 + 2.0 * dec.upper_risk[cols]) * dist, rtol=1e-12)


@pytest.mark.parametrize("weight", [-1.0, math.nan, math.inf, True, "6"])
def test_a_bad_risk_weight_is_rejected(dec, weight):
    with pytest.raises(InvalidInputError, match="risk_weight"):
        Planner(dec, risk_weight=weight)


def test_an_unknown_cost_name_is_rejected(dec):
    with pytest.raises(InvalidInputError, match="cost"):
        Planner(dec, cost="fastest")
