"""Reference implementations of the decomposition and the adjacency as they were before issue 12.

``reference_build`` is the breadth-first Algorithm 1 that splits every zone-0 cell
down to the deepest level (one numpy pass per level, all cells of a level in
memory), with issue 11's cost resolution (``split_risk``) as main had it before the
port; ``reference_adjacency`` the probe-and-sort adjacency. The library now
builds depth first, stops splitting cells inside obstacles and builds the graph in a
kernel; the tests compare it with these: free leaves, zones, bounds, adjacency and
routes must be identical. Kept verbatim (only renamed) from skyroute 0.1 at commit
d060269, plus the split-risk rule of main at 303d790 (``_Builder.step``); they
share the per-unit bound functions (tested on their own against
brute force in test_zone_kernels.py).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from skyroute.decomposition._kernels import classify_level
from skyroute.decomposition.builder import _whitening
from skyroute.decomposition.morton import morton_encode
from skyroute.decomposition.quadtree import Decomposition
from skyroute.field.risk_field import RiskField

Bound = Any


def reference_decompose(
    field: RiskField,
    *,
    extent: tuple[float, float, float, float],
    min_cell_m: float,
    max_cell_m: float = math.inf,
    zones: tuple[float, ...] = (0.8, 0.6, 0.4, 0.2),
    bound: str = "exact",
    uniform: bool = False,
    split_risk: float | None = 0.01,
) -> Decomposition:
    """Today's ``decompose`` (``uniform=False``) or ``grid`` (``uniform=True``) before issue 12.

    ``split_risk`` defaults to ``decompose``'s default (0.01); the grid ignores it.
    """
    return reference_build(
        field,
        extent=extent,
        zones=tuple(zones),
        min_cell_m=min_cell_m,
        max_cell_m=max_cell_m,
        bound=bound,
        uniform=uniform,
        progress=None,
        split_risk=None if uniform else split_risk,
    )


def reference_build(
    field: RiskField,
    *,
    extent: tuple[float, float, float, float],
    zones: tuple[float, ...],
    min_cell_m: float,
    max_cell_m: float,
    bound: Bound,
    uniform: bool,
    progress: Callable[[int, int], None] | None,
    split_risk: float | None = None,
) -> Decomposition:
    t0 = time.perf_counter()
    xmin, ymin, xmax, ymax = extent
    width = max(xmax - xmin, ymax - ymin)
    if uniform:
        # root = cell_m * 2**depth covering the extent; only cells meeting the extent are kept
        depth = max(0, math.ceil(math.log2(width / min_cell_m) - 1e-12))
        root = min_cell_m * (1 << depth)
        ox, oy = xmin, ymin
    else:
        root = width
        depth = max(0, math.ceil(math.log2(root / min_cell_m) - 1e-12))
        cxm, cym = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
        ox, oy = cxm - 0.5 * root, cym - 0.5 * root
    unit = root / (1 << depth)
    flat = field.flat
    thresholds = np.array([-math.log(b) for b in zones])
    safest = len(zones) + 1
    t_last = float(thresholds[-1])
    m_split = t_last if split_risk is None else max(t_last, -math.log(split_risk))
    w = _whitening(field)
    n_units = flat.n_units
    # level-0 state: one cell holding every unit
    ix = np.zeros(1, dtype=np.int64)
    iy = np.zeros(1, dtype=np.int64)
    pair_off = np.array([0, n_units], dtype=np.int64)
    pair_unit = np.arange(n_units, dtype=np.int64)
    # smallest d~^2 bound of the units dropped from each cell's ancestors (their risk here is
    # at most exp(-floor_m) <= the safest boundary)
    floor_m = np.full(1, np.inf)
    nx_lim = math.ceil((xmax - ox) / unit - 1e-9)
    ny_lim = math.ceil((ymax - oy) / unit - 1e-9)
    out_ix: list[NDArray[np.int64]] = []
    out_iy: list[NDArray[np.int64]] = []
    out_level: list[NDArray[np.int64]] = []
    out_zone: list[NDArray[np.int8]] = []
    out_m: list[NDArray[np.float64]] = []
    for k in range(depth + 1):
        span = 1 << (depth - k)
        n = span * unit
        if uniform and k > 0:
            keep = (ix < nx_lim) & (iy < ny_lim)
            if not keep.all():
                counts = np.diff(pair_off)
                pair_unit = pair_unit[np.repeat(keep, counts)]
                pair_off = np.concatenate([[0], np.cumsum(counts[keep])])
                ix, iy = ix[keep], iy[keep]
                floor_m = floor_m[keep]
        centers = np.column_stack(
            [
                ox - flat.origin[0] + (ix + 0.5 * span) * unit,
                oy - flat.origin[1] + (iy + 0.5 * span) * unit,
            ]
        )
        cell_zone, _, pair_m = classify_level(
            centers,
            n,
            pair_off,
            pair_unit,
            flat.seg,
            flat.unit_seg,
            flat.ainv,
            w,
            flat.part_seg,
            flat.unit_part,
            flat.ell,
            flat.unit_ell,
            thresholds,
            bound == "exact",
        )
        counts = np.diff(pair_off)
        parent_of_pair = np.repeat(np.arange(len(ix)), counts)
        has_pairs = counts > 0
        starts_nonempty = pair_off[:-1][has_pairs]
        cell_m = floor_m.copy()
        if len(starts_nonempty):
            cell_m[has_pairs] = np.minimum(
                cell_m[has_pairs], np.minimum.reduceat(np.maximum(pair_m, 0.0), starts_nonempty)
            )
        if k == depth:
            leaf = np.ones(len(ix), dtype=bool)
        elif uniform or n > max_cell_m:
            leaf = np.zeros(len(ix), dtype=bool)
        else:
            leaf = (cell_zone == safest) & (cell_m >= m_split)
        out_ix.append(ix[leaf])
        out_iy.append(iy[leaf])
        out_level.append(np.full(int(leaf.sum()), k, dtype=np.int64))
        out_zone.append(cell_zone[leaf])
        out_m.append(cell_m[leaf])
        if progress is not None:
            progress(k + 1, depth + 1)
        split = ~leaf
        if not split.any():
            break
        # children inherit the units whose bound is below m_split (pair_m is -1 in zone 0)
        keep_pair = (pair_m < m_split) & split[parent_of_pair]
        if len(starts_nonempty):  # pairs dropped here raise the floor of the children
            dropped_m = np.where(pair_m >= m_split, pair_m, np.inf)
            floor_m[has_pairs] = np.minimum(
                floor_m[has_pairs], np.minimum.reduceat(dropped_m, starts_nonempty)
            )
        floor_m = np.repeat(floor_m[split], 4)
        kept_units = pair_unit[keep_pair]
        kept_counts = np.bincount(parent_of_pair[keep_pair], minlength=len(ix))[split]
        starts = np.concatenate([[0], np.cumsum(kept_counts)[:-1]])
        child_counts = np.repeat(kept_counts, 4)
        child_starts = np.repeat(starts, 4)
        total = int(child_counts.sum())
        within = np.arange(total) - np.repeat(np.cumsum(child_counts) - child_counts, child_counts)
        pair_unit = kept_units[np.repeat(child_starts, child_counts) + within]
        pair_off = np.concatenate([[0], np.cumsum(child_counts)])
        half = span // 2
        px, py = ix[split], iy[split]
        ix = np.stack([px, px + half, px, px + half], axis=1).ravel()
        iy = np.stack([py, py, py + half, py + half], axis=1).ravel()
    lix = np.concatenate(out_ix)
    liy = np.concatenate(out_iy)
    order = np.argsort(morton_encode(lix, liy), kind="stable")
    dec = Decomposition(
        origin=(float(ox), float(oy)),
        root_size=float(root),
        depth=depth,
        ix=lix[order],
        iy=liy[order],
        level=np.concatenate(out_level)[order],
        zones=np.concatenate(out_zone)[order],
        risk_m=np.concatenate(out_m)[order],
        extent=extent,
        zone_bounds=zones,
        bound=bound,
        kind="grid" if uniform else "quadtree",
        build_s=time.perf_counter() - t0,
        min_cell_m=float(min_cell_m),
        max_cell_m=float(max_cell_m),
        split_risk=split_risk,
    )
    return dec


def reference_adjacency(dec: Decomposition) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Adjacency of the free (zone > 0) leaves of ``dec``."""
    n_leaves = len(dec)
    free = np.flatnonzero(dec.zones > 0)
    x0 = dec.ix[free]
    y0 = dec.iy[free]
    s = dec.span[free]
    h = s // 2
    side = np.int64(1) << dec.depth
    probes_x = np.stack([x0 - 1, x0 + s, x0 + h, x0 + h, x0 - 1, x0 + s, x0 - 1, x0 + s], axis=1)
    probes_y = np.stack([y0 + h, y0 + h, y0 - 1, y0 + s, y0 - 1, y0 - 1, y0 + s, y0 + s], axis=1)
    src = np.repeat(free, 8)
    px = probes_x.ravel()
    py = probes_y.ravel()
    ok = (px >= 0) & (py >= 0) & (px < side) & (py < side)
    src, px, py = src[ok], px[ok], py[ok]
    dst = dec.locate_cells(px, py)
    ok = dst >= 0
    src, dst = src[ok], dst[ok]
    ok = dec.zones[dst] > 0
    src, dst = src[ok], dst[ok]
    a = np.concatenate([src, dst])
    b = np.concatenate([dst, src])
    key = np.sort(a * np.int64(n_leaves) + b)
    if len(key):
        key = key[np.concatenate([[True], key[1:] != key[:-1]])]
    rows = key // n_leaves
    cols = key % n_leaves
    indptr = np.zeros(n_leaves + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n_leaves), out=indptr[1:])
    return indptr, cols.astype(np.int64)
