"""The multi-level graph: its search against Dijkstra, transitions and their columns, the energy model."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse
import scipy.sparse.csgraph
import shapely

from level_helpers import box_city
from skyroute import decompose
from skyroute._errors import InvalidInputError
from skyroute.graph.level_graph import endpoint_edges, level_graph, level_search, one_cell_decomposition
from skyroute.graph.vertical import DEFAULT_VERTICAL_COST, EnergyModel, VerticalCost
from skyroute.map.level import FlightLevels
from skyroute.map.level_airspace import level_airspace
from skyroute.map.solid import Solids

BOXES = [(40, 20, 70, 180), (120, 0, 140, 120), (90, 150, 190, 170)]
HEIGHTS = [32.0, 55.0, 18.0]


def _graph(levels=(20.0, 40.0, 60.0), clearance=1.0, vertical=DEFAULT_VERTICAL_COST):  # type: ignore[no-untyped-def]
    city = box_city(BOXES, HEIGHTS, clearance_m=clearance)
    air = level_airspace(city, FlightLevels(levels))
    decs = [decompose(f, extent=air.extent, min_cell_m=4.0) if f is not None else None for f in air.fields]
    like = next(d for d in decs if d is not None)
    decs = [
        d
        if d is not None
        else one_cell_decomposition(
            like, air.extent, min_cell_m=4.0, zone_bounds=like.zone_bounds, bound="exact"
        )
        for d in decs
    ]
    return air, level_graph(decs, levels, air.solids, clearance_m=clearance, vertical=vertical)


def _dijkstra(graph, src, dst) -> float:  # type: ignore[no-untyped-def]
    """Plain scipy Dijkstra over the CSR plus a source and a target node."""
    n = len(graph)
    rows = np.repeat(np.arange(n), np.diff(graph.indptr))
    r = np.concatenate([rows, np.full(len(src.nodes), n), dst.nodes])
    c = np.concatenate([graph.indices, src.nodes, np.full(len(dst.nodes), n + 1)])
    w = np.concatenate([graph.weights, src.costs, dst.costs])
    m = scipy.sparse.csr_matrix((w, (r, c)), shape=(n + 2, n + 2))
    return float(scipy.sparse.csgraph.dijkstra(m, indices=n)[n + 1])


@pytest.mark.parametrize("seed", range(4))
def test_search_cost_equals_dijkstra(seed: int) -> None:
    air, g = _graph()
    rng = np.random.default_rng(seed)
    done = 0
    for _ in range(20):
        s, t = rng.uniform(1, 199, 2), rng.uniform(1, 199, 2)
        src = endpoint_edges(g, s, air.solids, side="start")
        dst = endpoint_edges(g, t, air.solids, side="goal")
        if not len(src.nodes) or not len(dst.nodes):
            continue
        path, cost, _ = level_search(g, src, dst)
        ref = _dijkstra(g, src, dst)
        if math.isinf(ref):
            assert len(path) == 0
            continue
        assert math.isclose(cost, ref, rel_tol=1e-9), (cost, ref)
        # the path's own edge weights add up to its cost
        total = src.costs[list(src.nodes).index(path[0])] + dst.costs[list(dst.nodes).index(path[-1])]
        for a, b in zip(path[:-1], path[1:], strict=True):
            row = slice(g.indptr[a], g.indptr[a + 1])
            total += g.weights[row][list(g.indices[row]).index(b)]
        assert math.isclose(total, cost, rel_tol=1e-9)
        done += 1
    assert done >= 5


def test_transitions_climb_and_descend_at_their_costs() -> None:
    _, g = _graph(levels=(20.0, 40.0), clearance=0.0)
    assert g.transitions > 0
    lv = g.level_of(np.arange(len(g)))
    rows = np.repeat(np.arange(len(g)), np.diff(g.indptr))
    up = (lv[rows] == 0) & (lv[g.indices] == 1)
    down = (lv[rows] == 1) & (lv[g.indices] == 0)
    assert up.sum() == down.sum() == g.transitions
    # every climb costs at least climb_cost x 20 m, every descent descent_cost x 20 m
    assert (g.weights[up] >= 20.0 * DEFAULT_VERTICAL_COST.climb_cost - 1e-9).all()
    assert (g.weights[down] >= 20.0 * DEFAULT_VERTICAL_COST.descent_cost - 1e-9).all()


def test_a_solid_between_two_levels_closes_their_columns() -> None:
    city = box_city([(150, 150, 160, 160)], [5.0])
    air = level_airspace(city, FlightLevels((20.0, 60.0)))
    decs = [
        one_cell_decomposition(
            None, air.extent, min_cell_m=8.0, zone_bounds=(0.8, 0.6, 0.4, 0.2), bound="exact"
        )
        for _ in range(2)
    ]
    free = level_graph(decs, (20.0, 60.0), air.solids)
    assert free.transitions == 1  # one leaf per level: one column, at the centre
    slab = Solids(np.array([shapely.box(90, 90, 110, 110)]), [30.0], [40.0], ("zone",), ("slab",))
    assert level_graph(decs, (20.0, 60.0), slab).transitions == 0


def test_graph_refuses_decompositions_over_other_root_squares() -> None:
    air, g = _graph()
    other = decompose(air.fields[0], extent=(0, 0, 400, 400), min_cell_m=4.0)
    with pytest.raises(InvalidInputError, match="root square"):
        level_graph([g.decompositions[0], other], (20.0, 40.0), air.solids)


def test_energy_model_costs() -> None:
    vc = VerticalCost.from_energy_model()
    assert 3.0 < vc.climb_cost < 8.0 and 3.0 < vc.descent_cost < 8.0
    heavy = VerticalCost.from_energy_model(EnergyModel(mass_kg=4.0))
    fast = VerticalCost.from_energy_model(EnergyModel(climb_mps=6.0))
    assert fast.climb_cost < vc.climb_cost  # less time hovering per metre climbed
    assert heavy.climb_cost != vc.climb_cost
    assert vc.of(10.0) == pytest.approx(10 * vc.climb_cost) and vc.of(-10.0) == pytest.approx(
        10 * vc.descent_cost
    )
    with pytest.raises(InvalidInputError, match="efficiency"):
        EnergyModel(efficiency=1.5)


def test_cheaper_climbs_make_the_graph_cheaper() -> None:
    air, g_default = _graph(levels=(20.0, 60.0))
    _, g_cheap = _graph(levels=(20.0, 60.0), vertical=VerticalCost(climb_cost=1.0, descent_cost=1.0))
    s, t = (10.0, 100.0), (190.0, 100.0)
    costs = []
    for g in (g_default, g_cheap):
        src = endpoint_edges(g, s, air.solids, side="start")
        dst = endpoint_edges(g, t, air.solids, side="goal")
        costs.append(level_search(g, src, dst)[1])
    assert costs[1] < costs[0]


def test_leaf_to_leaf_searches_run_through_astar_on_the_union_graph() -> None:
    from skyroute.graph.astar import astar

    _, g = _graph()
    n = len(g)
    rows = np.repeat(np.arange(n), np.diff(g.indptr))
    m = scipy.sparse.csr_matrix((g.weights, (rows, g.indices)), shape=(n, n))
    free = np.flatnonzero(g.free)
    rng = np.random.default_rng(2)
    for _ in range(6):
        a, b = (int(v) for v in rng.choice(free, 2, replace=False))  # any levels
        path, cost, _ = astar(g.leaf_graph, a, b, cost=g.edge_cost)
        ref = float(scipy.sparse.csgraph.dijkstra(m, indices=a)[b])
        if math.isinf(ref):
            assert len(path) == 0
        else:
            assert math.isclose(cost, ref, rel_tol=1e-9) and path[0] == a and path[-1] == b
    with pytest.raises(InvalidInputError, match="symmetric"):
        astar(g.leaf_graph, int(free[0]), int(free[1]), cost=g.edge_cost, bidirectional=True)
