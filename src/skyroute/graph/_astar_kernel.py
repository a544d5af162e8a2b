"""Compiled kernel of :mod:`skyroute.graph.astar`."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from skyroute.graph._adjacency_kernel import _NO, _YES, _ZERO, free_neighbours
from skyroute.graph._cost_kernel import half_side, objective_weight, paper_weight
from skyroute.graph._heap_kernel import heap_grow, heap_pop, heap_push
from skyroute.graph._landmarks_kernel import UNREACHED, landmark_bound

__all__ = ["MODE_OBJECTIVE", "MODE_PAPER", "MODE_STORED", "astar_kernel", "bidirectional_kernel"]

MODE_STORED = 0
"""Edge weights are ``weights[q]``."""
MODE_PAPER = 1
"""Edge weights computed in the search: ``scale[b] |c_a - c_b|``."""
MODE_OBJECTIVE = 2
"""Edge weights computed in the search: ``scale[a] |c_a - p| + scale[b] |p - c_b|``."""

_HEAP_ROWS = 1024  # initial queue capacity (doubled when full)


@njit(cache=True, nogil=True)
def _with_landmarks(h, lm, lm_steps, lm_cols, node, goal_levels):  # type: ignore[no-untyped-def]
    """``h`` or the landmark bound if larger (a call of its own: searches without landmarks
    keep the plain kernel's loop, which the inlined bound slowed by about 15 %)."""
    b = landmark_bound(lm, lm_steps, lm_cols, node, goal_levels)
    return b if b > h else h


@njit(cache=True, nogil=True)
def astar_kernel(  # type: ignore[no-untyped-def]
    indptr,
    indices,
    weights,
    mode,
    scale,
    level,
    depth,
    unit,
    centers,
    start,
    goal,
    h_scale,
    implicit,
    ix,
    iy,
    zones,
    codes,
    table,
    shift2,
    g,
    parent,
    seen,
    stamp,
    reopen,
    lm,
    lm_steps,
    lm_cols,
):
    """A* with lazy deletion; returns ``(path, cost, expanded)`` (empty path if unreachable).

    Edge weights are ``weights[q]`` (``mode`` 0) or computed on the fly from the per-leaf
    ``scale`` with the cost kernels' own formulas (1 paper, 2 objective; the objective
    needs each leaf's ``level`` and the tree's ``depth`` and finest ``unit`` [m]), bit for
    bit what :mod:`skyroute.graph.cost` stores. ``g``, ``parent`` and ``seen`` are a
    reusable workspace: an entry is valid only where ``seen == stamp``, so a query costs
    what it expands, not the graph size. With ``implicit`` the graph is not stored: the
    free neighbours of an expanded leaf are found by Morton lookups (``ix``, ``iy``,
    ``level``, ``zones``, ``codes`` and the bucket ``table``), in the order the CSR
    adjacency stores them, so the search is the same as over the CSR arrays (``indptr``,
    ``indices`` unused). With ``reopen`` False (weighted A*) an expanded
    node is closed (``seen == -stamp``) and never expanded again, which keeps the
    ``h_scale`` suboptimality bound and expands each node at most once; with an admissible,
    consistent ``h_scale`` reopening never finds a cheaper path anyway. With landmark columns
    ``lm_cols`` (of the (L, K) uint16 ``lm`` levels, ``lm_steps`` [m] per level) the heuristic
    is the larger of that and the ALT bound
    (:func:`~skyroute.graph._landmarks_kernel.landmark_bound`): admissible, possibly
    inconsistent by a level step, so the optimal search (``reopen``) stays optimal; a leaf
    the landmarks prove cut off from the goal is never queued. Releases the GIL.
    """
    gx = centers[goal, 0]
    gy = centers[goal, 1]
    g[start] = 0.0
    parent[start] = -1
    seen[start] = stamp
    goal_levels = np.empty(lm_cols.shape[0], np.int64)
    for j in range(lm_cols.shape[0]):
        goal_levels[j] = lm[goal, lm_cols[j]]
    use_lm = lm_cols.shape[0] > 0
    h0 = h_scale * math.hypot(centers[start, 0] - gx, centers[start, 1] - gy)
    if use_lm:
        h0 = _with_landmarks(h0, lm, lm_steps, lm_cols, start, goal_levels)
        if h0 == math.inf:  # the landmarks prove the goal unreachable
            return np.empty(0, np.int64), math.inf, 0
    hp = np.empty((1, _HEAP_ROWS, 4), np.float64)
    heap_push(hp, 0, 0, h0, 0.0, float(start), 0.0)
    size = 1
    counter = 1
    expanded = 0
    found = False
    nbuf = np.empty(64 if implicit else 0, np.int32)
    while size > 0:
        f = hp[0, 0, 0]
        node = np.int64(hp[0, 0, 2])
        heap_pop(hp, 0, size)
        size -= 1
        gn = g[node]
        cx = centers[node, 0]
        cy = centers[node, 1]
        h_node = h_scale * math.hypot(cx - gx, cy - gy)
        if use_lm:
            h_node = _with_landmarks(h_node, lm, lm_steps, lm_cols, node, goal_levels)
        if f > gn + h_node:  # stale: a cheaper entry was pushed later
            continue
        if not reopen:
            if seen[node] == -stamp:
                continue
            seen[node] = -stamp
        expanded += 1
        if node == goal:
            found = True
            break
        if mode == MODE_OBJECTIVE:
            hn = half_side(level[node], depth, unit)
            sn = scale[node]
        else:
            hn = 0.0
            sn = 0.0
        if implicit:
            q0 = np.int64(0)
            q1 = np.int64(
                free_neighbours(node, ix, iy, level, zones, codes, depth, table, shift2, nbuf, _ZERO, _NO)
            )
            if q1 > nbuf.shape[0]:
                nbuf = np.empty(2 * q1, np.int32)
            free_neighbours(node, ix, iy, level, zones, codes, depth, table, shift2, nbuf, _ZERO, _YES)
        else:
            q0 = np.int64(indptr[node])
            q1 = np.int64(indptr[node + 1])
        for q in range(q0, q1):
            nb = np.int64(nbuf[q]) if implicit else np.int64(indices[q])  # heap entries stay int64
            if mode == MODE_STORED:
                cand = gn + weights[q]
            elif mode == MODE_PAPER:
                cand = gn + paper_weight(cx, cy, centers[nb, 0], centers[nb, 1], scale[nb])
            else:
                hb = half_side(level[nb], depth, unit)
                cand = gn + objective_weight(cx, cy, hn, sn, centers[nb, 0], centers[nb, 1], hb, scale[nb])
            if not reopen and seen[nb] == -stamp:
                continue
            if seen[nb] != stamp or cand < g[nb]:
                seen[nb] = stamp
                g[nb] = cand
                parent[nb] = node
                hh = h_scale * math.hypot(centers[nb, 0] - gx, centers[nb, 1] - gy)
                if use_lm:
                    hh = _with_landmarks(hh, lm, lm_steps, lm_cols, nb, goal_levels)
                    if hh == math.inf:
                        continue
                if size == hp.shape[1]:
                    hp = heap_grow(hp)
                heap_push(hp, 0, size, cand + hh, float(counter), float(nb), 0.0)
                size += 1
                counter += 1
    if not found:
        return np.empty(0, np.int64), math.inf, expanded
    n = 1
    v = np.int64(goal)
    while v != start:
        v = np.int64(parent[v])
        n += 1
    path = np.empty(n, np.int64)
    v = np.int64(goal)
    for k in range(n - 1, -1, -1):
        path[k] = v
        v = np.int64(parent[v])
    return path, g[goal], expanded


@njit(cache=True, nogil=True)
def _average_potential(node, centers, sx, sy, gx, gy, h_scale, lm, cols, steps, start_levels, goal_levels):  # type: ignore[no-untyped-def]
    """``(h_goal(node) - h_start(node)) / 2``: each ``h`` the larger of the Euclidean bound and
    the landmark bound over ``cols`` (levels of landmarks that reach both ends, so of every leaf
    either search labels: no unreached level is read)."""
    cx = centers[node, 0]
    cy = centers[node, 1]
    ht = h_scale * math.hypot(cx - gx, cy - gy)
    hs = h_scale * math.hypot(cx - sx, cy - sy)
    bt = 0.0
    bs = 0.0
    for j in range(cols.shape[0]):
        a = np.int64(lm[node, cols[j]])
        vt = (abs(a - goal_levels[j]) - 1) * steps[j]
        vs = (abs(a - start_levels[j]) - 1) * steps[j]
        bt = max(bt, vt)
        bs = max(bs, vs)
    return 0.5 * (max(ht, bt) - max(hs, bs))


@njit(cache=True, nogil=True)
def _edge_weight(mode, weights, q, scale, level, depth, unit, centers, a, b):  # type: ignore[no-untyped-def]
    """The objective weight of edge ``a -> b`` (CSR slot ``q`` when stored), as the searches add it."""
    if mode == MODE_STORED:
        return weights[q]
    return objective_weight(
        centers[a, 0],
        centers[a, 1],
        half_side(level[a], depth, unit),
        scale[a],
        centers[b, 0],
        centers[b, 1],
        half_side(level[b], depth, unit),
        scale[b],
    )


@njit(cache=True, nogil=True)
def bidirectional_kernel(  # type: ignore[no-untyped-def]
    indptr,
    indices,
    weights,
    mode,
    scale,
    level,
    depth,
    unit,
    centers,
    start,
    goal,
    h_scale,
    implicit,
    ix,
    iy,
    zones,
    codes,
    table,
    shift2,
    g_f,
    parent_f,
    seen_f,
    stamp_f,
    g_r,
    parent_r,
    seen_r,
    stamp_r,
    pot,
    lm,
    lm_steps,
    lm_cols,
):
    """Bidirectional A* for a symmetric cost; returns ``(path, cost, expanded)`` like :func:`astar_kernel`.

    Both searches run on the reduced costs of the average potential ``p(n) = (h_goal(n) -
    h_start(n)) / 2`` (Goldberg and Harrelson; Ikeda et al.): the forward search orders by
    ``g_f + p``, the reverse one (from the goal, over the same symmetric edges) by ``g_r - p``;
    each ``h`` is the larger of the Euclidean bound (``h_scale``) and, with landmark columns,
    the ALT bound. Each step expands the side whose smallest key is smaller; every label that
    improves is queued again (a node is reopened when a cheaper path reaches it), and a node
    labelled from both sides offers the meeting cost ``mu = g_f + g_r``. The search stops when
    the two smallest keys sum to at least ``mu + slack`` (or a side runs out).

    Exact: with consistent bounds ``p`` is consistent and ``slack = 0`` suffices. Stored
    landmark levels are floored, so each ALT bound lies less than two level steps below the
    exact (consistent) one; ``p`` then differs from a consistent potential by less than the
    largest step ``s``, so ``p(a) - p(b) <= d(a, b) + 2 s`` for any two leaves. While the
    optimal path is not found, it holds an open leaf with an optimal forward label before
    (or at) one with an optimal reverse label, whose keys sum to at most the optimum plus
    ``2 s``: ``slack = 2 s`` keeps the proof. A landmark that reaches exactly one end proves
    the ends disconnected (empty path at once); one that reaches neither is not used.

    The cost returned is the path's forward sum, as :func:`astar_kernel` adds it. ``mode`` is
    0 (``weights`` aligned with the CSR slots, symmetric) or 2 (objective weights computed);
    ``g_f``, ``parent_f``, ``seen_f``, ``stamp_f`` and the ``_r`` ones are two
    :func:`astar_kernel` workspaces; ``pot`` (a float per leaf) keeps each labelled leaf's
    potential (valid where either side's label is). ``expanded`` counts both sides.
    Releases the GIL.
    """
    if start == goal:
        path = np.empty(1, np.int64)
        path[0] = start
        return path, 0.0, 0
    sx = centers[start, 0]
    sy = centers[start, 1]
    gx = centers[goal, 0]
    gy = centers[goal, 1]
    # landmarks that reach both ends; one that reaches exactly one of them proves no path
    k = 0
    for j in range(lm_cols.shape[0]):
        a = lm[start, lm_cols[j]]
        b = lm[goal, lm_cols[j]]
        if (a == UNREACHED) != (b == UNREACHED):
            return np.empty(0, np.int64), math.inf, 0
        if a != UNREACHED:
            k += 1
    cols = np.empty(k, np.int64)
    steps = np.empty(k, np.float64)
    start_levels = np.empty(k, np.int64)
    goal_levels = np.empty(k, np.int64)
    slack = 0.0
    i = 0
    for j in range(lm_cols.shape[0]):
        c = lm_cols[j]
        if lm[start, c] != UNREACHED:
            cols[i] = c
            steps[i] = lm_steps[c]
            start_levels[i] = lm[start, c]
            goal_levels[i] = lm[goal, c]
            slack = max(slack, 2.0 * lm_steps[c])
            i += 1
    ends = (sx, sy, gx, gy, h_scale, lm, cols, steps, start_levels, goal_levels)
    p0 = _average_potential(start, centers, *ends)
    p1 = _average_potential(goal, centers, *ends)
    pot[start] = p0
    pot[goal] = p1
    g_f[start] = 0.0
    parent_f[start] = -1
    seen_f[start] = stamp_f
    g_r[goal] = 0.0
    parent_r[goal] = -1
    seen_r[goal] = stamp_r
    hp = np.empty((2, _HEAP_ROWS, 4), np.float64)  # plane 0 forward, 1 reverse
    heap_push(hp, 0, 0, p0, 0.0, float(start), 0.0)
    heap_push(hp, 1, 0, -p1, 1.0, float(goal), 0.0)
    sizes = np.ones(2, np.int64)
    counter = 2
    expanded = 0
    mu = math.inf
    meet = np.int64(-1)
    nbuf = np.empty(64 if implicit else 0, np.int32)
    while sizes[0] > 0 and sizes[1] > 0:
        top_f = hp[0, 0, 0]
        top_r = hp[1, 0, 0]
        if top_f + top_r >= mu + slack + 1e-12 * abs(mu):
            break
        if top_f <= top_r:  # this side's labels (o) and the other side's (x)
            side, g_o, seen_o, st_o, par_o, sign = 0, g_f, seen_f, stamp_f, parent_f, 1.0
            g_x, seen_x, st_x = g_r, seen_r, stamp_r
        else:
            side, g_o, seen_o, st_o, par_o, sign = 1, g_r, seen_r, stamp_r, parent_r, -1.0
            g_x, seen_x, st_x = g_f, seen_f, stamp_f
        node = np.int64(hp[side, 0, 2])
        gp = hp[side, 0, 3]
        heap_pop(hp, side, sizes[side])
        sizes[side] -= 1
        if gp > g_o[node]:  # stale: a cheaper entry was pushed later
            continue
        expanded += 1
        if implicit:
            q0 = np.int64(0)
            q1 = np.int64(
                free_neighbours(node, ix, iy, level, zones, codes, depth, table, shift2, nbuf, _ZERO, _NO)
            )
            if q1 > nbuf.shape[0]:
                nbuf = np.empty(2 * q1, np.int32)
            free_neighbours(node, ix, iy, level, zones, codes, depth, table, shift2, nbuf, _ZERO, _YES)
        else:
            q0 = np.int64(indptr[node])
            q1 = np.int64(indptr[node + 1])
        for q in range(q0, q1):
            nb = np.int64(nbuf[q]) if implicit else np.int64(indices[q])
            cand = gp + _edge_weight(mode, weights, q, scale, level, depth, unit, centers, node, nb)
            if seen_o[nb] == st_o:
                if cand >= g_o[nb]:
                    continue
                p = pot[nb]
            elif seen_x[nb] == st_x:
                p = pot[nb]
            else:
                p = _average_potential(nb, centers, *ends)
                pot[nb] = p
            seen_o[nb] = st_o
            g_o[nb] = cand
            par_o[nb] = node
            if sizes[side] == hp.shape[1]:
                hp = heap_grow(hp)
            heap_push(hp, side, sizes[side], cand + sign * p, float(counter), float(nb), cand)
            sizes[side] += 1
            counter += 1
            if seen_x[nb] == st_x and cand + g_x[nb] < mu:
                mu = cand + g_x[nb]
                meet = nb
    if meet < 0:
        return np.empty(0, np.int64), math.inf, expanded
    n = 1
    v = meet
    while v != start:
        v = np.int64(parent_f[v])
        n += 1
    m = n
    v = meet
    while v != goal:
        v = np.int64(parent_r[v])
        n += 1
    path = np.empty(n, np.int64)
    v = meet
    for i in range(m - 1, -1, -1):
        path[i] = v
        v = np.int64(parent_f[v])
    v = meet
    for i in range(m, n):
        v = np.int64(parent_r[v])
        path[i] = v
    cost = 0.0
    for i in range(n - 1):
        a = path[i]
        b = path[i + 1]
        slot = np.int64(-1)
        if mode == MODE_STORED:
            for qq in range(indptr[a], indptr[a + 1]):
                if indices[qq] == b:
                    slot = np.int64(qq)
                    break
        cost += _edge_weight(mode, weights, slot, scale, level, depth, unit, centers, a, b)
    return path, cost, expanded
