"""Risk-aware multi-scale cell decomposition (paper Section III-A, Algorithms 1-2).

The airspace is cut into a quadtree whose leaves carry a *zone*: 0 for cells
that may contain an obstacle (impassable), then 1 (most dangerous) to
``len(zones) + 1`` (safest), from an upper bound of the field's risk over the
cell. Leaves are stored as a struct of arrays in Morton (Z) order.
"""

from __future__ import annotations

import io
import json
import logging
import math
import time
import zipfile
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numba
import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError, ResourceLimitError
from skyroute.common.atomic import atomic_write_bytes
from skyroute.decomposition._kernels import classify_level
from skyroute.decomposition.morton import MAX_DEPTH, morton_encode
from skyroute.field.risk_field import RiskField

__all__ = [
    "BYTES_PER_LEAF",
    "DEFAULT_MAX_MEMORY_BYTES",
    "DEFAULT_SPLIT_RISK",
    "DEFAULT_ZONES",
    "Decomposition",
    "decompose",
    "estimate_leaves",
    "grid",
]

log = logging.getLogger(__name__)

BYTES_PER_LEAF = 600
"""Peak memory [bytes] per leaf of a decomposition plus the planner's graph over it
(measured: about 360 for :func:`decompose`, 460-560 with a Planner, Helsinki at 0.25-2 m cells)."""

DEFAULT_MAX_MEMORY_BYTES = 4 * 2**30
"""Default memory budget of :func:`decompose` and :func:`grid` (4 GiB, about 7 million leaves)."""

DEFAULT_ZONES = (0.8, 0.6, 0.4, 0.2)
"""Default zone boundaries (risk levels, descending), as in NOTES.md."""
DEFAULT_SPLIT_RISK = 0.01
"""Default cost resolution of :func:`decompose`: safest-zone cells split until their risk bound
is at most this (measured in ``benchmarks/cost_resolution.py``; docs/design.md)."""

Bound = Literal["exact", "paper"]

FORMAT_NAME = "skyroute-decomposition"
FORMAT_VERSION = 1
_ARRAYS = ("ix", "iy", "level", "zones")
_PARALLEL_PAIRS = 2048
"""Levels with fewer (cell, unit) pairs than this are classified on the calling thread."""
# what zipfile raises on a damaged member: bad CRC, broken deflate stream, cut-off data,
# flag bits or a compression method it does not support (encrypted, patched data, ...)
_ZIP_ERRORS = (zipfile.BadZipFile, OSError, EOFError, zlib.error, NotImplementedError, RuntimeError)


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
    out = np.empty((len(field), 3))
    for i, u in enumerate(field.units):
        vals, vecs = np.linalg.eigh(u.repulsion)
        w = (vecs * (1.0 / np.sqrt(vals))) @ vecs.T
        out[i] = (w[0, 0], 0.5 * (w[0, 1] + w[1, 0]), w[1, 1])
    return out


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
    ix: NDArray[np.int64]  # lower-left corner of each leaf, in finest units
    iy: NDArray[np.int64]
    level: NDArray[np.int64]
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
        for name in _ARRAYS:
            arr = np.ascontiguousarray(getattr(self, name))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        unit = self.unit_m
        span = (1 << (self.depth - self.level)).astype(np.int64)
        sizes = span * unit
        cx = self.origin[0] + (self.ix + 0.5 * span) * unit
        cy = self.origin[1] + (self.iy + 0.5 * span) * unit
        centers = np.column_stack([cx, cy])
        upper = np.ones(len(self.zones))
        b = np.asarray(self.zone_bounds)
        z = self.zones.astype(np.int64)
        m = z >= 2
        upper[m] = b[z[m] - 2]
        # without stored bounds, the zone tops are the bounds
        risk_m = -np.log(upper) if self.risk_m is None else np.array(self.risk_m, dtype=np.float64)
        risk_m[z == 0] = 0.0
        max_risk = np.exp(-risk_m)
        codes = morton_encode(self.ix, self.iy)
        for name, arr in (
            ("span", span),
            ("sizes", sizes),
            ("centers", centers),
            ("upper_risk", upper),
            ("risk_m", risk_m),
            ("max_risk", max_risk),
            ("_codes", codes),
        ):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    # declared for type checkers; set in __post_init__
    span: NDArray[np.int64] = field(init=False, repr=False)
    sizes: NDArray[np.float64] = field(init=False, repr=False)
    centers: NDArray[np.float64] = field(init=False, repr=False)
    upper_risk: NDArray[np.float64] = field(init=False, repr=False)
    max_risk: NDArray[np.float64] = field(init=False, repr=False)
    _codes: NDArray[np.int64] = field(init=False, repr=False)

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

    # -- persistence -----------------------------------------------------------
    def save(self, path: str | Path, *, attachments: dict[str, str] | None = None) -> None:
        """Save to ``path`` in the documented ``.npz`` format (see docs/formats.md).

        The file is a zip of ``.npy`` arrays (``ix``, ``iy``, ``level``, ``zones``)
        and ``header.json`` (format name and version, root square, extent, zone
        bounds, bound, metadata); ``attachments`` are extra UTF-8 text members
        (for example the map's RGeoJSON). No pickle: loading never runs code.
        """
        header = {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "origin": list(self.origin),
            "root_size": self.root_size,
            "depth": self.depth,
            "extent": list(self.extent),
            "zone_bounds": list(self.zone_bounds),
            "bound": self.bound,
            "kind": self.kind,
            "build_s": self.build_s,
            "min_cell_m": self.min_cell_m,
            "max_cell_m": None if math.isinf(self.max_cell_m) else self.max_cell_m,
            "split_risk": self.split_risk,
            "n_leaves": len(self),
            "metadata": self.metadata,
            "attachments": sorted(attachments or {}),
        }
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("header.json", json.dumps(header, indent=1, allow_nan=False))
            for name in (*_ARRAYS, "risk_m"):
                b = io.BytesIO()
                np.save(b, np.asarray(getattr(self, name)), allow_pickle=False)
                zf.writestr(f"{name}.npy", b.getvalue())
            for name, text in (attachments or {}).items():
                zf.writestr(f"attachments/{name}", text)
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path: str | Path) -> Decomposition:
        """Load a file written by :meth:`save`, validating everything it reads.

        Raises
        ------
        InvalidInputError
            If the file is missing, not a skyroute decomposition, of an unknown
            version, or corrupted (the message names the file and the problem).
        """
        return load_with_attachments(path)[0]


def load_with_attachments(path: str | Path) -> tuple[Decomposition, dict[str, str]]:
    """Load a saved decomposition and its text attachments (see :meth:`Decomposition.save`)."""
    p = Path(path)
    where = f"{p}"
    try:
        zf = zipfile.ZipFile(p)
    except FileNotFoundError as exc:
        raise InvalidInputError(f"{where}: no such file") from exc
    except (ValueError, *_ZIP_ERRORS) as exc:
        raise InvalidInputError(f"{where}: not a skyroute decomposition file ({exc})") from exc
    with zf:
        try:
            header = json.loads(zf.read("header.json").decode("utf-8"))
        except KeyError as exc:
            raise InvalidInputError(f"{where}: not a skyroute decomposition file (no header.json)") from exc
        except (ValueError, UnicodeDecodeError, *_ZIP_ERRORS) as exc:
            raise InvalidInputError(f"{where}: corrupted header ({exc})") from exc
        if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
            raise InvalidInputError(
                f"{where}: not a skyroute decomposition file (format is not {FORMAT_NAME!r})"
            )
        if header.get("version") != FORMAT_VERSION:
            raise InvalidInputError(
                f"{where}: unsupported format version {header.get('version')!r} "
                f"(this skyroute reads {FORMAT_VERSION})"
            )
        arrays: dict[str, NDArray[Any]] = {}
        for name in _ARRAYS:
            try:
                arrays[name] = np.load(io.BytesIO(zf.read(f"{name}.npy")), allow_pickle=False)
            except KeyError as exc:
                raise InvalidInputError(f"{where}: corrupted file, array {name!r} is missing") from exc
            except (ValueError, *_ZIP_ERRORS) as exc:
                raise InvalidInputError(f"{where}: corrupted array {name!r} ({exc})") from exc
        if "risk_m.npy" in zf.namelist():  # optional: files without it get the zone tops
            try:
                arrays["risk_m"] = np.load(io.BytesIO(zf.read("risk_m.npy")), allow_pickle=False)
            except (ValueError, *_ZIP_ERRORS) as exc:
                raise InvalidInputError(f"{where}: corrupted array 'risk_m' ({exc})") from exc
        attachments: dict[str, str] = {}
        names = header.get("attachments", [])
        if not isinstance(names, list):
            raise InvalidInputError(f"{where}: corrupted header (attachments is not a list: {names!r})")
        for name in names:
            try:
                attachments[str(name)] = zf.read(f"attachments/{name}").decode("utf-8")
            except (KeyError, UnicodeDecodeError, *_ZIP_ERRORS) as exc:
                raise InvalidInputError(f"{where}: corrupted attachment {name!r} ({exc})") from exc
    try:
        dec = _from_parts(header, arrays)
    except (KeyError, TypeError, ValueError) as exc:
        raise InvalidInputError(f"{where}: corrupted decomposition ({exc})") from exc
    return dec, attachments


def _from_parts(header: dict[str, Any], arrays: dict[str, NDArray[Any]]) -> Decomposition:
    depth = int(header["depth"])
    if not 0 <= depth <= MAX_DEPTH:
        raise ValueError(f"depth {depth} out of range")
    n = len(arrays["zones"])
    if n != int(header["n_leaves"]):
        raise ValueError(f"header says {header['n_leaves']} leaves, arrays hold {n}")
    for name in _ARRAYS:
        a = arrays[name]
        if a.shape != (n,) or a.dtype.kind not in "iu":
            raise ValueError(f"array {name!r} has shape {a.shape} and dtype {a.dtype}")
    zb = _validate_zones(header["zone_bounds"])
    level = arrays["level"].astype(np.int64)
    zones = arrays["zones"].astype(np.int8)
    ix = arrays["ix"].astype(np.int64)
    iy = arrays["iy"].astype(np.int64)
    if n and (level.min() < 0 or level.max() > depth):
        raise ValueError("leaf levels out of range")
    if n and (zones.min() < 0 or zones.max() > len(zb) + 1):
        raise ValueError("zones out of range")
    span = np.int64(1) << (depth - level)
    side = np.int64(1) << depth
    # compared as ix > side - span: ix + span could overflow int64 for a corrupted ix
    if n and ((ix < 0).any() or (iy < 0).any() or (ix > side - span).any() or (iy > side - span).any()):
        raise ValueError("leaves outside the root square")
    if n and ((ix % span).any() or (iy % span).any()):
        raise ValueError("leaves not aligned to the quadtree")
    codes = morton_encode(ix, iy)
    if n > 1 and (np.diff(codes) <= 0).any():
        raise ValueError("leaves not in Morton order")
    if n > 1 and (codes[:-1] + span[:-1] ** 2 > codes[1:]).any():
        raise ValueError("leaves overlap")
    origin = tuple(float(v) for v in header["origin"])
    extent = tuple(float(v) for v in header["extent"])
    root = float(header["root_size"])
    if len(origin) != 2 or len(extent) != 4 or not (root > 0 and math.isfinite(root)):
        raise ValueError("bad root square or extent")
    max_cell = header.get("max_cell_m")
    risk_m = arrays.get("risk_m")
    if risk_m is not None:
        if risk_m.shape != (n,) or risk_m.dtype.kind != "f":
            raise ValueError(f"array 'risk_m' has shape {risk_m.shape} and dtype {risk_m.dtype}")
        if np.isnan(risk_m).any() or (risk_m < 0).any():
            raise ValueError("array 'risk_m' holds NaN or negative values")
        upper = np.ones(n)
        z = zones.astype(np.int64)
        upper[z >= 2] = np.asarray(zb)[z[z >= 2] - 2]
        if (np.exp(-risk_m) > upper * (1 + 1e-9)).any():
            raise ValueError("array 'risk_m' disagrees with the zones")
    return Decomposition(
        risk_m=risk_m,
        origin=origin,  # type: ignore[arg-type]
        root_size=root,
        depth=depth,
        ix=ix,
        iy=iy,
        level=level,
        zones=zones,
        extent=extent,  # type: ignore[arg-type]
        zone_bounds=zb,
        bound=_validate_bound(str(header["bound"])),
        kind=str(header.get("kind", "quadtree")),
        build_s=float(header.get("build_s", 0.0)),
        min_cell_m=float(header.get("min_cell_m", 0.0)),
        max_cell_m=math.inf if max_cell is None else float(max_cell),
        split_risk=_validate_split_risk(header.get("split_risk"), zb),
        metadata=dict(header.get("metadata") or {}),
    )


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
    """The per-cell build routine of Algorithm 1, one quadtree level at a time.

    A full build runs :meth:`step` from :meth:`root` until no cell splits; the live
    airspace (:mod:`skyroute.decomposition.update`) runs the same steps on the cells
    a change can reach, so that its result is identical to a full build.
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
        """Decide every cell of ``level`` (leaf or split) and make the children of the split ones."""
        k = level.k
        ix, iy, pair_off, pair_unit = level.ix, level.iy, level.pair_off, level.pair_unit
        span = 1 << (self.depth - k)
        n = span * self.unit
        cell_zone, _, pair_m = self.classify(level)
        counts = np.diff(pair_off)
        parent_of_pair = np.repeat(np.arange(len(ix)), counts)
        has_pairs = counts > 0
        starts_nonempty = pair_off[:-1][has_pairs]
        cell_m = level.floor_m.copy()
        floor_m = level.floor_m.copy()
        if len(starts_nonempty):
            cell_m[has_pairs] = np.minimum(
                cell_m[has_pairs], np.minimum.reduceat(np.maximum(pair_m, 0.0), starts_nonempty)
            )
        if k == self.depth:
            leaf = np.ones(len(ix), dtype=bool)
        elif self.uniform or n > self.max_cell_m:
            leaf = np.zeros(len(ix), dtype=bool)
        else:
            leaf = (cell_zone == self.safest) & (cell_m >= self.m_split)
        split = ~leaf
        if not split.any():
            return _Step(leaf, cell_zone, cell_m, _Level.concat([], k + 1), np.empty(0, dtype=np.int64))
        # children inherit the units whose bound is below m_split (pair_m is -1 in zone 0)
        keep_pair = (pair_m < self.m_split) & split[parent_of_pair]
        if len(starts_nonempty):  # pairs dropped here raise the floor of the children
            dropped_m = np.where(pair_m >= self.m_split, pair_m, np.inf)
            floor_m[has_pairs] = np.minimum(
                floor_m[has_pairs], np.minimum.reduceat(dropped_m, starts_nonempty)
            )
        child_floor = np.repeat(floor_m[split], 4)
        kept_units = pair_unit[keep_pair]
        kept_counts = np.bincount(parent_of_pair[keep_pair], minlength=len(ix))[split]
        starts = np.concatenate([[0], np.cumsum(kept_counts)[:-1]]).astype(np.int64)
        child_counts = np.repeat(kept_counts, 4)
        child_starts = np.repeat(starts, 4)
        total = int(child_counts.sum())
        within = np.arange(total) - np.repeat(np.cumsum(child_counts) - child_counts, child_counts)
        child_units = kept_units[np.repeat(child_starts, child_counts) + within]
        child_off = np.concatenate([[0], np.cumsum(child_counts)]).astype(np.int64)
        half = span // 2
        px, py = ix[split], iy[split]
        cix = np.stack([px, px + half, px, px + half], axis=1).ravel()
        ciy = np.stack([py, py, py + half, py + half], axis=1).ravel()
        parent = np.repeat(np.flatnonzero(split), 4)
        children = _Level(k + 1, cix, ciy, child_off, child_units, child_floor)
        if self.uniform and len(cix):
            keep = (cix < self.nx_lim) & (ciy < self.ny_lim)
            if not keep.all():
                children = children.select(keep)
                parent = parent[keep]
        return _Step(leaf, cell_zone, cell_m, children, parent)

    def decomposition(
        self,
        ix: NDArray[np.int64],
        iy: NDArray[np.int64],
        level: NDArray[np.int64],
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
) -> Decomposition:
    t0 = time.perf_counter()
    b = _Builder(
        field, extent=extent, zones=zones, min_cell_m=min_cell_m, max_cell_m=max_cell_m,
        bound=bound, uniform=uniform, split_risk=split_risk,
    )  # fmt: skip
    level = b.root_level()
    out_ix: list[NDArray[np.int64]] = []
    out_iy: list[NDArray[np.int64]] = []
    out_level: list[NDArray[np.int64]] = []
    out_zone: list[NDArray[np.int8]] = []
    out_m: list[NDArray[np.float64]] = []
    while len(level):
        st = b.step(level)
        leaf = st.leaf
        out_ix.append(level.ix[leaf])
        out_iy.append(level.iy[leaf])
        out_level.append(np.full(int(leaf.sum()), level.k, dtype=np.int64))
        out_zone.append(st.zone[leaf])
        out_m.append(st.cell_m[leaf])
        if progress is not None:
            progress(level.k + 1, b.depth + 1)
        level = st.children
    dec = b.decomposition(
        np.concatenate(out_ix), np.concatenate(out_iy), np.concatenate(out_level),
        np.concatenate(out_zone), np.concatenate(out_m), build_s=time.perf_counter() - t0,
    )  # fmt: skip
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
        Called as ``progress(levels_done, levels_total)``.

    Returns
    -------
    Decomposition

    Raises
    ------
    InvalidInputError
        On a bad extent, zone list, cell size, bound or split risk.

    Notes
    -----
    Paper Section III-A: a cell of side ``n <= max_cell_m`` becomes a leaf when
    ``n <= min_cell_m`` or it is in the safest zone (and, with ``split_risk``, its bound is at
    most ``split_risk``); otherwise it splits in four, and units whose bound over it is below
    the stopping level are dropped from its subtree (their bound is carried down as a floor
    of ``max_risk``). Zones and zone 0 do not depend on ``split_risk``: its tree refines
    Algorithm 1's. docs/design.md "The route objective" gives the measurement behind the
    default.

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
    _check_memory(estimate_leaves(field, extent=ext, min_cell_m=float(min_cell_m)),
                  max_memory_bytes=_check_budget(max_memory_bytes), min_cell_m=float(min_cell_m),
                  width_m=max(ext[2] - ext[0], ext[3] - ext[1]), how="at least")  # fmt: skip
    return _build(
        field, extent=ext, zones=z, min_cell_m=float(min_cell_m), max_cell_m=float(max_cell_m),
        bound=b, uniform=False, progress=progress, split_risk=sr,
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
    _check_memory(float(_grid_cells(ext, cell_m)), max_memory_bytes=_check_budget(max_memory_bytes),
                  min_cell_m=float(cell_m), width_m=width, how="")  # fmt: skip
    return _build(
        field, extent=ext, zones=z, min_cell_m=float(cell_m), max_cell_m=math.inf,
        bound=b, uniform=True, progress=progress,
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
    need = leaves * BYTES_PER_LEAF
    if need > max_memory_bytes:
        raise ResourceLimitError(
            f"the decomposition would need {how} {leaves:.3g} leaves (about {_gib(need)} with the "
            f"planner's graph) for min_cell_m={min_cell_m:g} m over an extent {width_m:.6g} m wide, "
            f"more than the {_gib(max_memory_bytes)} allowed: raise the smallest cell (CLI --min-cell), "
            "clip a smaller area (--radius), or allow more memory (max_memory_bytes, CLI --max-memory)",
            needed_bytes=int(need),
            limit_bytes=int(max_memory_bytes),
        )


def estimate_leaves(field: RiskField, *, extent: tuple[float, float, float, float], min_cell_m: float) -> int:
    """A lower bound on the leaves :func:`decompose` makes, computed before decomposing.

    Every cell that meets an obstacle's boundary is split down to the finest
    level, and a curve of length ``P`` meets at least ``P / (sqrt(2) u)`` cells
    of side ``u``, the finest cell side for ``min_cell_m``.
    """
    xmin, ymin, xmax, ymax = extent
    width = max(xmax - xmin, ymax - ymin)
    depth = max(0, math.ceil(math.log2(width / min_cell_m) - 1e-12))
    unit = width / (1 << min(depth, 62))
    geoms = np.array([u.geometry for u in field.units], dtype=object)
    box = shapely.box(xmin, ymin, xmax, ymax)
    perimeter = float(shapely.length(shapely.intersection(shapely.boundary(geoms), box)).sum())
    return int(perimeter / (math.sqrt(2.0) * unit))
