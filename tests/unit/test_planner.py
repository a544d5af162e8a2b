"""Tests of the Planner (skyroute.route.planner): endpoints, snapping, routes, batches, via points."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from helpers_bounds import densify, free_leaves, free_points, zone_at
from skyroute import (
    InvalidInputError,
    NoRouteError,
    Planner,
    RiskField,
    Route,
    SkyrouteError,
    Unit,
    decompose,
    evaluate_route,
    route_collides,
)
from skyroute.graph.cost import DEFAULT_RISK_WEIGHT, heuristic_scale
from skyroute.route.smoothing import segment_allowed

# -- Planner.plan --------------------------------------------------------------------


def test_routes_start_and_end_exactly_and_never_collide(planner, town):
    dec = planner.decomposition
    rng = np.random.default_rng(5)
    pts = free_points(dec, rng, 60)
    for start, goal in zip(pts[:30], pts[30:], strict=True):
        for smooth in (True, False):
            route = planner.plan(start, goal, smooth=smooth)
            assert isinstance(route, Route) and route.smoothed == smooth
            assert np.array_equal(route.waypoints[0], start)
            assert np.array_equal(route.waypoints[-1], goal)
            assert np.array_equal(route.start, start) and np.array_equal(route.goal, goal)
            assert route.snapped_m == (0.0, 0.0)
            assert not route_collides(route.waypoints, town)
            seg = np.hypot(*np.diff(route.waypoints, axis=0).T)
            assert route.length_m == pytest.approx(seg.sum(), rel=1e-12)
            assert route.length_m >= np.hypot(*(goal - start)) - 1e-9


def test_unsmoothed_legs_lie_in_their_leaves(planner):
    dec = planner.decomposition
    rng = np.random.default_rng(6)
    pts = free_points(dec, rng, 40)
    for start, goal in zip(pts[:20], pts[20:], strict=True):
        route = planner.plan(start, goal, smooth=False)
        assert len(route.waypoints) == len(route.cells) + 1
        lo = dec.centers[route.cells] - 0.5 * dec.sizes[route.cells][:, None]
        hi = dec.centers[route.cells] + 0.5 * dec.sizes[route.cells][:, None]
        tol = 1e-9 * dec.root_size
        for end in (route.waypoints[:-1], route.waypoints[1:]):  # a leg's two ends
            assert ((end >= lo - tol) & (end <= hi + tol)).all()


def test_smoothing_never_raises_the_peak_zone(planner, town):
    dec = planner.decomposition
    rng = np.random.default_rng(7)
    pts = free_points(dec, rng, 60)
    bounds = (1.0, 1.0, *dec.zone_bounds)
    for start, goal in zip(pts[:30], pts[30:], strict=True):
        route = planner.plan(start, goal)
        raw = planner.plan(start, goal, smooth=False)
        assert np.array_equal(route.cells, raw.cells)
        peak_zone = int(dec.zones[route.cells].min())
        for a, b in zip(route.waypoints[:-1], route.waypoints[1:], strict=True):
            assert segment_allowed(dec, a, b, peak_zone)
        assert zone_at(dec, densify(route.waypoints, 0.1)).min() >= peak_zone
        assert route.length_m <= raw.length_m + 1e-9
        # exact bound: the peak risk stays inside the peak zone's range
        peak = evaluate_route(route.waypoints, town, step_m=0.2).peak_risk
        assert peak <= bounds[peak_zone] + 1e-12


def test_same_leaf_gives_a_straight_two_point_route(planner):
    dec = planner.decomposition
    xmin, ymin, xmax, ymax = dec.extent
    c, h = dec.centers, 0.5 * dec.sizes
    within = (c[:, 0] - h >= xmin) & (c[:, 0] + h <= xmax) & (c[:, 1] - h >= ymin)
    within &= c[:, 1] + h <= ymax
    big = int(np.argmax(np.where((dec.zones > 0) & within, dec.sizes, 0)))
    assert dec.sizes[big] > 4 * dec.sizes.min()
    c, h = dec.centers[big], 0.4 * dec.sizes[big]
    start, goal = c - h, c + np.array([h, -h])
    for smooth in (True, False):
        route = planner.plan(start, goal, smooth=smooth)
        assert route.waypoints.tolist() == [start.tolist(), goal.tolist()]
        assert route.cells.tolist() == [big]
        assert route.length_m == pytest.approx(2 * h)
        assert route.cost == pytest.approx(planner.scale[big] * 2 * h)
    route = planner.plan(start, start)
    assert route.length_m == 0.0 and len(route.waypoints) == 2


@pytest.mark.parametrize(
    "bad",
    [(-1e4, 50.0), (50.0, 1e6), (math.nan, 1.0), (1.0, math.inf), (1.0,), "here", None, (1, 2, 3)],
)
def test_bad_or_outside_endpoints_are_rejected(planner, bad):
    inside = planner.decomposition.centers[free_leaves(planner.decomposition)[0]]
    with pytest.raises(InvalidInputError, match="start"):
        planner.plan(bad, inside)
    with pytest.raises(InvalidInputError, match="goal"):
        planner.plan(inside, bad)


def test_outside_the_extent_but_inside_the_root_square_is_rejected(courtyard):
    dec = decompose(courtyard, min_cell_m=2.0, extent=(0.0, 0.0, 100.0, 60.0))
    assert dec.origin[1] < 0.0  # the root square is larger than the extent
    p = Planner(dec)
    assert dec.locate((5.0, 80.0)) >= 0
    with pytest.raises(InvalidInputError, match="outside the decomposition's extent"):
        p.plan((5.0, 5.0), (5.0, 80.0))


def test_endpoint_in_an_obstacle_cell(courtyard):
    p = Planner(decompose(courtyard, min_cell_m=1.0))
    inside = (85.0, 15.0)  # in the block
    with pytest.raises(InvalidInputError, match="obstacle"):
        p.plan(inside, (5.0, 5.0))
    with pytest.raises(InvalidInputError, match="obstacle"):
        p.plan((5.0, 5.0), inside)
    with pytest.raises(InvalidInputError, match="snap_m"):
        p.plan(inside, (5.0, 5.0), snap_m=1.0)  # the nearest free cell is ~5 m away
    route = p.plan(inside, (5.0, 5.0), snap_m=8.0)
    moved = route.snapped_m[0]
    assert 0.0 < moved <= 8.0 and route.snapped_m[1] == 0.0
    assert np.hypot(*(route.start - np.array(inside))) == pytest.approx(moved)
    assert np.array_equal(route.waypoints[0], route.start)
    assert p.decomposition.zones[p.decomposition.locate(route.start)] > 0
    # the snapped point is (about) the nearest free point: 5 m from the block, plus a leaf
    assert moved < 5.0 + 1.0 + 1e-6
    assert not route_collides(route.waypoints, courtyard)
    back = p.plan((5.0, 5.0), inside, snap_m=8.0)
    assert back.snapped_m[0] == 0.0 and back.snapped_m[1] == pytest.approx(moved)
    assert np.array_equal(back.waypoints[-1], back.goal)


def test_no_route_into_a_closed_courtyard(courtyard):
    p = Planner(decompose(courtyard, min_cell_m=1.0))
    dec = p.decomposition
    goal = (50.0, 50.0)
    assert dec.zones[dec.locate(goal)] > 0
    with pytest.raises(NoRouteError, match="no route") as info:
        p.plan((5.0, 5.0), goal)
    assert isinstance(info.value, SkyrouteError)
    with pytest.raises(NoRouteError):
        p.plan(goal, (95.0, 95.0))
    # inside the courtyard itself, routes exist
    route = p.plan((45.0, 45.0), (55.0, 56.0))
    assert not route_collides(route.waypoints, courtyard)


def test_plan_many_equals_repeated_plan(planner):
    dec = planner.decomposition
    rng = np.random.default_rng(8)
    pts = free_points(dec, rng, 20)
    pairs = list(zip(pts[:10], pts[10:], strict=True))
    many = planner.plan_many(pairs)
    assert len(many) == len(pairs)
    for (s, g), r in zip(pairs, many, strict=True):
        one = planner.plan(s, g)
        assert np.array_equal(r.waypoints, one.waypoints)
        assert np.array_equal(r.cells, one.cells)
        assert r.cost == one.cost
    raw = planner.plan_many(pairs[:3], smooth=False)
    assert all(not r.smoothed for r in raw)


def test_plan_many_returns_or_raises_errors(courtyard):
    p = Planner(decompose(courtyard, min_cell_m=1.0))
    pairs = [((5.0, 5.0), (95.0, 95.0)), ((5.0, 5.0), (500.0, 5.0)), ((5.0, 5.0), (50.0, 50.0))]
    out = p.plan_many(pairs, errors="return")
    assert isinstance(out[0], Route)
    assert isinstance(out[1], InvalidInputError) and "goal" in str(out[1])
    assert isinstance(out[2], NoRouteError)
    with pytest.raises(InvalidInputError):
        p.plan_many(pairs)
    with pytest.raises(InvalidInputError, match="errors"):
        p.plan_many(pairs, errors="ignore")
    assert p.plan_many([]) == []


def test_plan_via(planner, town):
    dec = planner.decomposition
    pts = free_points(dec, np.random.default_rng(9), 4)
    route = planner.plan_via(pts)
    assert np.array_equal(route.waypoints[0], pts[0])
    assert np.array_equal(route.waypoints[-1], pts[-1])
    for p in pts[1:-1]:  # every via point is a waypoint
        assert (np.abs(route.waypoints - p).max(axis=1) == 0).any()
    legs = [planner.plan(a, b) for a, b in zip(pts[:-1], pts[1:], strict=True)]
    assert route.cost == pytest.approx(sum(leg.cost for leg in legs))
    assert route.length_m == pytest.approx(sum(leg.length_m for leg in legs))
    assert not route_collides(route.waypoints, town)
    with pytest.raises(InvalidInputError, match="at least 2"):
        planner.plan_via(pts[:1])


def test_snapped_endpoint_stays_inside_the_extent():

    from skyroute import Planner, decompose

    # a building on the extent's top edge; the root square reaches 15 m above the extent, where
    # the nearest free cell to the goal lies
    field = RiskField([Unit(shapely.box(40, 55, 60, 70), 4.0)], extent=(0.0, 0.0, 100.0, 70.0))
    dec = decompose(field, min_cell_m=1.0)
    assert dec.origin[1] + dec.root_size > 80.0
    route = Planner(dec).plan((5.0, 5.0), (50.0, 69.5), snap_m=30.0)
    x, y = route.goal
    assert 0.0 <= x <= 100.0 and 0.0 <= y <= 70.0
    assert route.snapped_m[1] > 0


# -- construction ---------------------------------------------------------------------


def test_planner_validates_its_arguments(town):
    with pytest.raises(InvalidInputError, match="must be a Decomposition"):
        Planner(town)  # type: ignore[arg-type]
    dec = decompose(town, min_cell_m=8.0)
    with pytest.raises(InvalidInputError, match="risk must be"):
        Planner(dec, risk="max")  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="cost"):
        Planner(dec, cost=lambda r: 0.5 * np.ones_like(r))


def test_scale_and_edge_weights_follow_the_cost_model(planner):
    dec = planner.decomposition
    free = dec.zones > 0
    assert (planner.scale[free] >= 1.0).all()
    # the default cost is the objective: 1 + w * the leaf's continuous bound; the paper's is the zone scale
    np.testing.assert_allclose(planner.scale, 1.0 + DEFAULT_RISK_WEIGHT * dec.max_risk)
    np.testing.assert_allclose(Planner(dec, cost="paper").scale, 1.0 + 2.0 * dec.upper_risk)
    # every edge weighs at least the heuristic factor times its centre distance (admissible A*)
    adj = planner.adjacency
    rows = np.repeat(np.arange(len(dec)), np.diff(adj.indptr))
    dist = np.hypot(*(dec.centers[rows] - dec.centers[adj.indices]).T)
    h = heuristic_scale(dec, planner.scale)
    assert h == pytest.approx(float(planner.scale[free].min()))
    assert (planner.graph.data >= h * dist - 1e-9).all()
    assert repr(planner).startswith(f"Planner({len(dec)} leaves")


def test_planner_takes_a_given_adjacency_and_checks_it():
    from skyroute import synthetic_city
    from skyroute.graph import adjacency

    dec = decompose(synthetic_city(size_m=300.0, n_buildings=10, seed=2), min_cell_m=4.0)
    adj = adjacency(dec)
    given = Planner(dec, adjacency=adj)
    assert given.adjacency is adj
    a, b = (5.0, 5.0), (290.0, 290.0)
    assert np.array_equal(given.plan(a, b).waypoints, Planner(dec).plan(a, b).waypoints)
    other = decompose(synthetic_city(size_m=300.0, n_buildings=10, seed=2), min_cell_m=8.0)
    with pytest.raises(InvalidInputError, match="adjacency"):
        Planner(other, adjacency=adj)
