"""Footprint geometry steps: repair invalid footprints, clip to a circle, simplify outward."""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from skyroute.map.footprint import polygonal_part

__all__ = [
    "clearance_buffer_m",
    "clip_to_circle",
    "grow_by_clearance",
    "repair_footprints",
    "simplify_outward",
]

log = logging.getLogger(__name__)

_CIRCLE_QUAD_SEGS = 64  # the clip circle is a 256-gon inscribed in the true circle
_CLEARANCE_QUAD_SEGS = 8  # clearance buffers: 32 chords per turn, grown to circumscribe the arcs


def repair_footprints(geoms: NDArray[np.object_], source: str) -> tuple[NDArray[np.object_], int]:
    """Make every footprint valid (polygonal parts of make_valid); None where nothing is left."""
    out = geoms.copy()
    invalid = ~shapely.is_valid(out)
    n = int(invalid.sum())
    if n:
        fixed = shapely.make_valid(out[invalid])
        out[invalid] = [polygonal_part(g) for g in fixed]
        log.info("%s: repaired %d invalid footprints with make_valid", source, n)
    empty = np.array([g is None or g.is_empty or g.area <= 0.0 for g in out], dtype=bool)
    out[empty] = None
    if empty.any():
        log.info("%s: dropped %d footprints without area", source, int(empty.sum()))
    return out, n


def clip_to_circle(
    geoms: NDArray[np.object_], radius_m: float
) -> tuple[NDArray[np.object_], NDArray[np.bool_]]:
    """Footprints clipped to the circle of ``radius_m`` [m] around the origin (None outside)."""
    circle = shapely.Point(0.0, 0.0).buffer(radius_m, quad_segs=_CIRCLE_QUAD_SEGS)
    shapely.prepare(circle)
    hit = shapely.intersects(circle, geoms)
    inside = shapely.covers(circle, geoms)
    partial = hit & ~inside
    out = geoms.copy()
    out[~hit] = None
    if partial.any():
        cut = shapely.intersection(geoms[partial], circle)
        out[partial] = [polygonal_part(g) if not g.is_empty else None for g in cut]
    return out, partial


def simplify_outward(geoms: Any, tolerance_m: float) -> Any:
    """Simplified footprints that always contain the originals.

    Douglas-Peucker (topology preserving) with ``tolerance_m`` [m]. Where the
    result cuts into the original, it is grown outward (mitred joins) by the
    largest distance of an original vertex outside it; if that still misses a
    sliver, by ``tolerance_m`` (the original lies within ``tolerance_m`` of
    the simplified outline); and if even that fails, the original is unioned
    in. A result with no fewer vertices than the original is replaced by the
    original, so the output never has more vertices than the input.

    Parameters
    ----------
    geoms
        A (Multi)Polygon or an array of them, in metres.
    tolerance_m
        Simplification tolerance [m] (> 0).

    Returns
    -------
    shapely.Geometry or numpy.ndarray
        Same shape as ``geoms``; each result covers its original and lies within
        about ``2 * tolerance_m`` of it (it grows a footprint by at most that).

    Examples
    --------
    >>> import shapely
    >>> ring = shapely.Point(0, 0).buffer(20.0, quad_segs=32)     # 129 vertices
    >>> simple = simplify_outward(ring, 1.0)
    >>> simple.covers(ring), bool(shapely.get_num_coordinates(simple) < 40)
    (True, True)
    """
    arr = np.asarray(geoms, dtype=object)
    flat = arr.reshape(-1)
    out = shapely.simplify(flat, tolerance_m, preserve_topology=True)
    bad = np.flatnonzero(~shapely.covers(out, flat))
    if len(bad):
        orig, simp = flat[bad], out[bad]
        coords, which = shapely.get_coordinates(orig, return_index=True)
        dist = shapely.distance(shapely.points(coords), simp[which])
        need = np.zeros(len(bad))
        np.maximum.at(need, which, dist)
        grown = shapely.buffer(simp, need * (1 + 1e-9) + 1e-9, join_style="mitre", mitre_limit=2.0)
        miss = ~shapely.covers(grown, orig)
        if miss.any():
            grown[miss] = shapely.buffer(simp[miss], tolerance_m, join_style="mitre", mitre_limit=2.0)
            miss = ~shapely.covers(grown, orig)
            if miss.any():
                grown[miss] = shapely.union(grown[miss], orig[miss])
        out[bad] = grown
    worse = shapely.get_num_coordinates(out) >= shapely.get_num_coordinates(flat)
    out[worse] = flat[worse]
    return out.reshape(arr.shape) if arr.ndim else out[0]


def clearance_buffer_m(clearance_m: float) -> float:
    """The buffer distance [m] that grows a geometry by at least ``clearance_m`` everywhere.

    shapely approximates a buffer's round corners by chords *inside* the true
    arcs (``quad_segs`` per quarter turn), so a buffer of ``clearance_m`` itself
    would leave corners up to ``clearance_m (1 - cos(pi / (4 q)))`` short.
    Dividing by ``cos(pi / (4 q))`` puts every chord on or outside the circle
    of radius ``clearance_m``.

    Examples
    --------
    >>> round(clearance_buffer_m(1.0), 6)
    1.004839
    """
    if not clearance_m:
        return 0.0
    return clearance_m / math.cos(math.pi / (4 * _CLEARANCE_QUAD_SEGS)) * (1.0 + 1e-9)


def grow_by_clearance(geoms: Any, clearance_m: float) -> Any:
    """Geometries grown by ``clearance_m`` [m] (round joins; see :func:`clearance_buffer_m`).

    Every point within ``clearance_m`` of an original lies in its grown
    geometry; points and lines become polygons. ``clearance_m == 0`` returns
    the input unchanged.

    Examples
    --------
    >>> import shapely
    >>> grown = grow_by_clearance(shapely.box(0, 0, 10, 10), 2.0)
    >>> bool(grown.covers(shapely.Point(10, 10).buffer(2.0, quad_segs=64)))
    True
    """
    if not clearance_m:
        return geoms
    return shapely.buffer(geoms, clearance_buffer_m(clearance_m), quad_segs=_CLEARANCE_QUAD_SEGS)
