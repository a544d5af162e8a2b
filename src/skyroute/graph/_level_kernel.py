"""Compiled kernel of :mod:`skyroute.graph.level_graph`: A* from the ground to the ground."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from skyroute.graph._heap_kernel import heap_grow, heap_pop, heap_push

__all__ = ["level_astar_kernel"]

_HEAP_ROWS = 1024


@njit(cache=True, nogil=True)
def level_astar_kernel(  # type: ignore[no-untyped-def]
    indptr,
    indices,
    weights,
    centers,
    node_z,
    src_nodes,
    src_cost,
    dst_nodes,
    dst_cost,
    gx,
    gy,
    h_scale,
    h_down,
    g,
    parent,
    seen,
    stamp,
):
    """A* over a CSR graph with stored weights, from a virtual source to a virtual target.

    The source (the ground at the start) has edges to ``src_nodes`` costing ``src_cost``;
    ``dst_nodes`` have edges costing ``dst_cost`` to the target (the ground at the goal
    ``(gx, gy)``). The heuristic of node ``n`` is ``h_scale |c_n - goal| + h_down z_n``
    (horizontal distance times the smallest cost per metre, plus the descent still to come),
    consistent when every edge costs at least ``h_scale`` times its horizontal displacement
    plus ``h_down`` times its descent. Returns ``(path, cost, expanded)``: the nodes from the
    take-off node to the landing node; an empty path when no landing is reachable. ``g``,
    ``parent`` and ``seen`` are a reusable workspace (entries valid where ``seen == stamp``).
    """
    n = indptr.shape[0] - 1
    hp = np.empty((1, _HEAP_ROWS, 4), np.float64)
    size = 0
    counter = 0
    for i in range(src_nodes.shape[0]):
        s = np.int64(src_nodes[i])
        c = src_cost[i]
        if seen[s] == stamp and g[s] <= c:
            continue
        seen[s] = stamp
        g[s] = c
        parent[s] = -1
        h = h_scale * math.hypot(centers[s, 0] - gx, centers[s, 1] - gy) + h_down * node_z[s]
        if size == hp.shape[1]:
            hp = heap_grow(hp)
        heap_push(hp, 0, size, c + h, float(counter), float(s), 0.0)
        size += 1
        counter += 1
    best = math.inf
    last = np.int64(-1)
    expanded = 0
    while size > 0:
        f = hp[0, 0, 0]
        node = np.int64(hp[0, 0, 2])
        heap_pop(hp, 0, size)
        size -= 1
        if node == n:  # the target: every other entry is at least as costly
            break
        gn = g[node]
        h_node = h_scale * math.hypot(centers[node, 0] - gx, centers[node, 1] - gy) + h_down * node_z[node]
        if f > gn + h_node:  # stale
            continue
        expanded += 1
        for i in range(dst_nodes.shape[0]):
            if dst_nodes[i] == node:
                cand = gn + dst_cost[i]
                if cand < best:
                    best = cand
                    last = node
                    if size == hp.shape[1]:
                        hp = heap_grow(hp)
                    heap_push(hp, 0, size, cand, float(counter), float(n), 0.0)
                    size += 1
                    counter += 1
        for q in range(indptr[node], indptr[node + 1]):
            nb = np.int64(indices[q])
            cand = gn + weights[q]
            if seen[nb] != stamp or cand < g[nb]:
                seen[nb] = stamp
                g[nb] = cand
                parent[nb] = node
                hh = h_scale * math.hypot(centers[nb, 0] - gx, centers[nb, 1] - gy) + h_down * node_z[nb]
                if size == hp.shape[1]:
                    hp = heap_grow(hp)
                heap_push(hp, 0, size, cand + hh, float(counter), float(nb), 0.0)
                size += 1
                counter += 1
    if last < 0:
        return np.empty(0, np.int64), math.inf, expanded
    m = 1
    v = last
    while parent[v] >= 0:
        v = np.int64(parent[v])
        m += 1
    path = np.empty(m, np.int64)
    v = last
    for k in range(m - 1, -1, -1):
        path[k] = v
        v = np.int64(parent[v])
    return path, best, expanded
