"""The risk field: the maximum of its units' risks (paper Section II, NOTES.md).

For a unit with repulsion vector ``xbar(x)`` and repulsion matrix ``A``:
``d^2 = xbar^T xbar``, ``d~^2 = xbar^T A^-1 xbar`` and ``sigma = exp(-d~^2)``;
the field's risk is ``R(x) = max_u sigma_u(x)``. Inside a filled polygon the
repulsion vector is zero, so ``R = 1``.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.validate import as_xy
from skyroute.field import kernels as _kernels
from skyroute.field.flat import FlatField, concat_flat, flatten
from skyroute.field.unit import Unit, influence_radius

__all__ = ["DEFAULT_TOLERANCE", "RiskField"]

log = logging.getLogger(__name__)

DEFAULT_TOLERANCE = 1e-12
"""Units whose risk at a point is provably below this are skipped by :meth:`RiskField.risk`."""

_MAX_GRID_CELLS = 4_000_000
_GRID_CELL_RADII = 0.5
"""Side of the candidate grid's cells in median influence radii (before the cell cap)."""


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
    origin
        Reference point (x, y) [m] of the compiled kernels' local coordinates
        (default: the centre of :attr:`bounds`). Fields that must give
        bit-identical results while units come and go (the live airspace) share one.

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
        origin: tuple[float, float] | None = None,
        _flat: FlatField | None = None,
        _unit_bounds: NDArray[np.float64] | None = None,
        _radii: NDArray[np.float64] | None = None,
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
        # per-unit boxes and influence radii: given by extended() for the units it keeps
        b = np.array([u.geometry.bounds for u in units]) if _unit_bounds is None else _unit_bounds
        self._unit_bounds = b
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
        if origin is None:
            center = np.array(
                [0.5 * (self._bounds[0] + self._bounds[2]), 0.5 * (self._bounds[1] + self._bounds[3])]
            )
        else:
            center = np.array([float(v) for v in origin], dtype=np.float64)
            if center.shape != (2,) or not np.isfinite(center).all():
                raise InvalidInputError(f"origin must be a finite (x, y) pair [m], got {origin!r}")
        self._origin = center if origin is not None else None
        self._flat = flatten(units, center) if _flat is None else _flat
        self._radii = _influence_radii(units, self._tolerance) if _radii is None else _radii
        ai = self._flat.ainv  # largest eigenvalue of A^-1 = 1 / smallest of A
        lam = 0.5 * (ai[:, 0] + ai[:, 2]) + np.hypot(0.5 * (ai[:, 0] - ai[:, 2]), ai[:, 1])
        self._length_scale = float(1.0 / math.sqrt(lam.max()))
        # the candidate grid of point evaluation is built on first use (a field that is only
        # decomposed, as each live-airspace state is, never pays for it)
        self._grid_lock = threading.Lock()
        self._grid_ready = False

    # -- construction helpers -------------------------------------------------
    def _ensure_grid(self) -> None:
        if not self._grid_ready:
            with self._grid_lock:
                if not self._grid_ready:
                    self._build_grid()
                    self._grid_ready = True

    def _build_grid(self, *, prune: bool = True) -> None:
        """The candidate lists of point evaluation: per grid cell, the units' parts that may matter.

        Segments and ellipses are listed in the cells their boxes, grown by the unit's
        influence radius, overlap; polygon parts in the cells their boxes overlap. The
        lists are then pruned to what can change a result in the cell
        (:func:`~skyroute.field.kernels.prune_grid_lists`,
        :func:`~skyroute.field.kernels.prune_part_lists`): evaluation returns the same bits
        as over the full lists, with fewer tests.
        """
        flat = self._flat
        finite = np.isfinite(self._radii)
        empty = np.zeros(1, dtype=np.int64)
        if not finite.all() or (len(flat.seg) == 0 and len(flat.ell) == 0):
            self._gx0 = self._gy0 = 0.0
            self._h = 1.0
            self._nx = self._ny = 0
            self._cell_seg = (empty, np.empty(0, dtype=np.int64))
            self._cell_part = (empty, np.empty(0, dtype=np.int64))
            self._cell_ell = (empty, np.empty(0, dtype=np.int64))
            return
        r_seg = self._radii[flat.seg_unit]
        s = flat.seg
        lo = np.column_stack([np.minimum(s[:, 0], s[:, 2]), np.minimum(s[:, 1], s[:, 3])])
        hi = np.column_stack([np.maximum(s[:, 0], s[:, 2]), np.maximum(s[:, 1], s[:, 3])])
        lo_e = lo - r_seg[:, None]
        hi_e = hi + r_seg[:, None]
        eb = flat.unit_bbox[flat.ell_unit]
        r_ell = self._radii[flat.ell_unit]
        ell_lo = np.ascontiguousarray(eb[:, :2] - r_ell[:, None])
        ell_hi = np.ascontiguousarray(eb[:, 2:] + r_ell[:, None])
        all_lo = np.vstack([lo_e, ell_lo])
        all_hi = np.vstack([hi_e, ell_hi])
        gx0, gy0 = all_lo.min(axis=0)
        gx1, gy1 = all_hi.max(axis=0)
        w, hgt = max(gx1 - gx0, 1e-9), max(gy1 - gy0, 1e-9)
        h = max(_GRID_CELL_RADII * float(np.median(self._radii)), 1e-6)
        h = max(h, math.sqrt(w * hgt / _MAX_GRID_CELLS))
        nx = max(1, math.ceil(w / h))
        ny = max(1, math.ceil(hgt / h))
        self._gx0, self._gy0, self._h, self._nx, self._ny = float(gx0), float(gy0), h, nx, ny
        cell_seg = _kernels.build_grid_lists(lo_e, hi_e, self._gx0, self._gy0, h, nx, ny)
        if not prune:  # the full lists (tests compare against them)
            self._cell_seg = cell_seg
        else:  # only the segments that can be the nearest somewhere in a cell
            self._cell_seg = self._pruned_segments(cell_seg)
        pb = flat.part_bbox
        cell_part = _kernels.build_grid_lists(
            np.ascontiguousarray(pb[:, :2]),
            np.ascontiguousarray(pb[:, 2:]),
            self._gx0,
            self._gy0,
            h,
            nx,
            ny,
        )
        # only the parts that hold some point of a cell (fewer ring scans)
        self._cell_part = (
            cell_part
            if not prune
            else _kernels.prune_part_lists(
                cell_part[0], cell_part[1], flat.seg, flat.part_seg, self._gx0, self._gy0, h, nx, ny
            )
        )
        self._cell_ell = _kernels.build_grid_lists(ell_lo, ell_hi, self._gx0, self._gy0, h, nx, ny)
        log.debug(
            "risk field: %d units, %d segments, %d polygon parts, grid %dx%d (h=%.3g m), "
            "%d segment and %d part entries",
            len(self._units),
            len(flat.seg),
            len(flat.part_seg),
            nx,
            ny,
            h,
            len(self._cell_seg[1]),
            len(self._cell_part[1]),
        )

    def _pruned_segments(self, cell_seg: tuple[NDArray[np.int64], NDArray[np.int64]]) -> Any:
        flat = self._flat
        ai = flat.ainv  # eigenvalues of each A^-1, rounded outwards
        mid = 0.5 * (ai[:, 0] + ai[:, 2])
        rad = np.hypot(0.5 * (ai[:, 0] - ai[:, 2]), ai[:, 1])
        lam_min = np.maximum((mid - rad) * (1.0 - 1e-9) - 1e-12 * mid, 0.0)
        lam_max = (mid + rad) * (1.0 + 1e-9)
        return _kernels.prune_grid_lists(
            cell_seg[0],
            cell_seg[1],
            flat.seg,
            flat.seg_unit,
            lam_min,
            lam_max,
            self._gx0,
            self._gy0,
            self._h,
            self._nx,
            self._ny,
        )

    def _run(self, pts: NDArray[np.float64], *, exact: bool):
        self._ensure_grid()
        flat = self._flat
        local = np.ascontiguousarray(pts - flat.origin)
        n = len(local)
        d2 = np.empty(n)
        vec = np.empty((n, 2))
        unit = np.empty(n, dtype=np.int64)
        comp = np.empty(n, dtype=np.int64)
        cutoff = math.log(1.0 / self._tolerance) if self._tolerance > 0 else math.inf
        fallback = exact or self._nx == 0
        if n:
            _kernels.evaluate(
                local,
                flat.seg,
                flat.seg_unit,
                flat.ainv,
                flat.part_seg,
                flat.part_unit,
                flat.part_bbox,
                flat.ell,
                flat.ell_unit,
                self._gx0,
                self._gy0,
                self._h,
                self._nx,
                self._ny,
                self._cell_seg[0],
                self._cell_seg[1],
                self._cell_part[0],
                self._cell_part[1],
                self._cell_ell[0],
                self._cell_ell[1],
                cutoff,
                fallback,
                d2,
                vec,
                unit,
                comp,
            )
        return d2, vec, unit, comp, local

    # -- public API -----------------------------------------------------------
    def risk(self, xy: ArrayLike) -> Any:
        """Field risk ``R(x) = max_u exp(-d~^2_u(x))`` in (0, 1] at points ``xy`` [m].

        Returns an (N,) array, or a float for a single (2,) point. Values below
        :attr:`tolerance` may be reported as 0.
        """
        pts, single = as_xy(xy, "xy")
        d2 = self._run(pts, exact=False)[0]
        r = np.exp(-d2)
        return float(r[0]) if single else r

    def gradient(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Analytic gradient of the field's risk, ``grad R`` [1/m], at points ``xy`` [m].

        Returns an (N, 2) array, or a (2,) array for a single (2,) point. It is
        the gradient of exactly what :meth:`risk` reports (same units skipped
        below :attr:`tolerance`, where the gradient is 0).

        Notes
        -----
        ``R = max_u exp(-d~^2_u)``, so wherever one unit (and one part of it)
        attains the maximum, ``grad R = -R grad d~^2_u`` with
        ``grad d~^2 = 2 J^T A^-1 xbar`` and ``J`` the Jacobian of the repulsion
        vector: ``I`` for a point (or a segment's clamped end), ``I - d d^T / |d|^2``
        along a segment's interior (the paper's Euclidean foot point), and
        ``(1 - 1/k) I + u (grad k)^T / k^2`` for an ellipse. The risk is
        constant (1) inside polygons and ellipses, where the gradient is 0, and
        the gradient is continuous across their boundaries and across line
        units (``xbar`` vanishes there).

        Where the risk is not differentiable the result is the gradient of one
        branch, chosen as :meth:`nearest_unit` chooses: at ties between units
        (equal ``d~^2``, e.g. midway between two buildings) the lowest unit
        index; at ties between parts of one unit (a polyline's vertices on the
        reflex side, a polygon's medial axis) the first part in the unit's
        order; on the switch lines of an anisotropic segment's clamp
        (``t = 0`` or ``1`` exactly) the interior branch. Such points have
        measure zero; an optimiser that steps across them sees a kink, not a
        jump, since ``R`` itself is continuous.

        Examples
        --------
        >>> import math, shapely
        >>> from skyroute import RiskField, Unit
        >>> field = RiskField([Unit(shapely.Point(0.0, 0.0), 1.0)])
        >>> g = field.gradient([-1.0, 0.0])      # -R * 2 A^-1 xbar = (2/e, 0)
        >>> bool(abs(g[0] - 2 / math.e) < 1e-12 and g[1] == 0.0)
        True
        """
        return self.risk_and_gradient(xy)[1]

    def risk_and_gradient(self, xy: ArrayLike) -> tuple[Any, NDArray[np.float64]]:
        """``(risk(xy), gradient(xy))`` from one evaluation (see :meth:`gradient`)."""
        pts, single = as_xy(xy, "xy")
        d2, _, unit, comp, local = self._run(pts, exact=False)
        r = np.exp(-d2)
        g = np.zeros((len(pts), 2))
        if len(pts):
            flat = self._flat
            _kernels.gradient(local, comp, unit, flat.seg, flat.ainv, flat.ell, g)
            g *= -r[:, None]
        if single:
            return float(r[0]), g[0]
        return r, g

    def mahalanobis_sq(self, xy: ArrayLike) -> Any:
        """Minimum over units of the squared Mahalanobis distance ``d~^2`` (exact)."""
        pts, single = as_xy(xy, "xy")
        d2 = self._run(pts, exact=True)[0]
        return float(d2[0]) if single else d2

    def repulsion(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Repulsion vector [m] of the unit attaining the minimum ``d~^2``: (N, 2) or (2,)."""
        pts, single = as_xy(xy, "xy")
        vec = self._run(pts, exact=True)[1]
        return vec[0] if single else vec

    def nearest_unit(self, xy: ArrayLike) -> Any:
        """Index of the unit attaining the minimum ``d~^2`` (lowest index on ties)."""
        pts, single = as_xy(xy, "xy")
        unit = self._run(pts, exact=True)[2]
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
    def length_scale_m(self) -> float:
        """Smallest ``sqrt(lambda_min(A))`` over the units [m].

        Within this distance of a unit's geometry its risk is at least ``1/e``
        (``d~^2 <= |xbar|^2 / lambda_min(A)``), so no risk feature is narrower
        along any line; samplers and integrators use it to choose their first step.
        """
        return self._length_scale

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

    def extended(self, units: Sequence[Unit]) -> RiskField:
        """This field's units followed by ``units``: same extent, tolerance, metadata and origin.

        Equal to ``RiskField(field.units + units, origin=field.flat.origin, ...)``, but only
        the new units are flattened (the live airspace adds zones to a city this way).
        """
        extra = tuple(units)
        for i, u in enumerate(extra):
            if not isinstance(u, Unit):
                raise InvalidInputError(f"units[{i}] must be a skyroute Unit, got {type(u).__name__}")
        origin = self._flat.origin
        if not extra:
            return RiskField(
                self._units,
                extent=self._extent,
                tolerance=self._tolerance,
                metadata=self._metadata,
                origin=(float(origin[0]), float(origin[1])),
                _flat=self._flat,
                _unit_bounds=self._unit_bounds,
                _radii=self._radii,
            )
        # only the new units are flattened, boxed and sized (each unit's values do not depend
        # on the others, so these equal a fresh field's)
        flat = concat_flat(self._flat, flatten(extra, origin))
        bounds = np.vstack([self._unit_bounds, np.array([u.geometry.bounds for u in extra])])
        radii = np.concatenate([self._radii, _influence_radii(extra, self._tolerance)])
        return RiskField(
            self._units + extra,
            extent=self._extent,
            tolerance=self._tolerance,
            metadata=self._metadata,
            origin=(float(origin[0]), float(origin[1])),
            _flat=flat,
            _unit_bounds=bounds,
            _radii=radii,
        )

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
            origin=None if self._origin is None else (float(self._origin[0]), float(self._origin[1])),
        )

    @property
    def flat(self) -> FlatField:
        """Struct-of-arrays view used by the compiled kernels (coordinates minus ``flat.origin``)."""
        return self._flat

    def __repr__(self) -> str:
        kinds = ", ".join(f"{k}={v}" for k, v in sorted(self.kind_counts().items()))
        return f"RiskField({len(self)} units: {kinds}; bounds={tuple(round(v, 2) for v in self._bounds)})"


def _influence_radii(units: Sequence[Unit], tolerance: float) -> NDArray[np.float64]:
    """:func:`~skyroute.field.unit.influence_radius` of every unit, in one batched eigen solve."""
    if tolerance <= 0 or tolerance >= 1:
        return np.array([influence_radius(u.repulsion, tolerance) for u in units], dtype=np.float64)
    a = np.array([u.repulsion for u in units], dtype=np.float64).reshape(-1, 2, 2)
    lam_max = np.linalg.eigvalsh(a)[:, -1]
    return np.sqrt(lam_max * math.log(1.0 / tolerance))
