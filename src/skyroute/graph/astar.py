"""Risk-scaled A* over the leaf graph (paper Section III-B.2): ``astar(graph, source, target, cost=)``.

The search is a function of a :class:`~skyroute.graph.leaf_graph.LeafGraph` (the leaves, their
CSR or implicit edges, optionally stored edge weights) and an
:class:`~skyroute.graph.cost.EdgeCost` (per-leaf scale, edge form, admissible heuristic factor),
in the shape of networkx's ``astar_path(G, source, target, heuristic, weight)`` and OMPL's
planners (problem, objective whose heuristic it owns). Edge weights are the graph's stored ones,
or computed by the kernel during the search from the cost's scale, bit for bit as
:func:`~skyroute.graph.cost.edge_weights` (``form="paper"``) or
:func:`~skyroute.graph.cost.objective_edge_weights` (``form="objective"``) would store them.
With the cost's consistent heuristic the path cost equals Dijkstra's. A :class:`SearchWorkspace`
is reused between queries, so a query costs what it expands, not the size of the graph. The
kernels release the GIL: threads search in parallel.

Plug-in point: a new dimension of search is a new graph or a new cost, not new arguments. A
multi-level graph (issue 24: the leaves of several flight levels plus vertical transition
edges) is a ``LeafGraph`` whose CSR spans the union of the levels' leaves and stores its edge
weights (transitions included); time-dependent obstacles (issue 25) are a cost (or stored
weights) valid for the query's time window. Callers such as the planner keep passing
``(graph, source, target, cost=...)``; only :func:`_kernel_args` here learns a new layout.
"""

from __future__ import annotations

import math
import threading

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
from skyroute.graph.adjacency import Adjacency, ImplicitAdjacency
from skyroute.graph.cost import EdgeCost
from skyroute.graph.landmarks import Landmarks
from skyroute.graph.leaf_graph import LeafGraph

__all__ = ["SearchWorkspace", "WorkspacePool", "astar"]


def _empty(shape: int | tuple[int, int], dtype: type) -> NDArray:
    a = np.empty(shape, dtype=dtype)
    a.setflags(write=False)  # read-only like the graph's arrays: one compiled signature per kernel
    return a


_EMPTY_F = _empty(0, np.float64)
_EMPTY_I8 = _empty(0, np.int8)
_EMPTY_I4 = _empty(0, np.int32)
_EMPTY_I64 = _empty(0, np.int64)
_EMPTY_LM = _empty((0, 0), np.uint16)


class SearchWorkspace:
    """Per-node scratch arrays of one search at a time (16 bytes per leaf), reused across queries.

    Entries are valid only where ``seen`` equals the current stamp, so starting a
    query does not touch the arrays. Not shared between threads: a planner keeps a
    pool (:meth:`WorkspacePool.acquire` / :meth:`WorkspacePool.release`). A bidirectional
    search also uses the workspace's :meth:`reverse` half (allocated on first use).
    """

    def __init__(self, n_nodes: int) -> None:
        self.g = np.empty(n_nodes, dtype=np.float64)
        self.parent = np.empty(n_nodes, dtype=np.int32)
        self.seen = np.zeros(n_nodes, dtype=np.int32)
        self._stamp = 0
        self._extra: NDArray[np.float64] | None = None
        self._reverse: SearchWorkspace | None = None

    def reverse(self) -> SearchWorkspace:
        """The reverse search's labels (a second workspace of the same size, allocated on first use)."""
        if self._reverse is None:
            self._reverse = SearchWorkspace(len(self.g))
        return self._reverse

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
    graph: LeafGraph,
    source: int,
    target: int,
    *,
    cost: EdgeCost,
    landmarks: Landmarks | None = None,
    workspace: SearchWorkspace | None = None,
    bidirectional: bool = False,
    suboptimality: float = 0.0,
    active_landmarks: int | None = None,
) -> tuple[NDArray[np.int64], float, int]:
    """A* from leaf ``source`` to leaf ``target`` of ``graph`` under ``cost``.

    Parameters
    ----------
    graph
        The leaf graph (CSR or implicit edges; stored weights are used when present and must
        be ``cost``'s weights on this graph).
    source, target
        Leaf indices.
    cost
        Per-leaf scale, edge form and heuristic factor ``h_scale``. With its consistent
        ``h_scale`` (:meth:`~skyroute.graph.cost.EdgeCost.of`) the returned cost equals
        Dijkstra's; a queued node's priority is lowered whenever a cheaper path to it is found
        (lazy deletion) and a node is re-expanded when a cheaper path reaches it later.
    landmarks
        :class:`~skyroute.graph.landmarks.Landmarks` of this graph's objective cost: the
        heuristic is also bounded below by the landmark (ALT) bound, still admissible, so the
        cost stays the optimum and long queries expand far fewer leaves. Optimal search only.
    workspace
        Scratch labels reused between queries (default: new ones); a bidirectional search also
        uses its :meth:`SearchWorkspace.reverse` half.
    bidirectional
        A forward and a reverse search meet in the middle, both ordered by the average of the
        two directions' bounds (:func:`~skyroute.graph._astar_kernel.bidirectional_kernel`):
        the same optimal cost, fewer expansions on long queries; the path may differ from the
        one-way search's where several paths cost the same. Needs a symmetric cost
        (``form="objective"``) and the optimal search.
    suboptimality
        ``e > 0`` runs weighted A* (heuristic scaled by ``1 + e``) and closes an expanded node
        for good: the path costs at most ``(1 + e)`` times the optimum (for a consistent
        ``h_scale``) and inflated searches stop expanding nodes many times over.
    active_landmarks
        Use only that many landmarks (default all), the ones with the largest bound between
        ``source`` and ``target``.

    Returns
    -------
    path : (n,) int64 array
        Leaves from ``source`` to ``target``; empty when the target is unreachable.
    cost : float
        The path's cost (``inf`` when unreachable).
    expanded : int
        Leaves expanded (both sides for a bidirectional search).

    Raises
    ------
    InvalidInputError
        If ``cost``, ``landmarks`` or ``workspace`` do not fit ``graph``, or an option
        combination is not supported (landmarks or bidirectional with ``suboptimality > 0``,
        bidirectional with the paper's edge form).

    Examples
    --------
    >>> from skyroute import synthetic_city, decompose
    >>> from skyroute.graph.cost import EdgeCost, objective_scale
    >>> dec = decompose(synthetic_city(n_buildings=5, size_m=200, seed=1), min_cell_m=8.0)
    >>> cost = EdgeCost.of(dec, objective_scale(dec), form="objective")
    >>> graph = LeafGraph.from_decomposition(dec)
    >>> free = np.flatnonzero(dec.zones > 0)
    >>> path, c, expanded = astar(graph, free[0], free[-1], cost=cost)
    >>> int(path[0]) == free[0] and int(path[-1]) == free[-1] and c > 0
    True
    >>> astar(graph, free[0], free[0], cost=cost)[1]     # the same leaf: an empty walk
    0.0
    """
    if not isinstance(graph, LeafGraph):
        raise InvalidInputError(f"graph must be a LeafGraph, got {type(graph).__name__}")
    if not isinstance(cost, EdgeCost):
        raise InvalidInputError(f"cost must be an EdgeCost, got {type(cost).__name__}")
    n = graph.n_leaves
    if len(cost.scale) != n:
        raise InvalidInputError(f"cost has a scale for {len(cost.scale)} leaves, the graph has {n}")
    for name, v in (("source", source), ("target", target)):
        if not (isinstance(v, int | np.integer) and not isinstance(v, bool) and 0 <= v < n):
            raise InvalidInputError(f"{name} must be a leaf index in [0, {n}), got {v!r}")
    if isinstance(suboptimality, bool) or not isinstance(suboptimality, int | float):
        raise InvalidInputError(f"suboptimality must be a finite number >= 0, got {suboptimality!r}")
    if not (math.isfinite(suboptimality) and suboptimality >= 0):
        raise InvalidInputError(f"suboptimality must be a finite number >= 0, got {suboptimality!r}")
    optimal = suboptimality == 0
    if landmarks is not None:
        if not isinstance(landmarks, Landmarks) or landmarks.n_leaves != n:
            raise InvalidInputError(f"landmarks must be the Landmarks of this graph ({n} leaves)")
        if not optimal:
            raise InvalidInputError(
                f"landmarks need the optimal search (suboptimality=0, reopen=True), got {suboptimality!r}"
            )
    if bidirectional:
        if not optimal:
            raise InvalidInputError(
                f"bidirectional search needs the optimal search (suboptimality=0), got {suboptimality!r}"
            )
        if not cost.symmetric:
            raise InvalidInputError(
                f"bidirectional search needs a symmetric cost (form='objective'), got form {cost.form!r}"
            )
    ws = workspace if workspace is not None else SearchWorkspace(n)
    wr = ws.reverse() if bidirectional else None
    for w in (ws, wr):
        if w is not None and len(w.g) != n:
            raise InvalidInputError(f"workspace is for {len(w.g)} nodes, the graph has {n}")
    h_scale = cost.h_scale * (1.0 + float(suboptimality))
    args = _kernel_args(graph, cost, int(source), int(target), h_scale)
    lm = _landmark_args(landmarks, int(source), int(target), active_landmarks)
    labels = (ws.g, ws.parent, ws.seen, ws.next_stamp())
    if wr is not None:
        reverse = (wr.g, wr.parent, wr.seen, wr.next_stamp(), wr.g_extra())
        path, c, expanded = bidirectional_kernel(*args, *labels, *reverse, *lm)
    else:
        path, c, expanded = astar_kernel(*args, *labels, optimal, *lm)
    if len(path) == 0:
        return path, math.inf, int(expanded)
    return path, float(c), int(expanded)


def _kernel_args(graph: LeafGraph, cost: EdgeCost, source: int, target: int, h_scale: float) -> tuple:
    """The graph's and the cost's arrays in the kernels' order, one dtype each.

    ``(indptr, indices, weights, mode, scale, level, depth, unit, centers, start, goal, h_scale,
    implicit, ix, iy, zones, codes, table, shift2)``: the edge ``mode`` is stored weights when the
    graph has them, else the cost's form; the implicit graph's Morton arrays replace the CSR.
    """
    adj = graph.adjacency
    if graph.implicit:
        assert isinstance(adj, ImplicitAdjacency)
        d = adj.decomposition
        indptr, indices = _EMPTY_I64, _EMPTY_I4
        edges = (True, d.ix, d.iy, d.zones, d.codes, adj.table, np.int64(adj.shift2))
    else:
        assert isinstance(adj, Adjacency)
        indptr, indices = adj.indptr, adj.indices
        edges = (False, _EMPTY_I4, _EMPTY_I4, _EMPTY_I8, _EMPTY_I64, _EMPTY_I64, np.int64(0))
    if graph.weights is not None:
        mode, w, s = MODE_STORED, graph.weights, _EMPTY_F
    else:
        mode = MODE_OBJECTIVE if cost.form == "objective" else MODE_PAPER
        w, s = _EMPTY_F, cost.scale
    return (
        indptr,
        indices,
        w,
        mode,
        s,
        graph.level,
        np.int64(graph.depth),
        graph.unit_m,
        graph.centers,
        np.int64(source),
        np.int64(target),
        float(h_scale),
        *edges,
    )


def _landmark_args(
    landmarks: Landmarks | None, source: int, target: int, active: int | None
) -> tuple[NDArray[np.uint16], NDArray[np.float64], NDArray[np.int64]]:
    """``(levels, step_m, cols)`` of the landmarks a query uses (empty arrays without landmarks)."""
    if landmarks is None:
        return _EMPTY_LM, _EMPTY_F, _EMPTY_I64
    k = landmarks.count if active is None else int(active)
    if k >= landmarks.count:
        cols = np.arange(landmarks.count, dtype=np.int64)
    else:
        cols = landmarks.best(source, target, k)
    return _read_only(landmarks.levels), _read_only(landmarks.step_m), _read_only(cols)


def _read_only(a: NDArray) -> NDArray:
    """``a`` as a read-only view (as the landmarks computed here are): one kernel signature."""
    if not a.flags.writeable:
        return a
    v = a.view()
    v.setflags(write=False)
    return v
