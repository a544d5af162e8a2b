"""Compiled kernels of the decomposition: one unit's risk bound over one cell (numba).

Two bounds of a unit's risk over a square cell (centre ``(cx, cy)``, side ``n``):

- ``paper``: Algorithm 2 of the paper, exactly (zone 0 when the Euclidean
  length of the unit's repulsion vector at the centre is at most ``n / sqrt 2``,
  plus the ``_EPS_M`` margin against rounding;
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
  For an Ellipse unit (convex), zone 0 if and only if the closed square meets
  the ellipse (exact: the distance from the origin to the square mapped by
  ``S^-1`` is at most 1); otherwise a sound bound, ``m = max(m1, m2)``:
  ``m1`` the squared Euclidean distance between the whitened square and the
  whitened ellipse (the squared Mahalanobis distance from the square to the
  ellipse, computed from its dual form, so any rounding of the search only
  lowers it), and ``m2 = (1 - 1/k_min)^2 q_min`` with ``k_min`` the smallest
  ``||S^-1 (x - c)||`` and ``q_min`` the smallest ``||x - c||^2_{A^-1}`` over
  the square. The unit's radial repulsion vector ends on the ellipse, so its
  Mahalanobis norm is at least the distance (``m1``), and it equals
  ``(1 - 1/k)^2 ||x - c||^2_{A^-1}`` (``m2``). Both are exact for a circle
  with isotropic ``A``; otherwise the bound is conservative (see docs/design.md).

Coordinates are relative to the field origin. Zones are numbered as in
NOTES.md: 0 obstacle, 1 most dangerous ... ``len(bds) + 1`` safest.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from skyroute.field.kernels import ellipse_d2, point_in_part, segment_d2

__all__ = [
    "ellipse_box_m",
    "ellipse_contains_box",
    "ellipse_meets_box",
    "unit_contains_cell",
]

_EPS_M = 1e-7
"""A cell closer than this [m] to a unit's geometry counts as touching it (zone 0), so that
rounding never lets a free cell's closed square graze a building."""


@njit(cache=True, nogil=True, inline="always")
def _pt_seg_d2(px, py, x1, y1, x2, y2):  # type: ignore[no-untyped-def]
    """Squared Euclidean distance from a point to a segment."""
    return segment_d2(px, py, x1, y1, x2, y2, 1.0, 0.0, 1.0)[0]


@njit(cache=True, nogil=True, inline="always")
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


@njit(cache=True, nogil=True, inline="always")
def _bin(m, thresholds):  # type: ignore[no-untyped-def]
    """Zone of a cell whose minimum d~^2 is ``m`` (thresholds -ln(bds), ascending)."""
    z = 1
    for t in thresholds:
        if m >= t:
            z += 1
    return z


@njit(cache=True, nogil=True, inline="always")
def _origin_box_d2(qx, qy):  # type: ignore[no-untyped-def]
    """Squared distance from the origin to the convex quadrilateral ``q`` (0 if inside)."""
    pos = 0
    neg = 0
    best = np.inf
    for e in range(4):
        f = (e + 1) % 4
        cr = qx[e] * qy[f] - qy[e] * qx[f]
        if cr > 0.0:
            pos += 1
        elif cr < 0.0:
            neg += 1
        d = _pt_seg_d2(0.0, 0.0, qx[e], qy[e], qx[f], qy[f])
        if d < best:
            best = d
    if pos == 0 or neg == 0:
        return 0.0
    return best


@njit(cache=True, nogil=True, inline="always")
def _mapped_corners(xmin, ymin, xmax, ymax, ox, oy, m00, m01, m10, m11, qx, qy):  # type: ignore[no-untyped-def]
    """Corners of the box, counter-clockwise from (xmin, ymin), mapped by ``x -> M (x - o)``."""
    for k in range(4):
        x = (xmin if (k == 0 or k == 3) else xmax) - ox
        y = (ymin if k < 2 else ymax) - oy
        qx[k] = m00 * x + m01 * y
        qy[k] = m10 * x + m11 * y


@njit(cache=True, nogil=True)
def ellipse_meets_box(xmin, ymin, xmax, ymax, e):  # type: ignore[no-untyped-def]
    """Whether the closed box meets the closed ellipse ``e`` (a row of the ellipse table).

    Maps the box by ``x -> S^-1 (x - c)`` (the ellipse becomes the unit disk,
    the box a parallelogram) and compares their distance with 1.
    """
    qx = np.empty(4)
    qy = np.empty(4)
    _mapped_corners(xmin, ymin, xmax, ymax, e[0], e[1], e[6], e[7], e[8], e[9], qx, qy)
    return _origin_box_d2(qx, qy) <= 1.0


@njit(cache=True, nogil=True)
def ellipse_contains_box(xmin, ymin, xmax, ymax, e):  # type: ignore[no-untyped-def]
    """Whether the closed box lies inside the closed ellipse ``e`` (a row of the ellipse table).

    The ellipse is convex, so the box is inside if and only if its 4 corners are:
    ``||S^-1 (corner - c)|| <= 1``. (For a build that stops splitting cells
    inside obstacles; Ellipse units dispatch here as polygons do to their test.)
    """
    qx = np.empty(4)
    qy = np.empty(4)
    _mapped_corners(xmin, ymin, xmax, ymax, e[0], e[1], e[6], e[7], e[8], e[9], qx, qy)
    n_inside = 0
    for k in range(4):
        if qx[k] * qx[k] + qy[k] * qy[k] <= 1.0:
            n_inside += 1
    return n_inside == 4


@njit(cache=True, nogil=True)
def _toward_axis_ellipse(r0, r1, e0, e1):  # type: ignore[no-untyped-def]
    """Unit vector from a point (r0, r1) outside the axis-aligned ellipse with semi-axes
    (e0, e1) to its closest point on it (Eberly's bisection on the Lagrange parameter)."""
    y0 = abs(r0)
    y1 = abs(r1)
    a0 = e0 * y0
    a1 = e1 * y1
    q0 = e0 * e0
    q1 = e1 * e1
    lo = 0.0
    hi = math.sqrt(a0 * a0 + a1 * a1)
    for _ in range(200):
        t = 0.5 * (lo + hi)
        if t <= lo or t >= hi:
            break
        g0 = a0 / (t + q0)
        g1 = a1 / (t + q1)
        if g0 * g0 + g1 * g1 > 1.0:
            lo = t
        else:
            hi = t
    t = 0.5 * (lo + hi)
    dx = q0 * y0 / (t + q0) - y0
    dy = q1 * y1 / (t + q1) - y1
    if r0 < 0.0:
        dx = -dx
    if r1 < 0.0:
        dy = -dy
    nrm = math.sqrt(dx * dx + dy * dy)
    if nrm == 0.0:
        return 0.0, 0.0
    return dx / nrm, dy / nrm


@njit(cache=True, nogil=True)
def ellipse_box_m(xmin, ymin, xmax, ymax, e, w00, w01, w11):  # type: ignore[no-untyped-def]
    """Lower bound on the ellipse unit's d~^2 over a closed box that does not meet it.

    ``max(m1, m2)`` as described in the module docstring; ``W = [[w00, w01],
    [w01, w11]] = A^-1/2``. ``m1`` is the largest dual gap
    ``min_{y in E'} n.y - max_{x in P'} n.x`` over 8 candidate directions ``n``
    (the 4 outward edge normals of the whitened square P' and the directions from
    its 4 corners to their closest points on the whitened ellipse E'); one of
    them is the optimal separating direction, and every direction gives a lower
    bound, so an inexact closest point can only make ``m1`` smaller.
    """
    qx = np.empty(4)
    qy = np.empty(4)
    _mapped_corners(xmin, ymin, xmax, ymax, 0.0, 0.0, w00, w01, w01, w11, qx, qy)
    cx = w00 * e[0] + w01 * e[1]
    cy = w01 * e[0] + w11 * e[1]
    # M = W S maps the unit disk onto the whitened ellipse (centred at (cx, cy))
    m00 = w00 * e[2] + w01 * e[4]
    m01 = w00 * e[3] + w01 * e[5]
    m10 = w01 * e[2] + w11 * e[4]
    m11 = w01 * e[3] + w11 * e[5]
    # principal axes of E': eigen-decomposition of M M^T
    p = m00 * m00 + m01 * m01
    q = m00 * m10 + m01 * m11
    r = m10 * m10 + m11 * m11
    half_tr = 0.5 * (p + r)
    disc = math.sqrt(max(half_tr * half_tr - (p * r - q * q), 0.0))
    e0 = math.sqrt(half_tr + disc)
    e1 = math.sqrt(max(half_tr - disc, 0.0))
    th = 0.5 * math.atan2(2.0 * q, p - r)
    ux = math.cos(th)
    uy = math.sin(th)
    best = -np.inf
    for cand in range(8):
        if cand < 4:  # outward normal of edge cand (corners counter-clockwise; det W > 0)
            f = (cand + 1) % 4
            nx = qy[f] - qy[cand]
            ny = -(qx[f] - qx[cand])
        else:
            k = cand - 4
            rx = qx[k] - cx
            ry = qy[k] - cy
            d0, d1 = _toward_axis_ellipse(ux * rx + uy * ry, -uy * rx + ux * ry, e0, e1)
            nx = ux * d0 - uy * d1
            ny = uy * d0 + ux * d1
        nn = math.sqrt(nx * nx + ny * ny)
        if nn == 0.0:
            continue
        nx /= nn
        ny /= nn
        # min over E' of n.y = n.c' - |M^T n|
        low = nx * cx + ny * cy - math.sqrt((m00 * nx + m10 * ny) ** 2 + (m01 * nx + m11 * ny) ** 2)
        high = -np.inf
        for j in range(4):
            v = nx * qx[j] + ny * qy[j]
            if v > high:
                high = v
        if low - high > best:
            best = low - high
    m1 = best * best if best > 0.0 else 0.0
    # m2: (1 - 1/k_min)^2 q_min
    zx = np.empty(4)
    zy = np.empty(4)
    _mapped_corners(xmin, ymin, xmax, ymax, e[0], e[1], e[6], e[7], e[8], e[9], zx, zy)
    for k in range(4):
        qx[k] -= cx
        qy[k] -= cy
    k_min = math.sqrt(_origin_box_d2(zx, zy))
    m2 = 0.0
    if k_min > 1.0:
        g = 1.0 - 1.0 / k_min
        m2 = g * g * _origin_box_d2(qx, qy)
    return max(m1, m2)


@njit(cache=True, nogil=True)
def _ellipses_m(xmin, ymin, xmax, ymax, u, w, ell, unit_ell):  # type: ignore[no-untyped-def]
    """Smallest whitened d~^2 from the square to unit ``u``'s ellipses; -1 when the square meets one."""
    best = np.inf
    for j in range(unit_ell[u], unit_ell[u + 1]):
        if ellipse_meets_box(xmin - _EPS_M, ymin - _EPS_M, xmax + _EPS_M, ymax + _EPS_M, ell[j]):
            return -1.0
        m = ellipse_box_m(xmin, ymin, xmax, ymax, ell[j], w[u, 0], w[u, 1], w[u, 2])
        if m < best:
            best = m
    return best


@njit(cache=True, nogil=True, inline="always")
def _whiten_corners(xmin, ymin, xmax, ymax, w00, w01, w11, qx, qy):  # type: ignore[no-untyped-def]
    """Write the whitened corners of the square, in order (a parallelogram), to ``qx``, ``qy``."""
    for k in range(4):
        x = xmin if (k == 0 or k == 3) else xmax
        y = ymin if k < 2 else ymax
        qx[k] = w00 * x + w01 * y
        qy[k] = w01 * x + w11 * y


@njit(cache=True, nogil=True, inline="always")
def _seg_square_d2(x1, y1, x2, y2, w00, w01, w11, qx, qy):  # type: ignore[no-untyped-def]
    """Whitened squared distances between a segment and the whitened square's boundary.

    Returns ``(ends, edges)``: the smallest over the segment's two ends to the square's
    edges, and over the square's corners to the segment (their minimum is the distance
    when the two do not cross; crossing is tested before, in unwhitened coordinates).
    """
    a1 = w00 * x1 + w01 * y1
    b1 = w01 * x1 + w11 * y1
    a2 = w00 * x2 + w01 * y2
    b2 = w01 * x2 + w11 * y2
    ends = np.inf
    edges = np.inf
    for e in range(4):
        f = (e + 1) % 4
        ends = min(ends, _pt_seg_d2(a1, b1, qx[e], qy[e], qx[f], qy[f]))
        ends = min(ends, _pt_seg_d2(a2, b2, qx[e], qy[e], qx[f], qy[f]))
        edges = min(edges, _pt_seg_d2(qx[e], qy[e], a1, b1, a2, b2))
    return ends, edges


@njit(cache=True, nogil=True)
def _unit_exact_m(cx, cy, half, u, seg, unit_seg, w, part_seg, unit_part, ell, unit_ell):  # type: ignore[no-untyped-def]
    """Minimum over the closed square of the unit's true d~^2; -1 when the square meets it."""
    xmin = cx - half
    xmax = cx + half
    ymin = cy - half
    ymax = cy + half
    ell_best = _ellipses_m(xmin, ymin, xmax, ymax, u, w, ell, unit_ell)
    if ell_best < 0.0:
        return -1.0
    for p in range(unit_part[u], unit_part[u + 1]):
        if point_in_part(cx, cy, seg, part_seg[p, 0], part_seg[p, 1]):
            return -1.0
    w00 = w[u, 0]
    w01 = w[u, 1]
    w11 = w[u, 2]
    qx = np.empty(4)
    qy = np.empty(4)
    _whiten_corners(xmin, ymin, xmax, ymax, w00, w01, w11, qx, qy)
    best = np.inf
    for k in range(unit_seg[u], unit_seg[u + 1]):
        x1 = seg[k, 0]
        y1 = seg[k, 1]
        x2 = seg[k, 2]
        y2 = seg[k, 3]
        if _seg_hits_box(x1, y1, x2, y2, xmin - _EPS_M, ymin - _EPS_M, xmax + _EPS_M, ymax + _EPS_M):
            return -1.0
        ends, edges = _seg_square_d2(x1, y1, x2, y2, w00, w01, w11, qx, qy)
        best = min(best, ends, edges)
    return min(best, ell_best)


@njit(cache=True, nogil=True)
def _unit_d2_at(px, py, u, seg, unit_seg, ainv, part_seg, unit_part, ell, unit_ell):  # type: ignore[no-untyped-def]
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
    for j in range(unit_ell[u], unit_ell[u + 1]):
        d2, vx, vy = ellipse_d2(px, py, ell[j], ainv[u, 0], ainv[u, 1], ainv[u, 2])
        if d2 < best:
            best = d2
            bvx = vx
            bvy = vy
    return best, bvx, bvy


@njit(cache=True, nogil=True)
def _unit_paper_m(cx, cy, n, u, seg, unit_seg, ainv, part_seg, unit_part, ell, unit_ell):  # type: ignore[no-untyped-def]
    """Algorithm 2: -1 (zone 0) when |xbar(centre)| <= n / sqrt 2, else d~^2 at the point c.

    The radius has the ``_EPS_M`` margin of the exact bound's box test, so a cell whose
    corner just touches the geometry is not freed by rounding (the field's coordinates
    are relative to its origin: a distance of exactly ``n / sqrt 2`` may come out a few
    ulps larger).
    """
    _, vx, vy = _unit_d2_at(cx, cy, u, seg, unit_seg, ainv, part_seg, unit_part, ell, unit_ell)
    e2 = vx * vx + vy * vy
    lim = n / math.sqrt(2.0) + _EPS_M
    if e2 <= lim * lim:
        return -1.0
    scale = n / (math.sqrt(2.0) * math.sqrt(e2))
    px = cx - scale * vx
    py = cy - scale * vy
    m, _, _ = _unit_d2_at(px, py, u, seg, unit_seg, ainv, part_seg, unit_part, ell, unit_ell)
    return m


@njit(cache=True, nogil=True)
def unit_contains_cell(cx, cy, half, u, seg, unit_seg, part_seg, unit_part, ell, unit_ell):  # type: ignore[no-untyped-def]
    """True if the closed square (centre, half side) lies inside one of the unit's filled polygons.

    The centre is inside a filled part and no segment of the unit comes within
    ``_EPS_M`` of the square, so no boundary crosses it: every point of the square,
    and of every smaller square inside it, is inside the obstacle.
    """
    for j in range(unit_ell[u], unit_ell[u + 1]):  # an ellipse holding the whole square
        if ellipse_contains_box(cx - half, cy - half, cx + half, cy + half, ell[j]):
            return True
    inside = False
    for p in range(unit_part[u], unit_part[u + 1]):
        if point_in_part(cx, cy, seg, part_seg[p, 0], part_seg[p, 1]):
            inside = True
            break
    if not inside:
        return False
    xmin = cx - half - _EPS_M
    xmax = cx + half + _EPS_M
    ymin = cy - half - _EPS_M
    ymax = cy + half + _EPS_M
    for k in range(unit_seg[u], unit_seg[u + 1]):
        if _seg_hits_box(seg[k, 0], seg[k, 1], seg[k, 2], seg[k, 3], xmin, ymin, xmax, ymax):
            return False
    return True
