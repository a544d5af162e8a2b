"""Risk-scaled A* and Dijkstra over a CSR leaf graph (paper Section III-B.2).

Edge cost ``d(q_a, q_b) = s(q_b) * |c_a - c_b|`` with the risk scale ``s >= 1``
of the target leaf's zone; the default cost model is ``s = 1 + 2 * upper_risk``
(NOTES.md). A* uses the Euclidean heuristic scaled by the smallest ``s``, which
is consistent, so its path cost equals Dijkstra's.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable

import numpy as np
from numba import njit
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError

__all__ = ["CostModel", "astar", "default_cost", "resolve_cost"]

CostModel = Callable[[NDArray[np.float64]], NDArray[np.float64]]


def default_cost(upper_risk: NDArray[np.float64]) -> NDArray[np.float64]:
    """Risk scale ``s = 1 + 2 * upper_risk`` (1.4 in the safest zone, 3 next to obstacles)."""
    return 1.0 + 2.0 * np.asarray(upper_risk, dtype=np.float64)


def resolve_cost(cost: CostModel | None, upper_risk: NDArray[np.float64]) -> NDArray[np.float64]:
    """Evaluate a cost model once on every leaf's upper risk; validate ``s >= 1``."""
    fn = default_cost if cost is None else cost
    if not callable(fn):
        raise InvalidInputError(f"cost must be a callable of upper risk, got {cost!r}")
    try:
        s = np.asarray(fn(np.asarray(upper_risk, dtype=np.float64)), dtype=np.float64)
    except Exception as exc:
        raise InvalidInputError(f"cost callable failed on the leaves' upper risk: {exc}") from exc
    if s.shape == ():
        s = np.full(len(upper_risk), float(s))
    if s.shape != np.shape(upper_risk):
        raise InvalidInputError(f"cost must return one value per leaf, got shape {s.shape}")
    bad = ~(np.isfinite(s) & (s >= 1.0))  # NaN fails both tests
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InvalidInputError(
            f"cost must return finite values >= 1, got {float(s[i])!r} for leaf {i} "
            f"(upper risk {float(upper_risk[i])!r})"
        )
    return s


@njit(cache=True)
def _astar(indptr, indices, weights, centers, start, goal, h_scale, g, parent):  # type: ignore[no-untyped-def]
    gx = centers[goal, 0]
    gy = centers[goal, 1]
    g[start] = 0.0
    h0 = h_scale * math.hypot(centers[start, 0] - gx, centers[start, 1] - gy)
    heap = [(h0, 0, start)]
    counter = 1
    expanded = 0
    while len(heap) > 0:
        f, _, node = heapq.heappop(heap)
        gn = g[node]
        hn = h_scale * math.hypot(centers[node, 0] - gx, centers[node, 1] - gy)
        if f > gn + hn:  # stale entry: a cheaper one was pushed later
            continue
        expanded += 1
        if node == goal:
            break
        for q in range(indptr[node], indptr[node + 1]):
            nb = indices[q]
            cand = gn + weights[q]
            if cand < g[nb]:
                g[nb] = cand
                parent[nb] = node
                hb = h_scale * math.hypot(centers[nb, 0] - gx, centers[nb, 1] - gy)
                heapq.heappush(heap, (cand + hb, counter, nb))
                counter += 1
    return expanded


def astar(
    indptr: NDArray[np.int64],
    indices: NDArray[np.int64],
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
    expanded = _astar(indptr, indices, weights, centers, start, goal, h_scale, g, parent)
    if not np.isfinite(g[goal]):
        return np.empty(0, dtype=np.int64), math.inf, int(expanded)
    path = [goal]
    while path[-1] != start:
        path.append(int(parent[path[-1]]))
    return np.array(path[::-1], dtype=np.int64), float(g[goal]), int(expanded)
