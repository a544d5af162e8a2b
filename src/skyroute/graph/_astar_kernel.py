"""Compiled kernel of :mod:`skyroute.graph.astar`."""

from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit

from skyroute.graph._adjacency_kernel import free_neighbours
from skyroute.graph._cost_kernel import half_side, objective_weight, paper_weight
from skyroute.graph._landmarks_kernel import landmark_bound

__all__ = ["MODE_OBJECTIVE", "MODE_PAPER", "MODE_STORED", "astar_kernel"]

MODE_STORED = 0
"""Edge weights are ``weights[q]``."""
MODE_PAPER = 1
"""Edge weights computed in the search: ``scale[b] |c_a - c_b|``."""
MODE_OBJECTIVE = 2
"""Edge weights computed in the search: ``scale[a] |c_a - p| + scale[b] |p - c_b|``."""


@njit(cache=True, nogil=True)
def _with_landmarks(h, lm, lm_steps, lm_cols, node, goal_levels):  # type: ignore[no-untyped-def]
    """``h`` or the landmark bound if larger (a call of its own: searches without landmarks
    keep the plain kernel's loop, which the inlined bound slowed by about 15 %)."""
    b = landmark_bound(lm, lm_steps, lm_cols, node, goal_levels)
    return b if b > h else h


@njit(cache=True, nogil=True)
def astar_kernel(  # type: ignore[no-untyped-def]
    indptr, indices, weights, mode, scale, level, depth, unit, centers, start, goal, h_scale,
    g, parent, seen, stamp, reopen, implicit, ix, iy, zones, codes, table, shift2,
    lm, lm_steps, lm_cols,
):  # fmt: skip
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
    heap = [(h0, np.int64(0), np.int64(start))]
    counter = 1
    expanded = 0
    found = False
    nbuf = np.empty(64 if implicit else 0, np.int32)
    while len(heap) > 0:
        f, _, node = heapq.heappop(heap)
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
                free_neighbours(node, ix, iy, level, zones, codes, depth, table, shift2, nbuf, 0, False)
            )
            if q1 > nbuf.shape[0]:
                nbuf = np.empty(2 * q1, np.int32)
            free_neighbours(node, ix, iy, level, zones, codes, depth, table, shift2, nbuf, 0, True)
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
                heapq.heappush(heap, (cand + hh, np.int64(counter), nb))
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
