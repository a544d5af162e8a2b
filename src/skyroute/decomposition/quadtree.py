"""Risk-aware multi-scale cell decomposition (paper Section III-A, Algorithms 1-2).

The airspace is cut into a quadtree whose leaves carry a *zone*: 0 for cells
that may contain an obstacle (impassable), then 1 (most dangerous) to
``len(zones) + 1`` (safest), from an upper bound of the field's risk over the
cell. Leaves are stored as a struct of arrays in Morton (Z) order.
"""

from __future__ import annotations

import functools
import logging
import math
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Literal

import numba
import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError, ResourceLimitError
from skyroute.decomposition._kernels import build_subtrees, classify_level, leaf_geometry, scatter_leaves
from skyroute.decomposition.morton import MAX_DEPTH, morton_encode
from skyroute.field.risk_field import RiskField

__all__ = [
    "BYTES_PER_LEAF",
    "BYTES_PER_LEAF_IMPLICIT",
    "DEFAULT_MAX_MEMORY_BYTES",
    "DEFAULT_SPLIT_RISK",
    "DEFAULT_ZONES",
    "IMPLICIT_GRAPH_MIN_LEAVES",
    "Decomposition",
    "decompose",
    "estimate_leaves",
    "grid",
]

log = logging.getLogger(__name__)

BYTES_PER_LEAF = 170
"""Peak memory [bytes] per leaf of a decomposition plus the planner's graph and a query over it
(issue 12, process peak RSS / leaves on the 10 km synthetic city: 166 with the CSR graph at
min cell 4 m, 11.9 M leaves; 72 with the implicit graph at min cell 2 m, 43.7 M leaves)."""

BYTES_PER_LEAF_IMPLICIT = 80
"""The same for decompositions of :data:`IMPLICIT_GRAPH_MIN_LEAVES` leaves or more, whose planner
stores no graph (measured 72, see :data:`BYTES_PER_LEAF`)."""

IMPLICIT_GRAPH_MIN_LEAVES = 20_000_000
"""From this many leaves the planner stores no graph by default (the CSR arrays would take
~0.8 GB and more); its search finds neighbours by Morton lookups instead (issue 12)."""

DEFAULT_MAX_MEMORY_BYTES = 4 * 2**30
"""Default memory budget of :func:`decompose` and :func:`grid` (4 GiB: about 20 million leaves with
the planner's CSR graph, 53 million with its implicit graph)."""


def bytes_for_leaves(leaves: float) -> float:
    """Peak memory [bytes] of a decomposition of ``leaves`` leaves plus the planner over it."""
    per = BYTES_PER_LEAF if leaves < IMPLICIT_GRAPH_MIN_LEAVES else BYTES_PER_LEAF_IMPLICIT
    return float(leaves) * per


def leaves_within(budget_bytes: int) -> int:
    """The most leaves whose :func:`bytes_for_leaves` fits in ``budget_bytes``."""
    implicit = budget_bytes // BYTES_PER_LEAF_IMPLICIT
    if implicit >= IMPLICIT_GRAPH_MIN_LEAVES:
        return int(implicit)
    return int(min(budget_bytes // BYTES_PER_LEAF, IMPLICIT_GRAPH_MIN_LEAVES - 1))


DEFAULT_ZONES = (0.8, 0.6, 0.4, 0.2)
"""Default zone boundaries (risk levels, descending), as in NOTES.md."""
DEFAULT_SPLIT_RISK = 0.01
"""Default cost resolution of :func:`decompose`: safest-zone cells split until their risk bound
is at most this (measured in ``benchmarks/cost_resolution.py``; docs/design.md)."""

Bound = Literal["exact", "paper"]

_DTYPES: dict[str, Any] = {"ix": np.int32, "iy": np.int32, "level": np.int8, "zones": np.int8}
_CUT_LEVEL = 6
"""Level at which the build hands subtrees to worker threads (up to 4**6 = 4096 of them)."""
_PARALLEL_PAIRS = 2048
"""Levels with fewer (cell, unit) pairs than this are classified on the calling thread."""


def _validate_zones(zones: Sequence[float]) -> tuple[float, ...]:
    try:
        z = tuple(float(v) for v in zones)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"zones must be a sequence of risk levels, got {zones!r}") from exc
    if not z:
        raise InvalidInputError("zones must hold at least one boundary, got none")
    if any(not (0.0 < v < 1.0) for v in z) or any(a <= b for a, b in zip(z, z[1:], strict=False)):
        raise InvalidInputError(f"zones must be risk levels in (0, 1), strictly descending, got {zones!r}")
    return z


def _validate_split_risk(split_risk: object, zones: tuple[float, ...]) -> float | None:
    if split_risk is None:
        return None
    if isinstance(split_risk, bool) or not isinstance(split_risk, int | float):
        raise InvalidInputError(f"split_risk must be a risk level or None, got {split_risk!r}")
    v = float(split_risk)
    if not (0.0 < v <= zones[-1]):
        raise InvalidInputError(
            f"split_risk must be in (0, {zones[-1]!r}] (the lowest zone bound), got {split_risk!r}"
        )
    return None if v == zones[-1] else v


def _validate_bound(bound: str) -> Bound:
    if bound not in ("exact", "paper"):
        raise InvalidInputError(f"bound must be 'exact' or 'paper', got {bound!r}")
    return bound  # type: ignore[return-value]


def _whitening(field: RiskField) -> NDArray[np.float64]:
    """(U, 3) entries of W = A^-1/2 (symmetric) for every unit."""
    a = np.array([u.repulsion for u in field.units], dtype=np.float64).reshape(-1, 2, 2)
    vals, vecs = np.linalg.eigh(a)  # one batched call: the same LAPACK routine per matrix
    w = np.matmul(vecs * (1.0 / np.sqrt(vals))[:, None, :], np.swapaxes(vecs, 1, 2))
    return np.ascontiguousarray(np.column_stack([w[:, 0, 0], 0.5 * (w[:, 0, 1] + w[:, 1, 0]), w[:, 1, 1]]))


@dataclass(frozen=True, eq=False)
class Decomposition:
    """Leaves of a risk-annotated quadtree, as a struct of arrays (Morton order).

    Coordinates are the field's local metric coordinates [m]. Build one with
    :func:`decompose` or :func:`grid`; do not construct directly.

    Attributes
    ----------
    centers : (L, 2) float array
        Leaf centres [m].
    sizes : (L,) float array
        Leaf side lengths [m].
    zones : (L,) int array
        0 = may contain an obstacle (impassable), 1 = most dangerous ...
        ``len(zone_bounds) + 1`` = safest.
    upper_risk : (L,) float array
        Top of each leaf's zone range (1.0 for zones 0 and 1).
    max_risk : (L,) float array
        The bound itself, before binning: ``exp(-m)`` with ``m`` the smallest bound on
        ``d~^2`` over the leaf (1.0 in zone 0; never above ``upper_risk``). With the
        exact bound it is never below the field's risk anywhere in the leaf.
    extent : tuple
        The area that was decomposed (xmin, ymin, xmax, ymax) [m].
    zone_bounds : tuple
        The zone boundaries (risk levels, descending).
    bound : str
        ``"exact"`` or ``"paper"``.
    split_risk : float or None
        The cost resolution it was built with (:func:`decompose`); None for Algorithm 1 as
        written and for grids.
    """

    origin: tuple[float, float]  # lower-left corner of the root square [m]
    root_size: float  # side of the root square [m]
    depth: int  # deepest level; finest unit = root_size / 2**depth
    ix: NDArray[np.int32]  # lower-left corner of each leaf, in finest units
    iy: NDArray[np.int32]
    level: NDArray[np.int8]
    zones: NDArray[np.int8]
    extent: tuple[float, float, float, float]
    zone_bounds: tuple[float, ...]
    bound: str
    kind: str = "quadtree"  # or "grid"
    build_s: float = 0.0
    min_cell_m: float = 0.0
    max_cell_m: float = math.inf
    metadata: dict[str, Any] = field(default_factory=dict)
    risk_m: NDArray[np.float64] | None = None  # per-leaf d~^2 bound before binning (0 in zone 0)
    split_risk: float | None = None  # cost resolution the tree was built with (None: Algorithm 1)

    def __post_init__(self) -> None:
        # compact, read-only leaf arrays; arrays already in this form (a memory-mapped
        # saved build) are kept as they are, without a copy
        for name, dt in _DTYPES.items():
            arr = np.asarray(getattr(self, name))
            if arr.dtype != dt:
                if arr.size and (arr.min() < np.iinfo(dt).min or arr.max() > np.iinfo(dt).max):
                    raise InvalidInputError(f"leaf array {name!r} holds values outside {np.dtype(dt)}")
                arr = arr.astype(dt)
            arr = np.ascontiguousarray(arr)
            if arr.flags.writeable:
                arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.risk_m is None:  # without stored bounds, the zone tops are the bounds
            risk_m = -np.log(self._zone_tops())
        else:
            risk_m = np.ascontiguousarray(self.risk_m, dtype=np.float64)
            if (risk_m[self.zones == 0] != 0.0).any():
                risk_m = risk_m.copy()
                risk_m[self.zones == 0] = 0.0
        if risk_m.flags.writeable:
            risk_m.setflags(write=False)
        object.__setattr__(self, "risk_m", risk_m)

    # Derived per-leaf arrays are computed on first use (span, centres and Morton codes are
    # kept, read-only; 32 bytes per leaf); sizes, upper_risk and max_risk are computed on
    # each access. A decomposition opened from a file pays for what it uses.
    def _zone_tops(self) -> NDArray[np.float64]:
        tops = np.array([1.0, 1.0, *self.zone_bounds])
        return tops[self.zones]  # type: ignore[no-any-return]

    @functools.cached_property
    def _geometry(self) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.int64]]:
        ox, oy = float(self.origin[0]), float(self.origin[1])
        span, centers, codes = leaf_geometry(self.ix, self.iy, self.level, self.depth, ox, oy, self.unit_m)
        return _frozen(span), _frozen(centers), _frozen(codes)

    @property
    def span(self) -> NDArray[np.int64]:
        """(L,) leaf sides in finest-grid units (computed on first use, with centres and codes)."""
        return self._geometry[0]

    @property
    def sizes(self) -> NDArray[np.float64]:
        """(L,) leaf side lengths [m]; computed on each access."""
        return _frozen(self.span * self.unit_m)

    @property
    def centers(self) -> NDArray[np.float64]:
        """(L, 2) leaf centres [m]."""
        return self._geometry[1]

    @property
    def upper_risk(self) -> NDArray[np.float64]:
        """(L,) top of each leaf's zone range (1.0 for zones 0 and 1); computed on each access."""
        return _frozen(self._zone_tops())

    @property
    def max_risk(self) -> NDArray[np.float64]:
        """(L,) each leaf's risk bound ``exp(-risk_m)``; computed on each access."""
        return _frozen(np.exp(-np.asarray(self.risk_m)))

    @property
    def _codes(self) -> NDArray[np.int64]:
        return self._geometry[2]

    def stored_array(self, name: str) -> NDArray[Any]:
        """The leaf array ``name`` (``ix``, ``iy``, ``level``, ``zones`` or ``risk_m``) as stored."""
        if name not in (*_DTYPES, "risk_m"):
            raise InvalidInputError(f"no stored leaf array {name!r}")
        return getattr(self, name)  # type: ignore[no-any-return]

    @property
    def unit_m(self) -> float:
        """Side of the finest possible cell [m]."""
        return self.root_size / (1 << self.depth)

    @property
    def n_zones(self) -> int:
        """Number of zones, zone 0 included."""
        return len(self.zone_bounds) + 2

    @property
    def safest_zone(self) -> int:
        return len(self.zone_bounds) + 1

    def __len__(self) -> int:
        return len(self.zones)

    def __repr__(self) -> str:
        return (
            f"Decomposition({len(self)} leaves, bound={self.bound!r}, kind={self.kind!r}, "
            f"sizes {self.sizes.min():.3g}-{self.sizes.max():.3g} m)"
        )

    def cell_of(
        self, xy: NDArray[np.float64]
    ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
        """Finest-grid cell of each point, and whether it lies inside the root square."""
        n = 1 << self.depth
        fx = (xy[:, 0] - self.origin[0]) / self.unit_m
        fy = (xy[:, 1] - self.origin[1]) / self.unit_m
        inside = (fx >= 0) & (fy >= 0) & (fx <= n) & (fy <= n)
        cx = np.clip(np.floor(np.nan_to_num(fx)), 0, n - 1).astype(np.int64)
        cy = np.clip(np.floor(np.nan_to_num(fy)), 0, n - 1).astype(np.int64)
        return cx, cy, inside

    @property
    def codes(self) -> NDArray[np.int64]:
        """(L,) Morton code of each leaf's lower-left finest cell, ascending (read-only)."""
        return self._codes

    def locate_cells(self, cx: NDArray[np.int64], cy: NDArray[np.int64]) -> NDArray[np.int64]:
        """Leaf index holding each finest-grid cell, or -1."""
        code = morton_encode(cx, cy)
        idx = np.searchsorted(self._codes, code, side="right") - 1
        ok = idx >= 0
        safe = np.where(ok, idx, 0)
        ok &= code < self._codes[safe] + self.span[safe] * self.span[safe]
        return np.where(ok, idx, -1)

    def locate(self, xy: ArrayLike) -> NDArray[np.int64]:
        """Index of the leaf holding each point (N, 2) [m]; -1 outside every leaf.

        A point on a shared edge belongs to the leaf above / to the right (cells
        are half-open), except on the root's top and right edges.
        """
        pts = np.asarray(xy, dtype=np.float64)
        single = pts.shape == (2,)
        pts = pts.reshape(-1, 2)
        cx, cy, inside = self.cell_of(pts)
        out = np.where(inside, self.locate_cells(cx, cy), -1)
        return out[0] if single else out  # type: ignore[return-value]

    def stats(self) -> dict[str, Any]:
        """Leaves per zone, blocked area [m^2], leaf size range [m] and build time [s]."""
        counts = np.bincount(self.zones.astype(np.int64), minlength=self.n_zones)
        area = self.sizes**2
        return {
            "leaves": len(self),
            "leaves_per_zone": {int(z): int(c) for z, c in enumerate(counts)},
            "blocked_area_m2": float(area[self.zones == 0].sum()),
            "total_area_m2": float(area.sum()),
            "min_leaf_m": float(self.sizes.min()),
            "max_leaf_m": float(self.sizes.max()),
            "depth": int(self.depth),
            "bound": self.bound,
            "kind": self.kind,
            "build_s": float(self.build_s),
        }


def _frozen(arr: NDArray[Any]) -> NDArray[Any]:
    arr.setflags(write=False)
    return arr


# -- building ------------------------------------------------------------------


def _default_extent(field: RiskField, zones: tuple[float, ...]) -> tuple[float, float, float, float]:
    if field.extent is not None:
        return field.extent
    radii = field.influence_radii
    if not np.isfinite(radii).all():  # tolerance 0: use the safest zone's radius
        lam = np.array([np.linalg.eigvalsh(u.repulsion)[-1] for u in field.units])
        radii = np.sqrt(lam * math.log(1.0 / zones[-1]))
    m = float(radii.max())
    xmin, ymin, xmax, ymax = field.bounds
    return (xmin - m, ymin - m, xmax + m, ymax + m)


def _check_extent(extent: Any) -> tuple[float, float, float, float]:
    try:
        ext = tuple(float(v) for v in extent)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"extent must be (xmin, ymin, xmax, ymax) in metres, got {extent!r}") from exc
    if len(ext) != 4 or not all(map(math.isfinite, ext)) or ext[2] <= ext[0] or ext[3] <= ext[1]:
        raise InvalidInputError(
            f"extent must be (xmin, ymin, xmax, ymax) with xmin < xmax and ymin < ymax, got {extent!r}"
        )
    return ext  # type: ignore[return-value]


def _check_threads(threads: Any) -> int | None:
    if threads is None:
        return None
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise InvalidInputError(f"threads must be a positive integer, got {threads!r}")
    return threads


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
            np.ascontiguousarray(level.ix, dtype=np.int64), np.ascontiguousarray(level.iy, dtype=np.int64),
            np.ascontiguousarray(level.floor_m, dtype=np.float64),
            np.ascontiguousarray(level.pair_off, dtype=np.int64), units, k, *self._common, k + 1,
            np.zeros(1, np.int64), np.int64(2**62),
        )  # fmt: skip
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
            np.zeros(1, np.int64), np.zeros(1, np.int64), np.full(1, np.inf),
            np.array([0, n_units], dtype=np.int64), np.arange(n_units, dtype=np.int32), 0,
            *self._common, cut, counter, cap,
        )  # fmt: skip
        if stop:
            self._too_many(int(counter[0]), max_leaves)
        n_pend = len(p_ix)
        n_threads = max(1, threads if threads is not None else (os.cpu_count() or 1))
        n_chunks = min(n_pend, 32 * n_threads)
        bounds = np.linspace(0, n_pend, n_chunks + 1).astype(np.int64)

        def run(c: int) -> tuple[NDArray[Any], ...]:
            a, b = int(bounds[c]), int(bounds[c + 1])
            res = build_subtrees(
                p_ix[a:b], p_iy[a:b], p_fl[a:b], p_off[a : b + 1] - p_off[a],
                p_units[p_off[a] : p_off[b]], cut, *self._common, -1, counter, cap,
            )  # fmt: skip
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
        sub = [np.concatenate([p[i] for p in parts]) if parts else t[:0] for i, t in
               enumerate((t_ix, t_iy, t_lv, t_z, t_m), start=1)]  # fmt: skip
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


def _build(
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
    threads: int | None = None,
    max_memory_bytes: int | None = None,
) -> Decomposition:
    t0 = time.perf_counter()
    b = _Builder(
        field, extent=extent, zones=zones, min_cell_m=min_cell_m, max_cell_m=max_cell_m,
        bound=bound, uniform=uniform, split_risk=split_risk,
    )  # fmt: skip
    max_leaves = None if max_memory_bytes is None else max(1, leaves_within(max_memory_bytes))
    ix, iy, level, zone, risk_m = b.build(threads=threads, progress=progress, max_leaves=max_leaves)
    dec = b.decomposition(ix, iy, level, zone, risk_m, build_s=time.perf_counter() - t0, presorted=True)
    log.info(
        "decomposition (%s, %s bound): %d leaves, depth %d, %.3f s",
        dec.kind, bound, len(dec), dec.depth, dec.build_s,
    )  # fmt: skip
    return dec


def decompose(
    field: RiskField,
    *,
    extent: tuple[float, float, float, float] | None = None,
    zones: Sequence[float] = DEFAULT_ZONES,
    min_cell_m: float,
    max_cell_m: float = math.inf,
    bound: Bound = "exact",
    split_risk: float | None = DEFAULT_SPLIT_RISK,
    progress: Callable[[int, int], None] | None = None,
    max_memory_bytes: int | None = DEFAULT_MAX_MEMORY_BYTES,
    threads: int | None = None,
) -> Decomposition:
    """Risk-aware multi-scale decomposition of ``field`` (paper Algorithm 1).

    Parameters
    ----------
    field
        The risk field (local metric coordinates [m]).
    extent
        Area to cover (xmin, ymin, xmax, ymax) [m]; the root is the square
        around it. Default: the field's carried extent (a city map's area), else
        its bounds plus the largest influence radius.
    zones
        Zone boundaries: risk levels in (0, 1), descending.
    min_cell_m
        A cell of side <= ``min_cell_m`` [m] is a leaf.
    max_cell_m
        Cells larger than this [m] are always split.
    bound
        ``"exact"`` (default): never under-estimates a cell's risk, zone 0 iff
        the closed cell meets an obstacle. ``"paper"``: Algorithm 2 as written.
    split_risk
        Cost resolution of the low-risk band: a cell of the safest zone keeps splitting (down
        to ``min_cell_m``) until its continuous risk bound (``max_risk``) is at most
        ``split_risk``, so the route objective can tell a facade-side leaf from open air.
        In (0, the lowest zone bound]; default :data:`DEFAULT_SPLIT_RISK` (0.01). ``None``
        (or the lowest zone bound) is Algorithm 1 as written.
    progress
        Called as ``progress(steps_done, steps_total)``: the top levels, then one step
        per batch of subtrees.
    max_memory_bytes
        Refuse (ResourceLimitError) a build whose estimated leaves would need more memory
        than this (with the planner's graph, :func:`bytes_for_leaves`), and stop one
        that passes it while building; None: no limit.
    threads
        Worker threads for the subtrees (default: one per CPU). The result does not
        depend on it.

    Returns
    -------
    Decomposition

    Raises
    ------
    InvalidInputError
        On a bad extent, zone list, cell size, bound, split risk or thread count.
    ResourceLimitError
        If the estimate exceeds ``max_memory_bytes``.

    Notes
    -----
    Paper Section III-A: a cell of side ``n <= max_cell_m`` becomes a leaf when
    ``n <= min_cell_m`` or it is in the safest zone (and, with ``split_risk``, its bound is at
    most ``split_risk``); otherwise it splits in four, and units whose bound over it is below
    the stopping level are dropped from its subtree (their bound is carried down as a floor
    of ``max_risk``). Zones and zone 0 do not depend on ``split_risk``: its tree refines
    Algorithm 1's. docs/design.md "The route objective" gives the measurement behind the
    default.

    One addition (issue 12): a cell that lies entirely inside an obstacle (a filled
    polygon) is a zone-0 leaf at once, as every cell of its subtree would be zone 0 too;
    the free leaves are the same as with the full split, and ``locate`` still reports the
    obstacle. The tree is built depth first, one subtree per worker task, so memory holds
    the leaves, not every level's cells.

    Examples
    --------
    >>> from skyroute import synthetic_city, decompose
    >>> dec = decompose(synthetic_city(n_buildings=10, size_m=300), min_cell_m=4.0)
    >>> dec.stats()["leaves_per_zone"][0] > 0      # some cells hold buildings
    True
    """
    if not isinstance(field, RiskField):
        raise InvalidInputError(f"field must be a RiskField, got {type(field).__name__}")
    z = _validate_zones(zones)
    b = _validate_bound(bound)
    if not (isinstance(min_cell_m, int | float) and math.isfinite(min_cell_m) and min_cell_m > 0):
        raise InvalidInputError(f"min_cell_m must be > 0, got {min_cell_m!r}")
    if not (isinstance(max_cell_m, int | float) and max_cell_m >= min_cell_m):
        raise InvalidInputError(f"max_cell_m must be >= min_cell_m ({min_cell_m!r}), got {max_cell_m!r}")
    sr = _validate_split_risk(split_risk, z)
    ext = _check_extent(extent) if extent is not None else _default_extent(field, z)
    budget = _check_budget(max_memory_bytes)
    stop_risk = z[-1] if sr is None else sr
    _check_memory(estimate_leaves(field, extent=ext, min_cell_m=float(min_cell_m), stop_risk=stop_risk),
                  max_memory_bytes=budget, min_cell_m=float(min_cell_m),
                  width_m=max(ext[2] - ext[0], ext[3] - ext[1]), how="at least")  # fmt: skip
    return _build(
        field, extent=ext, zones=z, min_cell_m=float(min_cell_m), max_cell_m=float(max_cell_m),
        bound=b, uniform=False, progress=progress, split_risk=sr, threads=_check_threads(threads),
        max_memory_bytes=budget,
    )  # fmt: skip


def grid(
    field: RiskField,
    *,
    cell_m: float,
    extent: tuple[float, float, float, float] | None = None,
    zones: Sequence[float] = DEFAULT_ZONES,
    bound: Bound = "exact",
    progress: Callable[[int, int], None] | None = None,
    max_memory_bytes: int | None = DEFAULT_MAX_MEMORY_BYTES,
    threads: int | None = None,
) -> Decomposition:
    """The paper's fixed-grid ablation: uniform square cells of side ``cell_m`` [m].

    The cells cover ``extent`` (default as in :func:`decompose`) from its
    lower-left corner; zones use the same bound as :func:`decompose`.
    """
    if not isinstance(field, RiskField):
        raise InvalidInputError(f"field must be a RiskField, got {type(field).__name__}")
    z = _validate_zones(zones)
    b = _validate_bound(bound)
    if not (isinstance(cell_m, int | float) and math.isfinite(cell_m) and cell_m > 0):
        raise InvalidInputError(f"cell_m must be > 0, got {cell_m!r}")
    ext = _check_extent(extent) if extent is not None else _default_extent(field, z)
    width = max(ext[2] - ext[0], ext[3] - ext[1])
    budget = _check_budget(max_memory_bytes)
    _check_memory(float(_grid_cells(ext, cell_m)), max_memory_bytes=budget,
                  min_cell_m=float(cell_m), width_m=width, how="")  # fmt: skip
    return _build(
        field, extent=ext, zones=z, min_cell_m=float(cell_m), max_cell_m=math.inf,
        bound=b, uniform=True, progress=progress, threads=_check_threads(threads), max_memory_bytes=budget,
    )  # fmt: skip


def _gib(n_bytes: float) -> str:
    return f"{n_bytes / 2**30:.3g} GiB"


def _grid_cells(extent: tuple[float, float, float, float], cell_m: float) -> float:
    return math.ceil((extent[2] - extent[0]) / cell_m) * math.ceil((extent[3] - extent[1]) / cell_m)


def _check_budget(value: Any) -> int | None:
    if value is None:
        return None
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float | np.integer | np.floating)
        or not (math.isfinite(value) and value > 0)
    ):
        raise InvalidInputError(f"max_memory_bytes must be a number of bytes > 0 or None, got {value!r}")
    return int(value)


def _check_memory(
    leaves: float, *, max_memory_bytes: int | None, min_cell_m: float, width_m: float, how: str
) -> None:
    """Refuse a decomposition whose leaves (and the planner graph over them) exceed the budget."""
    if max_memory_bytes is None:
        return
    need = bytes_for_leaves(leaves)
    if need > max_memory_bytes:
        raise ResourceLimitError(
            f"the decomposition would need {how} {leaves:.3g} leaves (about {_gib(need)} with the "
            f"planner's graph) for min_cell_m={min_cell_m:g} m over an extent {width_m:.6g} m wide, "
            f"more than the {_gib(max_memory_bytes)} allowed: raise the smallest cell (CLI --min-cell), "
            "clip a smaller area (--radius), or allow more memory (max_memory_bytes, CLI --max-memory)",
            needed_bytes=int(need),
            limit_bytes=int(max_memory_bytes),
        )


def estimate_leaves(
    field: RiskField,
    *,
    extent: tuple[float, float, float, float],
    min_cell_m: float,
    stop_risk: float | None = None,
) -> int:
    """An estimate, from below, of the leaves :func:`decompose` makes, computed before decomposing.

    The larger of two figures. (1) A strict lower bound: every cell that meets an
    obstacle's boundary is split down to the finest level, and a curve of length ``P``
    meets at least ``P / (sqrt(2) u)`` cells of side ``u``, the finest cell side for
    ``min_cell_m``. (2) Every point whose risk exceeds ``stop_risk`` (the split risk, or
    the lowest zone bound; outside the obstacles) lies in a finest-level leaf, as no
    larger cell there can stop splitting: half of that area, sampled on a 256 x 256 grid
    over the extent, divided by ``u^2``. The in-build budget check of :func:`decompose`
    catches what the estimate misses.
    """
    xmin, ymin, xmax, ymax = extent
    width = max(xmax - xmin, ymax - ymin)
    depth = max(0, math.ceil(math.log2(width / min_cell_m) - 1e-12))
    unit = width / (1 << min(depth, 62))
    geoms = np.array([u.geometry for u in field.units], dtype=object)
    box = shapely.box(xmin, ymin, xmax, ymax)
    perimeter = float(shapely.length(shapely.intersection(shapely.boundary(geoms), box)).sum())
    bound = perimeter / (math.sqrt(2.0) * unit)
    if stop_risk is not None:
        n = 256
        gx, gy = np.meshgrid(
            xmin + (np.arange(n) + 0.5) * (xmax - xmin) / n, ymin + (np.arange(n) + 0.5) * (ymax - ymin) / n
        )
        r = np.asarray(field.risk(np.column_stack([gx.ravel(), gy.ravel()])))
        frac = float(np.mean((r > stop_risk) & (r < 1.0)))
        bound = max(bound, 0.5 * frac * (xmax - xmin) * (ymax - ymin) / unit**2)
    return int(min(bound, 2.0**62))
