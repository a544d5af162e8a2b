"""Tests of the leaf graph (skyroute.graph.adjacency) and of Planner.graph's edge costs."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from skyroute import InvalidInputError, Planner, RiskField, Unit, decompose, grid, synthetic_city
from skyroute.graph.adjacency import adjacency


@pytest.fixture(scope="module")
def scenes() -> dict[str, object]:
    """Small decompositions with leaves of many sizes, a grid, and the paper bound."""
    units = [
        Unit(shapely.box(10.3, 12.1, 21.7, 19.9), 20.0),
        Unit(shapely.LineString([(35.2, 8.4), (50.9, 30.3), (44.1, 55.5)]), 8.0),
        Unit(shapely.Point(20.5, 47.25), 30.0),
        Unit(shapely.affinity.rotate(shapely.box(26, 30, 34, 36), 30), [[40.0, 15.0], [15.0, 10.0]]),
    ]
    field = RiskField(units, extent=(0.0, 0.0, 64.0, 64.0))
    town = synthetic_city(size_m=200.0, n_buildings=6, seed=5)
    return {
        "quadtree": decompose(field, min_cell_m=1.0),
        "quadtree-paper": decompose(field, min_cell_m=1.0, bound="paper"),
        "coarse": decompose(field, min_cell_m=4.0, max_cell_m=16.0),
        "grid": grid(field, cell_m=2.5),
        "town": decompose(town, min_cell_m=4.0),
    }


def _int_boxes(dec) -> tuple[np.ndarray, ...]:
    return dec.ix, dec.iy, dec.ix + dec.span, dec.iy + dec.span


def _touching_pairs(dec) -> set[tuple[int, int]]:
    """Brute force: all ordered pairs of distinct free leaves whose closed squares touch."""
    x0, y0, x1, y1 = _int_boxes(dec)
    free = dec.zones > 0
    touch = (
        (x0[:, None] <= x1[None, :])
        & (x0[None, :] <= x1[:, None])
        & (y0[:, None] <= y1[None, :])
        & (y0[None, :] <= y1[:, None])
    )
    touch &= free[:, None] & free[None, :]
    np.fill_diagonal(touch, False)
    a, b = np.nonzero(touch)
    return set(zip(a.tolist(), b.tolist(), strict=True))


def _edges(planner) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    g = planner.graph.tocoo()
    return g.row.astype(np.int64), g.col.astype(np.int64), g.data


SCENES = ["quadtree", "quadtree-paper", "coarse", "grid", "town"]


@pytest.mark.parametrize("name", SCENES)
def test_edges_are_exactly_the_touching_free_pairs(scenes, name):
    dec = scenes[name]
    planner = Planner(dec)
    rows, cols, _ = _edges(planner)
    edges = set(zip(rows.tolist(), cols.tolist(), strict=True))
    assert len(edges) == len(rows)  # no duplicate entries
    expected = _touching_pairs(dec)
    assert edges == expected, f"missing {sorted(expected - edges)[:5]}, extra {sorted(edges - expected)[:5]}"
    # the scene has corner-only contacts and leaves of different sizes next to each other
    x0, y0, x1, y1 = _int_boxes(dec)
    corner = (np.minimum(x1[rows], x1[cols]) == np.maximum(x0[rows], x0[cols])) & (
        np.minimum(y1[rows], y1[cols]) == np.maximum(y0[rows], y0[cols])
    )
    assert corner.any()
    if name != "grid":
        assert (dec.span[rows] != dec.span[cols]).any()


@pytest.mark.parametrize("name", SCENES)
def test_graph_is_symmetric_and_never_touches_zone0(scenes, name):
    dec = scenes[name]
    planner = Planner(dec)
    g = planner.graph
    assert g.shape == (len(dec), len(dec))
    pattern = (g != 0).astype(np.int8)
    assert (pattern != pattern.T).nnz == 0
    rows, cols, _ = _edges(planner)
    assert (dec.zones[rows] > 0).all() and (dec.zones[cols] > 0).all()
    blocked = np.flatnonzero(dec.zones == 0)
    assert blocked.size and g[blocked].nnz == 0 and g[:, blocked].nnz == 0
    adj = adjacency(dec)
    assert adj.n_edges == g.nnz
    assert np.array_equal(adj.indptr, g.indptr) and np.array_equal(adj.indices, g.indices)


@pytest.mark.parametrize("name", SCENES)
def test_every_edge_joins_leaves_whose_closed_squares_touch(scenes, name):
    # a geometric check in metres, independent of the integer layout
    dec = scenes[name]
    rows, cols, _ = _edges(Planner(dec))
    d = np.abs(dec.centers[rows] - dec.centers[cols])
    reach = 0.5 * (dec.sizes[rows] + dec.sizes[cols])
    tol = 1e-9 * dec.root_size
    assert (np.abs(d.max(axis=1) - reach) <= tol).all()  # touching, not overlapping
    assert (d.min(axis=1) <= reach + tol).all()


@pytest.mark.parametrize("name", SCENES)
def test_paper_edge_weights_are_scaled_centre_distances(scenes, name):
    dec = scenes[name]
    planner = Planner(dec, cost="paper")
    rows, cols, w = _edges(planner)
    s = 1.0 + 2.0 * dec.upper_risk[cols]
    dist = np.hypot(*(dec.centers[rows] - dec.centers[cols]).T)
    np.testing.assert_allclose(w, s * dist, rtol=1e-12)
    np.testing.assert_allclose(planner.scale, 1.0 + 2.0 * dec.upper_risk, rtol=0)
    # the paper's scale is 1.4 in the safest zone and 3 next to obstacles
    safest = dec.zones == dec.safest_zone
    assert np.allclose(planner.scale[safest], 1.4)
    assert np.allclose(planner.scale[dec.zones == 1], 3.0)


def test_a_custom_cost_is_used(scenes):
    dec = scenes["quadtree"]
    seen = []

    def cost(upper):
        seen.append(np.array(upper))
        return 1.0 + 10.0 * upper**2

    planner = Planner(dec, cost=cost)
    assert len(seen) == 1 and np.array_equal(seen[0], dec.upper_risk)
    rows, cols, w = _edges(planner)
    dist = np.hypot(*(dec.centers[rows] - dec.centers[cols]).T)
    np.testing.assert_allclose(w, (1.0 + 10.0 * dec.upper_risk[cols] ** 2) * dist, rtol=1e-12)
    # a scalar cost is the plain length
    flat = Planner(dec, cost=lambda u: 1.0)
    _, _, w1 = _edges(flat)
    np.testing.assert_allclose(w1, dist, rtol=1e-12)


@pytest.mark.parametrize(
    ("cost", "match"),
    [
        (lambda u: 0.5 + u, ">= 1"),
        (lambda u: 0.99, ">= 1"),
        (lambda u: np.full_like(u, np.nan), ">= 1"),
        (lambda u: np.full_like(u, np.inf), ">= 1"),
        (lambda u: np.ones(3), "one value per leaf"),
        (lambda u: 1 / 0, "failed"),
        ("length", "callable"),
    ],
)
def test_a_bad_cost_is_rejected(scenes, cost, match):
    with pytest.raises(InvalidInputError, match=match):
        Planner(scenes["coarse"], cost=cost)


def test_planner_rejects_a_non_decomposition():
    with pytest.raises(InvalidInputError, match="Decomposition"):
        Planner("not a decomposition")


def test_a_fully_blocked_decomposition_has_no_edges():
    field = RiskField([Unit(shapely.box(-10, -10, 10, 10), 4.0)])
    dec = decompose(field, extent=(-5.0, -5.0, 5.0, 5.0), min_cell_m=1.0)
    assert (dec.zones == 0).all()
    planner = Planner(dec)
    assert planner.graph.nnz == 0
    assert math.isfinite(planner._h_scale)
