"""The quadtree build of Algorithm 1 (paper Section III-A): cells decided, split and collected.

``_Builder`` holds one build's geometry (root square, depth, finest unit [m]) and the field's
flattened arrays, and runs the compiled per-cell routine ``build_subtrees``
(:mod:`skyroute.decomposition._kernels`): depth first over worker threads for a whole build
(``_Builder.build``), or on one quadtree level (``_Builder.step``), which the live airspace
(:mod:`skyroute.decomposition.update`) runs on the cells a change can reach, so that its result
is identical to a full build. The leaves become a :class:`~skyroute.decomposition.tree.Decomposition`.
The public entry points, which check their options first, are
:func:`~skyroute.decomposition.quadtree.decompose` and :func:`~skyroute.decomposition.quadtree.grid`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Literal

import numba
import numpy as np
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError, ResourceLimitError
from skyroute.decomposition._kernels import build_subtrees, classify_level, scatter_leaves
from skyroute.decomposition.budget import bytes_for_leaves
from skyroute.decomposition.morton import MAX_DEPTH, morton_encode
from skyroute.decomposition.tree import Decomposition
from skyroute.field.risk_field import RiskField

__all__ = ["Bound"]

Bound = Literal["exact", "paper"]

_CUT_LEVEL = 6
"""Level at which the build hands subtrees to worker threads (up to 4**6 = 4096 of them)."""
_PARALLEL_PAIRS = 2048
"""Levels with fewer (cell, unit) pairs than this are classified on the calling thread."""


def _whitening(field: RiskField) -> NDArray[np.float64]:
    """(U, 3) entries of W = A^-1/2 (symmetric) for every unit."""
    a = np.array([u.repulsion for u in field.units], dtype=np.float64).reshape(-1, 2, 2)
    vals, vecs = np.linalg.eigh(a)  # one batched call: the same LAPACK routine per matrix
    w = np.matmul(vecs * (1.0 / np.sqrt(vals))[:, None, :], np.swapaxes(vecs, 1, 2))
    return np.ascontiguousarray(np.column_stack([w[:, 0, 0], 0.5 * (w[:, 0, 1] + w[:, 1, 0]), w[:, 1, 1]]))


@dataclass
class _Level:
    """Cells of one quadtree level still being decided, with their (cell, unit) pairs.

    ``pair_unit[pair_off[c]:pair_off[c + 1]]`` are the units cell ``c`` inherited (those
    not yet in the safest zone for an ancestor); ``floor_m`` is the smallest ``d~^2``
    bound of the units its ancestors dropped.
    """

    k: int
    ix: NDArray[np.int64]
    iy: NDArray[np.int64]
    pair_off: NDArray[np.int64]
    pair_unit: NDArray[np.int64]
    floor_m: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.ix)

    def select(self, keep: NDArray[np.bool_]) -> _Level:
        """The cells where ``keep`` is True, with their pairs."""
        counts = np.diff(self.pair_off)
        pair_unit = self.pair_unit[np.repeat(keep, counts)]
        pair_off = np.concatenate([[0], np.cumsum(counts[keep])]).astype(np.int64)
        return _Level(self.k, self.ix[keep], self.iy[keep], pair_off, pair_unit, self.floor_m[keep])

    @staticmethod
    def concat(levels: Sequence[_Level], k: int) -> _Level:
        if not levels:
            e = np.empty(0, dtype=np.int64)
            return _Level(k, e, e, np.zeros(1, dtype=np.int64), e, np.empty(0))
        offs = []
        base = 0
        for lv in levels:
            offs.append(lv.pair_off[:-1] + base)
            base += int(lv.pair_off[-1])
        return _Level(
            k,
            np.concatenate([lv.ix for lv in levels]),
            np.concatenate([lv.iy for lv in levels]),
            np.concatenate([*offs, [base]]).astype(np.int64),
            np.concatenate([lv.pair_unit for lv in levels]),
            np.concatenate([lv.floor_m for lv in levels]),
        )


@dataclass
class _Step:
    """What the build decided for the cells of one level."""

    leaf: NDArray[np.bool_]
    zone: NDArray[np.int8]
    cell_m: NDArray[np.float64]
    children: _Level  # the four children of every split cell, in cell order
    parent: NDArray[np.int64]  # index (in the level) of each child's parent


class _Builder:
    """The per-cell build routine of Algorithm 1 (one compiled kernel, ``build_subtrees``).

    A full build (:meth:`build`) runs the kernel depth first, one subtree per worker
    task; :meth:`step` runs the same kernel on one quadtree level (each cell decided,
    the children of the split ones returned), which is what the live airspace
    (:mod:`skyroute.decomposition.update`) runs on the cells a change can reach, so
    that its result is identical to a full build.
    """

    def __init__(
        self,
        field: RiskField,
        *,
        extent: tuple[float, float, float, float],
        zones: tuple[float, ...],
        min_cell_m: float,
        max_cell_m: float,
        bound: Bound,
        uniform: bool,
        split_risk: float | None = None,
        geometry: tuple[tuple[float, float], float, int] | None = None,
    ) -> None:
        xmin, ymin, xmax, ymax = extent
        width = max(xmax - xmin, ymax - ymin)
        if geometry is not None:
            (ox, oy), root, depth = geometry
        elif uniform:
            # root = cell_m * 2**depth covering the extent; only cells meeting the extent are kept
            depth = max(0, math.ceil(math.log2(width / min_cell_m) - 1e-12))
            root = min_cell_m * (1 << depth)
            ox, oy = xmin, ymin
        else:
            root = width
            depth = max(0, math.ceil(math.log2(root / min_cell_m) - 1e-12))
            cxm, cym = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
            ox, oy = cxm - 0.5 * root, cym - 0.5 * root
        if depth > MAX_DEPTH:
            raise InvalidInputError(
                f"min_cell_m={min_cell_m!r} is too small for an extent {width:.6g} m wide "
                f"(needs {depth} quadtree levels, at most {MAX_DEPTH})"
            )
        self.field = field
        self.extent = extent
        self.zones = zones
        self.min_cell_m = min_cell_m
        self.max_cell_m = max_cell_m
        self.bound = bound
        self.uniform = uniform
        self.origin = (float(ox), float(oy))
        self.root = float(root)
        self.depth = depth
        self.unit = root / (1 << depth)
        self.flat = field.flat
        self.thresholds = np.array([-math.log(b) for b in zones])
        self.safest = len(zones) + 1
        self.split_risk = split_risk
        # a cell of the safest zone keeps splitting until its d~^2 bound reaches m_split
        # (risk <= split_risk); None: Algorithm 1 (stop at the safest zone). Units whose
        # bound reaches m_split are dropped from the cell's subtree.
        t_last = float(self.thresholds[-1])
        self.m_split = t_last if split_risk is None else max(t_last, -math.log(split_risk))
        self.w = _whitening(field)
        self.nx_lim = math.ceil((xmax - ox) / self.unit - 1e-9)
        self.ny_lim = math.ceil((ymax - oy) / self.unit - 1e-9)
        flat = self.flat
        self._common = (
            depth, ox - flat.origin[0], oy - flat.origin[1], self.unit, max_cell_m, uniform,
            self.nx_lim, self.ny_lim, flat.seg, flat.unit_seg, flat.ainv, self.w, flat.part_seg,
            flat.unit_part, flat.ell, flat.unit_ell, self.thresholds, bound == "exact", self.m_split,
        )  # fmt: skip

    def root_level(self) -> _Level:
        """Level 0: one cell holding every unit."""
        n_units = self.flat.n_units
        return _Level(
            0,
            np.zeros(1, dtype=np.int64),
            np.zeros(1, dtype=np.int64),
            np.array([0, n_units], dtype=np.int64),
            np.arange(n_units, dtype=np.int64),
            np.full(1, np.inf),
        )

    def classify(self, level: _Level) -> tuple[NDArray[np.int8], NDArray[np.int8], NDArray[np.float64]]:
        """(cell zone, pair zone, pair d~^2 bound) of every cell and pair of ``level``."""
        span = 1 << (self.depth - level.k)
        flat = self.flat
        centers = np.column_stack(
            [
                self.origin[0] - flat.origin[0] + (level.ix + 0.5 * span) * self.unit,
                self.origin[1] - flat.origin[1] + (level.iy + 0.5 * span) * self.unit,
            ]
        )
        args = (
            centers, span * self.unit, level.pair_off, level.pair_unit, flat.seg, flat.unit_seg, flat.ainv,
            self.w, flat.part_seg, flat.unit_part, flat.ell, flat.unit_ell, self.thresholds,
            self.bound == "exact",
        )  # fmt: skip
        if len(level.pair_unit) >= _PARALLEL_PAIRS:
            return classify_level(*args)  # type: ignore[no-any-return]
        # small levels run on the calling thread: waking the worker threads costs more than
        # the work (tens of ms on a loaded machine); the per-cell arithmetic is the same
        threads = numba.get_num_threads()
        numba.set_num_threads(1)
        try:
            return classify_level(*args)  # type: ignore[no-any-return]
        finally:
            numba.set_num_threads(threads)

    def step(self, level: _Level) -> _Step:
        """Decide every cell of ``level`` (leaf or split) and make the children of the split ones.

        ``zone`` and ``cell_m`` of the result are set for the leaves (-1 and NaN for the
        split cells); the children carry the units and floor the kernel handed down.
        """
        k = level.k
        n = len(level)
        units = np.ascontiguousarray(level.pair_unit, dtype=np.int32)
        r_count, _, _, _, o_z, o_m, p_ix, p_iy, p_fl, p_off, p_units, _ = build_subtrees(
            np.ascontiguousarray(level.ix, dtype=np.int64),
            np.ascontiguousarray(level.iy, dtype=np.int64),
            np.ascontiguousarray(level.floor_m, dtype=np.float64),
            np.ascontiguousarray(level.pair_off, dtype=np.int64),
            units,
            k,
            *self._common,
            k + 1,
            np.zeros(1, np.int64),
            np.int64(2**62),
        )
        first = np.cumsum(r_count) - r_count
        leaf = np.zeros(n, dtype=bool)
        if n:
            leaf = o_z[first] >= 0  # a split cell's first output is a pending child (zone -1)
        zone = np.full(n, -1, dtype=np.int8)
        cell_m = np.full(n, np.nan)
        zone[leaf] = o_z[first[leaf]]
        cell_m[leaf] = o_m[first[leaf]]
        parent = np.repeat(np.flatnonzero(~leaf), r_count[~leaf]).astype(np.int64)
        children = _Level(
            k + 1, p_ix, p_iy, p_off.astype(np.int64), p_units.astype(np.int64), p_fl.astype(np.float64)
        )
        return _Step(leaf, zone, cell_m, children, parent)

    def build(
        self,
        *,
        threads: int | None = None,
        progress: Callable[[int, int], None] | None = None,
        max_leaves: int | None = None,
    ) -> tuple[NDArray[np.int32], NDArray[np.int32], NDArray[np.int8], NDArray[np.int8], NDArray[np.float64]]:
        """Every leaf ``(ix, iy, level, zone, risk_m)`` in Morton order, built depth first.

        Levels above :data:`_CUT_LEVEL` run in one call; the cells reaching it are the roots
        of subtrees built by ``threads`` worker threads (the kernel releases the GIL). The
        result does not depend on the thread count. With ``max_leaves`` the build stops
        (ResourceLimitError) once it has made about that many leaves.
        """
        depth = self.depth
        n_units = self.flat.n_units
        cut = min(_CUT_LEVEL, depth) if depth > 1 else -1
        counter = np.zeros(1, np.int64)
        cap = np.int64(2**62 if max_leaves is None else max_leaves)
        _, t_ix, t_iy, t_lv, t_z, t_m, p_ix, p_iy, p_fl, p_off, p_units, stop = build_subtrees(
            np.zeros(1, np.int64),
            np.zeros(1, np.int64),
            np.full(1, np.inf),
            np.array([0, n_units], dtype=np.int64),
            np.arange(n_units, dtype=np.int32),
            0,
            *self._common,
            cut,
            counter,
            cap,
        )
        if stop:
            self._too_many(int(counter[0]), max_leaves)
        n_pend = len(p_ix)
        n_threads = max(1, threads if threads is not None else (os.cpu_count() or 1))
        n_chunks = min(n_pend, 32 * n_threads)
        bounds = np.linspace(0, n_pend, n_chunks + 1).astype(np.int64)

        def run(c: int) -> tuple[NDArray[Any], ...]:
            a, b = int(bounds[c]), int(bounds[c + 1])
            res = build_subtrees(
                p_ix[a:b],
                p_iy[a:b],
                p_fl[a:b],
                p_off[a : b + 1] - p_off[a],
                p_units[p_off[a] : p_off[b]],
                cut,
                *self._common,
                -1,
                counter,
                cap,
            )
            return (*res[:6], res[11])  # type: ignore[no-any-return]

        parts: list[tuple[NDArray[Any], ...]] = []
        stopped = False
        with ThreadPoolExecutor(max_workers=n_threads) as pool:
            for done, res in enumerate(pool.map(run, range(n_chunks)), start=1):  # in order
                parts.append(res[:6])
                stopped |= bool(res[6])
                if progress is not None:
                    progress(done, n_chunks + 1)
        if stopped or int(counter[0]) > cap:
            self._too_many(int(counter[0]), max_leaves)
        # the top leaves, with each pending root replaced by its subtree's leaves (Morton order)
        counts = np.concatenate([p[0] for p in parts]) if parts else np.zeros(0, np.int64)
        pend = np.flatnonzero(t_z < 0)
        contrib = np.ones(len(t_z), np.int64)
        contrib[pend] = counts
        dest_top = np.cumsum(contrib) - contrib
        total = int(contrib.sum())
        sub = [
            np.concatenate([p[i] for p in parts]) if parts else t[:0]
            for i, t in enumerate((t_ix, t_iy, t_lv, t_z, t_m), start=1)
        ]
        del parts
        dest_sub = np.repeat(dest_top[pend] - (np.cumsum(counts) - counts), counts) + np.arange(len(sub[0]))
        out = scatter_leaves(  # type: ignore[call-arg]
            dest_top, np.flatnonzero(t_z >= 0), t_ix, t_iy, t_lv, t_z, t_m, dest_sub, *sub, total
        )
        if progress is not None:
            progress(n_chunks + 1, n_chunks + 1)
        return out  # type: ignore[no-any-return]

    def _too_many(self, made: int, max_leaves: int | None) -> None:
        raise ResourceLimitError(
            f"the decomposition passed {made:.3g} leaves (the memory budget allows {max_leaves:.3g} with "
            f"the planner's graph) for min_cell_m={self.min_cell_m:g} m "
            f"over an extent {max(self.extent[2] - self.extent[0], self.extent[3] - self.extent[1]):.6g} m "
            "wide: raise the smallest cell (CLI --min-cell), clip a smaller area (--radius), or allow more "
            "memory (max_memory_bytes, CLI --max-memory)",
            needed_bytes=int(bytes_for_leaves(made)),
            limit_bytes=int(bytes_for_leaves(max_leaves or 0)),
        )

    def decomposition(
        self,
        ix: NDArray[Any],
        iy: NDArray[Any],
        level: NDArray[Any],
        zones: NDArray[np.int8],
        risk_m: NDArray[np.float64],
        *,
        build_s: float,
        presorted: bool = False,
    ) -> Decomposition:
        """The Decomposition of these leaves (sorted into Morton order unless ``presorted``)."""
        if not presorted:
            order = np.argsort(morton_encode(ix, iy), kind="stable")
            ix, iy, level, zones, risk_m = ix[order], iy[order], level[order], zones[order], risk_m[order]
        return Decomposition(
            origin=self.origin,
            root_size=self.root,
            depth=self.depth,
            ix=ix,
            iy=iy,
            level=level,
            zones=zones,
            risk_m=risk_m,
            extent=self.extent,
            zone_bounds=self.zones,
            bound=self.bound,
            kind="grid" if self.uniform else "quadtree",
            build_s=build_s,
            min_cell_m=float(self.min_cell_m),
            max_cell_m=float(self.max_cell_m),
            split_risk=self.split_risk,
        )
