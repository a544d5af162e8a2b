"""Risk-scaled A* over a CSR leaf graph (paper Section III-B.2).

Edge weights come from :mod:`skyroute.graph.cost`: either an explicit array
aligned with the CSR indices, or (the planner's default, no memory per edge) the
per-leaf risk scale, from which the kernel computes ``s(q_b) * |c_a - c_b|`` bit
for bit as :func:`~skyroute.graph.cost.edge_weights` would. A* uses the
Euclidean heuristic scaled by the smallest ``s``, which is consistent, so its
path cost equals Dijkstra's. A :class:`SearchWorkspace` is reused between
queries, so a query costs what it expands, not the size of the graph.
"""

from __future__ import annotations

import math
import threading

import numpy as np
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.graph._astar_kernel import astar_kernel

__all__ = ["SearchWorkspace", "astar"]

_NO_WEIGHTS = np.empty(0, dtype=np.float64)


class SearchWorkspace:
    """Per-node scratch arrays of one search at a time (16 bytes per leaf), reused across queries.

    Entries are valid only where ``seen`` equals the current stamp, so starting a
    query does not touch the arrays. Not shared between threads: a planner keeps a
    pool (:meth:`acquire` / :meth:`release`).
    """

    def __init__(self, n_nodes: int) -> None:
        self.g = np.empty(n_nodes, dtype=np.float64)
        self.parent = np.empty(n_nodes, dtype=np.int32)
        self.seen = np.zeros(n_nodes, dtype=np.int32)
        self._stamp = 0

    def next_stamp(self) -> np.int32:
        if self._stamp >= 2**31 - 2:
            self.seen[:] = 0
            self._stamp = 0
        self._stamp += 1
        return np.int32(self._stamp)


class WorkspacePool:
    """Thread-safe pool of :class:`SearchWorkspace` for one graph (one per concurrent search)."""

    def __init__(self, n_nodes: int) -> None:
        self._n = n_nodes
        self._free: list[SearchWorkspace] = []
        self._lock = threading.Lock()

    def acquire(self) -> SearchWorkspace:
        with self._lock:
            if self._free:
                return self._free.pop()
        return SearchWorkspace(self._n)

    def release(self, ws: SearchWorkspace) -> None:
        with self._lock:
            self._free.append(ws)


def astar(
    indptr: NDArray[np.int64],
    indices: NDArray[np.integer],
    weights: NDArray[np.float64] | None,
    centers: NDArray[np.float64],
    start: int,
    goal: int,
    *,
    h_scale: float = 1.0,
    scale: NDArray[np.float64] | None = None,
    workspace: SearchWorkspace | None = None,
) -> tuple[NDArray[np.int64], float, int]:
    """A* from leaf ``start`` to leaf ``goal`` over CSR arrays.

    ``weights`` are the edge weights aligned with ``indices``; with ``weights=None``
    the weight of edge ``a -> b`` is ``scale[b] * |centers[a] - centers[b]|``,
    computed during the search. ``h_scale`` times the Euclidean distance between
    centres must not exceed the cost of any path (true when every edge weight is
    at least ``h_scale`` times its centre distance); a larger ``h_scale`` (weighted
    A*) finds a path within that factor of the optimum, faster. A queued node's
    priority is lowered whenever a cheaper path to it is found (lazy deletion),
    so with an admissible ``h_scale`` the returned cost equals Dijkstra's. Returns
    ``(path, cost, expanded)``; an empty path when the goal is unreachable.
    """
    n = len(indptr) - 1
    if weights is None:
        if scale is None:
            raise InvalidInputError("astar needs edge weights or a per-leaf scale")
        w, s = _NO_WEIGHTS, np.asarray(scale, dtype=np.float64)
    else:
        w, s = np.asarray(weights, dtype=np.float64), _NO_WEIGHTS
    ws = workspace if workspace is not None else SearchWorkspace(n)
    path, cost, expanded = astar_kernel(
        indptr, indices, w, s, centers, np.int64(start), np.int64(goal), float(h_scale),
        ws.g, ws.parent, ws.seen, ws.next_stamp(),
    )  # fmt: skip
    if len(path) == 0:
        return path, math.inf, int(expanded)
    return path, float(cost), int(expanded)
