"""Compiled kernels of :mod:`skyroute.route.planner`."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["nearest_free_point"]


@njit(cache=True, nogil=True)
def nearest_free_point(px, py, ix, iy, level, zones, depth, ox, oy, unit, xmin, ymin, xmax, ymax):  # type: ignore[no-untyped-def]
    """Nearest point to ``(px, py)`` [m] of any free leaf's closed square, pulled slightly inside it.

    The point is kept inside the extent (the root square may reach beyond it).
    Returns ``(leaf, qx, qy, distance)``; leaf -1 when there is no free leaf. Ties go
    to the lowest leaf index.
    """
    best = np.inf
    bk = -1
    bx = 0.0
    by = 0.0
    for i in range(ix.shape[0]):
        if zones[i] == 0:
            continue
        span = np.int64(1) << (depth - np.int64(level[i]))
        h = 0.5 * (span * unit)
        cx = ox + (ix[i] + 0.5 * span) * unit
        cy = oy + (iy[i] + 0.5 * span) * unit
        inset = min(1e-3, 0.25 * h)
        lox = max(cx - (h - inset), xmin)
        loy = max(cy - (h - inset), ymin)
        hix = min(cx + (h - inset), xmax)
        hiy = min(cy + (h - inset), ymax)
        if lox > hix or loy > hiy:
            continue
        qx = min(max(px, lox), hix)
        qy = min(max(py, loy), hiy)
        d = math.hypot(qx - px, qy - py)
        if d < best:
            best = d
            bk = i
            bx = qx
            by = qy
    return bk, bx, by, best
