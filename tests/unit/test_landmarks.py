"""Tests of the ALT landmark bounds (skyroute.graph.landmarks) and the A* that uses them."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from helpers_bounds import free_points
from skyroute import InvalidInputError, NoRouteError, Planner, decompose, synthetic_city
from skyroute.graph._landmarks_kernel import UNREACHED, landmark_bound
from skyroute.graph.adjacency import implicit_adjacency
from skyroute.graph.astar import astar
from skyroute.graph.cost import EdgeCost
from skyroute.graph.landmarks import (
    Landmarks,
    boundary_landmarks,
    cost_fingerprint,
    landmarks,
    load_landmarks,
    save_landmarks,
)
from skyroute.graph.leaf_graph import LeafGraph


@pytest.fixture(scope="module")
def lm_planner(planner) -> Planner:
    return Planner(planner.decomposition, landmarks=6)


@pytest.fixture(scope="module")
def exact(planner):
    """All-pairs-from-landmarks reference: scipy's Dijkstra over the stored objective weights."""
    return planner.graph


def test_objective_graph_is_symmetric(exact):
    # the claim ALT rests on: one Dijkstra per landmark serves both directions (same bits)
    diff = exact - exact.T
    assert diff.nnz == 0 or np.abs(diff.data).max() == 0.0


def test_levels_are_floored_distances(lm_planner, exact):
    lm = lm_planner.landmarks
    dec = lm_planner.decomposition
    assert lm.count == 6 and lm.levels.shape == (len(dec), 6) and not lm.levels.flags.writeable
    assert len(set(lm.leaves.tolist())) == 6 and (dec.zones[lm.leaves] > 0).all()
    ref = dijkstra(exact, indices=lm.leaves)  # (K, L)
    for k in range(lm.count):
        q = lm.levels[:, k].astype(np.int64)
        d = ref[k]
        reach = np.isfinite(d)
        assert (q[~reach] == UNREACHED).all() and (q[reach] < UNREACHED).all()
        assert (dec.zones[~reach] == 0).mean() > 0.5  # what is unreached is mostly obstacle
        step = lm.step_m[k]
        assert (q[reach] * step <= d[reach] * (1 + 1e-12)).all()
        assert (d[reach] < (q[reach] + 1) * step * (1 + 1e-12)).all()
        assert q[lm.leaves[k]] == 0 and q[reach].max() >= 65533  # the farthest leaf: the top level


def test_bound_is_admissible_and_the_kernel_matches_it(lm_planner, exact):
    lm = lm_planner.landmarks
    dec = lm_planner.decomposition
    rng = np.random.default_rng(5)
    goals = rng.choice(np.flatnonzero(dec.zones > 0), 6, replace=False)
    true = dijkstra(exact, indices=goals)  # symmetric: cost from every leaf to each goal
    cols = np.arange(lm.count, dtype=np.int64)
    for goal, d in zip(goals, true, strict=True):
        bound = lm.lower_bound(int(goal))
        reach = np.isfinite(d)
        assert (bound[reach] <= d[reach]).all()
        assert (bound[reach] > 0.5 * d[reach]).mean() > 0.5  # and it says something
        gl = lm.levels[goal].astype(np.int64)
        for n in rng.choice(len(dec), 200, replace=False):
            assert landmark_bound(lm.levels, lm.step_m, cols, n, gl) == bound[n]


def test_landmark_astar_finds_the_optimum_with_fewer_expansions(planner, lm_planner, exact):
    dec = planner.decomposition
    rng = np.random.default_rng(7)
    pts = free_points(dec, rng, 60)
    fewer = checked = 0
    for a, b in zip(pts[:30], pts[30:], strict=True):
        if dec.locate(a) == dec.locate(b):
            continue
        plain, alt = planner.plan(a, b, smooth=False), lm_planner.plan(a, b, smooth=False)
        ref = dijkstra(exact, indices=int(dec.locate(a)))[int(dec.locate(b))]
        assert alt.cost == pytest.approx(ref, rel=1e-12) and alt.cost == pytest.approx(plain.cost, rel=1e-12)
        w = np.asarray(exact[alt.cells[:-1], alt.cells[1:]]).ravel()
        assert (w > 0).all() and w.sum() == pytest.approx(alt.cost, rel=1e-12)
        fewer += alt.expanded < plain.expanded
        checked += 1
    assert checked >= 25 and fewer >= 0.8 * checked


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_maps_implicit_graph_and_active_landmarks(seed):
    field = synthetic_city(size_m=500.0, n_buildings=40, seed=seed, repulsion=50.0)
    dec = decompose(field, min_cell_m=2.0)
    plain = Planner(dec)
    ref = Planner(dec, landmarks=4)
    imp = Planner(dec, graph="implicit", landmarks=4)
    assert np.array_equal(ref.landmarks.levels, imp.landmarks.levels)  # same graph, same distances
    assert np.array_equal(ref.landmarks.step_m, imp.landmarks.step_m)
    rng = np.random.default_rng(seed)
    pts = free_points(dec, rng, 24)
    for a, b in zip(pts[:12], pts[12:], strict=True):
        s, g = int(dec.locate(a)), int(dec.locate(b))
        if s == g:
            continue
        want = plain.plan(a, b, smooth=False).cost
        assert imp.plan(a, b, smooth=False).cost == pytest.approx(want, rel=1e-12)
        _, cost, _ = astar(
            LeafGraph.from_decomposition(dec, ref.adjacency, weights=ref.weights),
            s,
            g,
            cost=EdgeCost(ref.scale, form="objective", h_scale=1.0),
            landmarks=ref.landmarks,
            active_landmarks=2,
        )
        assert cost == pytest.approx(want, rel=1e-12)


def test_threads_do_not_change_the_distances(planner):
    dec = planner.decomposition
    one = landmarks(dec, planner.scale, count=3, graph=planner.adjacency, threads=1)
    two = landmarks(dec, planner.scale, count=3, graph=implicit_adjacency(dec), threads=2)
    assert np.array_equal(one.levels, two.levels) and np.array_equal(one.step_m, two.step_m)
    assert np.array_equal(one.leaves, boundary_landmarks(dec, 3))


def test_a_closed_courtyard_is_proved_unreachable(courtyard):
    dec = decompose(courtyard, min_cell_m=1.0)
    inside = (50.0, 50.0)
    assert dec.zones[dec.locate(inside)] > 0
    plain, alt = Planner(dec), Planner(dec, landmarks=4)
    for p in (plain, alt):
        with pytest.raises(NoRouteError, match="no chain of free cells"):
            p.plan(inside, (5.0, 95.0))
    bound = alt.landmarks.lower_bound(int(dec.locate(inside)))
    assert bound[int(dec.locate((5.0, 95.0)))] == np.inf
    adj = alt.adjacency
    path, cost, expanded = astar(
        LeafGraph.from_decomposition(dec, adj, weights=alt.weights),
        int(dec.locate(inside)),
        int(dec.locate((5.0, 95.0))),
        cost=EdgeCost(alt.scale, form="objective", h_scale=1.0),
        landmarks=alt.landmarks,
    )
    assert len(path) == 0 and cost == np.inf and expanded == 0


def test_bad_landmark_options(planner, lm_planner):
    dec = planner.decomposition
    for bad in (0, 65, True, 2.5, "4"):
        with pytest.raises(InvalidInputError, match="landmarks must be"):
            Planner(dec, landmarks=bad)
    with pytest.raises(InvalidInputError, match="'objective' cost"):
        Planner(dec, cost="paper", landmarks=4)
    other = Planner(
        decompose(synthetic_city(size_m=300.0, n_buildings=5, seed=1), min_cell_m=4.0), landmarks=2
    )
    with pytest.raises(InvalidInputError, match="landmarks cover"):
        Planner(dec, landmarks=other.landmarks)
    adj = planner.adjacency
    with pytest.raises(InvalidInputError, match="reopen=True"):
        astar(
            LeafGraph.from_decomposition(dec, adj, weights=planner.weights),
            0,
            1,
            cost=EdgeCost(planner.scale, form="objective", h_scale=1.0),
            suboptimality=0.5,
            landmarks=lm_planner.landmarks,
        )
    with pytest.raises(InvalidInputError, match="sources must be free leaves"):
        landmarks(dec, planner.scale, graph=adj, sources=np.array([len(dec)]))
    with pytest.raises(InvalidInputError, match="count must be"):
        boundary_landmarks(dec, 0)
    lm = lm_planner.landmarks
    with pytest.raises(InvalidInputError, match="uint16"):
        Landmarks(leaves=lm.leaves, levels=lm.levels.astype(np.int32), step_m=lm.step_m, fingerprint="")
    # weighted queries keep working and do not use the landmarks
    pts = free_points(dec, np.random.default_rng(1), 2)
    r = lm_planner.plan(pts[0], pts[1], suboptimality=0.5, smooth=False)
    assert r.cost == planner.plan(pts[0], pts[1], suboptimality=0.5, smooth=False).cost


def test_save_load_and_the_fingerprint(planner, lm_planner, tmp_path):
    dec = planner.decomposition
    lm = lm_planner.landmarks
    assert lm.fingerprint == cost_fingerprint(dec, planner.scale)
    path = tmp_path / "town.landmarks.npz"
    save_landmarks(path, lm)
    back = load_landmarks(path)
    assert np.array_equal(back.levels, lm.levels) and np.array_equal(back.step_m, lm.step_m)
    assert np.array_equal(back.leaves, lm.leaves) and back.fingerprint == lm.fingerprint
    pts = free_points(dec, np.random.default_rng(2), 2)
    again = Planner(dec, landmarks=back).plan(pts[0], pts[1], smooth=False)
    assert again.cost == lm_planner.plan(pts[0], pts[1], smooth=False).cost
    # the same leaves with another risk weight: other edge costs, so other distances: refused
    with pytest.raises(InvalidInputError, match="fingerprint differs"):
        Planner(dec, risk_weight=2.0, landmarks=back)
    # not a landmarks file, a wrong member type, a missing file: errors naming the file
    np.savez(tmp_path / "other.npz", leaves=lm.leaves)
    with pytest.raises(InvalidInputError, match=r"other\.npz: not a landmarks file"):
        load_landmarks(tmp_path / "other.npz")
    np.savez(
        tmp_path / "bad.npz",
        leaves=lm.leaves,
        levels=lm.levels.astype(np.int32),
        step_m=lm.step_m,
        fingerprint=np.frombuffer(b"x", dtype=np.uint8),
    )
    with pytest.raises(InvalidInputError, match=r"bad\.npz: levels must be uint16"):
        load_landmarks(tmp_path / "bad.npz")
    with pytest.raises(InvalidInputError, match=r"missing\.npz: cannot read"):
        load_landmarks(tmp_path / "missing.npz")


def test_lower_bound_in_chunks_is_the_same(lm_planner, monkeypatch):
    import skyroute.graph.landmarks as mod

    lm = lm_planner.landmarks
    goal = int(lm.leaves[1])
    whole = lm.lower_bound(goal)
    monkeypatch.setattr(mod, "_CHUNK", 1000)
    assert np.array_equal(lm.lower_bound(goal), whole) and whole.max() > 0


def test_progress_callback_and_compute_landmarks(planner):
    dec = planner.decomposition
    calls: list[tuple[int, int]] = []
    lm = planner.compute_landmarks(3, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(1, 3), (2, 3), (3, 3)]  # once per landmark, in the calling thread's order
    same = Planner(dec, landmarks=3).landmarks
    assert np.array_equal(lm.levels, same.levels) and lm.fingerprint == same.fingerprint
    with pytest.raises(InvalidInputError, match="progress must be"):
        landmarks(dec, planner.scale, count=2, graph=planner.adjacency, progress="bar")
    with pytest.raises(InvalidInputError, match="'objective' cost"):
        Planner(dec, cost="paper").compute_landmarks(2)
