"""The decomposition of an open level: one free cell where nothing blocks (issue 24)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from skyroute.decomposition.quadtree import Decomposition

__all__ = ["one_cell_decomposition"]


def one_cell_decomposition(
    like: Decomposition | None,
    extent: tuple[float, float, float, float],
    *,
    min_cell_m: float,
    zone_bounds: Sequence[float],
    bound: str,
) -> Decomposition:
    """One free leaf over the root square of ``extent``: a level where nothing blocks.

    It has the root square, depth and finest cell of ``like`` (another level's decomposition)
    when given, else of :func:`~skyroute.decomposition.quadtree.decompose` at ``min_cell_m``, so
    its leaf nests with every other level's leaves. Its risk bound is 0 (no unit at all).
    """
    if like is not None:
        origin, root, depth = like.origin, like.root_size, like.depth
    else:
        x0, y0, x1, y1 = extent
        root = max(x1 - x0, y1 - y0)
        depth = max(0, math.ceil(math.log2(root / min_cell_m) - 1e-12))
        origin = (0.5 * (x0 + x1) - 0.5 * root, 0.5 * (y0 + y1) - 0.5 * root)
    zb = tuple(float(b) for b in zone_bounds)
    return Decomposition(
        origin=(float(origin[0]), float(origin[1])),
        root_size=float(root),
        depth=int(depth),
        ix=np.zeros(1, np.int32),
        iy=np.zeros(1, np.int32),
        level=np.zeros(1, np.int8),
        zones=np.full(1, len(zb) + 1, np.int8),
        extent=tuple(float(v) for v in extent),  # type: ignore[arg-type]
        zone_bounds=zb,
        bound=bound,
        min_cell_m=float(min_cell_m),
        risk_m=np.full(1, np.inf),
        metadata={"open": True},
    )
