"""Property tests of the decomposition bounds and the planner (Hypothesis).

The invariants of STYLE.md "Tests": a cell's zone bound is never below the risk
sampled inside it (exact bound; the paper bound for isotropic A); zone 0 is
exactly the cells meeting an obstacle; A* cost equals Dijkstra cost; a route
starts at start, ends at goal and never enters an obstacle; smoothing never
raises the peak zone.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import dijkstra

from helpers_bounds import (
    EXTENT,
    densify,
    free_points,
    leaf_boxes,
    leaves_meeting_geometry,
    random_fields,
    sample_in_leaves,
    spd_matrix,
    violation_rate,
    zone_at,
)
from skyroute import (
    NoRouteError,
    Planner,
    RiskField,
    Unit,
    decompose,
    evaluate_route,
    route_collides,
    synthetic_city,
)
from skyroute.decomposition._kernels import _EPS_M
from skyroute.route.smoothing import segment_allowed

SETTINGS = settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

cell_sizes = st.sampled_from([1.0, 2.0])


def _upper_of_zone(dec, zone: int) -> float:
    """Top of a zone's risk range (1 for zones 0 and 1)."""
    return 1.0 if zone <= 1 else dec.zone_bounds[zone - 2]


# -- bounds ------------------------------------------------------------------------


@SETTINGS
@given(field=random_fields(), min_cell=cell_sizes, seed=st.integers(0, 2**16))
def test_exact_bound_is_never_below_sampled_risk(field, min_cell, seed):
    dec = decompose(field, extent=EXTENT, min_cell_m=min_cell, bound="exact")
    pts, leaf = sample_in_leaves(dec, np.random.default_rng(seed), n_points=10_000)
    assert len(pts) >= 10_000
    r = np.asarray(field.risk(pts))
    excess = r - dec.upper_risk[leaf]
    worst = int(np.argmax(excess))
    assert excess[worst] <= 1e-12, (
        f"risk {r[worst]!r} at {pts[worst].tolist()} above upper risk "
        f"{dec.upper_risk[leaf[worst]]!r} of leaf {leaf[worst]} (zone {dec.zones[leaf[worst]]})"
    )


@SETTINGS
@given(field=random_fields(), min_cell=cell_sizes)
def test_exact_zone0_is_exactly_the_leaves_meeting_geometry(field, min_cell):
    dec = decompose(field, extent=EXTENT, min_cell_m=min_cell, bound="exact")
    meets = leaves_meeting_geometry(dec, field)
    # never free while the closed square meets an obstacle
    missed = np.flatnonzero(meets & (dec.zones > 0))
    assert len(missed) == 0, (
        f"{len(missed)} free leaves meet geometry, first {missed[0]}: zone "
        f"{dec.zones[missed[0]]}, square {leaf_boxes(dec)[missed[0]].tolist()}"
    )
    # blocked only when it does, up to the kernel's contact margin (a geometry within
    # _EPS_M = 0.1 um of the closed square counts as touching it, against rounding)
    extra = np.flatnonzero(~meets & (dec.zones == 0))
    if len(extra):
        b = leaf_boxes(dec)[extra]
        boxes = shapely.box(b[:, 0], b[:, 1], b[:, 2], b[:, 3])
        geoms = shapely.union_all([u.geometry for u in field.units])
        gap = shapely.distance(boxes, geoms)
        assert gap.max() <= 1.01 * _EPS_M, (
            f"leaf {extra[np.argmax(gap)]} is blocked but {gap.max()!r} m from every obstacle"
        )


@SETTINGS
@given(field=random_fields(isotropic=True), min_cell=cell_sizes, seed=st.integers(0, 2**16))
def test_paper_bound_is_never_below_sampled_risk_for_isotropic_a(field, min_cell, seed):
    dec = decompose(field, extent=EXTENT, min_cell_m=min_cell, bound="paper")
    assert violation_rate(dec, field, n_points=10_000, seed=seed) == 0.0


@SETTINGS
@given(field=random_fields(isotropic=True), min_cell=cell_sizes)
def test_paper_zone0_covers_every_leaf_meeting_geometry_for_isotropic_a(field, min_cell):
    # isotropic A: the circumscribed-circle test is conservative, so an obstacle cell is blocked
    dec = decompose(field, extent=EXTENT, min_cell_m=min_cell, bound="paper")
    meets = leaves_meeting_geometry(dec, field)
    assert (dec.zones[meets] == 0).all()


def _anisotropic_fields(n: int, seed: int) -> list[RiskField]:
    """``n`` reproducible random fields of 1-4 units with strongly anisotropic, rotated A."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        units = []
        for _ in range(int(rng.integers(1, 5))):
            a = spd_matrix(rng.uniform(50, 200), rng.uniform(2, 10), rng.uniform(0, math.pi))
            x, y = rng.uniform(12, 50, size=2)
            kind = rng.integers(3)
            if kind == 0:
                g = shapely.Point(x, y)
            elif kind == 1:
                g = shapely.LineString([(x, y), tuple(rng.uniform(12, 50, size=2))])
            else:
                w, h = rng.uniform(1, 6, size=2)
                g = shapely.affinity.rotate(shapely.box(x - w, y - h, x + w, y + h), rng.uniform(0, 180))
            units.append(Unit(g, a))
        out.append(RiskField(units, extent=EXTENT))
    return out


def test_paper_bound_violation_rate_for_anisotropic_a_is_reported(record_property):
    rates = []
    for field in _anisotropic_fields(8, seed=7):
        dec = decompose(field, extent=EXTENT, min_cell_m=1.0, bound="paper")
        rate = violation_rate(dec, field, n_points=10_000, seed=1)
        assert math.isfinite(rate) and 0.0 <= rate <= 1.0
        rates.append(rate)
        exact = decompose(field, extent=EXTENT, min_cell_m=1.0, bound="exact")
        assert violation_rate(exact, field, n_points=10_000, seed=1) == 0.0
    record_property("paper_violation_rates", [round(r, 5) for r in rates])
    print("paper bound, anisotropic A, violation rate per field:", [f"{r:.4f}" for r in rates])


def test_paper_bound_under_estimates_for_strongly_anisotropic_a():
    # A point unit whose ellipse is 10x longer than wide (eigenvalues 200 and 2 m^2), rotated
    # 45 degrees: the point of the circumscribed circle along the Euclidean repulsion vector
    # is not the riskiest point of the cell (NOTES.md, Algorithm 2).
    field = RiskField([Unit(shapely.Point(32.3, 31.7), spd_matrix(200.0, 2.0, math.pi / 4))])
    paper = decompose(field, extent=EXTENT, min_cell_m=1.0, bound="paper")
    exact = decompose(field, extent=EXTENT, min_cell_m=1.0, bound="exact")
    assert violation_rate(paper, field, n_points=20_000) > 0.01
    assert violation_rate(exact, field, n_points=20_000) == 0.0


def test_paper_zone0_test_can_leave_an_obstacle_cell_passable():
    # MultiPoint unit, A stretched along (1, -1): the far point p2 is Mahalanobis-closer to the
    # cell centre than p1, which lies inside the cell; Algorithm 2 then uses |p2 - c| > n/sqrt 2
    # and does not block the cell (NOTES.md), while the exact bound does.
    a = spd_matrix(200.0, 2.0, -math.pi / 4)
    c = np.array([34.0, 34.0])  # centre of a 4 m leaf of the 64 m root
    p1 = c + 0.9 * np.array([2.0, 2.0])
    p2 = c + 20.0 / math.sqrt(2.0) * np.array([1.0, -1.0])
    field = RiskField([Unit(shapely.MultiPoint([p1, p2]), a)], extent=EXTENT)
    # the premise: p2 is the Mahalanobis-closest part at c, but Euclidean-far
    ainv = np.linalg.inv(a)
    d1, d2 = (p1 - c) @ ainv @ (p1 - c), (p2 - c) @ ainv @ (p2 - c)
    assert d2 < d1 and np.hypot(*(p2 - c)) > 4.0 / math.sqrt(2.0)
    paper = decompose(field, extent=EXTENT, min_cell_m=4.0, max_cell_m=4.0, bound="paper")
    exact = decompose(field, extent=EXTENT, min_cell_m=4.0, max_cell_m=4.0, bound="exact")
    for dec, blocked in ((paper, False), (exact, True)):
        leaf = int(dec.locate(c))
        assert dec.sizes[leaf] == 4.0
        assert (dec.zones[leaf] == 0) == blocked


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_exact_bound_gives_no_more_leaves_than_paper_for_isotropic_a(seed):
    field = synthetic_city(size_m=300.0, n_buildings=12, seed=seed, repulsion=20.0)
    exact = decompose(field, min_cell_m=2.0, bound="exact")
    paper = decompose(field, min_cell_m=2.0, bound="paper")
    assert len(exact) <= len(paper)
    # the exact tree is a subtree of the paper tree, with zones at least as safe
    at = exact.locate(paper.centers)
    assert (exact.sizes[at] >= paper.sizes).all()
    assert (exact.zones[at] >= paper.zones).all()


# -- planner -------------------------------------------------------------------------


def _check_route(planner, field, route, start, goal):
    dec = planner.decomposition
    assert np.array_equal(route.waypoints[0], start)
    assert np.array_equal(route.waypoints[-1], goal)
    assert route.length_m >= float(np.hypot(*(goal - start))) - 1e-9
    assert not route_collides(route.waypoints, field)
    # smoothing never raises the peak zone
    peak_zone = int(dec.zones[route.cells].min())
    for a, b in zip(route.waypoints[:-1], route.waypoints[1:], strict=True):
        assert segment_allowed(dec, a, b, peak_zone)
    dense = densify(route.waypoints, 0.05 * dec.unit_m)
    assert zone_at(dec, dense).min() >= peak_zone
    # a bound that never under-estimates: the peak risk is within the peak zone's range
    m = evaluate_route(route.waypoints, field, step_m=0.1)
    assert m.peak_risk <= _upper_of_zone(dec, peak_zone) + 1e-12


COSTS = {
    "default": None,
    "steep": lambda u: 1.0 + 10.0 * u**2,
    "length": lambda u: 1.0,
}


def _queries(field, dec, planner, seed):
    rng = np.random.default_rng(seed)
    pts = free_points(dec, rng, 8)
    for start, goal in zip(pts[:4], pts[4:], strict=True):
        s_leaf, g_leaf = int(dec.locate(start)), int(dec.locate(goal))
        ref = dijkstra(planner.graph, indices=s_leaf)[g_leaf]
        try:
            route = planner.plan(start, goal)
        except NoRouteError:
            assert s_leaf != g_leaf and not np.isfinite(ref)
            continue
        if s_leaf != g_leaf:
            assert route.cost == pytest.approx(ref, rel=1e-9)
        _check_route(planner, field, route, start, goal)
        raw = planner.plan(start, goal, smooth=False)
        _check_route(planner, field, raw, start, goal)
        assert route.length_m <= raw.length_m + 1e-9


@SETTINGS
@given(
    field=random_fields(),
    min_cell=cell_sizes,
    cost=st.sampled_from(sorted(COSTS)),
    seed=st.integers(0, 2**16),
)
def test_routes_on_random_fields(field, min_cell, cost, seed):
    dec = decompose(field, extent=EXTENT, min_cell_m=min_cell, bound="exact")
    _queries(field, dec, Planner(dec, cost=COSTS[cost]), seed)


@SETTINGS
@given(field=random_fields(isotropic=True), min_cell=cell_sizes, seed=st.integers(0, 2**16))
def test_routes_on_random_fields_paper_bound_isotropic_a(field, min_cell, seed):
    # for isotropic A the paper bound is conservative too: the same guarantees hold
    dec = decompose(field, extent=EXTENT, min_cell_m=min_cell, bound="paper")
    _queries(field, dec, Planner(dec), seed)
