"""Compiled kernels of :mod:`skyroute.graph.landmarks`: one-to-all Dijkstra, quantisation, bound."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from skyroute.graph._adjacency_kernel import _NO, _YES, _ZERO, free_neighbours
from skyroute.graph._cost_kernel import half_side, objective_weight
from skyroute.graph._heap_kernel import heap_grow, heap_pop, heap_push

__all__ = [
    "MAX_LEVEL",
    "UNREACHED",
    "dijkstra_kernel",
    "landmark_bound",
    "nearest_free_leaf",
    "quantise_kernel",
]

UNREACHED = 65535
"""Stored level of a leaf the landmark cannot reach (another component, or zone 0)."""
MAX_LEVEL = 65534
"""Largest stored distance level: the farthest reached leaf of each landmark."""


@njit(cache=True, nogil=True)
def dijkstra_kernel(  # type: ignore[no-untyped-def]
    indptr,
    indices,
    weights,
    scale,
    level,
    depth,
    unit,
    centers,
    source,
    dist,
    implicit,
    ix,
    iy,
    zones,
    codes,
    table,
    shift2,
):
    """Objective-cost distances [m] from leaf ``source`` to every leaf, written to ``dist``.

    ``dist`` (L,) float64 is overwritten (``inf`` where unreached). Edge weights are
    ``weights[q]`` when given (aligned with ``indices``), else computed with the cost
    kernel's objective formula from ``scale``, ``level``, ``depth`` and ``unit`` [m] (the
    same bits). With ``implicit`` the neighbours come from Morton lookups, as in the A*
    kernel. Returns the number of settled leaves. Releases the GIL.
    """
    dist[:] = math.inf
    dist[source] = 0.0
    hp = np.empty((1, 1024, 4), np.float64)  # rows (d, node, node, 0): heapq's (d, node) order
    heap_push(hp, 0, 0, 0.0, float(source), float(source), 0.0)
    size = 1
    settled = 0
    stored = weights.shape[0] > 0
    nbuf = np.empty(64 if implicit else 0, np.int32)
    while size > 0:
        d = hp[0, 0, 0]
        node = np.int64(hp[0, 0, 2])
        heap_pop(hp, 0, size)
        size -= 1
        if d > dist[node]:  # stale: settled through a cheaper entry
            continue
        settled += 1
        cx = centers[node, 0]
        cy = centers[node, 1]
        hn = half_side(level[node], depth, unit)
        sn = scale[node]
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
            if stored:
                c = d + weights[q]
            else:
                hb = half_side(level[nb], depth, unit)
                c = d + objective_weight(cx, cy, hn, sn, centers[nb, 0], centers[nb, 1], hb, scale[nb])
            if c < dist[nb]:
                dist[nb] = c
                if size == hp.shape[1]:
                    hp = heap_grow(hp)
                heap_push(hp, 0, size, c, float(nb), float(nb), 0.0)
                size += 1
    return settled


@njit(cache=True, nogil=True)
def quantise_kernel(dist, out, col):  # type: ignore[no-untyped-def]
    """Write ``floor(dist / step)`` into ``out[:, col]`` (uint16); return ``step`` [m].

    ``step`` is the largest finite distance / :data:`MAX_LEVEL` (1 when every reached leaf is
    at 0), so a stored level ``q`` means ``q * step <= d < (q + 1) * step``; unreached
    leaves get :data:`UNREACHED`.
    """
    top = 0.0
    for i in range(dist.shape[0]):
        d = dist[i]
        if d != math.inf and d > top:
            top = d
    step = top / MAX_LEVEL if top > 0.0 else 1.0
    for i in range(dist.shape[0]):
        d = dist[i]
        if d == math.inf:
            out[i, col] = UNREACHED
        else:
            out[i, col] = np.uint16(min(float(MAX_LEVEL), math.floor(d / step)))
    return step


@njit(cache=True, nogil=True, inline="always")
def landmark_bound(lm, steps, cols, node, goal_levels):  # type: ignore[no-untyped-def]
    """Largest ALT lower bound on the cost from ``node`` to the goal over landmarks ``cols`` [m].

    ``goal_levels[j]`` is the goal's stored level for landmark ``cols[j]``. For a symmetric
    cost, ``|d(L, g) - d(L, n)| <= d(n, g)`` (triangle inequality); with floored levels
    ``|q_g - q_n| - 1`` steps never exceed it. A landmark that reaches exactly one of the
    two proves them disconnected: ``inf``.
    """
    h = 0.0
    for j in range(cols.shape[0]):
        a = np.int64(lm[node, cols[j]])
        b = goal_levels[j]
        if a == UNREACHED or b == UNREACHED:
            if a != b:
                return math.inf
            continue
        k = abs(a - b) - 1
        if k > 0:
            v = k * steps[cols[j]]
            if v > h:
                h = v
    return h


@njit(cache=True, nogil=True)
def nearest_free_leaf(px, py, centers, zones):  # type: ignore[no-untyped-def]
    """Index of the free leaf whose centre is nearest (x, y) [m], or -1 when none is free."""
    best = -1
    bd = math.inf
    for i in range(zones.shape[0]):
        if zones[i] > 0:
            d = math.hypot(centers[i, 0] - px, centers[i, 1] - py)
            if d < bd:
                bd = d
                best = i
    return best
