"""The result of a decomposition: its leaves as a struct of arrays in Morton (Z) order.

:class:`Decomposition` is immutable after construction: read-only leaf arrays (``ix``, ``iy``,
``level``, ``zones``, ``risk_m``), derived arrays (centres, sizes, Morton codes) computed on
first use, and the queries that return leaf indices (:meth:`Decomposition.locate`,
:meth:`Decomposition.locate_cells`). It is made by
:func:`~skyroute.decomposition.quadtree.decompose` and :func:`~skyroute.decomposition.quadtree.grid`
(the build is :mod:`skyroute.decomposition.builder`) and opened from a file by
:mod:`skyroute.decomposition.build_file`. Coordinates are the field's local metres.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.decomposition._kernels import leaf_geometry
from skyroute.decomposition.morton import morton_encode

__all__ = ["Decomposition"]

_DTYPES: dict[str, Any] = {"ix": np.int32, "iy": np.int32, "level": np.int8, "zones": np.int8}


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
