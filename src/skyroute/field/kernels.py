"""Compiled kernels of the risk field (numba).

The plain-Python reference these are tested against lives in
``tests/reference.py``. All coordinates are relative to the field origin.

The kernels are serial, one compilation each: a parallel ``evaluate`` and ``gradient`` beside
serial twins for small inputs were three times the compile time of a first run's field (issue
28, ``benchmarks/bench_cold_start.py``) for at most the second core on large inputs. On an idle
2-core machine the parallel kernels made ``benchmarks/bench_planner.py``'s refined queries about
10 % faster (7.7-8.3 ms median against 8.8-9.1 ms serial, 2026-12-15); on a loaded one their
threads made them several times slower (issue 28: 895-1212 ms against 107-137 ms at load 14-20,
and seven times the CPU). Processes that plan in parallel (batch and service workers) run one
numba thread anyway.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "build_grid_lists",
    "ellipse_d2",
    "evaluate",
    "gradient",
    "point_in_part",
    "prune_grid_lists",
    "prune_part_lists",
    "segment_d2",
]


@njit(cache=True, nogil=True, inline="always")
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


@njit(cache=True, nogil=True, inline="always")
def segment_d2(px, py, x1, y1, x2, y2, a, b, c):  # type: ignore[no-untyped-def]
    """Paper's Line unit: vector from the Euclidean foot point, then its A^-1 norm.

    Returns (d~^2, xbar_x, xbar_y).
    """
    _, vx, vy = _segment_foot(px, py, x1, y1, x2, y2)
    return a * vx * vx + 2.0 * b * vx * vy + c * vy * vy, vx, vy


@njit(cache=True, nogil=True, inline="always")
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


@njit(cache=True, nogil=True, inline="always")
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


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True, inline="always")
def _point_segment_d2(px, py, x1, y1, x2, y2):  # type: ignore[no-untyped-def]
    """Squared Euclidean distance from a point to the segment 1-2."""
    _, vx, vy = _segment_foot(px, py, x1, y1, x2, y2)
    return vx * vx + vy * vy


@njit(cache=True, nogil=True, inline="always")
def _box_segment_d2_range(x0, y0, x1, y1, sx1, sy1, sx2, sy2):  # type: ignore[no-untyped-def]
    """(min, max) over the box [x0, x1] x [y0, y1] of the squared distance to segment s.

    The maximum of a convex function over the box is at a corner; the minimum is 0 when
    the segment meets the box (separating axes x, y and the segment's normal), else it
    is attained at a vertex of one of the two (a segment end or a box corner).
    """
    c0 = _point_segment_d2(x0, y0, sx1, sy1, sx2, sy2)
    c1 = _point_segment_d2(x1, y0, sx1, sy1, sx2, sy2)
    c2 = _point_segment_d2(x0, y1, sx1, sy1, sx2, sy2)
    c3 = _point_segment_d2(x1, y1, sx1, sy1, sx2, sy2)
    hi = max(max(c0, c1), max(c2, c3))
    meets = min(sx1, sx2) <= x1 and max(sx1, sx2) >= x0 and min(sy1, sy2) <= y1 and max(sy1, sy2) >= y0
    if meets:
        nx = sy2 - sy1
        ny = sx1 - sx2
        s0 = nx * (x0 - sx1) + ny * (y0 - sy1)
        s1 = nx * (x1 - sx1) + ny * (y0 - sy1)
        s2 = nx * (x0 - sx1) + ny * (y1 - sy1)
        s3 = nx * (x1 - sx1) + ny * (y1 - sy1)
        lo_s = min(min(s0, s1), min(s2, s3))
        hi_s = max(max(s0, s1), max(s2, s3))
        if lo_s <= 0.0 <= hi_s:
            return 0.0, hi
    lo = min(min(c0, c1), min(c2, c3))
    for qx, qy in ((sx1, sy1), (sx2, sy2)):
        dx = max(x0 - qx, 0.0, qx - x1)
        dy = max(y0 - qy, 0.0, qy - y1)
        lo = min(lo, dx * dx + dy * dy)
    return lo, hi


@njit(cache=True, nogil=True)
def prune_grid_lists(offsets, idx, seg, seg_unit, lam_min, lam_max, gx0, gy0, h, nx, ny):  # type: ignore[no-untyped-def]
    """Drop from each cell's segment list the segments that cannot be nearest anywhere in it.

    For a segment ``k`` of unit ``u`` and a point ``x`` at Euclidean distance ``e`` from
    it, ``lam_min[u] e^2 <= d~^2 <= lam_max[u] e^2`` (the eigenvalues of ``A_u^-1``; the
    paper's repulsion vector runs from the segment's closest point). Over the cell,
    ``U = min_k lam_max (e_centre + half diagonal)^2`` bounds the smallest ``d~^2`` from
    above everywhere, so a segment whose lower bound ``lam_min e_min^2`` exceeds ``U`` is
    never the minimum, nor tied with it: evaluation gives the same bits with the shorter
    lists. The cell is taken slightly larger than its grid square and the comparison has
    a margin, so rounding never drops a candidate. Order within each list is kept.
    """
    n_cells = nx * ny
    keep = np.zeros(idx.shape[0], dtype=np.bool_)
    counts = np.zeros(n_cells + 1, dtype=np.int64)
    for cell in range(n_cells):
        a = offsets[cell]
        b = offsets[cell + 1]
        if b == a:
            continue
        ix = cell % nx
        iy = cell // nx
        x0 = gx0 + ix * h
        y0 = gy0 + iy * h
        eps = 1e-9 * (h + abs(x0) + abs(y0))
        x0 -= eps
        y0 -= eps
        x1 = x0 + h + 2.0 * eps
        y1 = y0 + h + 2.0 * eps
        cx = 0.5 * (x0 + x1)
        cy = 0.5 * (y0 + y1)
        half_diag = 0.5 * math.sqrt((x1 - x0) ** 2 + (y1 - y0) ** 2)
        upper = np.inf
        for q in range(a, b):
            k = idx[q]
            e = math.sqrt(_point_segment_d2(cx, cy, seg[k, 0], seg[k, 1], seg[k, 2], seg[k, 3]))
            upper = min(upper, lam_max[seg_unit[k]] * (e + half_diag) ** 2)
        limit = upper * (1.0 + 1e-9) + 1e-12
        c = 0
        for q in range(a, b):
            k = idx[q]
            lm = lam_min[seg_unit[k]] * (1.0 - 1e-9)
            # the segment's box first (a lower bound of its distance), then the segment
            dx = max(x0 - max(seg[k, 0], seg[k, 2]), 0.0, min(seg[k, 0], seg[k, 2]) - x1)
            dy = max(y0 - max(seg[k, 1], seg[k, 3]), 0.0, min(seg[k, 1], seg[k, 3]) - y1)
            if lm * (dx * dx + dy * dy) > limit:
                continue
            dlo, _ = _box_segment_d2_range(x0, y0, x1, y1, seg[k, 0], seg[k, 1], seg[k, 2], seg[k, 3])
            if lm * dlo <= limit:
                keep[q] = True
                c += 1
        counts[cell + 1] = c
    new_off = np.cumsum(counts)
    new_idx = np.empty(new_off[-1], dtype=np.int64)
    for cell in range(n_cells):
        w = new_off[cell]
        for q in range(offsets[cell], offsets[cell + 1]):
            if keep[q]:
                new_idx[w] = idx[q]
                w += 1
    return new_off, new_idx


@njit(cache=True, nogil=True)
def prune_part_lists(offsets, idx, seg, part_seg, gx0, gy0, h, nx, ny):  # type: ignore[no-untyped-def]
    """Drop from each cell's polygon-part list the parts that hold no point of the cell.

    A cell that no ring segment of part ``p`` meets lies in one face of ``p``'s rings,
    so every point of it is inside ``p`` exactly when its centre is (the even-odd rule of
    :func:`point_in_part`, evaluated here by one scan line per cell row). Such cells
    outside ``p`` lose ``p``; cells the rings cross, and cells inside, keep it. A large
    polygon with a hole (the fence outside a clipped map) then costs nothing where
    routes fly. Cells are taken slightly larger than their grid squares, so points
    rounded across a cell edge are still covered. Order within each list is kept.
    """
    keep = np.ones(idx.shape[0], dtype=np.bool_)
    n_parts = part_seg.shape[0]
    for p in range(n_parts):
        s0 = part_seg[p, 0]
        s1 = part_seg[p, 1]
        if s1 - s0 < 8:
            continue  # small rings: the test in the kernel is cheap
        bx0 = np.inf
        by0 = np.inf
        bx1 = -np.inf
        by1 = -np.inf
        for k in range(s0, s1):
            bx0 = min(bx0, seg[k, 0], seg[k, 2])
            bx1 = max(bx1, seg[k, 0], seg[k, 2])
            by0 = min(by0, seg[k, 1], seg[k, 3])
            by1 = max(by1, seg[k, 1], seg[k, 3])
        ix0 = max(0, min(nx - 1, int(math.floor((bx0 - gx0) / h))))
        iy0 = max(0, min(ny - 1, int(math.floor((by0 - gy0) / h))))
        ix1 = max(0, min(nx - 1, int(math.floor((bx1 - gx0) / h))))
        iy1 = max(0, min(ny - 1, int(math.floor((by1 - gy0) / h))))
        mx = ix1 - ix0 + 1
        my = iy1 - iy0 + 1
        if mx * my <= 4:
            continue
        crossed = np.zeros((my, mx), dtype=np.bool_)
        for k in range(s0, s1):
            ax, ay, cx, cy = seg[k, 0], seg[k, 1], seg[k, 2], seg[k, 3]
            jx0 = max(ix0, min(ix1, int(math.floor((min(ax, cx) - gx0) / h)) - 1))
            jx1 = max(ix0, min(ix1, int(math.floor((max(ax, cx) - gx0) / h)) + 1))
            jy0 = max(iy0, min(iy1, int(math.floor((min(ay, cy) - gy0) / h)) - 1))
            jy1 = max(iy0, min(iy1, int(math.floor((max(ay, cy) - gy0) / h)) + 1))
            for iy in range(jy0, jy1 + 1):
                for ix in range(jx0, jx1 + 1):
                    if crossed[iy - iy0, ix - ix0]:
                        continue
                    x0 = gx0 + ix * h
                    y0 = gy0 + iy * h
                    eps = 1e-9 * (h + abs(x0) + abs(y0))
                    dlo, _ = _box_segment_d2_range(
                        x0 - eps, y0 - eps, x0 + h + eps, y0 + h + eps, ax, ay, cx, cy
                    )
                    if dlo == 0.0:
                        crossed[iy - iy0, ix - ix0] = True
        xs = np.empty(s1 - s0)
        for iy in range(iy0, iy1 + 1):
            py = gy0 + (iy + 0.5) * h
            m = 0
            for k in range(s0, s1):  # the crossings of point_in_part's scan line at this row
                y1 = seg[k, 1]
                y2 = seg[k, 3]
                if (y1 > py) != (y2 > py):
                    x1 = seg[k, 0]
                    x2 = seg[k, 2]
                    xs[m] = x1 + (py - y1) * (x2 - x1) / (y2 - y1)
                    m += 1
            for ix in range(ix0, ix1 + 1):
                if crossed[iy - iy0, ix - ix0]:
                    continue
                px = gx0 + (ix + 0.5) * h
                inside = False
                for q in range(m):
                    if px < xs[q]:
                        inside = not inside
                if inside:
                    continue
                cell = iy * nx + ix
                for q in range(offsets[cell], offsets[cell + 1]):
                    if idx[q] == p:
                        keep[q] = False
    counts = np.zeros(nx * ny + 1, dtype=np.int64)
    for cell in range(nx * ny):
        c = 0
        for q in range(offsets[cell], offsets[cell + 1]):
            if keep[q]:
                c += 1
        counts[cell + 1] = c
    new_off = np.cumsum(counts)
    new_idx = np.empty(new_off[-1], dtype=np.int64)
    w = 0
    for q in range(idx.shape[0]):
        if keep[q]:
            new_idx[w] = idx[q]
            w += 1
    return new_off, new_idx


@njit(cache=True, nogil=True, inline="always")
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


@njit(cache=True, nogil=True)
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
    for i in range(n):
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
                px,
                py,
                cell_part_idx[cell_part_off[cell] : cell_part_off[cell + 1]],
                cell_seg_idx[cell_seg_off[cell] : cell_seg_off[cell + 1]],
                cell_ell_idx[cell_ell_off[cell] : cell_ell_off[cell + 1]],
                seg,
                seg_unit,
                ainv,
                part_seg,
                part_unit,
                part_bbox,
                ell,
                ell_unit,
            )
        if fallback and best >= cutoff:
            best, bu, bvx, bvy, comp = _nearest(
                px,
                py,
                all_parts,
                all_segs,
                all_ells,
                seg,
                seg_unit,
                ainv,
                part_seg,
                part_unit,
                part_bbox,
                ell,
                ell_unit,
            )
        if best == 0.0:
            bvx = 0.0
            bvy = 0.0
        out_d2[i] = best
        out_vec[i, 0] = bvx
        out_vec[i, 1] = bvy
        out_unit[i] = bu
        out_comp[i] = comp


@njit(cache=True, nogil=True)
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
    for i in range(n):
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
