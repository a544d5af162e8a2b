"""Line-of-sight smoothing under a risk constraint (paper Section III-B.2).

A shortcut between two waypoints replaces the sub-path between them only if
the straight segment passes only through leaves whose zone is at least the
lowest zone of that sub-path, and never through a zone-0 leaf. The check is
exact: it walks every leaf the segment crosses (no sampling). Points on a leaf
edge count as covered by either closed leaf; a segment running exactly along a
leaf edge is accepted when the leaves on one side all qualify.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from skyroute.decomposition import Decomposition

__all__ = ["segment_allowed", "smooth_path", "transition_points"]


@njit(cache=True, inline="always")
def _spread(v):  # type: ignore[no-untyped-def]
    x = np.uint64(v) & np.uint64(0xFFFFFFFF)
    x = (x | (x << np.uint64(16))) & np.uint64(0x0000FFFF0000FFFF)
    x = (x | (x << np.uint64(8))) & np.uint64(0x00FF00FF00FF00FF)
    x = (x | (x << np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    x = (x | (x << np.uint64(2))) & np.uint64(0x3333333333333333)
    x = (x | (x << np.uint64(1))) & np.uint64(0x5555555555555555)
    return x


@njit(cache=True, inline="always")
def _locate(cx, cy, codes, span):  # type: ignore[no-untyped-def]
    code = np.int64(_spread(cx) | (_spread(cy) << np.uint64(1)))
    i = np.searchsorted(codes, code, side="right") - 1
    if i < 0:
        return -1
    s = span[i]
    if code >= codes[i] + s * s:
        return -1
    return i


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
        leaf = _locate(cx, cy, codes, span)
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
def _segment_allowed(ax, ay, bx, by, min_zone, codes, span, ixs, iys, zones, side):  # type: ignore[no-untyped-def]
    if ax == bx or ay == by:  # along a grid line: either side may carry it
        for tx in (1, -1):
            for ty in (1, -1):
                if _walk(ax, ay, bx, by, tx, ty, min_zone, codes, span, ixs, iys, zones, side):
                    return True
        return False
    return _walk(ax, ay, bx, by, 1, 1, min_zone, codes, span, ixs, iys, zones, side)


@njit(cache=True)
def _smooth(pts, leg_zone, codes, span, ixs, iys, zones, side):  # type: ignore[no-untyped-def]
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
            if _segment_allowed(
                pts[i, 0], pts[i, 1], pts[j, 0], pts[j, 1], mz, codes, span, ixs, iys, zones, side
            ):
                best = j
            else:
                break
        keep[best] = True
        i = best
    return keep


def _arrays(dec: Decomposition):  # type: ignore[no-untyped-def]
    return dec._codes, dec.span, dec.ix, dec.iy, dec.zones, np.int64(1) << dec.depth


def _to_units(dec: Decomposition, xy: NDArray[np.float64]) -> NDArray[np.float64]:
    """Points [m] in finest-grid units; a point on a leaf edge lands exactly on the lattice line.

    A leaf edge (or a transition point on it) given in metres comes back from
    ``(x - origin) / unit`` a few ulps off its integer, and the walk would then
    start in the leaf on the wrong side of the edge. Values within the rounding
    error of the conversion are put on the line.
    """
    origin = np.asarray(dec.origin, dtype=np.float64)
    u = (xy - origin) / dec.unit_m
    tol = 8.0 * np.finfo(np.float64).eps * ((np.abs(xy) + np.abs(origin)) / dec.unit_m + np.abs(u))
    r = np.round(u)
    return np.where(np.abs(u - r) <= tol, r, u)


def segment_allowed(
    dec: Decomposition, a: NDArray[np.float64], b: NDArray[np.float64], min_zone: int
) -> bool:
    """Whether segment a->b [m] crosses only leaves with zone >= ``min_zone`` (and > 0)."""
    u = _to_units(dec, np.array([a, b], dtype=np.float64))
    return bool(_segment_allowed(u[0, 0], u[0, 1], u[1, 0], u[1, 1], int(min_zone), *_arrays(dec)))


def transition_points(dec: Decomposition, cells: NDArray[np.int64]) -> NDArray[np.float64]:
    """Midpoint of the shared edge (or the shared corner) of each consecutive leaf pair [m]."""
    a, b = cells[:-1], cells[1:]
    ha = 0.5 * dec.sizes[a]
    hb = 0.5 * dec.sizes[b]
    ca, cb = dec.centers[a], dec.centers[b]
    lo = np.maximum(ca - ha[:, None], cb - hb[:, None])
    hi = np.minimum(ca + ha[:, None], cb + hb[:, None])
    return 0.5 * (lo + hi)


def smooth_path(
    dec: Decomposition, waypoints: NDArray[np.float64], leg_cells: NDArray[np.int64]
) -> NDArray[np.float64]:
    """Line-of-sight smoothing of ``waypoints`` (K, 2) [m]; leg ``i`` lies in leaf ``leg_cells[i]``."""
    if len(waypoints) <= 2:
        return waypoints.copy()
    units = np.ascontiguousarray(_to_units(dec, waypoints))
    leg_zone = dec.zones[leg_cells].astype(np.int64)
    keep = _smooth(units, leg_zone, *_arrays(dec))
    return waypoints[keep].copy()
