"""Compiled kernels of the risk field (numba).

The plain-Python reference these are tested against lives in
``tests/reference.py``. All coordinates are relative to the field origin.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

__all__ = ["build_grid_lists", "evaluate", "point_in_part", "segment_d2"]


@njit(cache=True, inline="always")
def segment_d2(px, py, x1, y1, x2, y2, a, b, c):  # type: ignore[no-untyped-def]
    """Paper's Line unit: vector from the Euclidean foot point, then its A^-1 norm.

    Returns (d~^2, xbar_x, xbar_y).
    """
    dx = x2 - x1
    dy = y2 - y1
    l2 = dx * dx + dy * dy
    t = 0.0
    if l2 > 0.0:
        t = ((px - x1) * dx + (py - y1) * dy) / l2
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
    vx = px - (x1 + t * dx)
    vy = py - (y1 + t * dy)
    return a * vx * vx + 2.0 * b * vx * vy + c * vy * vy, vx, vy


@njit(cache=True, inline="always")
def point_in_part(px, py, seg, s0, s1):  # type: ignore[no-untyped-def]
    """Even-odd crossing test over the closed rings stored in ``seg[s0:s1]``."""
    inside = False
    for k in range(s0, s1):
        y1 = seg[k, 1]
        y2 = seg[k, 3]
        if (y1 > py) != (y2 > py):
            x1 = seg[k, 0]
            x2 = seg[k, 2]
            xint = x1 + (py - y1) * (x2 - x1) / (y2 - y1)
            if px < xint:
                inside = not inside
    return inside


@njit(cache=True)
def build_grid_lists(lo, hi, gx0, gy0, h, nx, ny):  # type: ignore[no-untyped-def]
    """CSR lists of the items whose boxes [lo, hi] overlap each grid cell.

    Items are listed in increasing index order inside each cell.
    """
    n = lo.shape[0]
    counts = np.zeros(nx * ny + 1, dtype=np.int64)
    ranges = np.empty((n, 4), dtype=np.int64)
    for k in range(n):
        ix0 = max(0, min(nx - 1, int(math.floor((lo[k, 0] - gx0) / h))))
        iy0 = max(0, min(ny - 1, int(math.floor((lo[k, 1] - gy0) / h))))
        ix1 = max(0, min(nx - 1, int(math.floor((hi[k, 0] - gx0) / h))))
        iy1 = max(0, min(ny - 1, int(math.floor((hi[k, 1] - gy0) / h))))
        ranges[k, 0] = ix0
        ranges[k, 1] = iy0
        ranges[k, 2] = ix1
        ranges[k, 3] = iy1
        for iy in range(iy0, iy1 + 1):
            for ix in range(ix0, ix1 + 1):
                counts[iy * nx + ix + 1] += 1
    offsets = np.cumsum(counts)
    fill = offsets[:-1].copy()
    idx = np.empty(offsets[-1], dtype=np.int64)
    for k in range(n):
        for iy in range(ranges[k, 1], ranges[k, 3] + 1):
            for ix in range(ranges[k, 0], ranges[k, 2] + 1):
                cell = iy * nx + ix
                idx[fill[cell]] = k
                fill[cell] += 1
    return offsets, idx


@njit(cache=True, inline="always")
def _nearest(px, py, part_ids, seg_ids, seg, seg_unit, ainv, part_seg, part_unit, part_bbox):  # type: ignore[no-untyped-def]
    """(d~^2, unit, xbar_x, xbar_y) of the closest of the listed polygon parts and segments."""
    for p in part_ids:
        if (
            px >= part_bbox[p, 0]
            and px <= part_bbox[p, 2]
            and py >= part_bbox[p, 1]
            and py <= part_bbox[p, 3]
        ):
            if point_in_part(px, py, seg, part_seg[p, 0], part_seg[p, 1]):
                return 0.0, part_unit[p], 0.0, 0.0
    best = np.inf
    bu = -1
    bvx = 0.0
    bvy = 0.0
    for k in seg_ids:
        u = seg_unit[k]
        d2, vx, vy = segment_d2(
            px, py, seg[k, 0], seg[k, 1], seg[k, 2], seg[k, 3], ainv[u, 0], ainv[u, 1], ainv[u, 2]
        )
        if d2 < best:
            best = d2
            bu = u
            bvx = vx
            bvy = vy
    return best, bu, bvx, bvy


@njit(cache=True, parallel=True)
def evaluate(  # type: ignore[no-untyped-def]
    pts,
    seg,
    seg_unit,
    ainv,
    part_seg,
    part_unit,
    part_bbox,
    gx0,
    gy0,
    h,
    nx,
    ny,
    cell_seg_off,
    cell_seg_idx,
    cell_part_off,
    cell_part_idx,
    cutoff,
    fallback,
    out_d2,
    out_vec,
    out_unit,
):
    """Minimum Mahalanobis distance over units at each point, with its unit and vector.

    Candidates come from the grid cell of the point. When the best candidate is
    at or beyond ``cutoff`` (or the point is off the grid) and ``fallback`` is
    set, every unit is searched, so the result is exact.
    """
    n = pts.shape[0]
    all_parts = np.arange(part_seg.shape[0])
    all_segs = np.arange(seg.shape[0])
    for i in prange(n):
        px = pts[i, 0]
        py = pts[i, 1]
        best = np.inf
        bu = -1
        bvx = 0.0
        bvy = 0.0
        fx = (px - gx0) / h
        fy = (py - gy0) / h
        if fx >= 0.0 and fy >= 0.0 and fx < nx and fy < ny:
            cell = int(fy) * nx + int(fx)
            best, bu, bvx, bvy = _nearest(
                px, py, cell_part_idx[cell_part_off[cell] : cell_part_off[cell + 1]],
                cell_seg_idx[cell_seg_off[cell] : cell_seg_off[cell + 1]],
                seg, seg_unit, ainv, part_seg, part_unit, part_bbox,
            )  # fmt: skip
        if fallback and best >= cutoff:
            best, bu, bvx, bvy = _nearest(
                px, py, all_parts, all_segs, seg, seg_unit, ainv, part_seg, part_unit, part_bbox
            )
        if best == 0.0:
            bvx = 0.0
            bvy = 0.0
        out_d2[i] = best
        out_vec[i, 0] = bvx
        out_vec[i, 1] = bvy
        out_unit[i] = bu
