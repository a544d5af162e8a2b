"""Line-of-sight smoothing under a risk constraint (paper Section III-B.2).

A shortcut between two waypoints replaces the sub-path between them only if
the straight segment passes only through leaves whose zone is at least the
lowest zone of that sub-path, and never through a zone-0 leaf. The check is
exact: it walks every leaf the segment crosses (no sampling). Points on a leaf
edge count as covered by either closed leaf; a segment running exactly along a
leaf edge is accepted when the leaves on one side all qualify.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from skyroute.decomposition.quadtree import Decomposition
from skyroute.route._smoothing_kernels import segment_allowed_kernel, smooth_kernel

__all__ = ["segment_allowed", "smooth_path", "transition_points"]


def _arrays(dec: Decomposition):  # type: ignore[no-untyped-def]
    return dec.codes, dec.span, dec.ix, dec.iy, dec.zones, np.int64(1) << dec.depth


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
    return bool(segment_allowed_kernel(u[0, 0], u[0, 1], u[1, 0], u[1, 1], int(min_zone), *_arrays(dec)))


def transition_points(dec: Decomposition, cells: NDArray[np.int64]) -> NDArray[np.float64]:
    """Midpoint of the shared edge (or the shared corner) of each consecutive leaf pair [m]."""
    a, b = cells[:-1], cells[1:]
    # sizes of the path's leaves only (span * unit, as Decomposition.sizes): no (L,) array
    ha = 0.5 * (dec.span[a] * dec.unit_m)
    hb = 0.5 * (dec.span[b] * dec.unit_m)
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
    keep = smooth_kernel(units, leg_zone, *_arrays(dec))
    return waypoints[keep].copy()
