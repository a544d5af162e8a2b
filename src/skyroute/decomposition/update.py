"""Incremental decomposition: add or remove one unit without a full rebuild.

The quadtree build (:class:`_Builder`) decides every cell from its own state only:
its position and level, the units it inherited (those not yet in the safest zone
for an ancestor) and the floor of the units its ancestors dropped. Adding or
removing a unit ``u`` therefore changes

1. the decision and the leaves of the cells where ``u`` is inherited, and of
   every cell below a leaf that now splits ("fresh" cells): those subtrees are
   re-run through the same build steps, from the root down;
2. below a cell ``c`` where ``u`` is dropped (its bound reaches the build's split level): nothing
   but the floor ``m_u(c)`` of the leaves' risk bound. Adding ``u`` lowers their
   bound to ``min(bound, m_u(c))``; removing it can only raise the bound of the
   leaves whose bound *was* ``m_u(c)``, and those (only) are re-run from ``c``'s
   children.

A removal runs the build's own :meth:`_Builder.step` (all candidate units) on the
cells it visits, level by level. An addition needs less: a cell's other units keep
their bounds, so the added unit's bound alone decides what changes
(:mod:`skyroute.decomposition._update_kernel`: one compiled descent over Morton
windows, with the build's per-cell routine and leaf rule). Both end in one compiled
splice of the leaf arrays. The leaves, zones and bounds are identical to a full build
of the new field (the property tests compare them).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.pool import shared_pool
from skyroute.decomposition._kernels import build_subtrees
from skyroute.decomposition._update_kernel import add_unit_kernel, splice_leaves
from skyroute.decomposition.morton import morton_encode
from skyroute.decomposition.quadtree import Decomposition, _Builder, _Level
from skyroute.field.risk_field import RiskField

__all__ = ["LeafPatch", "cell_ranges", "expand_ranges", "update_decomposition"]

_INTERNAL, _LEAF, _FRESH = 0, 1, 2
_DIFF, _NEW, _TARGET = 0, 1, 2


@dataclass(frozen=True, eq=False)
class LeafPatch:
    """The result of one incremental update.

    Attributes
    ----------
    decomposition
        The new decomposition (identical to a full build of the new field).
    kept
        (L_old,) new index of every old leaf, -1 where it was replaced.
    added
        Indices (in the new decomposition) of the leaves that are not old leaves.
    regions
        (R, 3) replaced cells (ix, iy, level): every old leaf inside them was
        removed and every added leaf lies inside them.
    risk_changed
        Indices (new) of kept leaves whose risk bound changed.
    visited
        Number of cells the descent decided.
    """

    decomposition: Decomposition
    kept: NDArray[np.int64]
    added: NDArray[np.int64]
    regions: NDArray[np.int64]
    risk_changed: NDArray[np.int64]
    visited: int


def _risk(dec: Decomposition) -> NDArray[np.float64]:
    """The leaves' d~^2 bounds (always set after construction)."""
    assert dec.risk_m is not None
    return dec.risk_m


def _old_status(dec: Decomposition, level: _Level) -> NDArray[np.int64]:
    """For each cell: an old internal node, exactly an old leaf, or inside a larger old leaf."""
    idx = dec.locate_cells(level.ix, level.iy)
    lev = dec.level[idx]
    return np.where(lev < level.k, _FRESH, np.where(lev == level.k, _LEAF, _INTERNAL))


def _unit_level(level: _Level, u: int) -> _Level:
    """``level`` with ``u`` as the only pair of every cell."""
    n = len(level)
    return _Level(
        level.k,
        level.ix,
        level.iy,
        np.arange(n + 1, dtype=np.int64),
        np.full(n, u, dtype=np.int64),
        level.floor_m,
    )


def cell_ranges(
    codes: NDArray[np.int64], c0: NDArray[np.int64], span: NDArray[np.int64]
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Index range [lo, hi) of the sorted Morton ``codes`` in each cell (first code ``c0``, side ``span``)."""
    lo = np.searchsorted(codes, c0, side="left")
    hi = np.searchsorted(codes, c0 + span * span, side="left")
    return lo, hi


def expand_ranges(lo: NDArray[np.int64], hi: NDArray[np.int64]) -> NDArray[np.int64]:
    """The concatenated integer ranges [lo[i], hi[i])."""
    n = hi - lo
    total = int(n.sum())
    if total == 0:
        return np.empty(0, dtype=np.int64)
    starts = np.repeat(lo - (np.cumsum(n) - n), n)
    return starts + np.arange(total, dtype=np.int64)


def _remove_unit(dec: Decomposition, builder: _Builder, unit: int, *, unit_builder: _Builder) -> LeafPatch:
    """Update ``dec`` after one unit was removed from its field (the build's steps, level by level).

    Parameters
    ----------
    dec
        The decomposition of the old field (a quadtree, same extent and options).
    builder
        The build routine of the NEW field.
    unit
        The removed unit's index in ``unit_builder``'s field.
    unit_builder
        The build routine of the old field, which holds the unit.
    """
    m_split = builder.m_split
    depth = builder.depth
    old_codes = dec.codes
    old_risk = _risk(dec)
    level = builder.root_level()
    mode = np.full(1, _DIFF, dtype=np.int64)
    out: list[tuple[NDArray[Any], NDArray[Any], Any, NDArray[np.int8], NDArray[np.float64]]] = []
    regions: list[tuple[NDArray[np.int64], NDArray[np.int64], int]] = []
    target_codes = np.empty(0, dtype=np.int64)
    visited = 0
    while len(level):
        k = level.k
        span = np.int64(1) << (depth - k)
        visited += len(level)
        st = builder.step(level)
        leaf = st.leaf
        status = np.where(mode == _NEW, _FRESH, _old_status(dec, level))
        if leaf.any():
            out.append((level.ix[leaf], level.iy[leaf], k, st.zone[leaf], st.cell_m[leaf]))
        split = ~leaf
        fresh = status == _FRESH
        # replaced regions: new leaves outside fresh subtrees, and old leaves that now split
        repl = ~fresh & (leaf | (status == _LEAF))
        if repl.any():
            regions.append((level.ix[repl], level.iy[repl], k))
        diff = mode == _DIFF
        u_kept = np.zeros(len(level), dtype=bool)
        if diff.any():
            sub = level.select(diff)
            _, _, um_pairs = unit_builder.classify(_unit_level(sub, unit))
            u_kept[diff] = um_pairs < m_split  # inherited by the children (the build's own rule)
            drop = np.zeros(len(level), dtype=bool)
            drop[diff] = um_pairs >= m_split
            floor_cells = drop & split & (status == _INTERNAL)
            if floor_cells.any():
                um = np.zeros(len(level))
                um[diff] = um_pairs
                fx, fy, fm = level.ix[floor_cells], level.iy[floor_cells], um[floor_cells]
                # leaves whose bound was this unit's floor are re-run from here
                lo, hi = cell_ranges(old_codes, morton_encode(fx, fy), np.full(len(fx), span))
                cand = expand_ranges(lo, hi)
                which = np.repeat(np.arange(len(fx)), hi - lo)
                hit = cand[old_risk[cand] == fm[which]]
                if len(hit):
                    target_codes = np.union1d(target_codes, old_codes[hit])
        # which children go on
        go = split & ((mode == _NEW) | (status == _LEAF) | (diff & u_kept) | ((mode == _TARGET) & split))
        child_mode_of_parent = np.where((mode == _NEW) | (status == _LEAF), _NEW, mode)
        ch = st.children
        if not len(ch):
            break
        parent = st.parent
        keep = go[parent]
        cmode = child_mode_of_parent[parent]
        # children of a floor cell that hold a target leaf (removal)
        if len(target_codes):
            cspan = span // 2
            lo, hi = cell_ranges(target_codes, morton_encode(ch.ix, ch.iy), np.full(len(ch), cspan))
            has_target = hi > lo
            tgt = has_target & ~keep & split[parent] & (status[parent] == _INTERNAL)
            tgt &= (mode[parent] == _TARGET) | (mode[parent] == _DIFF)
            keep |= tgt
            cmode = np.where(tgt, _TARGET, cmode)
            # target-mode parents pass on only the children holding targets
            keep &= ~((mode[parent] == _TARGET) & ~has_target)
        level = ch.select(keep)
        mode = cmode[keep]
        fresh_next = mode == _NEW
        if fresh_next.any():  # below old leaves that now split: whole subtrees of the build at once
            visited += _build_fresh(builder, level.select(fresh_next), out)
            level = level.select(~fresh_next)
            mode = mode[~fresh_next]
    return _splice(dec, builder, out, regions, visited=visited)


_WINDOWS_PER_THREAD = 3
"""An addition is cut into this many Morton windows per worker thread (taken in turn, so a
thread that finishes early takes the next one)."""


def _windows(dec: Decomposition, builder: _Builder, unit: int, n: int) -> NDArray[np.int64]:
    """``n + 1`` increasing Morton codes cutting the root square into windows of about equal work.

    The work lies along the unit's outline, so the cuts are quantiles of the codes of its
    segments' end points (and its ellipses' centres), moved back to the start of the old
    leaf holding them: no old leaf straddles two windows.
    """
    flat = builder.flat
    end = np.int64(1) << (2 * dec.depth)
    a, b = int(flat.unit_seg[unit]), int(flat.unit_seg[unit + 1])
    e0, e1 = int(flat.unit_ell[unit]), int(flat.unit_ell[unit + 1])
    pts = np.vstack([flat.seg[a:b, :2], flat.seg[a:b, 2:], flat.ell[e0:e1, :2]])
    if n <= 1 or len(pts) < 2 * n:
        return np.array([0, end], dtype=np.int64)
    ox, oy = builder._common[1], builder._common[2]
    side = (1 << dec.depth) - 1
    fx = np.clip(np.floor((pts[:, 0] - ox) / builder.unit), 0, side).astype(np.int64)
    fy = np.clip(np.floor((pts[:, 1] - oy) / builder.unit), 0, side).astype(np.int64)
    q = np.sort(morton_encode(fx, fy))[(np.arange(1, n) * len(pts)) // n]
    codes = dec.codes
    cut = codes[np.maximum(np.searchsorted(codes, q, side="right") - 1, 0)]
    return np.unique(np.concatenate([[0], cut, [end]]))


def _add_unit(dec: Decomposition, builder: _Builder, unit: int, threads: int) -> LeafPatch:
    """Update ``dec`` after ``unit`` was added to its field: compiled descents (threads) and one splice.

    The root square is cut into Morton windows (:func:`_windows`) done by ``threads`` worker
    threads; the result does not depend on their number.
    """
    bounds = _windows(dec, builder, unit, _WINDOWS_PER_THREAD * threads if threads > 1 else 1)
    # the unit as an int32, as the build passes it to the cell bounds: one kernel signature
    old = (dec.level, dec.zones, _risk(dec), dec.codes, np.int32(unit))

    def run(w: int) -> tuple[NDArray[Any], ...]:
        return add_unit_kernel(*old, bounds[w], bounds[w + 1], *builder._common)  # type: ignore[no-any-return]

    windows = range(len(bounds) - 1)
    parts = list(shared_pool(threads).map(run, windows)) if len(bounds) > 2 else [run(0)]
    visited = sum(int(p[-1]) for p in parts)
    if len(parts) == 1:
        leaves = list(parts[0][:-1])
    else:
        base = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
        leaves = [np.concatenate([p[i] for p in parts]) for i in range(11)]
        leaves[9] = np.concatenate([p[9] + b for p, b in zip(parts, base, strict=True)])  # new-leaf offsets
    return _spliced(dec, builder, tuple(leaves[:5]), tuple(leaves[5:]), visited)


def _build_fresh(
    builder: _Builder,
    roots: _Level,
    out: list[tuple[NDArray[Any], NDArray[Any], Any, NDArray[np.int8], NDArray[np.float64]]],
) -> int:
    """Build the subtrees below ``roots`` (one level, with their candidates and floors) to the leaves.

    The build's own kernel (:func:`build_subtrees`, depth first, no cut): the leaves are
    appended to ``out``; returns how many cells it decided (each split cell adds 3 to the leaves).
    """
    _, ix, iy, lv, zone, m, *_ = build_subtrees(
        np.ascontiguousarray(roots.ix, dtype=np.int64),
        np.ascontiguousarray(roots.iy, dtype=np.int64),
        np.ascontiguousarray(roots.floor_m, dtype=np.float64),
        np.ascontiguousarray(roots.pair_off, dtype=np.int64),
        np.ascontiguousarray(roots.pair_unit, dtype=np.int32),
        roots.k,
        *builder._common,
        -1,
        np.zeros(1, np.int64),
        np.int64(2**62),
    )
    out.append((ix, iy, lv, zone, m))
    return len(ix) + (len(ix) - len(roots)) // 3


def _splice(
    dec: Decomposition,
    builder: _Builder,
    out: list[tuple[NDArray[Any], NDArray[Any], Any, NDArray[np.int8], NDArray[np.float64]]],
    regions: list[tuple[NDArray[np.int64], NDArray[np.int64], int]],
    *,
    visited: int,
) -> LeafPatch:
    """The patch of a removal: the old leaves of every replaced region give way to the new leaves.

    The regions are disjoint cells and hold every new leaf, so in Morton order they are the
    replace operations of :func:`splice_leaves`, each followed by the new leaves it holds.
    """
    depth = builder.depth
    if regions:
        rx = np.concatenate([r[0] for r in regions])
        ry = np.concatenate([r[1] for r in regions])
        rk = np.concatenate([np.full(len(r[0]), r[2], dtype=np.int64) for r in regions])
    else:
        rx = ry = rk = np.empty(0, dtype=np.int64)
    rcode = morton_encode(rx, ry)
    order = np.argsort(rcode, kind="stable")
    rx, ry, rk, rcode = rx[order], ry[order], rk[order], rcode[order]
    lo, hi = cell_ranges(dec.codes, rcode, np.int64(1) << (depth - rk))
    if out:
        nix = np.concatenate([o[0] for o in out])
        niy = np.concatenate([o[1] for o in out])
        nlev = np.concatenate([np.broadcast_to(np.asarray(o[2], dtype=np.int64), len(o[0])) for o in out])
        nzone = np.concatenate([o[3] for o in out]).astype(np.int8)
        nm = np.concatenate([o[4] for o in out])
    else:
        nix = niy = nlev = np.empty(0, dtype=np.int64)
        nzone = np.empty(0, dtype=np.int8)
        nm = np.empty(0)
    ncode = morton_encode(nix, niy)
    norder = np.argsort(ncode, kind="stable")
    first_new = np.searchsorted(ncode[norder], rcode).astype(np.int64)  # each region's first new leaf
    ops = (
        np.full(len(rx), 1, dtype=np.int8), lo.astype(np.int64), hi.astype(np.int64), np.zeros(len(rx)),
        first_new, np.column_stack([rx, ry, rk]).astype(np.int64),
    )  # fmt: skip
    new = (
        nix[norder].astype(np.int32), niy[norder].astype(np.int32), nlev[norder].astype(np.int8),
        nzone[norder], nm[norder].astype(np.float64),
    )  # fmt: skip
    return _spliced(dec, builder, new, ops, visited)


def _spliced(
    dec: Decomposition,
    builder: _Builder,
    new: tuple[NDArray[Any], ...],
    ops: tuple[NDArray[Any], ...],
    visited: int,
) -> LeafPatch:
    """The :class:`LeafPatch` of the old leaves, new leaves and operations (:func:`splice_leaves`)."""
    ix, iy, lv, zone, risk_m, span, centers, codes, kept, added, changed, regions = splice_leaves(  # type: ignore[call-arg]
        dec.ix,
        dec.iy,
        dec.level,
        dec.zones,
        _risk(dec),
        dec.span,
        dec.centers,
        dec.codes,
        *new,
        *ops,
        dec.depth,
        float(dec.origin[0]),
        float(dec.origin[1]),
        dec.unit_m,
    )
    new_dec = builder.decomposition(ix, iy, lv, zone, risk_m, build_s=0.0, presorted=True)
    for arr in (span, centers, codes):
        arr.setflags(write=False)
    # the per-leaf geometry, made by the splice as Decomposition would make it on first use
    new_dec.__dict__["_geometry"] = (span, centers, codes)
    return LeafPatch(
        decomposition=new_dec, kept=kept, added=added, regions=regions, risk_changed=changed, visited=visited
    )


def _builder(dec: Decomposition, field: RiskField) -> _Builder:
    return _Builder(
        field,
        extent=dec.extent,
        zones=dec.zone_bounds,
        min_cell_m=dec.min_cell_m,
        max_cell_m=dec.max_cell_m,
        bound=dec.bound,  # type: ignore[arg-type]
        uniform=False,
        split_risk=dec.split_risk,
        geometry=(dec.origin, dec.root_size, dec.depth),
    )


def update_decomposition(
    dec: Decomposition,
    field: RiskField,
    *,
    added: int | None = None,
    removed: int | None = None,
    old_field: RiskField | None = None,
    threads: int | None = None,
) -> LeafPatch:
    """The decomposition of ``field``, from ``dec`` (of the old field) and one changed unit.

    Parameters
    ----------
    dec
        A quadtree decomposition (:func:`~skyroute.decompose`) of the old field.
    field
        The new field: the old one with one unit added, or one removed. It must
        share the old field's kernel origin (``RiskField(origin=...)``) so that
        both evaluate every cell with the same arithmetic.
    added
        Index in ``field`` of the added unit.
    removed
        Index in ``old_field`` of the removed unit (give ``old_field`` too).
    threads
        Worker threads of an addition (default 1: on the 2-core machine two threads gave the
        same median, 14.8 against 14.2 ms for decomposition and graph patch, idle or not).
        The result does not depend on it.

    Returns
    -------
    LeafPatch
        The new decomposition (identical to ``decompose(field, ...)`` with ``dec``'s
        options) and what changed, for the graph patch
        (:func:`skyroute.graph.update.patch_adjacency`).

    Raises
    ------
    InvalidInputError
        If not exactly one of ``added`` / ``removed`` is given, the index is out of
        range, ``dec`` is a grid, the fields do not share an origin, or ``threads`` is
        not a positive integer.
    """
    if (added is None) == (removed is None):
        raise InvalidInputError("give exactly one of added= or removed=")
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
        raise InvalidInputError(f"threads must be a positive integer, got {threads!r}")
    if dec.kind != "quadtree":
        raise InvalidInputError(f"only quadtree decompositions can be updated, got kind {dec.kind!r}")
    if removed is not None:
        if old_field is None:
            raise InvalidInputError("removed= needs old_field= (the field that holds the removed unit)")
        ref, idx = old_field, removed
    else:
        ref, idx = field, added  # type: ignore[assignment]
    if not (isinstance(idx, int | np.integer) and 0 <= idx < len(ref)):
        raise InvalidInputError(f"unit index {idx!r} is out of range for a field of {len(ref)} units")
    if old_field is not None and not np.array_equal(old_field.flat.origin, field.flat.origin):
        raise InvalidInputError(
            "the old and new fields have different kernel origins; "
            "build both with the same RiskField(origin=...)"
        )
    new_builder = _builder(dec, field)
    if added is not None:
        n_threads = 1 if threads is None else threads
        return _add_unit(dec, new_builder, int(idx), n_threads)
    return _remove_unit(dec, new_builder, int(idx), unit_builder=_builder(dec, ref))
