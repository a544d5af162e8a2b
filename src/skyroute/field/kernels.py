"""Compiled kernels of the risk field (numba).

The plain-Python reference these are tested against lives in
``tests/reference.py``. All coordinates are relative to the field origin.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

__all__ = [
    "PARALLEL_MIN_POINTS",
    "build_grid_lists",
    "ellipse_d2",
    "evaluate",
    "evaluate_serial",
    "gradient",
    "gradient_serial",
    "point_in_part",
    "segment_d2",
]


@njit(cache=True, inline="always")
def _segment_foot(px, py, x1, y1, x2, y2):  # type: ignore[no-untyped-def]
    """Paper's Euclidean foot parameter ``t`` (clamped to [0, 1]) on segment 1-2 and ``x - foot``."""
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
    return t, px - (x1 + t * dx), py - (y1 + t * dy)


@njit(cache=True, inline="always")
def segment_d2(px, py, x1, y1, x2, y2, a, b, c):  # type: ignore[no-untyped-def]
    """Paper's Line unit: vector from the Euclidean foot point, then its A^-1 norm.

    Returns (d~^2, xbar_x, xbar_y).
    """
    _, vx, vy = _segment_foot(px, py, x1, y1, x2, y2)
    return a * vx * vx + 2.0 * b * vx * vy + c * vy * vy, vx, vy


@njit(cache=True, inline="always")
def ellipse_d2(px, py, e, a, b, c):  # type: ignore[no-untyped-def]
    """Ellipse unit (row ``e`` of the ellipse table): radial offset from the boundary.

    ``xbar = (x - c) (1 - 1 / k)`` with ``k = ||S^-1 (x - c)||``, zero inside
    (``k <= 1``). Returns (d~^2, xbar_x, xbar_y).
    """
    ux = px - e[0]
    uy = py - e[1]
    zx = e[6] * ux + e[7] * uy
    zy = e[8] * ux + e[9] * uy
    k = math.sqrt(zx * zx + zy * zy)
    if k <= 1.0:
        return 0.0, 0.0, 0.0
    f = 1.0 - 1.0 / k
    vx = f * ux
    vy = f * uy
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
def _nearest(
    px, py, part_ids, seg_ids, ell_ids, seg, seg_unit, ainv, part_seg, part_unit, part_bbox, ell, ell_unit
):  # type: ignore[no-untyped-def]
    """(d~^2, unit, xbar_x, xbar_y, component) of the closest listed part, segment or ellipse.

    ``component`` is the segment index (>= 0), ``-2 - e`` for ellipse ``e``, or
    -1 inside a filled polygon (or when nothing is listed). Ties go to the
    lowest unit index.
    """
    for p in part_ids:
        if (
            px >= part_bbox[p, 0]
            and px <= part_bbox[p, 2]
            and py >= part_bbox[p, 1]
            and py <= part_bbox[p, 3]
        ):
            if point_in_part(px, py, seg, part_seg[p, 0], part_seg[p, 1]):
                return 0.0, part_unit[p], 0.0, 0.0, -1
    best = np.inf
    bu = -1
    bvx = 0.0
    bvy = 0.0
    comp = -1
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
            comp = k
    for e in ell_ids:
        u = ell_unit[e]
        d2, vx, vy = ellipse_d2(px, py, ell[e], ainv[u, 0], ainv[u, 1], ainv[u, 2])
        if d2 < best or (d2 == best and u < bu):
            best = d2
            bu = u
            bvx = vx
            bvy = vy
            comp = -2 - e
    return best, bu, bvx, bvy, comp


@njit(cache=True, parallel=True)
def evaluate(  # type: ignore[no-untyped-def]
    pts,
    seg,
    seg_unit,
    ainv,
    part_seg,
    part_unit,
    part_bbox,
    ell,
    ell_unit,
    gx0,
    gy0,
    h,
    nx,
    ny,
    cell_seg_off,
    cell_seg_idx,
    cell_part_off,
    cell_part_idx,
    cell_ell_off,
    cell_ell_idx,
    cutoff,
    fallback,
    out_d2,
    out_vec,
    out_unit,
    out_comp,
):
    """Minimum Mahalanobis distance over units at each point, with its unit, vector and component.

    Candidates come from the grid cell of the point. When the best candidate is
    at or beyond ``cutoff`` (or the point is off the grid) and ``fallback`` is
    set, every unit is searched, so the result is exact. ``out_comp`` names the
    component that attains the minimum (see :func:`_nearest`), for :func:`gradient`.
    """
    n = pts.shape[0]
    all_parts = np.arange(part_seg.shape[0])
    all_segs = np.arange(seg.shape[0])
    all_ells = np.arange(ell.shape[0])
    for i in prange(n):
        px = pts[i, 0]
        py = pts[i, 1]
        best = np.inf
        bu = -1
        bvx = 0.0
        bvy = 0.0
        comp = -1
        fx = (px - gx0) / h
        fy = (py - gy0) / h
        if fx >= 0.0 and fy >= 0.0 and fx < nx and fy < ny:
            cell = int(fy) * nx + int(fx)
            best, bu, bvx, bvy, comp = _nearest(
                px, py, cell_part_idx[cell_part_off[cell] : cell_part_off[cell + 1]],
                cell_seg_idx[cell_seg_off[cell] : cell_seg_off[cell + 1]],
                cell_ell_idx[cell_ell_off[cell] : cell_ell_off[cell + 1]],
                seg, seg_unit, ainv, part_seg, part_unit, part_bbox, ell, ell_unit,
            )  # fmt: skip
        if fallback and best >= cutoff:
            best, bu, bvx, bvy, comp = _nearest(
                px, py, all_parts, all_segs, all_ells, seg, seg_unit, ainv, part_seg, part_unit,
                part_bbox, ell, ell_unit,
            )  # fmt: skip
        if best == 0.0:
            bvx = 0.0
            bvy = 0.0
        out_d2[i] = best
        out_vec[i, 0] = bvx
        out_vec[i, 1] = bvy
        out_unit[i] = bu
        out_comp[i] = comp


@njit(cache=True, parallel=True)
def gradient(pts, comp, unit, seg, ainv, ell, out):  # type: ignore[no-untyped-def]
    """Gradient of d~^2 of the component ``comp[i]`` at each point (zero where d~^2 is 0).

    Line component (paper's Euclidean foot point ``t``): ``xbar = x - x1 - t d``;
    for ``0 < t < 1`` the Jacobian is ``I - d d^T / |d|^2``, at a clamped end
    (``t`` = 0 or 1, a point unit) it is ``I``. Ellipse component:
    ``xbar = u (1 - 1 / k)``, ``u = x - c``, ``k = ||S^-1 u||``, with Jacobian
    ``(1 - 1/k) I + u (grad k)^T / k^2`` and ``grad k = S^-T S^-1 u / k``. In both
    cases ``grad d~^2 = 2 J^T A^-1 xbar``.
    """
    n = pts.shape[0]
    for i in prange(n):
        gx = 0.0
        gy = 0.0
        k = comp[i]
        if k != -1:
            u = unit[i]
            a = ainv[u, 0]
            b = ainv[u, 1]
            c = ainv[u, 2]
            px = pts[i, 0]
            py = pts[i, 1]
            if k >= 0:
                x1 = seg[k, 0]
                y1 = seg[k, 1]
                dx = seg[k, 2] - x1
                dy = seg[k, 3] - y1
                l2 = dx * dx + dy * dy
                t, vx, vy = _segment_foot(px, py, x1, y1, seg[k, 2], seg[k, 3])
                qx = a * vx + b * vy
                qy = b * vx + c * vy
                if l2 > 0.0 and t > 0.0 and t < 1.0:
                    proj = (qx * dx + qy * dy) / l2
                    qx -= proj * dx
                    qy -= proj * dy
                gx = 2.0 * qx
                gy = 2.0 * qy
            else:
                e = -2 - k
                ux = px - ell[e, 0]
                uy = py - ell[e, 1]
                zx = ell[e, 6] * ux + ell[e, 7] * uy
                zy = ell[e, 8] * ux + ell[e, 9] * uy
                kk = math.sqrt(zx * zx + zy * zy)
                if kk > 1.0:
                    f = 1.0 - 1.0 / kk
                    vx = f * ux
                    vy = f * uy
                    qx = a * vx + b * vy
                    qy = b * vx + c * vy
                    # grad k = S^-T z / k
                    kx = (ell[e, 6] * zx + ell[e, 8] * zy) / kk
                    ky = (ell[e, 7] * zx + ell[e, 9] * zy) / kk
                    uq = (ux * qx + uy * qy) / (kk * kk)
                    gx = 2.0 * (f * qx + kx * uq)
                    gy = 2.0 * (f * qy + ky * uq)
        out[i, 0] = gx
        out[i, 1] = gy


# Serial twins for small inputs: a parallel region costs more than the work below a few
# thousand points (and on a loaded machine far more), so the wrappers pick by size.
PARALLEL_MIN_POINTS = 4096
"""Inputs with fewer points run the serial kernels (results are identical)."""

evaluate_serial = njit(cache=True)(evaluate.py_func)
gradient_serial = njit(cache=True)(gradient.py_func)
