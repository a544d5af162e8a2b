"""Compiled kernel of :mod:`skyroute.graph.astar`."""

from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit

__all__ = ["astar_kernel"]


@njit(cache=True)
def astar_kernel(indptr, indices, weights, centers, start, goal, h_scale, g, parent):  # type: ignore[no-untyped-def]
    gx = centers[goal, 0]
    gy = centers[goal, 1]
    g[start] = 0.0
    h0 = h_scale * math.hypot(centers[start, 0] - gx, centers[start, 1] - gy)
    heap = [(h0, 0, start)]
    counter = 1
    expanded = 0
    while len(heap) > 0:
        f, _, node = heapq.heappop(heap)
        gn = g[node]
        hn = h_scale * math.hypot(centers[node, 0] - gx, centers[node, 1] - gy)
        if f > gn + hn:  # stale entry: a cheaper one was pushed later
            continue
        expanded += 1
        if node == goal:
            break
        for q in range(indptr[node], indptr[node + 1]):
            nb = np.int64(indices[q])  # int32 CSR indices; heap entries stay int64
            cand = gn + weights[q]
            if cand < g[nb]:
                g[nb] = cand
                parent[nb] = node
                hb = h_scale * math.hypot(centers[nb, 0] - gx, centers[nb, 1] - gy)
                heapq.heappush(heap, (cand + hb, counter, nb))
                counter += 1
    return expanded
