"""Compiled kernel of :mod:`skyroute.decomposition.update`: one unit added, in one pass (numba).

Why one unit's bound decides everything (the build's rule, :func:`build_subtrees`): a
cell's floor (the bound of the units its ancestors dropped) is never below the build's
split level ``m_split``, so a cell of side ``n <= max_cell_m`` above the deepest level
is a leaf exactly when none of its candidate units stays below ``m_split`` or it lies
inside an obstacle. Adding unit ``u`` leaves every other unit's bound unchanged, so

- an old internal cell where ``u`` is dropped keeps its subtree; only its leaves'
  bounds become ``min(bound, m_u)`` (a floor);
- an old internal cell where ``u`` is kept still splits, unless it lies inside ``u``:
  then it becomes one zone-0 leaf;
- an old leaf of zone > 0 above the deepest level had no kept unit, so its new state
  is decided by ``u`` alone with its stored bound as floor, and if it now splits, its
  children's only candidate is ``u`` (with that floor): a one-unit build below it;
- a deepest-level leaf takes ``min`` of the zones and bounds; a zone-0 leaf is unchanged.

The descent visits cells in Morton order, calling the build's own per-cell routine
(:func:`classify_cell`) and leaf rule (:func:`is_leaf`) on ``u`` only, so the leaves are
those of a full build of the new field (the property tests compare them).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from skyroute.decomposition._cell_bound_kernels import (
    _EPS_M,
    _bin,
    _ellipses_m,
    _seg_hits_box,
    _seg_square_d2,
    _whiten_corners,
    unit_contains_cell,
)
from skyroute.decomposition._kernels import classify_cell, is_leaf
from skyroute.decomposition.morton import morton_code
from skyroute.field.kernels import point_in_part

__all__ = ["add_unit_kernel", "group_boxes", "splice_leaves"]

_FLOOR, _REPLACE = 0, 1
_ZERO, _ONE = np.int64(0), np.int64(1)
"""Integer arguments of kernel-to-kernel calls: a literal is typed ``Literal[int]``, which would
compile the callee again beside its ``int64`` specialisation."""
_CULL_REL = 1e-6
"""Relative and absolute margin [d~^2] by which a segment's lower bound must exceed the best
distance so far before the segment is skipped (far above the rounding of either)."""
_GROUP = 8
"""Segments per group of :func:`group_boxes` (consecutive segments of a ring lie close together)."""


@njit(cache=True, nogil=True)
def group_boxes(seg, s0, s1):  # type: ignore[no-untyped-def]
    """(G, 4) bounding boxes (xmin, ymin, xmax, ymax) of ``seg[s0:s1]`` in groups of :data:`_GROUP`."""
    n_grp = (s1 - s0 + _GROUP - 1) // _GROUP
    out = np.empty((n_grp, 4))
    for g in range(n_grp):
        out[g, 0] = np.inf
        out[g, 1] = np.inf
        out[g, 2] = -np.inf
        out[g, 3] = -np.inf
        for k in range(s0 + g * _GROUP, min(s0 + (g + 1) * _GROUP, s1)):
            out[g, 0] = min(out[g, 0], seg[k, 0], seg[k, 2])
            out[g, 1] = min(out[g, 1], seg[k, 1], seg[k, 3])
            out[g, 2] = max(out[g, 2], seg[k, 0], seg[k, 2])
            out[g, 3] = max(out[g, 3], seg[k, 1], seg[k, 3])
    return out


@njit(cache=True, nogil=True)
def _exact_m_culled(  # type: ignore[no-untyped-def]
    cx, cy, half, u, seg, unit_seg, w, part_seg, unit_part, ell, unit_ell, sig2, hint, outside, qx, qy, gbox
):
    """``_cell_bound_kernels._unit_exact_m``: the same value, skips far segments.

    ``sig2`` is at most the smallest eigenvalue of ``A^-1``, so ``sig2 * e^2`` (``e`` the
    Euclidean distance from the square to a segment's bounding box) bounds that
    segment's whitened squared distance from below. A segment is skipped only when that
    bound exceeds the best distance so far by a margin, so the minimum is the same
    number; a segment that may touch the square (``e`` within ``2 _EPS_M``) is never
    skipped, so zone 0 is found as before. The segments are taken from ``hint[0]`` on
    (where the last call found its minimum; updated): the order changes which segments
    are skipped, never the minimum. ``outside`` says the square is known to lie outside
    the unit's polygons (it is inside a square that met none of the unit's segments and
    whose centre was outside): the point-in-polygon test is skipped, as it would say no.
    ``qx``, ``qy`` are scratch arrays of 4 (the whitened corners); ``gbox`` holds the
    bounding boxes of the unit's segments in groups of :data:`_GROUP` (:func:`group_boxes`),
    tested before their segments.
    """
    xmin = cx - half
    xmax = cx + half
    ymin = cy - half
    ymax = cy + half
    ell_best = _ellipses_m(xmin, ymin, xmax, ymax, u, w, ell, unit_ell)
    if ell_best < 0.0:
        return -1.0
    if not outside:
        for p in range(unit_part[u], unit_part[u + 1]):
            if point_in_part(cx, cy, seg, part_seg[p, 0], part_seg[p, 1]):
                return -1.0
    w00 = w[u, 0]
    w01 = w[u, 1]
    w11 = w[u, 2]
    _whiten_corners(xmin, ymin, xmax, ymax, w00, w01, w11, qx, qy)
    best = np.inf
    near2 = (2.0 * _EPS_M) ** 2
    s0 = unit_seg[u]
    n_seg = unit_seg[u + 1] - s0
    n_grp = gbox.shape[0]
    g0 = hint[0] // _GROUP if 0 <= hint[0] < n_seg else 0
    for tg in range(n_grp):
        g = (g0 + tg) % n_grp  # from the group nearest to the previous cell: far ones are skipped
        gx = max(0.0, gbox[g, 0] - xmax, xmin - gbox[g, 2])
        gy = max(0.0, gbox[g, 1] - ymax, ymin - gbox[g, 3])
        ge2 = gx * gx + gy * gy
        if ge2 > near2 and sig2 * ge2 > best + _CULL_REL * (1.0 + best):
            continue  # (a group's box holds its segments: each would be skipped)
        for k in range(s0 + g * _GROUP, s0 + min((g + 1) * _GROUP, n_seg)):
            x1 = seg[k, 0]
            y1 = seg[k, 1]
            x2 = seg[k, 2]
            y2 = seg[k, 3]
            ex = max(0.0, min(x1, x2) - xmax, xmin - max(x1, x2))
            ey = max(0.0, min(y1, y2) - ymax, ymin - max(y1, y2))
            e2 = ex * ex + ey * ey
            if e2 > near2 and sig2 * e2 > best + _CULL_REL * (1.0 + best):
                continue
            if _seg_hits_box(x1, y1, x2, y2, xmin - _EPS_M, ymin - _EPS_M, xmax + _EPS_M, ymax + _EPS_M):
                return -1.0
            ends, edges = _seg_square_d2(x1, y1, x2, y2, w00, w01, w11, qx, qy)
            best = min(best, ends)
            if edges < best:
                best = edges
                hint[0] = k - s0
    return min(best, ell_best)


@njit(cache=True, nogil=True)
def _classify_one(  # type: ignore[no-untyped-def]
    cx,
    cy,
    n,
    floor_m,
    u,
    nu,
    buf,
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
    sig2,
    hint,
    outside,
    qx,
    qy,
    gbox,
):
    """:func:`classify_cell` with ``u`` as the only candidate (``nu == 1``) or none (``nu == 0``).

    Same results; with the exact bound the unit's bound comes from :func:`_exact_m_culled`.
    Returns ``(zone, cell_m, child_floor, kept, inside, children_outside)``: the last says
    the closed square lies outside the unit (so do its children).
    """
    if nu == 0 or not exact or sig2 <= 0.0:
        buf[0] = u
        zone, cell_m, child_floor, top, inside = classify_cell(
            cx,
            cy,
            n,
            floor_m,
            buf,
            _ZERO,
            nu,
            nu,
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
        )
        return zone, cell_m, child_floor, top > nu, inside, False
    half = 0.5 * n
    m = _exact_m_culled(
        cx,
        cy,
        half,
        u,
        seg,
        unit_seg,
        w,
        part_seg,
        unit_part,
        ell,
        unit_ell,
        sig2,
        hint,
        outside,
        qx,
        qy,
        gbox,
    )
    zone = 0 if m < 0.0 else _bin(m, thresholds)
    mm = m if m > 0.0 else 0.0
    cell_m = floor_m
    if mm < cell_m:
        cell_m = mm
    child_floor = floor_m
    inside = False
    kept = False
    if m >= m_split:
        if m < child_floor:
            child_floor = m
    else:
        kept = True
        if zone == 0 and stop_inside:
            inside = unit_contains_cell(cx, cy, half, u, seg, unit_seg, part_seg, unit_part, ell, unit_ell)
    return zone, cell_m, child_floor, kept, inside, m >= 0.0


@njit(cache=True, nogil=True, inline="always")
def _grow(arr, n):  # type: ignore[no-untyped-def]
    out = np.empty(2 * arr.shape[0], arr.dtype)
    out[:n] = arr[:n]
    return out


@njit(cache=True, nogil=True)
def add_unit_kernel(  # type: ignore[no-untyped-def]
    o_lv,
    o_z,
    o_m,
    o_codes,
    u,
    c_lo,
    c_hi,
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
):
    """What adding unit ``u`` changes in the old leaves (Morton order), decided from ``u`` alone.

    The arguments after ``u`` are the build's (``_Builder._common``; ``nx_lim`` and
    ``ny_lim`` unused). Returns the new leaves ``(ix, iy, level, zone, m)`` of the
    replaced cells, in Morton order; the operations on ranges of old leaves for
    :func:`splice_leaves` ``(kind, lo, hi, m, new, cell)``; the number of cells decided.
    A leaf is replaced when its square or its zone changes; a kept leaf may get a lower
    bound (a floor operation).

    Only the part of the root square with Morton codes in ``[c_lo, c_hi)`` is done (both
    the codes of old leaves' corners, or 0 and ``4**depth``): cells outside it are skipped
    and operations are clipped to it, so the outputs of consecutive windows, put one after
    the other, are those of the whole square (the worker threads of :mod:`update`).
    """
    safest = thresholds.shape[0] + 1
    i_lo = np.searchsorted(o_codes, c_lo)
    i_hi = np.searchsorted(o_codes, c_hi)
    buf = np.empty(2, np.int32)
    hint = np.zeros(1, np.int64)
    qx = np.empty(4)
    qy = np.empty(4)
    gbox = group_boxes(seg, unit_seg[u], unit_seg[u + 1])
    # smallest eigenvalue of A^-1 (a little less, for rounding): whitened d^2 >= sig2 * d^2
    a00, a01, a11 = ainv[u, 0], ainv[u, 1], ainv[u, 2]
    sig2 = 0.999 * (0.5 * (a00 + a11) - np.hypot(0.5 * (a00 - a11), a01))
    # new leaves (of replaced cells), in Morton order
    cap = 256
    n_ix = np.empty(cap, np.int32)
    n_iy = np.empty(cap, np.int32)
    n_lv = np.empty(cap, np.int8)
    n_z = np.empty(cap, np.int8)
    n_m = np.empty(cap, np.float64)
    n_new = 0
    # operations on ranges of old leaves, in Morton order
    ocap = 256
    op_kind = np.empty(ocap, np.int8)
    op_lo = np.empty(ocap, np.int64)
    op_hi = np.empty(ocap, np.int64)
    op_m = np.empty(ocap, np.float64)
    op_new = np.empty(ocap, np.int64)
    op_cell = np.empty((ocap, 3), np.int64)
    n_op = 0
    st_n = 4 * (depth + 1) + 4
    s_ix = np.empty(st_n, np.int64)
    s_iy = np.empty(st_n, np.int64)
    s_lv = np.empty(st_n, np.int64)
    s_fresh = np.empty(st_n, np.bool_)
    s_nu = np.empty(st_n, np.int64)
    s_out = np.empty(st_n, np.bool_)
    s_lo = np.empty(st_n, np.int64)  # the old leaves of a (non-fresh) cell lie in [s_lo, s_hi)
    s_hi = np.empty(st_n, np.int64)
    s_fl = np.empty(st_n, np.float64)
    s_ix[0] = 0
    s_iy[0] = 0
    s_lv[0] = 0
    s_fresh[0] = False
    s_nu[0] = 1
    s_out[0] = False
    s_lo[0] = 0
    s_hi[0] = o_codes.shape[0]
    s_fl[0] = np.inf
    sp = 1
    visited = 0
    while sp > 0:
        sp -= 1
        ix = s_ix[sp]
        iy = s_iy[sp]
        k = s_lv[sp]
        fresh = s_fresh[sp]
        nu = s_nu[sp]
        outside = s_out[sp]
        r_lo = s_lo[sp]
        r_hi = s_hi[sp]
        floor_m = s_fl[sp]
        span = np.int64(1) << (depth - k)
        code = morton_code(ix, iy)
        if code + span * span <= c_lo or code >= c_hi:
            continue  # outside the window
        starts_here = code >= c_lo  # (a cell straddling the window's start belongs to the window before)
        n = span * unit
        cx = ox + (ix + 0.5 * span) * unit
        cy = oy + (iy + 0.5 * span) * unit
        stop_inside = not uniform and n <= max_cell_m
        if n_new + 1 >= n_ix.shape[0]:
            n_ix = _grow(n_ix, n_new)
            n_iy = _grow(n_iy, n_new)
            n_lv = _grow(n_lv, n_new)
            n_z = _grow(n_z, n_new)
            n_m = _grow(n_m, n_new)
        if n_op + 1 >= op_kind.shape[0]:
            op_kind = _grow(op_kind, n_op)
            op_lo = _grow(op_lo, n_op)
            op_hi = _grow(op_hi, n_op)
            op_m = _grow(op_m, n_op)
            op_new = _grow(op_new, n_op)
            grown = np.empty((2 * op_cell.shape[0], 3), np.int64)
            grown[:n_op] = op_cell[:n_op]
            op_cell = grown
        split = False
        child_floor = floor_m
        child_out = False
        j = r_lo
        hi = r_hi
        child_nu = 0
        if fresh:  # below a replaced old leaf: the build's own step with u as the only candidate
            zone, cell_m, child_floor, kept_u, inside, child_out = _classify_one(
                cx,
                cy,
                n,
                floor_m,
                u,
                nu,
                buf,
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
                sig2,
                hint,
                outside,
                qx,
                qy,
                gbox,
            )
            visited += 1
            if is_leaf(k, depth, uniform, n, max_cell_m, zone, safest, cell_m, m_split, inside):
                n_ix[n_new] = ix
                n_iy[n_new] = iy
                n_lv[n_new] = k
                n_z[n_new] = zone
                n_m[n_new] = cell_m
                n_new += 1
            else:
                split = True
                child_nu = 1 if kept_u else 0
        else:
            # the first old leaf inside the cell starts at its corner
            j = r_lo + np.searchsorted(o_codes[r_lo:r_hi], code)
            old_leaf = np.int64(o_lv[j]) == k
            if old_leaf and o_z[j] == 0:
                continue  # zone 0 stays zone 0 with bound 0
            ro = o_m[j] if old_leaf else np.inf
            zu, cell_m, child_floor, kept_u, inside, child_out = _classify_one(
                cx,
                cy,
                n,
                ro,
                u,
                _ONE,
                buf,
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
                sig2,
                hint,
                outside,
                qx,
                qy,
                gbox,
            )
            visited += 1
            kind = -1  # the operation on the old leaves of this cell, if any
            hi = j + 1  # (an old leaf)
            if old_leaf:  # no kept unit before (or the deepest level): u decides, with ro as floor
                zo = o_z[j]
                zone = min(zo, zu)
                if is_leaf(k, depth, uniform, n, max_cell_m, zone, safest, cell_m, m_split, inside):
                    if zone != zo:  # one new leaf, same square
                        kind = _REPLACE
                        n_ix[n_new] = ix
                        n_iy[n_new] = iy
                        n_lv[n_new] = k
                        n_z[n_new] = zone
                        n_m[n_new] = cell_m
                        n_new += 1
                    elif cell_m != ro:
                        kind = _FLOOR
                    else:
                        continue
                else:  # replaced by a one-unit subtree, whose leaves come next
                    kind = _REPLACE
                    split = True
                    child_nu = 1 if kept_u else 0
            else:  # an old internal cell
                hi = j + np.searchsorted(o_codes[j:r_hi], code + span * span)
                if not kept_u:  # u dropped here: only the leaves' floor changes
                    kind = _FLOOR
                    cell_m = child_floor
                elif k == depth or (not (uniform or n > max_cell_m) and inside):
                    kind = _REPLACE  # inside u: one zone-0 leaf (made by the window it starts in)
                    if starts_here:
                        n_ix[n_new] = ix
                        n_iy[n_new] = iy
                        n_lv[n_new] = k
                        n_z[n_new] = 0
                        n_m[n_new] = 0.0
                        n_new += 1
                else:
                    split = True
            if kind >= 0:
                op_kind[n_op] = kind
                op_lo[n_op] = max(j, i_lo)
                op_hi[n_op] = min(hi, i_hi)
                op_m[n_op] = cell_m
                op_new[n_op] = n_new - 1 if (kind == _REPLACE and not split and starts_here) else n_new
                op_cell[n_op, 0] = ix
                op_cell[n_op, 1] = iy
                op_cell[n_op, 2] = k if starts_here else -1  # the region is the window's it starts in
                n_op += 1
            fresh = old_leaf
        if split:
            h = span // 2
            for ch in range(3, -1, -1):  # pushed in reverse: child 0 is visited first
                s_ix[sp] = ix + (ch & 1) * h
                s_iy[sp] = iy + (ch >> 1) * h
                s_lv[sp] = k + 1
                s_fresh[sp] = fresh
                s_nu[sp] = child_nu
                s_out[sp] = child_out
                s_lo[sp] = j
                s_hi[sp] = hi
                s_fl[sp] = child_floor
                sp += 1
    return (
        n_ix[:n_new],
        n_iy[:n_new],
        n_lv[:n_new],
        n_z[:n_new],
        n_m[:n_new],
        op_kind[:n_op],
        op_lo[:n_op],
        op_hi[:n_op],
        op_m[:n_op],
        op_new[:n_op],
        op_cell[:n_op],
        visited,
    )


@njit(cache=True, nogil=True)
def splice_leaves(  # type: ignore[no-untyped-def]
    o_ix,
    o_iy,
    o_lv,
    o_z,
    o_m,
    o_span,
    o_centers,
    o_codes,
    n_ix,
    n_iy,
    n_lv,
    n_z,
    n_m,
    op_kind,
    op_lo,
    op_hi,
    op_m,
    op_new,
    op_cell,
    depth,
    ox,
    oy,
    unit,
):
    """The new leaf arrays: the old ones with the operations of :func:`add_unit_kernel` applied.

    Operation ``q`` (in Morton order) either lowers the bound of old leaves
    ``[op_lo[q], op_hi[q])`` to at most ``op_m[q]`` (a floor) or replaces them with the new
    leaves ``[op_new[q], op_new[q + 1])``; the other old leaves are copied. Also makes
    each leaf's span, centre [m] (root corner ``(ox, oy)``, finest cell ``unit`` [m]) and
    Morton code, as :func:`leaf_geometry` does (copied for old leaves). Returns ``(ix, iy,
    level, zone, m, span, centers, codes, kept, added, risk_changed, regions)``.
    """
    n_old = o_ix.shape[0]
    n_new = n_ix.shape[0]
    n_op = op_kind.shape[0]
    total = n_old
    n_regions = 0
    for q in range(n_op):
        if op_kind[q] == _REPLACE:
            end = op_new[q + 1] if q + 1 < n_op else n_new
            total += (end - op_new[q]) - (op_hi[q] - op_lo[q])
            if op_cell[q, 2] >= 0:
                n_regions += 1
    ix_out = np.empty(total, np.int32)
    iy_out = np.empty(total, np.int32)
    lv_out = np.empty(total, np.int8)
    z_out = np.empty(total, np.int8)
    m_out = np.empty(total, np.float64)
    span_out = np.empty(total, np.int64)
    c_out = np.empty((total, 2))
    code_out = np.empty(total, np.int64)
    kept = np.empty(n_old, np.int64)
    added = np.empty(n_new, np.int64)
    changed = np.empty(n_old, np.int64)
    n_changed = 0
    regions = np.empty((n_regions, 3), np.int64)
    r = 0
    pos = 0
    cur = 0
    for q in range(n_op + 1):
        lo = op_lo[q] if q < n_op else n_old
        hi = op_hi[q] if q < n_op else n_old
        floor = q < n_op and op_kind[q] == _FLOOR
        m = op_m[q] if floor else np.inf
        for i in range(cur, hi if floor else lo):  # copied (a floor lowers the bound)
            ix_out[pos] = o_ix[i]
            iy_out[pos] = o_iy[i]
            lv_out[pos] = o_lv[i]
            z_out[pos] = o_z[i]
            span_out[pos] = o_span[i]
            c_out[pos, 0] = o_centers[i, 0]
            c_out[pos, 1] = o_centers[i, 1]
            code_out[pos] = o_codes[i]
            v = o_m[i]
            if i >= lo and m < v:
                v = m
                changed[n_changed] = pos
                n_changed += 1
            m_out[pos] = v
            kept[i] = pos
            pos += 1
        if q == n_op:
            break
        if not floor:
            for i in range(lo, hi):
                kept[i] = -1
            end = op_new[q + 1] if q + 1 < n_op else n_new
            for t in range(op_new[q], end):
                x = np.int64(n_ix[t])
                y = np.int64(n_iy[t])
                sp = np.int64(1) << (depth - np.int64(n_lv[t]))
                ix_out[pos] = n_ix[t]
                iy_out[pos] = n_iy[t]
                lv_out[pos] = n_lv[t]
                z_out[pos] = n_z[t]
                m_out[pos] = n_m[t]
                span_out[pos] = sp
                c_out[pos, 0] = ox + (x + 0.5 * sp) * unit
                c_out[pos, 1] = oy + (y + 0.5 * sp) * unit
                code_out[pos] = morton_code(x, y)
                added[t] = pos
                pos += 1
            if op_cell[q, 2] >= 0:
                regions[r, 0] = op_cell[q, 0]
                regions[r, 1] = op_cell[q, 1]
                regions[r, 2] = op_cell[q, 2]
                r += 1
        cur = hi
    return (
        ix_out,
        iy_out,
        lv_out,
        z_out,
        m_out,
        span_out,
        c_out,
        code_out,
        kept,
        added,
        changed[:n_changed].copy(),
        regions,
    )
