"""Compiled kernels of :mod:`skyroute.route.smoothing`: the exact leaf walk of a segment.

The walk visits every leaf a segment crosses, in order, and returns the sum over those
leaves of ``scale[leaf]`` times the fraction of the segment inside the leaf (so times the
segment's length it is the segment's objective ``J``), or -1 when the segment meets a leaf of
zone 0 or below a minimum zone. With ``scale`` all ones it is the plain zone check.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from skyroute.decomposition.morton import locate_leaf

__all__ = ["leg_costs_kernel", "segment_cost_kernel", "segments_cost_kernel", "smooth_kernel"]

_ONE = np.int64(1)
"""1 as an int64 for kernel-to-kernel calls: a literal ``1`` is typed ``Literal[int](1)``, which
compiles the callee again (another specialisation) beside its ``int64`` one."""


@njit(cache=True, nogil=True)
def _walk(ax, ay, bx, by, tie_x, tie_y, min_zone, scale, codes, span, ixs, iys, zones, side):  # type: ignore[no-untyped-def]
    """Fraction-weighted ``scale`` of the leaves segment A->B (finest units) crosses; -1 if one
    of them has zone 0 or zone < ``min_zone``."""
    dx = bx - ax
    dy = by - ay
    sx = tie_x if dx == 0.0 else (1 if dx > 0.0 else -1)
    sy = tie_y if dy == 0.0 else (1 if dy > 0.0 else -1)
    cx = int(math.floor(ax)) if sx > 0 else int(math.ceil(ax)) - 1
    cy = int(math.floor(ay)) if sy > 0 else int(math.ceil(ay)) - 1
    acc = 0.0
    t_prev = 0.0
    for _ in range(8 * side + 8):
        if cx < 0 or cy < 0 or cx >= side or cy >= side:
            return -1.0
        leaf = locate_leaf(cx, cy, codes, span)
        if leaf < 0:
            return -1.0
        z = zones[leaf]
        if z == 0 or z < min_zone:
            return -1.0
        x0 = ixs[leaf]
        y0 = iys[leaf]
        s = span[leaf]
        tx = np.inf
        ty = np.inf
        if dx > 0.0:
            tx = (x0 + s - ax) / dx
        elif dx < 0.0:
            tx = (x0 - ax) / dx
        if dy > 0.0:
            ty = (y0 + s - ay) / dy
        elif dy < 0.0:
            ty = (y0 - ay) / dy
        t = min(tx, ty)
        if t >= 1.0:
            return acc + (1.0 - t_prev) * scale[leaf]
        if t > t_prev:
            acc += (t - t_prev) * scale[leaf]
            t_prev = t
        if tx < ty:  # leaves through a vertical edge
            cx = x0 + s if dx > 0.0 else x0 - 1
            yy = ay + t * dy
            cy_new = int(math.floor(yy)) if sy > 0 else int(math.ceil(yy)) - 1
            cy = min(max(cy_new, y0), y0 + s - 1)
        elif ty < tx:  # through a horizontal edge
            cy = y0 + s if dy > 0.0 else y0 - 1
            xx = ax + t * dx
            cx_new = int(math.floor(xx)) if sx > 0 else int(math.ceil(xx)) - 1
            cx = min(max(cx_new, x0), x0 + s - 1)
        else:  # through a corner: the diagonal leaf comes next
            cx = x0 + s if dx > 0.0 else x0 - 1
            cy = y0 + s if dy > 0.0 else y0 - 1
    return -1.0


@njit(cache=True, nogil=True)
def segment_cost_kernel(ax, ay, bx, by, min_zone, scale, codes, span, ixs, iys, zones, side):  # type: ignore[no-untyped-def]
    """``_walk`` of A->B; a segment along a grid line may use either side: the cheaper that
    qualifies. -1 when none qualifies."""
    if ax == bx or ay == by:
        best = -1.0
        for tx in (_ONE, -_ONE):
            for ty in (_ONE, -_ONE):
                c = _walk(ax, ay, bx, by, tx, ty, min_zone, scale, codes, span, ixs, iys, zones, side)
                if c >= 0.0 and (best < 0.0 or c < best):
                    best = c
        return best
    return _walk(ax, ay, bx, by, _ONE, _ONE, min_zone, scale, codes, span, ixs, iys, zones, side)


@njit(cache=True, nogil=True)
def segments_cost_kernel(units, idx, min_zone, scale, codes, span, ixs, iys, zones, side):  # type: ignore[no-untyped-def]
    """``segment_cost_kernel`` of the segments ``idx[q] -> idx[q] + 1`` of a polyline."""
    out = np.empty(idx.shape[0])
    for q in range(idx.shape[0]):
        k = idx[q]
        out[q] = segment_cost_kernel(
            units[k, 0],
            units[k, 1],
            units[k + 1, 0],
            units[k + 1, 1],
            min_zone,
            scale,
            codes,
            span,
            ixs,
            iys,
            zones,
            side,
        )
    return out


@njit(cache=True, nogil=True)
def leg_costs_kernel(pts, leg_cells, scale, codes, span, ixs, iys, zones, side):  # type: ignore[no-untyped-def]
    """Objective of each leg of a leaf path (finest units): the walk's, capped by the leg's own
    leaf (a leg lies in its leaf; the walk may credit a cheaper neighbour on a shared edge)."""
    n = pts.shape[0]
    out = np.empty(n - 1)
    for k in range(n - 1):
        ax = pts[k, 0]
        ay = pts[k, 1]
        bx = pts[k + 1, 0]
        by = pts[k + 1, 1]
        length = math.hypot(bx - ax, by - ay)
        c = segment_cost_kernel(ax, ay, bx, by, _ONE, scale, codes, span, ixs, iys, zones, side)
        own = scale[leg_cells[k]]
        out[k] = length * (own if c < 0.0 or c > own else c)
    return out


@njit(cache=True, nogil=True)
def smooth_kernel(pts, leg_zone, leg_cost, use_cost, max_misses, scale, codes, span, ixs, iys, zones, side):  # type: ignore[no-untyped-def]
    """Greedy line of sight: from each anchor, the farthest waypoint it may reach.

    A shortcut i -> j is allowed when it crosses no leaf of zone 0 or below the lowest zone of
    the sub-path it replaces and, with ``use_cost``, when its objective (walk times length) is
    at most the sub-path's (the sum of ``leg_cost``). A blocked shortcut ends the scan from i;
    with ``use_cost``, up to ``max_misses`` costlier ones in a row are skipped.
    """
    n = pts.shape[0]
    keep = np.zeros(n, dtype=np.bool_)
    keep[0] = True
    keep[n - 1] = True
    prefix = np.zeros(n)
    for k in range(n - 1):
        prefix[k + 1] = prefix[k] + leg_cost[k]
    i = 0
    while i < n - 1:
        best = i + 1
        mz = leg_zone[i]
        misses = 0
        for j in range(i + 2, n):
            if leg_zone[j - 1] < mz:
                mz = leg_zone[j - 1]
            ax = pts[i, 0]
            ay = pts[i, 1]
            bx = pts[j, 0]
            by = pts[j, 1]
            c = segment_cost_kernel(ax, ay, bx, by, mz, scale, codes, span, ixs, iys, zones, side)
            if c < 0.0:
                break
            if not use_cost:
                best = j
                continue
            if c * math.hypot(bx - ax, by - ay) <= (prefix[j] - prefix[i]) * (1.0 + 1e-12):
                best = j
                misses = 0
            else:
                misses += 1
                if misses > max_misses:
                    break
        keep[best] = True
        i = best
    return keep
