"""Compiled kernels of the decomposition: cell classification and the tree build (numba).

Algorithm 1 of the paper: :func:`classify_level` and :func:`classify_cell` bin each cell by the
bounds of :mod:`skyroute.decomposition._cell_bound_kernels` (whose docstring describes the
``paper`` and ``exact`` bounds), :func:`build_subtrees` builds the tree depth first, and
:func:`scatter_leaves`, :func:`check_leaves` and :func:`leaf_geometry` assemble, check and
describe its leaves.

Coordinates are relative to the field origin. Zones are numbered as in
NOTES.md: 0 obstacle, 1 most dangerous ... ``len(bds) + 1`` safest.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

# the geometry and bounds live in _cell_bound_kernels; re-exported here for existing importers
from skyroute.decomposition._cell_bound_kernels import (
    _EPS_M,  # noqa: F401 (re-exported: tests import it from here)
    _bin,
    _unit_exact_m,
    _unit_paper_m,
    ellipse_box_m,
    ellipse_contains_box,
    ellipse_meets_box,
    unit_contains_cell,
)
from skyroute.decomposition.morton import morton_code

__all__ = [
    "build_subtrees",
    "check_leaves",
    "classify_cell",
    "classify_level",
    "ellipse_box_m",
    "ellipse_contains_box",
    "ellipse_meets_box",
    "is_leaf",
    "scatter_leaves",
    "unit_contains_cell",
]


@njit(cache=True, nogil=True, parallel=True)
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
    ell,
    unit_ell,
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
            u = np.int32(pair_unit[q])  # an int32, as build_subtrees passes it: one bound signature
            if exact:
                m = _unit_exact_m(cx, cy, half, u, seg, unit_seg, w, part_seg, unit_part, ell, unit_ell)
            else:
                m = _unit_paper_m(cx, cy, n, u, seg, unit_seg, ainv, part_seg, unit_part, ell, unit_ell)
            z = 0 if m < 0.0 else _bin(m, thresholds)
            pair_zone[q] = z
            pair_m[q] = m
            if z < zmin:
                zmin = z
        cell_zone[c] = zmin
    return cell_zone, pair_zone, pair_m


@njit(cache=True, nogil=True)
def classify_cell(
    cx,
    cy,
    n,
    floor_m,
    buf,
    a,
    b,
    top,
    seg,
    unit_seg,
    ainv,
    w,
    part_seg,
    unit_part,
    ell,
    unit_ell,
    thresholds,
    exact,
    m_split,
    stop_inside,
):  # type: ignore[no-untyped-def]
    """Zone and bounds of one cell (centre ``(cx, cy)``, side ``n``) from its candidate units.

    The one per-cell classification of Algorithm 1, used by the full build and by
    anything that rebuilds part of a tree. ``buf[a:b]`` lists the units that may
    reach the cell (in order); those whose ``d~^2`` bound over it is below ``m_split``
    (the build's stopping level: the safest zone's threshold, or higher with a split
    risk) are appended at ``buf[top:]`` (the children's candidates). ``floor_m`` bounds
    ``d~^2`` of the units dropped from its ancestors.

    Returns ``(zone, cell_m, child_floor_m, new_top, inside)``: the cell's zone (the
    minimum over its units; the safest zone when none reaches it), its ``d~^2``
    bound (0 in zone 0), the children's floor, the end of the kept list and whether
    the closed cell lies inside an obstacle (only tested when ``stop_inside``).
    """
    safest = thresholds.shape[0] + 1
    half = 0.5 * n
    zmin = safest
    cell_m = floor_m
    child_floor = floor_m
    inside = False
    for q in range(a, b):
        u = buf[q]
        if exact:
            m = _unit_exact_m(cx, cy, half, u, seg, unit_seg, w, part_seg, unit_part, ell, unit_ell)
        else:
            m = _unit_paper_m(cx, cy, n, u, seg, unit_seg, ainv, part_seg, unit_part, ell, unit_ell)
        z = 0 if m < 0.0 else _bin(m, thresholds)
        if z < zmin:
            zmin = z
        mm = m if m > 0.0 else 0.0
        if mm < cell_m:
            cell_m = mm
        if m >= m_split:
            if m < child_floor:
                child_floor = m
        else:
            buf[top] = u
            top += 1
            if z == 0 and stop_inside and not inside:
                inside = unit_contains_cell(
                    cx, cy, half, u, seg, unit_seg, part_seg, unit_part, ell, unit_ell
                )
    return zmin, cell_m, child_floor, top, inside


@njit(cache=True, nogil=True, inline="always")
def is_leaf(k, depth, uniform, n, max_cell_m, zone, safest, cell_m, m_split, inside):  # type: ignore[no-untyped-def]
    """Algorithm 1's leaf rule for a classified cell of level ``k`` and side ``n`` [m].

    A leaf at the deepest level; never while larger than ``max_cell_m`` (or in a grid);
    otherwise when it is in the safest zone with its ``d~^2`` bound at ``m_split`` or
    more (no candidate unit kept), or it lies inside an obstacle.
    """
    if k == depth:
        return True
    if uniform or n > max_cell_m:
        return False
    return (zone == safest and cell_m >= m_split) or inside


@njit(cache=True, nogil=True, inline="always")
def _grow(arr, n):  # type: ignore[no-untyped-def]
    out = np.empty(2 * arr.shape[0], arr.dtype)
    # an element loop, not ``out[:n] = arr[:n]``: the slice assignment's shape check formats its
    # error message in compiled code (numba's str and join), seconds of a first run's compile
    for i in range(n):
        out[i] = arr[i]
    return out


@njit(cache=True, nogil=True, inline="always")
def _push_pending(p_ix, p_iy, p_fl, p_off, p_units, n_pend, ix, iy, floor_m, buf, a, b):  # type: ignore[no-untyped-def]
    """Append pending root ``n_pend`` (corner, floor, candidates ``buf[a:b]``), growing the arrays."""
    if n_pend == p_ix.shape[0]:
        p_ix = _grow(p_ix, n_pend)
        p_iy = _grow(p_iy, n_pend)
        p_fl = _grow(p_fl, n_pend)
        p_off = _grow(p_off, n_pend + 1)
    while p_off[n_pend] + (b - a) > p_units.shape[0]:
        p_units = _grow(p_units, p_off[n_pend])
    p_ix[n_pend] = ix
    p_iy[n_pend] = iy
    p_fl[n_pend] = floor_m
    base = p_off[n_pend]
    for q in range(a, b):
        p_units[base + q - a] = buf[q]
    p_off[n_pend + 1] = base + (b - a)
    return p_ix, p_iy, p_fl, p_off, p_units


@njit(cache=True, nogil=True)
def build_subtrees(  # type: ignore[no-untyped-def]
    root_ix,
    root_iy,
    root_floor,
    root_off,
    root_units,
    level0,
    depth,
    ox,
    oy,
    unit,
    max_cell_m,
    uniform,
    nx_lim,
    ny_lim,
    seg,
    unit_seg,
    ainv,
    w,
    part_seg,
    unit_part,
    ell,
    unit_ell,
    thresholds,
    exact,
    m_split,
    cut,
    counter,
    max_leaves,
):
    """Algorithm 1, depth first, below each of the given cells (all at level ``level0``).

    Root ``r`` is the cell at finest-grid corner ``(root_ix[r], root_iy[r])`` with
    candidate units ``root_units[root_off[r]:root_off[r + 1]]`` and floor
    ``root_floor[r]``. Cells are visited children in Morton order (x bit first), so
    the leaves come out in Morton order, root after root. A cell is a leaf at the
    deepest level, when it is no larger than ``max_cell_m`` and its ``d~^2`` bound
    reaches ``m_split`` (in the safest zone, at the split risk), or (quadtree only)
    when it lies inside an obstacle: its whole subtree would be zone 0. ``uniform``
    (the fixed grid) splits every cell to the deepest level and drops cells at or
    beyond ``(nx_lim, ny_lim)``. With ``cut >= 0``, cells reaching
    level ``cut`` are not classified but returned as pending roots (placeholder leaf
    with zone -1 and ``m`` = the pending index), with their candidates and floor.

    Coordinates are finest-grid units; ``(ox, oy)`` is the root square's corner
    relative to the field origin [m]. Returns the leaves ``(count per root, ix, iy,
    level, zone, m)``, the pending roots ``(ix, iy, floor, offsets, units)`` and whether
    the build stopped early: ``counter[0]`` (shared by concurrent calls, updated without
    locks, so approximate) adds up the leaves made, and a call stops once it passes
    ``max_leaves`` (the caller's memory budget).
    """
    cap = 1024
    o_ix = np.empty(cap, np.int32)
    o_iy = np.empty(cap, np.int32)
    o_lv = np.empty(cap, np.int8)
    o_z = np.empty(cap, np.int8)
    o_m = np.empty(cap, np.float64)
    n_out = 0
    pcap = 64
    p_ix = np.empty(pcap, np.int64)
    p_iy = np.empty(pcap, np.int64)
    p_fl = np.empty(pcap, np.float64)
    p_off = np.zeros(pcap + 1, np.int64)
    p_units = np.empty(1024, np.int32)
    n_pend = 0
    n_roots = root_ix.shape[0]
    max_units = 0
    for r in range(n_roots):
        max_units = max(max_units, root_off[r + 1] - root_off[r])
    n_levels = depth - level0 + 1
    buf = np.empty((n_levels + 1) * max_units + 1, np.int32)
    st_n = 4 * n_levels + 4
    s_ix = np.empty(st_n, np.int64)
    s_iy = np.empty(st_n, np.int64)
    s_lv = np.empty(st_n, np.int64)
    s_fl = np.empty(st_n, np.float64)
    s_a = np.empty(st_n, np.int64)
    s_b = np.empty(st_n, np.int64)
    r_count = np.zeros(n_roots, np.int64)
    reported = 0
    aborted = False
    for r in range(n_roots):
        start_out = n_out
        a0 = root_off[r]
        n0 = root_off[r + 1] - a0
        for q in range(n0):
            buf[q] = root_units[a0 + q]
        s_ix[0] = root_ix[r]
        s_iy[0] = root_iy[r]
        s_lv[0] = level0
        s_fl[0] = root_floor[r]
        s_a[0] = 0
        s_b[0] = n0
        sp = 1
        while sp > 0:
            sp -= 1
            ix = s_ix[sp]
            iy = s_iy[sp]
            k = s_lv[sp]
            floor_m = s_fl[sp]
            a = s_a[sp]
            b = s_b[sp]
            if n_out == o_ix.shape[0]:
                counter[0] += n_out - reported
                reported = n_out
                if counter[0] > max_leaves:
                    aborted = True
                    break
                o_ix = _grow(o_ix, n_out)
                o_iy = _grow(o_iy, n_out)
                o_lv = _grow(o_lv, n_out)
                o_z = _grow(o_z, n_out)
                o_m = _grow(o_m, n_out)
            if k == cut:
                p_ix, p_iy, p_fl, p_off, p_units = _push_pending(
                    p_ix, p_iy, p_fl, p_off, p_units, n_pend, ix, iy, floor_m, buf, a, b
                )
                o_ix[n_out] = ix
                o_iy[n_out] = iy
                o_lv[n_out] = k
                o_z[n_out] = -1
                o_m[n_out] = n_pend
                n_pend += 1
                n_out += 1
                continue
            span = np.int64(1) << (depth - k)
            n = span * unit
            cx = ox + (ix + 0.5 * span) * unit
            cy = oy + (iy + 0.5 * span) * unit
            zone, cell_m, child_floor, top, inside = classify_cell(
                cx,
                cy,
                n,
                floor_m,
                buf,
                a,
                b,
                b,
                seg,
                unit_seg,
                ainv,
                w,
                part_seg,
                unit_part,
                ell,
                unit_ell,
                thresholds,
                exact,
                m_split,
                not uniform and n <= max_cell_m,
            )
            safest = thresholds.shape[0] + 1
            if is_leaf(k, depth, uniform, n, max_cell_m, zone, safest, cell_m, m_split, inside):
                o_ix[n_out] = ix
                o_iy[n_out] = iy
                o_lv[n_out] = k
                o_z[n_out] = zone
                o_m[n_out] = cell_m
                n_out += 1
                continue
            h = span // 2
            for ch in range(3, -1, -1):  # pushed in reverse: child 0 is visited first
                jx = ix + (ch & 1) * h
                jy = iy + (ch >> 1) * h
                if uniform and (jx >= nx_lim or jy >= ny_lim):
                    continue
                s_ix[sp] = jx
                s_iy[sp] = jy
                s_lv[sp] = k + 1
                s_fl[sp] = child_floor
                s_a[sp] = b
                s_b[sp] = top
                sp += 1
        r_count[r] = n_out - start_out
        if aborted:
            break
    counter[0] += n_out - reported - n_pend  # pending roots are placeholders, not leaves
    return (
        r_count,
        o_ix[:n_out].copy(),
        o_iy[:n_out].copy(),
        o_lv[:n_out].copy(),
        o_z[:n_out].copy(),
        o_m[:n_out].copy(),
        p_ix[:n_pend].copy(),
        p_iy[:n_pend].copy(),
        p_fl[:n_pend].copy(),
        p_off[: n_pend + 1].copy(),
        p_units[: p_off[n_pend]].copy(),
        aborted,
    )


@njit(cache=True, nogil=True, parallel=True)
def scatter_leaves(
    dest_top, top_keep, t_ix, t_iy, t_lv, t_z, t_m, dest_sub, s_ix, s_iy, s_lv, s_z, s_m, total
):  # type: ignore[no-untyped-def]
    """Assemble the final leaf arrays from the top leaves and the subtree leaves (given destinations)."""
    ix = np.empty(total, np.int32)
    iy = np.empty(total, np.int32)
    lv = np.empty(total, np.int8)
    z = np.empty(total, np.int8)
    m = np.empty(total, np.float64)
    for j in prange(top_keep.shape[0]):
        i = top_keep[j]
        d = dest_top[i]
        ix[d] = t_ix[i]
        iy[d] = t_iy[i]
        lv[d] = t_lv[i]
        z[d] = t_z[i]
        m[d] = t_m[i]
    for i in prange(s_ix.shape[0]):
        d = dest_sub[i]
        ix[d] = s_ix[i]
        iy[d] = s_iy[i]
        lv[d] = s_lv[i]
        z[d] = s_z[i]
        m[d] = s_m[i]
    return ix, iy, lv, z, m


@njit(cache=True, nogil=True)
def check_leaves(ix, iy, level, zones, risk_m, depth, zone_bounds):  # type: ignore[no-untyped-def]
    """0 if the leaf arrays form a valid decomposition, else the code of the first problem.

    1 level out of range, 2 zone out of range, 3 leaf outside the root square, 4 leaf
    not aligned to its level, 5 leaves not in strict Morton order or overlapping,
    6 ``risk_m`` NaN or negative, 7 ``risk_m`` above its zone's top (or non-zero in zone 0).
    """
    n = ix.shape[0]
    side = np.int64(1) << depth
    n_zones = zone_bounds.shape[0] + 2
    prev_end = np.int64(-1)
    for i in range(n):
        lv = np.int64(level[i])
        if lv < 0 or lv > depth:
            return 1
        z = np.int64(zones[i])
        if z < 0 or z >= n_zones:
            return 2
        span = np.int64(1) << (depth - lv)
        x = np.int64(ix[i])
        y = np.int64(iy[i])
        if x < 0 or y < 0 or x > side - span or y > side - span:
            return 3
        if x % span != 0 or y % span != 0:
            return 4
        code = morton_code(x, y)
        if code < prev_end:
            return 5
        prev_end = code + span * span
        r = risk_m[i]
        if not (r >= 0.0):
            return 6
        if z == 0:
            if r != 0.0:
                return 7
        elif z >= 2 and math.exp(-r) > zone_bounds[z - 2] * (1.0 + 1e-9):
            return 7
    return 0


@njit(cache=True, nogil=True, parallel=True)
def leaf_geometry(ix, iy, level, depth, ox, oy, unit):  # type: ignore[no-untyped-def]
    """Per-leaf ``(span, centers, codes)`` in one pass, without temporaries.

    ``span = 2**(depth - level)`` (finest units), ``centers = origin + (corner + span / 2) * unit``
    [m] (the same operations, so the same bits, as the numpy expression) and the Morton code of
    each leaf's lower-left finest cell.
    """
    n = ix.shape[0]
    span = np.empty(n, np.int64)
    centers = np.empty((n, 2))
    codes = np.empty(n, np.int64)
    for i in prange(n):
        s = np.int64(1) << (depth - np.int64(level[i]))
        span[i] = s
        x = np.int64(ix[i])
        y = np.int64(iy[i])
        centers[i, 0] = ox + (x + 0.5 * s) * unit
        centers[i, 1] = oy + (y + 0.5 * s) * unit
        codes[i] = morton_code(x, y)
    return span, centers, codes
