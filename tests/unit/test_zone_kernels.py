"""The compiled zone kernels against a plain shapely reference.

For isotropic A = a I the exact bound is the true maximum of each unit's risk
over the closed cell: exp(-dist(cell, unit)^2 / a), with dist the Euclidean
distance between the cell's square and the unit's geometry.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from skyroute import RiskField, Unit, decompose, synthetic_city
from skyroute.decomposition.decomposition_file import load_decomposition, save_decomposition


def reference_zones(dec, field) -> np.ndarray:
    boxes = shapely.box(
        dec.centers[:, 0] - dec.sizes / 2,
        dec.centers[:, 1] - dec.sizes / 2,
        dec.centers[:, 0] + dec.sizes / 2,
        dec.centers[:, 1] + dec.sizes / 2,
    )
    thresholds = [-math.log(b) for b in dec.zone_bounds]
    m = np.full(len(dec), np.inf)
    for u in field.units:
        a = float(u.repulsion[0, 0])
        m = np.minimum(m, shapely.distance(boxes, u.geometry) ** 2 / a)
    zones = 1 + sum((m >= t).astype(int) for t in thresholds)
    zones[m == 0] = 0
    return zones


def assert_matches(dec, field, ref):
    """Kernel zones equal the reference, except cells within 1e-6 m of geometry may be zone 0."""
    assert (dec.zones <= ref).all()  # never less conservative than the reference
    differ = np.flatnonzero(dec.zones != ref)
    if len(differ):
        boxes = shapely.box(
            dec.centers[differ, 0] - dec.sizes[differ] / 2,
            dec.centers[differ, 1] - dec.sizes[differ] / 2,
            dec.centers[differ, 0] + dec.sizes[differ] / 2,
            dec.centers[differ, 1] + dec.sizes[differ] / 2,
        )
        gap = np.min([shapely.distance(boxes, u.geometry) for u in field.units], axis=0)
        assert (dec.zones[differ] == 0).all() and (gap < 1e-6).all()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_exact_zones_equal_shapely_reference_for_isotropic_a(seed):
    field = synthetic_city(n_buildings=25, size_m=500, seed=seed, repulsion=30.0)
    dec = decompose(field, min_cell_m=3.0)
    assert_matches(dec, field, reference_zones(dec, field))


def test_exact_zones_reference_with_points_lines_and_holes():
    units = [
        Unit(shapely.Point(20, 30), 10.0),
        Unit(shapely.LineString([(50, 10), (80, 40), (60, 70)]), 25.0),
        Unit(
            shapely.Polygon(
                [(0, 60), (40, 60), (40, 100), (0, 100)], [[(10, 70), (30, 70), (30, 90), (10, 90)]]
            ),
            15.0,
        ),
    ]
    field = RiskField(units)
    dec = decompose(field, min_cell_m=1.0)
    ref = reference_zones(dec, field)
    assert_matches(dec, field, ref)
    # the hole's middle is free air
    assert dec.zones[dec.locate([20.0, 80.0])] > 0


def reference_max_risk(dec, field) -> np.ndarray:
    """Exact max of the field's risk over each closed leaf, for isotropic units (shapely)."""
    boxes = shapely.box(
        dec.centers[:, 0] - dec.sizes / 2,
        dec.centers[:, 1] - dec.sizes / 2,
        dec.centers[:, 0] + dec.sizes / 2,
        dec.centers[:, 1] + dec.sizes / 2,
    )
    m = np.full(len(dec), np.inf)
    for u in field.units:
        m = np.minimum(m, shapely.distance(boxes, u.geometry) ** 2 / float(u.repulsion[0, 0]))
    return np.exp(-m)


@pytest.mark.parametrize("seed", [0, 3])
def test_leaf_max_risk_is_exact_for_isotropic_a(seed):
    field = synthetic_city(n_buildings=25, size_m=500, seed=seed, repulsion=30.0)
    dec = decompose(field, min_cell_m=3.0)
    ref = reference_max_risk(dec, field)
    assert (dec.max_risk <= dec.upper_risk + 1e-12).all()
    assert (dec.max_risk >= ref - 1e-12).all()
    # below the safest zone the bound is attained by a unit that was never pruned: equality
    inner = (dec.zones > 0) & (dec.zones < dec.safest_zone)
    np.testing.assert_allclose(dec.max_risk[inner], ref[inner], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("bound", ["exact", "paper"])
def test_leaf_max_risk_never_below_sampled_risk_for_anisotropic_a(bound):
    q = np.array([[math.cos(0.7), -math.sin(0.7)], [math.sin(0.7), math.cos(0.7)]])
    a = q @ np.diag([80.0, 6.0]) @ q.T
    field = synthetic_city(n_buildings=30, size_m=500, seed=4, repulsion=0.5 * (a + a.T))
    dec = decompose(field, min_cell_m=2.0, bound=bound)
    rng = np.random.default_rng(0)
    idx = rng.integers(0, len(dec), 40_000)
    pts = dec.centers[idx] + rng.uniform(-0.5, 0.5, (len(idx), 2)) * dec.sizes[idx, None]
    over = np.asarray(field.risk(pts)) > dec.max_risk[idx] + 1e-12
    if bound == "exact":
        assert not over.any()
    else:  # the paper's bound under-estimates for anisotropic A (NOTES.md); just bounded by zones
        assert (dec.max_risk <= dec.upper_risk + 1e-12).all()


def test_leaf_max_risk_survives_save_and_load(tmp_path):
    dec = decompose(synthetic_city(n_buildings=10, size_m=300, seed=1), min_cell_m=2.0)
    save_decomposition(tmp_path / "d.npz", dec)
    back = load_decomposition(tmp_path / "d.npz")[0]
    np.testing.assert_array_equal(back.max_risk, dec.max_risk)
    assert (dec.max_risk < dec.upper_risk).any()  # the bound is finer than the zones


def test_planner_can_cost_leaves_by_their_own_bound():
    from scipy.sparse.csgraph import dijkstra

    from skyroute import InvalidInputError, Planner, route_collides

    field = synthetic_city(n_buildings=30, size_m=500, seed=2, repulsion=50.0)
    dec = decompose(field, min_cell_m=2.0)
    zone, leaf = Planner(dec, cost="paper"), Planner(dec, cost="paper", risk="leaf")
    np.testing.assert_allclose(leaf.scale, 1 + 2 * dec.max_risk)
    assert (leaf.scale <= zone.scale).all() and (leaf.scale < zone.scale).any()
    rng = np.random.default_rng(5)
    pts = rng.uniform(0, 500, (400, 2))
    pts = pts[np.asarray(field.risk(pts)) <= 0.2]
    for a, b in zip(pts[0:20:2], pts[1:20:2], strict=True):
        route = leaf.plan(a, b)
        assert route.cost == pytest.approx(dijkstra(leaf.graph, indices=route.cells[0])[route.cells[-1]])
        assert not route_collides(route.waypoints, field)
    with pytest.raises(InvalidInputError, match="risk must be"):
        Planner(dec, risk="continuous")  # type: ignore[arg-type]
