"""Compiled kernels of :mod:`skyroute.route.smoothing`: the exact leaf walk of a segment."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from skyroute.decomposition.morton import locate_leaf

__all__ = ["segment_allowed_kernel", "smooth_kernel"]


@njit(cache=True)
def _walk(ax, ay, bx, by, tie_x, tie_y, min_zone, codes, span, ixs, iys, zones, side):  # type: ignore[no-untyped-def]
    """True if every leaf the segment A->B (finest units) crosses has zone >= min_zone > 0."""
    dx = bx - ax
    dy = by - ay
    sx = tie_x if dx == 0.0 else (1 if dx > 0.0 else -1)
    sy = tie_y if dy == 0.0 else (1 if dy > 0.0 else -1)
    cx = int(math.floor(ax)) if sx > 0 else int(math.ceil(ax)) - 1
    cy = int(math.floor(ay)) if sy > 0 else int(math.ceil(ay)) - 1
    for _ in range(8 * side + 8):
        if cx < 0 or cy < 0 or cx >= side or cy >= side:
            return False
        leaf = locate_leaf(cx, cy, codes, span)
        if leaf < 0:
            return False
        z = zones[leaf]
        if z == 0 or z < min_zone:
            return False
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
            return True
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
    return False


@njit(cache=True)
def segment_allowed_kernel(ax, ay, bx, by, min_zone, codes, span, ixs, iys, zones, side):  # type: ignore[no-untyped-def]
    if ax == bx or ay == by:  # along a grid line: either side may carry it
        for tx in (1, -1):
            for ty in (1, -1):
                if _walk(ax, ay, bx, by, tx, ty, min_zone, codes, span, ixs, iys, zones, side):
                    return True
        return False
    return _walk(ax, ay, bx, by, 1, 1, min_zone, codes, span, ixs, iys, zones, side)


@njit(cache=True)
def smooth_kernel(pts, leg_zone, codes, span, ixs, iys, zones, side):  # type: ignore[no-untyped-def]
    """Greedy line-of-sight: from each anchor, the farthest waypoint it may reach."""
    n = pts.shape[0]
    keep = np.zeros(n, dtype=np.bool_)
    keep[0] = True
    keep[n - 1] = True
    i = 0
    while i < n - 1:
        best = i + 1
        mz = leg_zone[i]
        for j in range(i + 2, n):
            if leg_zone[j - 1] < mz:
                mz = leg_zone[j - 1]
            if segment_allowed_kernel(
                pts[i, 0], pts[i, 1], pts[j, 0], pts[j, 1], mz, codes, span, ixs, iys, zones, side
            ):
                best = j
            else:
                break
        keep[best] = True
        i = best
    return keep
