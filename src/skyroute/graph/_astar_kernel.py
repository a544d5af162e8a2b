"""Compiled kernel of :mod:`skyroute.graph.astar`."""

from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit

__all__ = ["astar_kernel"]


@njit(cache=True, nogil=True)
def astar_kernel(indptr, indices, weights, scale, centers, start, goal, h_scale, g, parent, seen, stamp):  # type: ignore[no-untyped-def]
    """A* with lazy deletion; returns ``(path, cost, expanded)`` (empty path if unreachable).

    Edge weights are ``weights[q]`` when ``weights`` is not empty, else computed on the
    fly as ``scale[j] * |c_i - c_j|`` (bit for bit what :func:`~skyroute.graph.cost.edge_weights`
    stores). ``g``, ``parent`` and ``seen`` are a reusable workspace: an entry is valid
    only where ``seen == stamp``, so a query costs what it expands, not the graph size.
    """
    explicit = weights.shape[0] > 0
    gx = centers[goal, 0]
    gy = centers[goal, 1]
    g[start] = 0.0
    parent[start] = -1
    seen[start] = stamp
    h0 = h_scale * math.hypot(centers[start, 0] - gx, centers[start, 1] - gy)
    heap = [(h0, np.int64(0), np.int64(start))]
    counter = 1
    expanded = 0
    found = False
    while len(heap) > 0:
        f, _, node = heapq.heappop(heap)
        gn = g[node]
        cx = centers[node, 0]
        cy = centers[node, 1]
        if f > gn + h_scale * math.hypot(cx - gx, cy - gy):  # stale: a cheaper entry was pushed later
            continue
        expanded += 1
        if node == goal:
            found = True
            break
        for q in range(indptr[node], indptr[node + 1]):
            nb = np.int64(indices[q])
            if explicit:
                cand = gn + weights[q]
            else:
                cand = gn + scale[nb] * math.hypot(cx - centers[nb, 0], cy - centers[nb, 1])
            if seen[nb] != stamp or cand < g[nb]:
                seen[nb] = stamp
                g[nb] = cand
                parent[nb] = node
                hb = h_scale * math.hypot(centers[nb, 0] - gx, centers[nb, 1] - gy)
                heapq.heappush(heap, (cand + hb, np.int64(counter), nb))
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
