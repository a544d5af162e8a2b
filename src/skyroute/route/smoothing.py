"""Line-of-sight smoothing that never makes the route worse (paper Section III-B.2, issue 11).

A shortcut between two waypoints replaces the sub-path between them only if (1) the straight
segment passes only through leaves whose zone is at least the lowest zone of that sub-path,
and never through a zone-0 leaf, and (2) given a per-leaf scale ``s = 1 + w r`` (the
objective's, :func:`skyroute.graph.cost.objective_scale`), its objective -- the length inside
each crossed leaf times that leaf's ``s`` -- is no larger than the sub-path's. So smoothing
never raises the peak zone nor the objective ``J`` (:func:`path_cost`). Without a scale only
rule (1) applies: the paper's line-of-sight smoothing.

The checks are exact: they walk every leaf the segment crosses (no sampling). Points on a leaf
edge count as covered by either closed leaf; a segment running exactly along a leaf edge may
use the leaves on either side (the cheaper side that qualifies).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from skyroute.decomposition.quadtree import Decomposition
from skyroute.kernel_cache import readonly
from skyroute.route._smoothing_kernels import (
    leg_costs_kernel,
    segment_cost_kernel,
    segments_cost_kernel,
    smooth_kernel,
)

__all__ = [
    "MAX_MISSES",
    "path_cost",
    "segment_allowed",
    "segments_free",
    "smooth_path",
    "transition_points",
]

MAX_MISSES = 8
"""Costlier shortcuts skipped in a row before the scan from an anchor stops."""


def _arrays(dec: Decomposition):  # type: ignore[no-untyped-def]
    # one argument type per kernel parameter (read-only, C-contiguous, fixed dtypes): one compilation
    return (
        readonly(dec.codes, np.int64),
        readonly(dec.span, np.int64),
        readonly(dec.ix, np.int32),
        readonly(dec.iy, np.int32),
        readonly(dec.zones, np.int8),
        np.int64(1) << np.int64(dec.depth),
    )


def _ones(dec: Decomposition) -> NDArray[np.float64]:
    """A unit scale per leaf (the plain zone walk), cached on the decomposition."""
    ones = dec.__dict__.get("_unit_scale")
    if ones is None:
        ones = np.ones(len(dec))
        ones.setflags(write=False)
        object.__setattr__(dec, "_unit_scale", ones)
    return ones  # type: ignore[no-any-return]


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
    return readonly(np.where(np.abs(u - r) <= tol, r, u), np.float64)


def _scale(dec: Decomposition, scale: NDArray[np.float64] | None) -> NDArray[np.float64]:
    if scale is None:
        return _ones(dec)
    s = readonly(scale, np.float64)  # as _ones: read-only
    if s.shape != (len(dec),):
        raise ValueError(f"scale must hold one value per leaf ({len(dec)}), got shape {s.shape}")
    return s


def segment_allowed(
    dec: Decomposition, a: NDArray[np.float64], b: NDArray[np.float64], min_zone: int
) -> bool:
    """Whether segment a->b [m] crosses only leaves with zone >= ``min_zone`` (and > 0)."""
    u = _to_units(dec, np.array([a, b], dtype=np.float64))
    c = segment_cost_kernel(u[0, 0], u[0, 1], u[1, 0], u[1, 1], int(min_zone), _ones(dec), *_arrays(dec))
    return bool(c >= 0.0)


def segments_free(
    dec: Decomposition, waypoints: NDArray[np.float64], idx: NDArray[np.int64] | None = None
) -> NDArray[np.bool_]:
    """Whether each segment ``k -> k + 1`` of ``waypoints`` (K, 2) [m] crosses only free leaves
    (``k`` in ``idx``, default every segment): :func:`segment_allowed` with zone 1, in one call."""
    w = np.asarray(waypoints, dtype=np.float64)
    k = readonly(np.arange(len(w) - 1) if idx is None else idx, np.int64)
    if len(k) == 0:
        return np.zeros(0, dtype=bool)
    cost = segments_cost_kernel(_to_units(dec, w), k, 1, _ones(dec), *_arrays(dec))
    return np.asarray(cost >= 0.0)


def path_cost(dec: Decomposition, waypoints: NDArray[np.float64], scale: NDArray[np.float64]) -> float:
    """Objective of a polyline (K, 2) [m] on the leaves: the sum over the leaves each segment
    crosses of ``scale[leaf]`` times the length inside the leaf [m] (exact leaf walk); ``inf``
    when a segment meets a zone-0 leaf or leaves the decomposition."""
    w = np.asarray(waypoints, dtype=np.float64)
    if len(w) < 2:
        return 0.0
    k = readonly(np.arange(len(w) - 1), np.int64)
    frac = segments_cost_kernel(_to_units(dec, w), k, 1, _scale(dec, scale), *_arrays(dec))
    if (frac < 0.0).any():
        return math.inf
    return float(np.sum(frac * np.hypot(*np.diff(w, axis=0).T)))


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
    dec: Decomposition,
    waypoints: NDArray[np.float64],
    leg_cells: NDArray[np.int64],
    *,
    scale: NDArray[np.float64] | None = None,
    max_misses: int = MAX_MISSES,
) -> NDArray[np.float64]:
    """Line-of-sight smoothing of ``waypoints`` (K, 2) [m]; leg ``i`` lies in leaf ``leg_cells[i]``.

    With ``scale`` (one value >= 1 per leaf) a shortcut must also not raise the path's
    objective (:func:`path_cost`), so the result's ``path_cost`` is at most the input's;
    without it only the zone rule applies (the paper's smoothing). Either way the result
    never crosses a leaf below the lowest zone of ``leg_cells``.
    """
    if len(waypoints) <= 2:
        return waypoints.copy()
    units = _to_units(dec, waypoints)
    leg_zone = readonly(dec.zones[leg_cells], np.int64)
    arrs = _arrays(dec)
    sc = _scale(dec, scale)
    if scale is not None:
        leg_cost = readonly(leg_costs_kernel(units, readonly(leg_cells, np.int64), sc, *arrs), np.float64)
    else:
        leg_cost = readonly(np.zeros(len(waypoints) - 1), np.float64)
    keep = smooth_kernel(units, leg_zone, leg_cost, bool(scale is not None), int(max_misses), sc, *arrs)
    return waypoints[keep].copy()
