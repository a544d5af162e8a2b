"""Tests of the bidirectional A* (skyroute.graph.astar ``bidirectional=True``) and the planner option."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from skyroute import InvalidInputError, NoRouteError, Planner, decompose, synthetic_city
from skyroute.graph._landmarks_kernel import UNREACHED
from skyroute.graph.adjacency import implicit_adjacency
from skyroute.graph.astar import SearchWorkspace, astar
from skyroute.graph.cost import EdgeCost, heuristic_scale
from skyroute.graph.landmarks import Landmarks, boundary_landmarks
from skyroute.graph.leaf_graph import LeafGraph


def _search(p: Planner, s: int, g: int, *, bidirectional: bool, landmarks=None, stored=True, implicit=None):
    dec = p.decomposition
    graph = LeafGraph.from_decomposition(
        dec, implicit if implicit is not None else p.adjacency, weights=p.weights if stored else None
    )
    cost = EdgeCost(p.scale, form="objective", h_scale=heuristic_scale(dec, p.scale))
    return astar(graph, s, g, cost=cost, landmarks=landmarks, bidirectional=bidirectional)


def _check_path(p: Planner, path, cost, s: int, g: int) -> None:
    """``path`` joins ``s`` to ``g`` over graph edges, visits no leaf twice, costs ``cost`` (forward sum)."""
    assert path[0] == s and path[-1] == g and len(set(path.tolist())) == len(path)
    w = np.asarray(p.graph[path[:-1], path[1:]]).ravel()
    assert (w > 0).all()
    total = 0.0
    for v in w:  # the search's own order of addition
        total += v
    assert total == cost


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_optimal_on_random_maps_every_graph_and_bound(seed):
    field = synthetic_city(size_m=500.0, n_buildings=45, seed=seed, repulsion=40.0)
    dec = decompose(field, min_cell_m=2.0)
    p = Planner(dec, landmarks=5)
    imp = implicit_adjacency(dec)
    free = np.flatnonzero(dec.zones > 0)
    rng = np.random.default_rng(seed)
    pairs = rng.choice(free, (25, 2))
    ref = dijkstra(p.graph, indices=np.unique(pairs[:, 0]))
    row = {int(v): i for i, v in enumerate(np.unique(pairs[:, 0]))}
    for s, g in pairs.tolist():
        want = ref[row[s], g]
        for lm in (None, p.landmarks):
            for kw in ({"stored": True}, {"stored": False}, {"stored": False, "implicit": imp}):
                path, cost, _ = _search(p, s, g, bidirectional=True, landmarks=lm, **kw)
                if not np.isfinite(want):
                    assert len(path) == 0 and cost == np.inf
                    continue
                assert cost == pytest.approx(want, rel=1e-12)
                _check_path(p, path, cost, s, g)


def test_fewer_expansions_than_the_one_way_search_on_long_queries():
    field = synthetic_city(size_m=1500.0, n_buildings=400, seed=3, repulsion=60.0)
    dec = decompose(field, min_cell_m=4.0)
    p = Planner(dec, landmarks=8, bidirectional=False)
    c = dec.centers
    free = np.flatnonzero(dec.zones > 0)
    rng = np.random.default_rng(0)
    one = two = n = 0
    while n < 12:
        s, g = (int(v) for v in rng.choice(free, 2))
        if np.hypot(*(c[s] - c[g])) < 900.0:
            continue
        _, c1, e1 = _search(p, s, g, bidirectional=False, landmarks=p.landmarks)
        _, c2, e2 = _search(p, s, g, bidirectional=True, landmarks=p.landmarks)
        if not np.isfinite(c1):
            continue
        assert c2 == pytest.approx(c1, rel=1e-12)
        one, two, n = one + e1, two + e2, n + 1
    assert two < 0.7 * one


def test_planner_default_and_option(town):
    dec = decompose(town, min_cell_m=2.0)
    plain = Planner(dec)
    alt = Planner(dec, landmarks=4)
    both = Planner(dec, bidirectional=True)
    assert not plain.bidirectional and alt.bidirectional and both.bidirectional
    assert not Planner(dec, landmarks=alt.landmarks, bidirectional=False).bidirectional
    rng = np.random.default_rng(2)
    for _ in range(10):
        a, b = rng.uniform(5.0, 295.0, (2, 2))
        try:
            want = plain.plan(a, b, smooth=False)
        except (NoRouteError, InvalidInputError):
            continue
        for q in (alt, both):
            got = q.plan(a, b, smooth=False)
            assert got.cost == pytest.approx(want.cost, rel=1e-12)
        # weighted searches stay one-way (and keep their bound)
        w = alt.plan(a, b, smooth=False, suboptimality=0.5)
        assert want.cost <= w.cost * (1 + 1e-12) <= 1.5 * want.cost * (1 + 1e-9)


def test_unreachable_goal_and_the_same_leaf(courtyard):
    dec = decompose(courtyard, min_cell_m=1.0)
    inside, outside = int(dec.locate((50.0, 50.0))), int(dec.locate((5.0, 95.0)))
    p = Planner(dec, landmarks=3)
    for lm in (None, p.landmarks):
        path, cost, expanded = _search(p, inside, outside, bidirectional=True, landmarks=lm)
        assert len(path) == 0 and cost == np.inf
        assert (expanded == 0) if lm is not None else (expanded > 0)  # landmarks prove it at once
    with pytest.raises(NoRouteError, match="no chain of free cells"):
        p.plan((50.0, 50.0), (5.0, 95.0))
    path, cost, expanded = _search(p, outside, outside, bidirectional=True)
    assert path.tolist() == [outside] and cost == 0.0 and expanded == 0


def test_bad_options(town):
    dec = decompose(town, min_cell_m=4.0)
    p = Planner(dec)
    adj = p.adjacency
    s, g = (int(v) for v in np.flatnonzero(dec.zones > 0)[[0, -1]])
    stored = LeafGraph.from_decomposition(dec, adj, weights=p.weights)
    objective = EdgeCost(p.scale, form="objective", h_scale=1.0)
    with pytest.raises(InvalidInputError, match="symmetric cost"):
        astar(
            LeafGraph.from_decomposition(dec, adj),
            s,
            g,
            cost=EdgeCost(p.scale, form="paper", h_scale=1.0),
            bidirectional=True,
        )
    with pytest.raises(InvalidInputError, match="optimal search"):
        astar(stored, s, g, cost=objective, suboptimality=0.5, bidirectional=True)
    # the reverse labels are the workspace's own second half, never the forward ones
    ws = SearchWorkspace(len(dec))
    astar(stored, s, g, cost=objective, workspace=ws, bidirectional=True)
    assert ws.reverse() is ws.reverse() and ws.reverse() is not ws and len(ws.reverse().g) == len(dec)
    for bad in (SearchWorkspace(len(dec) + 1), SearchWorkspace(len(dec) - 1)):
        with pytest.raises(InvalidInputError, match="workspace is for"):
            astar(stored, s, g, cost=objective, workspace=bad, bidirectional=True)
    with pytest.raises(InvalidInputError, match="bidirectional must be"):
        Planner(dec, bidirectional="yes")  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="objective"):
        Planner(dec, cost="paper", bidirectional=True)


def test_stale_workspaces_do_not_leak_between_queries(planner):
    # the two workspaces' stamps move independently; a reused pair must give fresh answers
    dec = planner.decomposition
    free = np.flatnonzero(dec.zones > 0)
    rng = np.random.default_rng(11)
    pairs = rng.choice(free, (30, 2))
    wf = SearchWorkspace(len(dec))
    wf.reverse().next_stamp()  # out of step with the forward one
    adj = planner.adjacency
    graph = LeafGraph.from_decomposition(dec, adj, weights=planner.weights)
    cost = EdgeCost(planner.scale, form="objective", h_scale=heuristic_scale(dec, planner.scale))
    ref = dijkstra(planner.graph, indices=np.unique(pairs[:, 0]))
    row = {int(v): i for i, v in enumerate(np.unique(pairs[:, 0]))}
    for s, g in pairs.tolist():
        _, c, _ = astar(graph, s, g, cost=cost, workspace=wf, bidirectional=True)
        want = ref[row[s], g]
        assert c == pytest.approx(want, rel=1e-12) if np.isfinite(want) else c == np.inf


def test_coarse_landmark_levels_keep_the_optimum():
    # levels floored to 25 m steps: the bound stays admissible but is inconsistent by up to a
    # step per edge; the stopping rule's slack (two steps) is what keeps the search exact
    field = synthetic_city(size_m=800.0, n_buildings=120, seed=5, repulsion=40.0)
    dec = decompose(field, min_cell_m=2.0)
    p = Planner(dec)
    src = boundary_landmarks(dec, 6)
    d = dijkstra(p.graph, indices=src)  # (K, L)
    step = np.full(len(src), 25.0)
    levels = np.where(np.isfinite(d), np.floor(np.nan_to_num(d, posinf=0.0) / 25.0), UNREACHED).T
    levels = np.ascontiguousarray(levels.astype(np.uint16))
    lm = Landmarks(leaves=src, levels=levels, step_m=step, fingerprint="")
    free = np.flatnonzero(dec.zones > 0)
    rng = np.random.default_rng(4)
    pairs = rng.choice(free, (60, 2))
    ref = dijkstra(p.graph, indices=np.unique(pairs[:, 0]))
    row = {int(v): i for i, v in enumerate(np.unique(pairs[:, 0]))}
    for s, g in pairs.tolist():
        want = ref[row[s], g]
        path, cost, _ = _search(p, s, g, bidirectional=True, landmarks=lm)
        if np.isfinite(want):
            assert cost == pytest.approx(want, rel=1e-12)
            _check_path(p, path, cost, s, g)
