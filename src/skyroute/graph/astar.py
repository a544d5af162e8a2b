"""Risk-scaled A* and Dijkstra over a CSR leaf graph (paper Section III-B.2).

Edge weights come from :mod:`skyroute.graph.cost`. A* uses the Euclidean
heuristic scaled by the smallest ``s``, which is consistent, so its path cost
equals Dijkstra's.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from skyroute.graph._astar_kernel import astar_kernel

__all__ = ["astar"]


def astar(
    indptr: NDArray[np.int64],
    indices: NDArray[np.integer],
    weights: NDArray[np.float64],
    centers: NDArray[np.float64],
    start: int,
    goal: int,
    *,
    h_scale: float = 1.0,
) -> tuple[NDArray[np.int64], float, int]:
    """A* from leaf ``start`` to leaf ``goal`` over CSR arrays.

    ``h_scale`` times the Euclidean distance between centres must not exceed
    the cost of any path (true when every edge weight is at least ``h_scale``
    times its centre distance). A queued node's priority is lowered whenever a
    cheaper path to it is found (lazy deletion), so the returned cost equals
    Dijkstra's. Returns ``(path, cost, expanded)``; an empty path when the goal
    is unreachable.
    """
    n = len(indptr) - 1
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    expanded = astar_kernel(indptr, indices, weights, centers, start, goal, h_scale, g, parent)
    if not np.isfinite(g[goal]):
        return np.empty(0, dtype=np.int64), math.inf, int(expanded)
    path = [goal]
    while path[-1] != start:
        path.append(int(parent[path[-1]]))
    return np.array(path[::-1], dtype=np.int64), float(g[goal]), int(expanded)
