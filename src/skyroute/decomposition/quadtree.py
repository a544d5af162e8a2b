"""Risk-aware multi-scale cell decomposition (paper Section III-A, Algorithms 1-2).

The airspace is cut into a quadtree whose leaves carry a *zone*: 0 for cells
that may contain an obstacle (impassable), then 1 (most dangerous) to
``len(zones) + 1`` (safest), from an upper bound of the field's risk over the
cell. Leaves are stored as a struct of arrays in Morton (Z) order.

The public entry points live here: :func:`decompose` (Algorithm 1) and :func:`grid` (the
fixed-grid ablation) check their options and run the build. The result,
:class:`~skyroute.decomposition.tree.Decomposition`, is in :mod:`skyroute.decomposition.tree`,
the build itself in :mod:`skyroute.decomposition.builder` and the memory budget in
:mod:`skyroute.decomposition.budget`; every name this module exported before that split is
still importable from here.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from skyroute._errors import InvalidInputError
from skyroute.decomposition.budget import (
    BYTES_PER_LEAF,
    BYTES_PER_LEAF_IMPLICIT,
    DEFAULT_MAX_MEMORY_BYTES,
    IMPLICIT_GRAPH_MIN_LEAVES,
    _check_budget,
    _check_memory,
    _grid_cells,
    bytes_for_leaves,  # noqa: F401  (importable from here, as before the split)
    estimate_leaves,
    leaves_within,
)
from skyroute.decomposition.builder import (
    Bound,
    _Builder,
    _Level,  # noqa: F401  (decomposition.update imports it from here)
)
from skyroute.decomposition.tree import Decomposition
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

DEFAULT_ZONES = (0.8, 0.6, 0.4, 0.2)
"""Default zone boundaries (risk levels, descending), as in NOTES.md."""
DEFAULT_SPLIT_RISK = 0.01
"""Default cost resolution of :func:`decompose`: safest-zone cells split until their risk bound
is at most this (measured in ``benchmarks/cost_resolution.py``; docs/design.md)."""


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
        field,
        extent=extent,
        zones=zones,
        min_cell_m=min_cell_m,
        max_cell_m=max_cell_m,
        bound=bound,
        uniform=uniform,
        split_risk=split_risk,
    )
    max_leaves = None if max_memory_bytes is None else max(1, leaves_within(max_memory_bytes))
    ix, iy, level, zone, risk_m = b.build(threads=threads, progress=progress, max_leaves=max_leaves)
    dec = b.decomposition(ix, iy, level, zone, risk_m, build_s=time.perf_counter() - t0, presorted=True)
    log.info(
        "decomposition (%s, %s bound): %d leaves, depth %d, %.3f s",
        dec.kind,
        bound,
        len(dec),
        dec.depth,
        dec.build_s,
    )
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
    _check_memory(
        estimate_leaves(field, extent=ext, min_cell_m=float(min_cell_m), stop_risk=stop_risk),
        max_memory_bytes=budget,
        min_cell_m=float(min_cell_m),
        width_m=max(ext[2] - ext[0], ext[3] - ext[1]),
        how="at least",
    )
    return _build(
        field,
        extent=ext,
        zones=z,
        min_cell_m=float(min_cell_m),
        max_cell_m=float(max_cell_m),
        bound=b,
        uniform=False,
        progress=progress,
        split_risk=sr,
        threads=_check_threads(threads),
        max_memory_bytes=budget,
    )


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
    _check_memory(
        float(_grid_cells(ext, cell_m)),
        max_memory_bytes=budget,
        min_cell_m=float(cell_m),
        width_m=width,
        how="",
    )
    return _build(
        field,
        extent=ext,
        zones=z,
        min_cell_m=float(cell_m),
        max_cell_m=math.inf,
        bound=b,
        uniform=True,
        progress=progress,
        threads=_check_threads(threads),
        max_memory_bytes=budget,
    )
