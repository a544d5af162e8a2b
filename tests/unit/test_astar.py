"""Tests of risk-scaled A* (skyroute.graph.astar) and the cost models (skyroute.graph.cost)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from helpers_bounds import free_points
from skyroute import (
    InvalidInputError,
)
from skyroute.graph.adjacency import Adjacency
from skyroute.graph.astar import astar
from skyroute.graph.cost import EdgeCost, default_cost, resolve_cost
from skyroute.graph.leaf_graph import LeafGraph

# -- the search itself ---------------------------------------------------------------


def test_astar_cost_equals_dijkstra(planner):
    dec = planner.decomposition
    rng = np.random.default_rng(3)
    pts = free_points(dec, rng, 80)
    checked = 0
    for start, goal in zip(pts[:40], pts[40:], strict=True):
        s_leaf, g_leaf = int(dec.locate(start)), int(dec.locate(goal))
        if s_leaf == g_leaf:
            continue
        ref = dijkstra(planner.graph, indices=s_leaf)[g_leaf]
        route = planner.plan(start, goal)
        assert route.cost == pytest.approx(ref, rel=1e-9)
        # the cell path is a chain of graph edges whose weights add up to the cost
        c = route.cells
        assert c[0] == s_leaf and c[-1] == g_leaf
        w = np.asarray(planner.graph[c[:-1], c[1:]]).ravel()
        assert (w > 0).all()
        assert w.sum() == pytest.approx(route.cost, rel=1e-12)
        checked += 1
    assert checked >= 30


def test_astar_on_a_hand_made_graph():
    # 0 -> 1 -> 3 costs 2 + 2, 0 -> 2 -> 3 costs 1 + 5, 4 is unreachable
    centers = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, -1.0], [2.0, 0.0], [9.0, 9.0]])
    edges = {(0, 1): 2.0, (1, 3): 2.0, (0, 2): 1.5, (2, 3): 5.0}
    edges |= {(b, a): w for (a, b), w in edges.items()}
    order = sorted(edges)
    rows = np.array([a for a, _ in order])
    indptr = np.searchsorted(rows, np.arange(6))
    indices = np.array([b for _, b in order], dtype=np.int64)
    weights = np.array([edges[e] for e in order])
    adj = Adjacency(indptr=indptr, indices=indices)
    graph = LeafGraph(centers, np.zeros(5, np.int8), 0, 0.0, adj, weights)
    unit = EdgeCost(np.ones(5), form="paper", h_scale=1.0)  # weights >= the centre distance
    path, cost, expanded = astar(graph, 0, 3, cost=unit)
    assert path.tolist() == [0, 1, 3] and cost == 4.0 and expanded >= 2
    path, cost, _ = astar(graph, 3, 0, cost=unit)
    assert path.tolist() == [3, 1, 0] and cost == 4.0
    path, cost, _ = astar(graph, 0, 4, cost=unit)
    assert len(path) == 0 and cost == math.inf
    path, cost, _ = astar(graph, 2, 2, cost=unit)
    assert path.tolist() == [2] and cost == 0.0


def test_astar_with_a_lowered_heuristic_finds_the_same_cost(planner):
    # h_scale = 0 is Dijkstra; the default (smallest s) must not change the optimum
    dec = planner.decomposition
    adj = planner.adjacency
    rng = np.random.default_rng(4)
    free = np.flatnonzero(dec.zones > 0)
    graph = LeafGraph.from_decomposition(dec, adj, weights=planner.weights)
    for s_leaf, g_leaf in rng.choice(free, (10, 2)):
        _, c1, e1 = astar(graph, s_leaf, g_leaf, cost=EdgeCost(planner.scale, form="objective", h_scale=1.0))
        _, c0, e0 = astar(graph, s_leaf, g_leaf, cost=EdgeCost(planner.scale, form="objective", h_scale=0.0))
        assert c1 == pytest.approx(c0, rel=1e-9)
        assert e1 <= e0


def test_default_cost_and_resolve_cost():
    u = np.array([0.2, 0.4, 0.6, 0.8, 1.0])
    np.testing.assert_allclose(default_cost(u), [1.4, 1.8, 2.2, 2.6, 3.0])
    np.testing.assert_allclose(resolve_cost(None, u), default_cost(u))
    np.testing.assert_allclose(resolve_cost(lambda x: 2.0, u), np.full(5, 2.0))
    with pytest.raises(InvalidInputError, match=">= 1"):
        resolve_cost(lambda x: x, u)
