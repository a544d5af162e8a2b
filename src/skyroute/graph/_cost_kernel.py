"""Compiled kernels of :mod:`skyroute.graph.cost`: the edge weights of both cost models.

The per-edge formulas are inline functions shared with the A* kernel
(:mod:`skyroute.graph._astar_kernel`), which computes the weights during the search
when they are not stored: the same operations in the same order, so the same bits.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

__all__ = ["objective_weight", "objective_weights_kernel", "paper_weight", "paper_weights_kernel"]


@njit(cache=True, nogil=True, inline="always")
def paper_weight(ax, ay, bx, by, sb):  # type: ignore[no-untyped-def]
    """``s_b * |c_a - c_b|``: the paper's edge weight (target leaf's scale)."""
    return sb * math.hypot(ax - bx, ay - by)


@njit(cache=True, nogil=True, inline="always")
def objective_weight(ax, ay, ha, sa, bx, by, hb, sb):  # type: ignore[no-untyped-def]
    """``s_a |c_a - p| + s_b |p - c_b|``, ``p`` the midpoint of the leaves' shared edge or corner.

    ``ha``, ``hb`` are the half sides [m]; ``s_a``, ``s_b`` the cost per metre in each leaf.
    """
    px = 0.5 * (max(ax - ha, bx - hb) + min(ax + ha, bx + hb))
    py = 0.5 * (max(ay - ha, by - hb) + min(ay + ha, by + hb))
    return math.hypot(ax - px, ay - py) * sa + math.hypot(px - bx, py - by) * sb


@njit(cache=True, nogil=True, inline="always")
def half_side(level, depth, unit):  # type: ignore[no-untyped-def]
    """Half the side [m] of a leaf at ``level`` (``span * unit / 2``, as ``Decomposition.sizes``)."""
    span = np.int64(1) << (depth - np.int64(level))
    return 0.5 * (span * unit)


@njit(cache=True, nogil=True, parallel=True)
def paper_weights_kernel(indptr, indices, centers, scale):  # type: ignore[no-untyped-def]
    """:func:`paper_weight` of every edge i -> j, aligned with ``indices``."""
    n = indptr.shape[0] - 1
    w = np.empty(indices.shape[0])
    for i in prange(n):
        cx = centers[i, 0]
        cy = centers[i, 1]
        for q in range(indptr[i], indptr[i + 1]):
            j = indices[q]
            w[q] = paper_weight(cx, cy, centers[j, 0], centers[j, 1], scale[j])
    return w


@njit(cache=True, nogil=True, parallel=True)
def objective_weights_kernel(indptr, indices, centers, level, depth, unit, scale):  # type: ignore[no-untyped-def]
    """:func:`objective_weight` of every edge i -> j, aligned with ``indices``."""
    n = indptr.shape[0] - 1
    w = np.empty(indices.shape[0])
    for i in prange(n):
        cx = centers[i, 0]
        cy = centers[i, 1]
        hi = half_side(level[i], depth, unit)
        si = scale[i]
        for q in range(indptr[i], indptr[i + 1]):
            j = indices[q]
            hj = half_side(level[j], depth, unit)
            w[q] = objective_weight(cx, cy, hi, si, centers[j, 0], centers[j, 1], hj, scale[j])
    return w
