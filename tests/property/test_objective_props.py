"""Property tests of the route objective J (issue 11): smoothing never increases J nor raises
the peak zone; A* on the objective's weights equals Dijkstra; refinement never increases J and
keeps the route in free leaves."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import dijkstra

from helpers_bounds import EXTENT, free_points, random_fields
from skyroute import NoRouteError, Planner, decompose, route_collides
from skyroute.route.refine import RefineOptions, refine_path, route_objective
from skyroute.route.smoothing import path_cost, segment_allowed, segments_free, smooth_path

SETTINGS = settings(
    max_examples=20,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def _raw(dec, planner, start, goal):
    route = planner.plan(start, goal, smooth=False)
    return route.waypoints, route.cells


@SETTINGS
@given(
    field=random_fields(),
    min_cell=st.sampled_from([1.0, 2.0]),
    split=st.sampled_from([None, 0.05, 0.01]),
    weight=st.sampled_from([0.0, 1.0, 6.0, 50.0]),
    seed=st.integers(0, 2**16),
)
def test_smoothing_never_increases_j_nor_raises_the_peak_zone(field, min_cell, split, weight, seed):
    dec = decompose(field, extent=EXTENT, min_cell_m=min_cell, split_risk=split)
    planner = Planner(dec, risk_weight=weight)
    rng = np.random.default_rng(seed)
    pts = free_points(dec, rng, 8)
    for start, goal in zip(pts[:4], pts[4:], strict=True):
        s_leaf, g_leaf = int(dec.locate(start)), int(dec.locate(goal))
        try:
            raw, cells = _raw(dec, planner, start, goal)
        except NoRouteError:
            continue
        # A* on the objective's edge weights equals Dijkstra
        if s_leaf != g_leaf:
            ref = dijkstra(planner.graph, indices=s_leaf)[g_leaf]
            assert planner.plan(start, goal, smooth=False).cost == pytest.approx(ref, rel=1e-9)
        smooth = smooth_path(dec, raw, cells, scale=planner.scale)
        j_raw = path_cost(dec, raw, planner.scale)
        j_smooth = path_cost(dec, smooth, planner.scale)
        assert np.isfinite(j_raw)
        assert j_smooth <= j_raw * (1 + 1e-9) + 1e-9
        peak_zone = int(dec.zones[cells].min())
        for a, b in zip(smooth[:-1], smooth[1:], strict=True):
            assert segment_allowed(dec, a, b, peak_zone)
        assert np.array_equal(smooth[0], start) and np.array_equal(smooth[-1], goal)
        assert not route_collides(smooth, field)


@SETTINGS
@given(
    field=random_fields(isotropic=True),
    weight=st.sampled_from([1.0, 6.0, 30.0]),
    seed=st.integers(0, 2**16),
)
def test_refinement_never_increases_j_and_stays_in_free_leaves(field, weight, seed):
    dec = decompose(field, extent=EXTENT, min_cell_m=1.0, split_risk=0.01)
    planner = Planner(dec, risk_weight=weight)
    rng = np.random.default_rng(seed)
    pts = free_points(dec, rng, 6)
    opts = RefineOptions(iterations=6, sample_m=0.5)
    for start, goal in zip(pts[:3], pts[3:], strict=True):
        try:
            route = planner.plan(start, goal)
        except NoRouteError:
            continue
        out = refine_path(dec, route.waypoints, field, risk_weight=weight, options=opts)
        j_in = route_objective(route.waypoints, field, risk_weight=weight, sample_m=0.5)
        j_out = route_objective(out, field, risk_weight=weight, sample_m=0.5)
        assert j_out <= j_in * (1 + 1e-12)
        assert np.array_equal(out[0], route.waypoints[0]) and np.array_equal(out[-1], route.waypoints[-1])
        assert segments_free(dec, out).all()
        assert not route_collides(out, field)
