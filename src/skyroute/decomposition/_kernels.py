"""Compiled kernels of the decomposition: per-cell zone bounds (numba).

Two bounds of a unit's risk over a square cell (centre ``(cx, cy)``, side ``n``):

- ``paper``: Algorithm 2 of the paper, exactly (zone 0 when the Euclidean
  length of the unit's repulsion vector at the centre is at most ``n / sqrt 2``;
  otherwise the risk at the point ``c`` of the circumscribed circle along the
  repulsion vector, binned).
- ``exact``: zone 0 if and only if the closed square intersects the unit's
  geometry; otherwise ``max sigma = exp(-m)`` with ``m`` the minimum over the
  square of the *true* squared Mahalanobis distance to the unit, computed by
  whitening with ``W = A^-1/2``: the square becomes a parallelogram, each
  segment a segment, and ``m`` the squared Euclidean distance between them
  (12 point-segment distances per segment, as they do not intersect). The true
  Mahalanobis distance to a segment is never larger than the paper's
  (Euclidean foot point, then its A^-1 norm), so the bound never under-estimates
  the field's risk; for isotropic ``A`` the two coincide and the bound is exact.

Coordinates are relative to the field origin. Zones are numbered as in
NOTES.md: 0 obstacle, 1 most dangerous ... ``len(bds) + 1`` safest.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from skyroute.field.kernels import point_in_part, segment_d2

__all__ = ["classify_level"]

_EPS_M = 1e-7
"""A cell closer than this [m] to a unit's geometry counts as touching it (zone 0), so that
rounding never lets a free cell's closed square graze a building."""


@njit(cache=True, inline="always")
def _pt_seg_d2(px, py, x1, y1, x2, y2):  # type: ignore[no-untyped-def]
    """Squared Euclidean distance from a point to a segment."""
    return segment_d2(px, py, x1, y1, x2, y2, 1.0, 0.0, 1.0)[0]


@njit(cache=True, inline="always")
def _seg_hits_box(x1, y1, x2, y2, xmin, ymin, xmax, ymax):  # type: ignore[no-untyped-def]
    """Closed segment vs closed axis-aligned box (Liang-Barsky)."""
    t0 = 0.0
    t1 = 1.0
    dx = x2 - x1
    dy = y2 - y1
    for axis in range(2):
        if axis == 0:
            d = dx
            p = x1
            lo = xmin
            hi = xmax
        else:
            d = dy
            p = y1
            lo = ymin
            hi = ymax
        if d == 0.0:
            if p < lo or p > hi:
                return False
        else:
            ta = (lo - p) / d
            tb = (hi - p) / d
            if ta > tb:
                ta, tb = tb, ta
            if ta > t0:
                t0 = ta
            if tb < t1:
                t1 = tb
            if t0 > t1:
                return False
    return True


@njit(cache=True, inline="always")
def _bin(m, thresholds):  # type: ignore[no-untyped-def]
    """Zone of a cell whose minimum d~^2 is ``m`` (thresholds -ln(bds), ascending)."""
    z = 1
    for t in thresholds:
        if m >= t:
            z += 1
    return z


@njit(cache=True)
def _unit_exact_m(cx, cy, half, u, seg, unit_seg, w, part_seg, unit_part):  # type: ignore[no-untyped-def]
    """Minimum over the closed square of the unit's true d~^2; -1 when the square meets it."""
    xmin = cx - half
    xmax = cx + half
    ymin = cy - half
    ymax = cy + half
    for p in range(unit_part[u], unit_part[u + 1]):
        if point_in_part(cx, cy, seg, part_seg[p, 0], part_seg[p, 1]):
            return -1.0
    w00 = w[u, 0]
    w01 = w[u, 1]
    w11 = w[u, 2]
    # whitened corners of the square, in order (a parallelogram)
    qx = np.empty(4)
    qy = np.empty(4)
    for k in range(4):
        x = xmin if (k == 0 or k == 3) else xmax
        y = ymin if k < 2 else ymax
        qx[k] = w00 * x + w01 * y
        qy[k] = w01 * x + w11 * y
    best = np.inf
    for k in range(unit_seg[u], unit_seg[u + 1]):
        x1 = seg[k, 0]
        y1 = seg[k, 1]
        x2 = seg[k, 2]
        y2 = seg[k, 3]
        if _seg_hits_box(x1, y1, x2, y2, xmin - _EPS_M, ymin - _EPS_M, xmax + _EPS_M, ymax + _EPS_M):
            return -1.0
        a1 = w00 * x1 + w01 * y1
        b1 = w01 * x1 + w11 * y1
        a2 = w00 * x2 + w01 * y2
        b2 = w01 * x2 + w11 * y2
        for e in range(4):
            f = (e + 1) % 4
            d = _pt_seg_d2(a1, b1, qx[e], qy[e], qx[f], qy[f])
            if d < best:
                best = d
            d = _pt_seg_d2(a2, b2, qx[e], qy[e], qx[f], qy[f])
            if d < best:
                best = d
            d = _pt_seg_d2(qx[e], qy[e], a1, b1, a2, b2)
            if d < best:
                best = d
    return best


@njit(cache=True)
def _unit_d2_at(px, py, u, seg, unit_seg, ainv, part_seg, unit_part):  # type: ignore[no-untyped-def]
    """Paper's unit d~^2 at a point, with the repulsion vector of the closest part."""
    for p in range(unit_part[u], unit_part[u + 1]):
        if point_in_part(px, py, seg, part_seg[p, 0], part_seg[p, 1]):
            return 0.0, 0.0, 0.0
    best = np.inf
    bvx = 0.0
    bvy = 0.0
    for k in range(unit_seg[u], unit_seg[u + 1]):
        d2, vx, vy = segment_d2(
            px, py, seg[k, 0], seg[k, 1], seg[k, 2], seg[k, 3], ainv[u, 0], ainv[u, 1], ainv[u, 2]
        )
        if d2 < best:
            best = d2
            bvx = vx
            bvy = vy
    return best, bvx, bvy


@njit(cache=True)
def _unit_paper_m(cx, cy, n, u, seg, unit_seg, ainv, part_seg, unit_part):  # type: ignore[no-untyped-def]
    """Algorithm 2: -1 (zone 0) when |xbar(centre)|^2 <= n^2 / 2, else d~^2 at the point c."""
    _, vx, vy = _unit_d2_at(cx, cy, u, seg, unit_seg, ainv, part_seg, unit_part)
    e2 = vx * vx + vy * vy
    if e2 <= 0.5 * n * n:
        return -1.0
    scale = n / (math.sqrt(2.0) * math.sqrt(e2))
    px = cx - scale * vx
    py = cy - scale * vy
    m, _, _ = _unit_d2_at(px, py, u, seg, unit_seg, ainv, part_seg, unit_part)
    return m


@njit(cache=True, parallel=True)
def classify_level(  # type: ignore[no-untyped-def]
    centers,
    n,
    pair_off,
    pair_unit,
    seg,
    unit_seg,
    ainv,
    w,
    part_seg,
    unit_part,
    thresholds,
    exact,
):
    """Zones of all cells of one level (side ``n``) and of each (cell, unit) pair.

    Returns ``(cell_zone, pair_zone, pair_m)``: a cell's zone is the minimum over
    its pairs (the safest zone when it has none); ``pair_m`` is each pair's bound
    on ``d~^2`` before binning (-1 for zone 0), so ``exp(-max(m, 0))`` bounds the
    unit's risk over the cell.
    """
    n_cells = centers.shape[0]
    safest = thresholds.shape[0] + 1
    cell_zone = np.full(n_cells, safest, dtype=np.int8)
    pair_zone = np.empty(pair_unit.shape[0], dtype=np.int8)
    pair_m = np.empty(pair_unit.shape[0])
    half = 0.5 * n
    for c in prange(n_cells):
        cx = centers[c, 0]
        cy = centers[c, 1]
        zmin = safest
        for q in range(pair_off[c], pair_off[c + 1]):
            u = pair_unit[q]
            if exact:
                m = _unit_exact_m(cx, cy, half, u, seg, unit_seg, w, part_seg, unit_part)
            else:
                m = _unit_paper_m(cx, cy, n, u, seg, unit_seg, ainv, part_seg, unit_part)
            z = 0 if m < 0.0 else _bin(m, thresholds)
            pair_zone[q] = z
            pair_m[q] = m
            if z < zmin:
                zmin = z
        cell_zone[c] = zmin
    return cell_zone, pair_zone, pair_m
