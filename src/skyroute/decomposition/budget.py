"""Memory budget of a decomposition: peak bytes per leaf, and the leaf estimate made before a build.

:func:`~skyroute.decomposition.quadtree.decompose` and :func:`~skyroute.decomposition.quadtree.grid`
refuse (:class:`~skyroute.ResourceLimitError`) a build whose :func:`estimate_leaves` would need
more memory than ``max_memory_bytes`` (:func:`bytes_for_leaves`: the leaves plus the planner's
graph over them), and the build (:mod:`skyroute.decomposition.builder`) stops one that passes the
budget while building (issue 12).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely

from skyroute._errors import InvalidInputError, ResourceLimitError
from skyroute.field.risk_field import RiskField

__all__ = [
    "BYTES_PER_LEAF",
    "BYTES_PER_LEAF_IMPLICIT",
    "DEFAULT_MAX_MEMORY_BYTES",
    "IMPLICIT_GRAPH_MIN_LEAVES",
    "bytes_for_leaves",
    "estimate_leaves",
    "leaves_within",
]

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
