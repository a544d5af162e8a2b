"""Flattening of units into struct-of-arrays form for the compiled kernels.

Every unit becomes a contiguous run of segments (a point is a segment of zero
length); every filled polygon becomes a *part* whose ring segments are a
contiguous sub-run, used for the point-in-polygon test; an Ellipse unit becomes
one row of the ellipse table (and no segments). The kernels dispatch on these
component kinds: a unit's d~^2 is the minimum over its segments, parts and
ellipses. Coordinates are stored
relative to ``origin`` (the centre of the field's bounds) so that projected
coordinates of any size (UTM: x ~ 5e5, y ~ 4e6) keep full precision.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from skyroute.field.unit import Unit

__all__ = ["FlatField", "concat_flat", "flatten"]


@dataclass(frozen=True, eq=False)
class FlatField:
    """Struct-of-arrays view of a list of units (coordinates relative to ``origin``)."""

    origin: NDArray[np.float64]  # (2,) [m]
    seg: NDArray[np.float64]  # (S, 4) x1, y1, x2, y2 [m]
    seg_unit: NDArray[np.int64]  # (S,)
    unit_seg: NDArray[np.int64]  # (U + 1,) offsets into seg
    ainv: NDArray[np.float64]  # (U, 3) a, b, c of A^-1 = [[a, b], [b, c]]
    part_seg: NDArray[np.int64]  # (P, 2) segment range [start, end) of each filled polygon
    part_unit: NDArray[np.int64]  # (P,)
    part_bbox: NDArray[np.float64]  # (P, 4) xmin, ymin, xmax, ymax [m]
    unit_part: NDArray[np.int64]  # (U + 1,) offsets into part arrays
    unit_bbox: NDArray[np.float64]  # (U, 4)
    ell: NDArray[np.float64]  # (E, 10) cx, cy, S (row-major, 4), S^-1 (row-major, 4) [m, 1/m]
    ell_unit: NDArray[np.int64]  # (E,)
    unit_ell: NDArray[np.int64]  # (U + 1,) offsets into ell

    @property
    def n_units(self) -> int:
        return int(self.ainv.shape[0])


def _ring_segments(coords: NDArray[np.float64]) -> NDArray[np.float64]:
    c = np.asarray(coords, dtype=np.float64)[:, :2]
    if len(c) < 2:
        return np.empty((0, 4))
    return np.hstack([c[:-1], c[1:]])


def _pieces(geom: shapely.Geometry) -> list[tuple[NDArray[np.float64], bool]]:
    """(segments, is_filled_polygon) for each simple piece of ``geom``."""
    kind = geom.geom_type
    if kind == "Point":
        x, y = geom.coords[0][:2]
        return [(np.array([[x, y, x, y]], dtype=np.float64), False)]
    if kind == "LineString":
        segs = _ring_segments(np.asarray(geom.coords))
        if len(segs) == 0:
            x, y = geom.coords[0][:2]
            segs = np.array([[x, y, x, y]], dtype=np.float64)
        return [(segs, False)]
    if kind == "LinearRing":
        return [(_ring_segments(np.asarray(geom.coords)), False)]
    if kind == "Polygon":
        rings = [geom.exterior, *geom.interiors]
        segs = np.vstack([_ring_segments(np.asarray(r.coords)) for r in rings])
        return [(segs, True)]
    out: list[tuple[NDArray[np.float64], bool]] = []
    for sub in getattr(geom, "geoms", ()):
        if not sub.is_empty:
            out.extend(_pieces(sub))
    return out


def flatten(units: Sequence[Unit], origin: NDArray[np.float64]) -> FlatField:
    """Flatten ``units`` into a :class:`FlatField` with coordinates relative to ``origin``."""
    seg_chunks: list[NDArray[np.float64]] = []
    seg_unit: list[NDArray[np.int64]] = []
    unit_seg = [0]
    part_seg: list[tuple[int, int]] = []
    part_unit: list[int] = []
    unit_part = [0]
    ainv = np.empty((len(units), 3))
    ell_rows: list[list[float]] = []
    ell_unit: list[int] = []
    unit_ell = [0]
    n_seg = 0
    ox, oy = float(origin[0]), float(origin[1])
    shift = np.array([ox, oy, ox, oy])
    for u, unit in enumerate(units):
        inv = np.linalg.inv(unit.repulsion)
        ainv[u] = (inv[0, 0], 0.5 * (inv[0, 1] + inv[1, 0]), inv[1, 1])
        if unit.kind == "Ellipse":
            assert unit.center is not None and unit.shape is not None
            sm = np.asarray(unit.shape, dtype=np.float64)
            si = np.linalg.inv(sm)
            ell_rows.append([unit.center[0] - ox, unit.center[1] - oy, *sm.ravel(), *si.ravel()])
            ell_unit.append(u)
            unit_seg.append(n_seg)
            unit_part.append(len(part_seg))
            unit_ell.append(len(ell_rows))
            continue
        for segs, filled in _pieces(unit.geometry):
            segs = segs - shift
            if filled:
                part_seg.append((n_seg, n_seg + len(segs)))
                part_unit.append(u)
            seg_chunks.append(segs)
            seg_unit.append(np.full(len(segs), u, dtype=np.int64))
            n_seg += len(segs)
        unit_seg.append(n_seg)
        unit_part.append(len(part_seg))
        unit_ell.append(len(ell_rows))
    ell = np.array(ell_rows, dtype=np.float64).reshape(-1, 10)
    seg = np.vstack(seg_chunks) if seg_chunks else np.empty((0, 4))
    ps = np.array(part_seg, dtype=np.int64).reshape(-1, 2)
    pb = np.empty((len(ps), 4))
    for p, (s0, s1) in enumerate(ps):
        s = seg[s0:s1]
        pb[p] = (
            min(s[:, 0].min(), s[:, 2].min()),
            min(s[:, 1].min(), s[:, 3].min()),
            max(s[:, 0].max(), s[:, 2].max()),
            max(s[:, 1].max(), s[:, 3].max()),
        )
    ub = np.empty((len(units), 4))
    offs = np.array(unit_seg, dtype=np.int64)
    for u in range(len(units)):
        s = seg[offs[u] : offs[u + 1]]
        if len(s) == 0:  # an ellipse: c +- the row norms of S
            e = ell[unit_ell[u]]
            hx, hy = math.hypot(e[2], e[3]), math.hypot(e[4], e[5])
            ub[u] = (e[0] - hx, e[1] - hy, e[0] + hx, e[1] + hy)
            continue
        ub[u] = (
            min(s[:, 0].min(), s[:, 2].min()),
            min(s[:, 1].min(), s[:, 3].min()),
            max(s[:, 0].max(), s[:, 2].max()),
            max(s[:, 1].max(), s[:, 3].max()),
        )
    return FlatField(
        origin=np.array([ox, oy]),
        seg=np.ascontiguousarray(seg),
        seg_unit=np.concatenate(seg_unit) if seg_unit else np.empty(0, dtype=np.int64),
        unit_seg=offs,
        ainv=ainv,
        part_seg=ps,
        part_unit=np.array(part_unit, dtype=np.int64),
        part_bbox=pb,
        unit_part=np.array(unit_part, dtype=np.int64),
        unit_bbox=ub,
        ell=np.ascontiguousarray(ell),
        ell_unit=np.array(ell_unit, dtype=np.int64),
        unit_ell=np.array(unit_ell, dtype=np.int64),
    )


def concat_flat(a: FlatField, b: FlatField) -> FlatField:
    """The flat view of ``a``'s units followed by ``b``'s (same origin), without re-flattening.

    Equal, array for array, to :func:`flatten` of the concatenated units: every unit's rows
    are computed from that unit alone, so only the offsets and unit indices shift.
    """
    if not np.array_equal(a.origin, b.origin):
        raise ValueError("concat_flat needs two flat views with the same origin")
    nu, ns, npart, ne = a.n_units, len(a.seg), len(a.part_seg), len(a.ell)
    return FlatField(
        origin=a.origin.copy(),
        seg=np.ascontiguousarray(np.vstack([a.seg, b.seg])),
        seg_unit=np.concatenate([a.seg_unit, b.seg_unit + nu]),
        unit_seg=np.concatenate([a.unit_seg, b.unit_seg[1:] + ns]),
        ainv=np.vstack([a.ainv, b.ainv]),
        part_seg=np.vstack([a.part_seg, b.part_seg + ns]).reshape(-1, 2),
        part_unit=np.concatenate([a.part_unit, b.part_unit + nu]),
        part_bbox=np.vstack([a.part_bbox, b.part_bbox]).reshape(-1, 4),
        unit_part=np.concatenate([a.unit_part, b.unit_part[1:] + npart]),
        unit_bbox=np.vstack([a.unit_bbox, b.unit_bbox]),
        ell=np.ascontiguousarray(np.vstack([a.ell, b.ell]).reshape(-1, 10)),
        ell_unit=np.concatenate([a.ell_unit, b.ell_unit + nu]),
        unit_ell=np.concatenate([a.unit_ell, b.unit_ell[1:] + ne]),
    )
