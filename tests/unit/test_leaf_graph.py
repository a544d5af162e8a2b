"""Tests of the search's graph and cost objects (skyroute.graph.leaf_graph, EdgeCost) and the astar entry."""

from __future__ import annotations

import numpy as np
import pytest

from skyroute import InvalidInputError, NoRouteError, Planner, decompose, synthetic_city
from skyroute.graph._astar_kernel import astar_kernel, bidirectional_kernel
from skyroute.graph.adjacency import adjacency, edge_keys, from_keys, implicit_adjacency, probe_edges
from skyroute.graph.astar import SearchWorkspace, astar
from skyroute.graph.cost import EdgeCost, objective_scale
from skyroute.graph.leaf_graph import LeafGraph


@pytest.fixture(scope="module")
def small():
    dec = decompose(synthetic_city(size_m=300.0, n_buildings=12, seed=4), min_cell_m=4.0)
    return dec, EdgeCost.of(dec, objective_scale(dec), form="objective")


def test_every_graph_form_finds_the_same_search(small):
    dec, cost = small
    adj = adjacency(dec)
    free = np.flatnonzero(dec.zones > 0)
    keys = edge_keys(*probe_edges(dec, np.arange(len(dec), dtype=np.int64)), len(dec))
    wide = from_keys(keys, len(dec))  # int64 indices, writable: normalised to the kernels' dtypes
    assert wide.indices.dtype == np.int64 and np.array_equal(wide.indices, adj.indices)
    graphs = [
        LeafGraph.from_decomposition(dec, adj, weights=cost.edge_weights(dec, adj)),
        LeafGraph.from_decomposition(dec, adj),
        LeafGraph.from_decomposition(dec, wide),
        LeafGraph.from_decomposition(dec, implicit_adjacency(dec)),
    ]
    g2 = graphs[2]
    assert g2.adjacency.indices.dtype == np.int32 and not g2.adjacency.indices.flags.writeable
    assert [g.implicit for g in graphs] == [False, False, False, True]
    rng = np.random.default_rng(1)
    for s, g in rng.choice(free, (12, 2)).tolist():
        for bidirectional in (False, True):
            got = [astar(gr, s, g, cost=cost, bidirectional=bidirectional) for gr in graphs]
            for path, c, e in got[1:]:
                assert np.array_equal(path, got[0][0]) and c == got[0][1] and e == got[0][2]


def test_each_search_kernel_is_compiled_for_one_signature(small):
    dec, cost = small
    adj = adjacency(dec)
    free = np.flatnonzero(dec.zones > 0)
    paper = EdgeCost(cost.scale, form="paper", h_scale=cost.h_scale)
    for graph in (
        LeafGraph.from_decomposition(dec, adj, weights=cost.edge_weights(dec, adj)),
        LeafGraph.from_decomposition(dec, adj),
        LeafGraph.from_decomposition(dec, implicit_adjacency(dec)),
    ):
        for c in (cost, paper):
            astar(graph, int(free[0]), int(free[-1]), cost=c)
            astar(graph, int(free[0]), int(free[-1]), cost=c, suboptimality=0.5)
        astar(graph, int(free[0]), int(free[-1]), cost=cost, bidirectional=True)
    assert len(astar_kernel.signatures) == 1
    assert len(bidirectional_kernel.signatures) == 1


def test_the_planner_searches_what_astar_finds(small):
    dec, cost = small
    p = Planner(dec)
    graph = LeafGraph.from_decomposition(dec, p.adjacency, weights=p.weights)
    free = np.flatnonzero(dec.zones > 0)
    rng = np.random.default_rng(5)
    for s, g in rng.choice(free, (8, 2)).tolist():
        if s == g:
            continue
        for e in (0.0, 0.5):
            try:
                route = p.plan(dec.centers[s], dec.centers[g], smooth=False, suboptimality=e)
            except NoRouteError:
                path, c, _ = astar(graph, s, g, cost=cost, suboptimality=e)
                assert len(path) == 0
                continue
            path, c, expanded = astar(graph, s, g, cost=cost, suboptimality=e)
            assert np.array_equal(route.cells, path) and route.cost == c and route.expanded == expanded


def test_bad_graphs_costs_and_queries(small):
    dec, cost = small
    adj = adjacency(dec)
    with pytest.raises(InvalidInputError, match="align with the graph's"):
        LeafGraph.from_decomposition(dec, adj, weights=np.ones(adj.n_edges + 1))
    with pytest.raises(InvalidInputError, match="implicit graph stores no edges"):
        LeafGraph.from_decomposition(dec, implicit_adjacency(dec), weights=np.ones(adj.n_edges))
    with pytest.raises(InvalidInputError, match="shape"):
        LeafGraph(dec.centers[:, :1], dec.level, dec.depth, dec.unit_m, adj)
    with pytest.raises(InvalidInputError, match="a row per leaf"):
        LeafGraph(dec.centers[:-1], dec.level[:-1], dec.depth, dec.unit_m, adj)
    with pytest.raises(InvalidInputError, match="Adjacency or ImplicitAdjacency"):
        LeafGraph(dec.centers, dec.level, dec.depth, dec.unit_m, "csr")  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="form must be"):
        EdgeCost(cost.scale, form="time", h_scale=1.0)  # type: ignore[arg-type]
    for bad in (-1.0, float("nan"), True):
        with pytest.raises(InvalidInputError, match="h_scale must be"):
            EdgeCost(cost.scale, form="objective", h_scale=bad)
    graph = LeafGraph.from_decomposition(dec, adj)
    with pytest.raises(InvalidInputError, match="scale for"):
        astar(graph, 0, 1, cost=EdgeCost(cost.scale[:-1], form="objective", h_scale=1.0))
    for bad in (-1, len(dec), 1.5):
        with pytest.raises(InvalidInputError, match="source must be a leaf index"):
            astar(graph, bad, 1, cost=cost)  # type: ignore[arg-type]
    for bad in (-0.5, float("inf"), "1"):
        with pytest.raises(InvalidInputError, match="suboptimality must be"):
            astar(graph, 0, 1, cost=cost, suboptimality=bad)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="graph must be a LeafGraph"):
        astar(adj, 0, 1, cost=cost)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="cost must be an EdgeCost"):
        astar(graph, 0, 1, cost=cost.scale)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="workspace is for"):
        astar(graph, 0, 1, cost=cost, workspace=SearchWorkspace(len(dec) + 1))


def test_the_graph_and_cost_do_not_hold_writable_views_of_the_callers_arrays(small):
    dec, _ = small
    scale = objective_scale(dec)
    c = EdgeCost(scale, form="objective", h_scale=1.0)
    assert not c.scale.flags.writeable and scale.flags.writeable  # the caller's array untouched
    centers = np.array(dec.centers)
    g = LeafGraph(centers, dec.level, dec.depth, dec.unit_m, adjacency(dec))
    assert not g.centers.flags.writeable and centers.flags.writeable
