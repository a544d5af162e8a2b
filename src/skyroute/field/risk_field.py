"""The risk field: the maximum of its units' risks (paper Section II, NOTES.md).

For a unit with repulsion vector ``xbar(x)`` and repulsion matrix ``A``:
``d^2 = xbar^T xbar``, ``d~^2 = xbar^T A^-1 xbar`` and ``sigma = exp(-d~^2)``;
the field's risk is ``R(x) = max_u sigma_u(x)``. Inside a filled polygon the
repulsion vector is zero, so ``R = 1``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.validate import as_xy
from skyroute.field import kernels as _kernels
from skyroute.field.flat import FlatField, flatten
from skyroute.field.unit import Unit, influence_radius

__all__ = ["DEFAULT_TOLERANCE", "RiskField"]

log = logging.getLogger(__name__)

DEFAULT_TOLERANCE = 1e-12
"""Units whose risk at a point is provably below this are skipped by :meth:`RiskField.risk`."""

_MAX_GRID_CELLS = 4_000_000


class RiskField:
    """A continuous risk field made of units, in local metric coordinates [m].

    Parameters
    ----------
    units
        The field's units (:class:`~skyroute.field.unit.Unit`), in order.
    extent
        Optional area of interest (xmin, ymin, xmax, ymax) [m] that planners
        cover by default (a city map's clip area). Defaults to :attr:`bounds`.
    tolerance
        :meth:`risk` may skip a unit only where its risk is provably below
        ``tolerance`` (each unit's influence radius follows from its ``A``; see
        :func:`~skyroute.field.unit.influence_radius`), so the result differs
        from the exact maximum by less than ``tolerance``. ``0`` disables
        skipping. :meth:`mahalanobis_sq`, :meth:`repulsion` and
        :meth:`nearest_unit` are always exact.
    metadata
        Free-form top-level members (for example ``name`` and ``crs`` of an
        RGeoJSON file), kept for round trips.

    Examples
    --------
    >>> import shapely
    >>> from skyroute import RiskField, Unit
    >>> field = RiskField([Unit(shapely.box(0, 0, 10, 10), 20.0)])
    >>> float(field.risk([5.0, 5.0]))      # inside the building
    1.0
    >>> round(float(field.risk([15.0, 5.0])), 6)   # 5 m from the facade: exp(-25/20)
    0.286505
    """

    def __init__(
        self,
        units: Sequence[Unit],
        *,
        extent: tuple[float, float, float, float] | None = None,
        tolerance: float = DEFAULT_TOLERANCE,
        metadata: Mapping[str, Any] | None = None,
    ) -> None:
        units = tuple(units)
        if not units:
            raise InvalidInputError("a risk field needs at least one unit, got none")
        for i, u in enumerate(units):
            if not isinstance(u, Unit):
                raise InvalidInputError(f"units[{i}] must be a skyroute Unit, got {type(u).__name__}")
        if not (isinstance(tolerance, int | float) and 0 <= tolerance < 1):
            raise InvalidInputError(f"tolerance must be in [0, 1), got {tolerance!r}")
        self._units = units
        self._tolerance = float(tolerance)
        self._metadata = dict(metadata or {})
        b = np.array([u.geometry.bounds for u in units])
        self._bounds = (
            float(b[:, 0].min()),
            float(b[:, 1].min()),
            float(b[:, 2].max()),
            float(b[:, 3].max()),
        )
        if extent is not None:
            ext = tuple(float(v) for v in extent)
            if len(ext) != 4 or not all(map(math.isfinite, ext)) or ext[2] <= ext[0] or ext[3] <= ext[1]:
                raise InvalidInputError(
                    f"extent must be (xmin, ymin, xmax, ymax) with xmin < xmax, ymin < ymax, got {extent!r}"
                )
            self._extent: tuple[float, float, float, float] | None = ext  # type: ignore[assignment]
        else:
            self._extent = None
        origin = np.array(
            [0.5 * (self._bounds[0] + self._bounds[2]), 0.5 * (self._bounds[1] + self._bounds[3])]
        )
        self._flat = flatten(units, origin)
        self._radii = np.array([influence_radius(u.repulsion, self._tolerance) for u in units])
        self._build_grid()
        log.debug(
            "risk field: %d units, %d segments, %d polygon parts, grid %dx%d (h=%.3g m)",
            len(units), len(self._flat.seg), len(self._flat.part_seg), self._nx, self._ny, self._h,
        )  # fmt: skip

    # -- construction helpers -------------------------------------------------
    def _build_grid(self) -> None:
        flat = self._flat
        finite = np.isfinite(self._radii)
        if not finite.all() or len(flat.seg) == 0:
            self._gx0 = self._gy0 = 0.0
            self._h = 1.0
            self._nx = self._ny = 0
            empty = np.zeros(1, dtype=np.int64)
            self._cell_seg = (empty, np.empty(0, dtype=np.int64))
            self._cell_part = (empty, np.empty(0, dtype=np.int64))
            return
        r_seg = self._radii[flat.seg_unit]
        s = flat.seg
        lo = np.column_stack([np.minimum(s[:, 0], s[:, 2]), np.minimum(s[:, 1], s[:, 3])])
        hi = np.column_stack([np.maximum(s[:, 0], s[:, 2]), np.maximum(s[:, 1], s[:, 3])])
        lo_e = lo - r_seg[:, None]
        hi_e = hi + r_seg[:, None]
        gx0, gy0 = lo_e.min(axis=0)
        gx1, gy1 = hi_e.max(axis=0)
        w, hgt = max(gx1 - gx0, 1e-9), max(gy1 - gy0, 1e-9)
        h = max(0.5 * float(np.median(self._radii)), 1e-6)
        h = max(h, math.sqrt(w * hgt / _MAX_GRID_CELLS))
        nx = max(1, math.ceil(w / h))
        ny = max(1, math.ceil(hgt / h))
        self._gx0, self._gy0, self._h, self._nx, self._ny = float(gx0), float(gy0), h, nx, ny
        self._cell_seg = _kernels.build_grid_lists(lo_e, hi_e, self._gx0, self._gy0, h, nx, ny)
        pb = flat.part_bbox
        self._cell_part = _kernels.build_grid_lists(
            np.ascontiguousarray(pb[:, :2]), np.ascontiguousarray(pb[:, 2:]),
            self._gx0, self._gy0, h, nx, ny,
        )  # fmt: skip

    def _run(self, pts: NDArray[np.float64], *, exact: bool):
        flat = self._flat
        local = np.ascontiguousarray(pts - flat.origin)
        n = len(local)
        d2 = np.empty(n)
        vec = np.empty((n, 2))
        unit = np.empty(n, dtype=np.int64)
        cutoff = math.log(1.0 / self._tolerance) if self._tolerance > 0 else math.inf
        fallback = exact or self._nx == 0
        if n:
            _kernels.evaluate(
                local, flat.seg, flat.seg_unit, flat.ainv, flat.part_seg, flat.part_unit,
                flat.part_bbox, self._gx0, self._gy0, self._h, self._nx, self._ny,
                self._cell_seg[0], self._cell_seg[1], self._cell_part[0], self._cell_part[1],
                cutoff, fallback, d2, vec, unit,
            )  # fmt: skip
        return d2, vec, unit

    # -- public API -----------------------------------------------------------
    def risk(self, xy: ArrayLike) -> Any:
        """Field risk ``R(x) = max_u exp(-d~^2_u(x))`` in (0, 1] at points ``xy`` [m].

        Returns an (N,) array, or a float for a single (2,) point. Values below
        :attr:`tolerance` may be reported as 0.
        """
        pts, single = as_xy(xy, "xy")
        d2, _, _ = self._run(pts, exact=False)
        r = np.exp(-d2)
        return float(r[0]) if single else r

    def mahalanobis_sq(self, xy: ArrayLike) -> Any:
        """Minimum over units of the squared Mahalanobis distance ``d~^2`` (exact)."""
        pts, single = as_xy(xy, "xy")
        d2, _, _ = self._run(pts, exact=True)
        return float(d2[0]) if single else d2

    def repulsion(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Repulsion vector [m] of the unit attaining the minimum ``d~^2``: (N, 2) or (2,)."""
        pts, single = as_xy(xy, "xy")
        _, vec, _ = self._run(pts, exact=True)
        return vec[0] if single else vec

    def nearest_unit(self, xy: ArrayLike) -> Any:
        """Index of the unit attaining the minimum ``d~^2`` (lowest index on ties)."""
        pts, single = as_xy(xy, "xy")
        _, _, unit = self._run(pts, exact=True)
        return int(unit[0]) if single else unit

    @property
    def units(self) -> tuple[Unit, ...]:
        """The units, in order."""
        return self._units

    def __len__(self) -> int:
        return len(self._units)

    def __getitem__(self, index: int) -> Unit:
        return self._units[index]

    def __iter__(self) -> Iterator[Unit]:
        return iter(self._units)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) [m] of all units' geometry."""
        return self._bounds

    @property
    def extent(self) -> tuple[float, float, float, float] | None:
        """The area of interest carried with the field (a city map's area), or None."""
        return self._extent

    @property
    def tolerance(self) -> float:
        return self._tolerance

    @property
    def metadata(self) -> dict[str, Any]:
        """Top-level members kept for round trips (a copy)."""
        return dict(self._metadata)

    @property
    def influence_radii(self) -> NDArray[np.float64]:
        """(U,) Euclidean radius [m] beyond which each unit's risk is below :attr:`tolerance`."""
        r = self._radii.copy()
        r.setflags(write=False)
        return r

    def repulsion_matrices(self) -> list[tuple[tuple[float, float], tuple[float, float], int]]:
        """The distinct repulsion matrices used, with how many units use each."""
        seen: dict[tuple[float, float, float], int] = {}
        for u in self._units:
            key = (float(u.repulsion[0, 0]), float(u.repulsion[0, 1]), float(u.repulsion[1, 1]))
            seen[key] = seen.get(key, 0) + 1
        return [((a, b), (b, c), n) for (a, b, c), n in seen.items()]

    def kind_counts(self) -> dict[str, int]:
        """Number of units of each kind."""
        out: dict[str, int] = {}
        for u in self._units:
            out[u.kind] = out.get(u.kind, 0) + 1
        return out

    def replace(
        self,
        *,
        units: Sequence[Unit] | None = None,
        extent: tuple[float, float, float, float] | None = None,
        metadata: Mapping[str, Any] | None = None,
    ) -> RiskField:
        """A new field with some parts replaced (this one is unchanged)."""
        return RiskField(
            self._units if units is None else units,
            extent=self._extent if extent is None else extent,
            tolerance=self._tolerance,
            metadata=self._metadata if metadata is None else metadata,
        )

    @property
    def flat(self) -> FlatField:
        """Struct-of-arrays view used by the compiled kernels (coordinates minus ``flat.origin``)."""
        return self._flat

    def __repr__(self) -> str:
        kinds = ", ".join(f"{k}={v}" for k, v in sorted(self.kind_counts().items()))
        return f"RiskField({len(self)} units: {kinds}; bounds={tuple(round(v, 2) for v in self._bounds)})"
