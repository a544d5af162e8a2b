"""Risk-scaled A* over a CSR leaf graph (paper Section III-B.2).

Edge weights come from :mod:`skyroute.graph.cost`: either an explicit array
aligned with the CSR indices, or (large graphs, no memory per edge) computed by
the kernel during the search from the per-leaf cost scale, bit for bit as
:func:`~skyroute.graph.cost.edge_weights` (``cost="paper"``) or
:func:`~skyroute.graph.cost.objective_edge_weights` (``cost="objective"``)
would store them. A* uses the Euclidean heuristic scaled by the smallest scale,
which is consistent, so its path cost equals Dijkstra's. A
:class:`SearchWorkspace` is reused between queries, so a query costs what it
expands, not the size of the graph. The kernel releases the GIL: threads search
in parallel.
"""

from __future__ import annotations

import math
import threading
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.graph._astar_kernel import (
    MODE_OBJECTIVE,
    MODE_PAPER,
    MODE_STORED,
    astar_kernel,
    bidirectional_kernel,
)
from skyroute.graph.adjacency import ImplicitAdjacency
from skyroute.graph.landmarks import Landmarks

__all__ = ["SearchWorkspace", "WorkspacePool", "astar"]

_EMPTY_F = np.empty(0, dtype=np.float64)
_EMPTY_I8 = np.empty(0, dtype=np.int8)
_EMPTY_I4 = np.empty(0, dtype=np.int32)
_EMPTY_I64 = np.empty(0, dtype=np.int64)
_EMPTY_LM = np.empty((0, 0), dtype=np.uint16)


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
        self._extra: NDArray[np.float64] | None = None

    def g_extra(self) -> NDArray[np.float64]:
        """A second float per node (allocated on first use: the bidirectional search's potentials)."""
        if self._extra is None:
            self._extra = np.empty(len(self.g), dtype=np.float64)
        return self._extra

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
    computed: Literal["paper", "objective"] = "paper",
    level: NDArray[np.integer] | None = None,
    depth: int = 0,
    unit_m: float = 0.0,
    workspace: SearchWorkspace | None = None,
    reopen: bool | None = None,
    implicit: ImplicitAdjacency | None = None,
    landmarks: Landmarks | None = None,
    active_landmarks: int | None = None,
    bidirectional: bool = False,
    reverse_workspace: SearchWorkspace | None = None,
) -> tuple[NDArray[np.int64], float, int]:
    """A* from leaf ``start`` to leaf ``goal`` over CSR arrays.

    ``weights`` are the edge weights aligned with ``indices``. With ``weights=None`` they
    are computed during the search from the per-leaf ``scale``: ``computed="paper"`` gives
    ``scale[b] * |centers[a] - centers[b]|``; ``computed="objective"`` the objective's
    half-edge form, which also needs each leaf's ``level``, the tree ``depth`` and its
    finest cell ``unit_m`` [m]. ``h_scale`` times the Euclidean distance between centres
    must not exceed the cost of any path (true when every edge weight is at least
    ``h_scale`` times its centre distance); a larger ``h_scale`` (weighted A*) finds a
    path within that factor of the optimum, faster. A queued node's priority is lowered
    whenever a cheaper path to it is found (lazy deletion), so with an admissible
    ``h_scale`` the returned cost equals Dijkstra's. ``reopen`` (default True)
    re-expands a node when a cheaper path to it is found later; with ``reopen=False``
    (what the planner uses for weighted searches) an expanded node is closed and
    expanded once: the path cost stays within ``h_scale / (smallest admissible scale)``
    of the optimum, and inflated searches stop expanding nodes many times over.
    With ``implicit`` (an :class:`~skyroute.graph.adjacency.ImplicitAdjacency`) the graph
    is not stored: ``indptr`` and ``indices`` are ignored, neighbours are found during
    the search, and the edge weights must be computed (``weights=None``).
    With ``landmarks`` (:class:`~skyroute.graph.landmarks.Landmarks` of this graph's
    objective cost) the heuristic is also bounded below by the landmark (ALT) bound: still
    admissible, so with ``reopen`` the cost is the optimum, and long queries expand far
    fewer leaves; ``active_landmarks`` (default all) uses only that many landmarks, the
    ones with the largest bound between ``start`` and ``goal``. Landmarks need the
    reopening search (an inflated ``h_scale`` with ``reopen=False`` is refused with them:
    their floored bound is not consistent, so the weighted bound would not hold).
    With ``bidirectional`` (symmetric objective cost only: ``computed="objective"``, or
    ``weights`` that are the objective's) a forward and a reverse search meet in the middle,
    both ordered by the average of the two directions' bounds
    (:func:`~skyroute.graph._astar_kernel.bidirectional_kernel`): the same optimal cost,
    fewer expansions on long queries; the path may differ from the one-way search's where
    several paths cost the same. It needs the optimal search and uses ``reverse_workspace``
    (default: a new one) for the reverse labels.
    Returns ``(path, cost, expanded)``; an empty path when the goal is unreachable.
    """
    n = len(indptr) - 1 if implicit is None else implicit.n_leaves
    lv: NDArray[np.integer] = _EMPTY_I8
    if weights is not None:
        mode, w, s = MODE_STORED, np.asarray(weights, dtype=np.float64), _EMPTY_F
    elif scale is None:
        raise InvalidInputError("astar needs edge weights or a per-leaf scale")
    elif computed == "paper":
        mode, w, s = MODE_PAPER, _EMPTY_F, np.asarray(scale, dtype=np.float64)
    elif computed == "objective":
        if level is None:
            raise InvalidInputError("astar with computed objective weights needs the leaves' level")
        mode, w, s, lv = MODE_OBJECTIVE, _EMPTY_F, np.asarray(scale, dtype=np.float64), level
    else:
        raise InvalidInputError(f"computed must be 'paper' or 'objective', got {computed!r}")
    if implicit is not None:
        if mode == MODE_STORED:
            raise InvalidInputError("astar over an implicit graph computes its weights: give scale=")
        d = implicit.decomposition
        if mode != MODE_OBJECTIVE:
            lv = d.level
        codes = np.ascontiguousarray(d.codes)
        graph = (True, d.ix, d.iy, d.zones, codes, implicit.table, np.int64(implicit.shift2))
    else:
        graph = (False, _EMPTY_I4, _EMPTY_I4, _EMPTY_I8, _EMPTY_I64, _EMPTY_I64, np.int64(0))
    do_reopen = True if reopen is None else bool(reopen)
    if landmarks is not None:
        if not isinstance(landmarks, Landmarks) or landmarks.n_leaves != n:
            raise InvalidInputError(f"landmarks must be the Landmarks of this graph ({n} leaves)")
        if not do_reopen:
            raise InvalidInputError("landmarks need the optimal search (reopen=True)")
        k = landmarks.count if active_landmarks is None else int(active_landmarks)
        cols = (
            np.arange(landmarks.count, dtype=np.int64)
            if k >= landmarks.count
            else landmarks.best(start, goal, k)
        )
        lm = (landmarks.levels, landmarks.step_m, cols)
    else:
        lm = (_EMPTY_LM, _EMPTY_F, _EMPTY_I64)
    ws = workspace if workspace is not None else SearchWorkspace(n)
    if len(ws.g) != n:
        raise InvalidInputError(f"workspace is for {len(ws.g)} nodes, the graph has {n}")
    if bidirectional:
        if not do_reopen:
            raise InvalidInputError("bidirectional search needs the optimal search (reopen=True)")
        if mode == MODE_PAPER:
            raise InvalidInputError(
                "bidirectional search needs a symmetric cost: computed='objective' or the objective's weights"
            )
        wr = reverse_workspace if reverse_workspace is not None else SearchWorkspace(n)
        if wr is ws:
            raise InvalidInputError("reverse_workspace must not be the forward workspace")
        if len(wr.g) != n:
            raise InvalidInputError(f"reverse_workspace is for {len(wr.g)} nodes, the graph has {n}")
    common = (
        indptr, indices, w, mode, s, lv, np.int64(depth), float(unit_m), centers, np.int64(start),
        np.int64(goal), float(h_scale), ws.g, ws.parent, ws.seen, ws.next_stamp(),
    )  # fmt: skip
    if bidirectional:
        path, cost, expanded = bidirectional_kernel(
            *common, wr.g, wr.parent, wr.seen, wr.next_stamp(), wr.g_extra(), *graph, *lm
        )
    else:
        path, cost, expanded = astar_kernel(*common, do_reopen, *graph, *lm)
    if len(path) == 0:
        return path, math.inf, int(expanded)
    return path, float(cost), int(expanded)
