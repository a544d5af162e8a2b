"""The multi-level leaf graph: the leaves of every flight level and the vertical moves between (issue 24).

Nodes are the leaves of each level's decomposition, level after level (node ``offsets[k] + i``
is leaf ``i`` of level ``k``). Edges, stored as one CSR with float64 weights:

- *level edges*: each level's own leaf adjacency with the objective's weights
  (:func:`~skyroute.graph.cost.objective_edge_weights`, ``J = integral of (1 + w r) ds``);
- *transitions*: between a free leaf of level ``k`` and a free leaf of level ``k + 1`` that
  overlap (the levels share one root square, so one contains the other), at the centre ``p`` of
  the smaller one, allowed only where the whole vertical column at ``p`` between the two levels
  is free of every solid (exact, :meth:`~skyroute.map.solid.Solids.column_clear`). Its cost:
  ``s_big |c_big - p|`` (the horizontal move inside the larger leaf) plus ``climb_cost`` (up) or
  ``descent_cost`` (down) per metre, plus ``w r`` per metre with ``r`` the larger of the two
  leaves' risk bounds (:class:`~skyroute.graph.vertical.VerticalCost`).

Take-off and landing (:func:`endpoint_edges`) are per query: vertical legs from the ground at
the start to its leaf at each level, and from the goal's leaf at each level to the ground,
checked against the solids and costed the same way (their risk the largest of the leaf bounds
over the levels they cross and the map's risk at the point on the ground).

Every edge costs at least ``h_scale`` times its horizontal displacement (``h_scale`` the smallest
cost per metre of a free leaf) plus ``descent_cost`` times its descent, so the search's heuristic
``h_scale |c - goal| + descent_cost z`` is consistent and the search exact
(:func:`level_search`).

Memory: as the single-level CSR per level (int32 indices, float64 weights: 12 B per directed
edge), plus two edges per transition.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import math
import time
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.decomposition.open_sky import one_cell_decomposition
from skyroute.decomposition.quadtree import Decomposition
from skyroute.graph._level_kernel import level_astar_kernel
from skyroute.graph.adjacency import Adjacency, adjacency
from skyroute.graph.astar import SearchWorkspace
from skyroute.graph.cost import (
    DEFAULT_RISK_WEIGHT,
    EdgeCost,
    check_risk_weight,
    objective_edge_weights,
    objective_scale,
)
from skyroute.graph.leaf_graph import LeafGraph
from skyroute.graph.vertical import DEFAULT_VERTICAL_COST, VerticalCost
from skyroute.kernel_cache import readonly
from skyroute.map.solid import Solids

__all__ = [
    "EndpointEdges",
    "LevelCost",
    "LevelGraph",
    "endpoint_edges",
    "level_graph",
    "level_search",
    "one_cell_decomposition",
]

log = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True, eq=False)
class LevelGraph:
    """The multi-level graph (module notes). Build it with :func:`level_graph`; immutable.

    Attributes
    ----------
    decompositions
        One per level, sharing one root square.
    altitudes_m
        (K,) the levels [m above ground].
    offsets
        (K + 1,) first node of each level; ``offsets[-1]`` is the node count.
    indptr, indices, weights
        The CSR (int64, int32, float64 [m of objective]); weights are directed (climbing and
        descending cost differently).
    centers
        (N, 2) node centres [m]; ``node_z`` (N,) their altitude [m].
    scale
        (N,) cost per metre in each leaf, ``1 + w max_risk``; ``max_risk`` (N,) the bounds.
    free
        (N,) True for leaves of zone > 0.
    transitions
        Number of level-to-level pairs (each two directed edges).
    h_scale
        Smallest ``scale`` of a free leaf: the heuristic's factor.
    vertical, risk_weight, clearance_m
        What the weights were built with.
    build_s
        Wall time [s].
    """

    decompositions: tuple[Decomposition, ...]
    altitudes_m: NDArray[np.float64]
    offsets: NDArray[np.int64]
    indptr: NDArray[np.int64]
    indices: NDArray[np.int32]
    weights: NDArray[np.float64]
    centers: NDArray[np.float64]
    node_z: NDArray[np.float64]
    scale: NDArray[np.float64]
    max_risk: NDArray[np.float64]
    free: NDArray[np.bool_]
    transitions: int
    h_scale: float
    vertical: VerticalCost
    risk_weight: float
    clearance_m: float
    build_s: float = 0.0

    def __len__(self) -> int:
        return int(self.offsets[-1])

    @property
    def n_edges(self) -> int:
        return int(self.indices.shape[0])

    @property
    def nbytes(self) -> int:
        """Memory of the stored graph [bytes] (CSR, weights and per-node arrays)."""
        per_node = self.centers.nbytes + self.node_z.nbytes + self.scale.nbytes + self.max_risk.nbytes
        return int(self.indptr.nbytes + self.indices.nbytes + self.weights.nbytes + per_node)

    def level_of(self, nodes: ArrayLike) -> NDArray[np.int64]:
        """Level index of each node."""
        return np.searchsorted(self.offsets, np.asarray(nodes, dtype=np.int64), side="right") - 1

    def leaf_of(self, nodes: ArrayLike) -> NDArray[np.int64]:
        """Leaf index (in its level's decomposition) of each node."""
        nodes = np.asarray(nodes, dtype=np.int64)
        return nodes - self.offsets[self.level_of(nodes)]

    def column_risk(self, node_a: int, node_b: int) -> float:
        """The risk bound a transition between two nodes carries per metre: the larger leaf bound."""
        return float(max(self.max_risk[node_a], self.max_risk[node_b]))

    def transition_point(self, node_a: int, node_b: int) -> NDArray[np.float64]:
        """Where the vertical leg between two overlapping nodes of neighbouring levels runs [m]."""
        ka, kb = (int(k) for k in self.level_of([node_a, node_b]))
        la, lb = int(node_a - self.offsets[ka]), int(node_b - self.offsets[kb])
        sa = self.decompositions[ka].span[la] * self.decompositions[ka].unit_m
        sb = self.decompositions[kb].span[lb] * self.decompositions[kb].unit_m
        return np.array(self.centers[node_a] if sa <= sb else self.centers[node_b], dtype=float)

    @functools.cached_property
    def leaf_graph(self) -> LeafGraph:
        """The union of the levels' leaves as a :class:`~skyroute.graph.leaf_graph.LeafGraph` with the
        stored weights (transitions included), for :func:`~skyroute.graph.astar.astar` between leaves."""
        level = np.concatenate([d.level for d in self.decompositions])
        d0 = self.decompositions[0]
        adj = Adjacency(indptr=self.indptr, indices=self.indices)
        return LeafGraph(self.centers, level, d0.depth, d0.unit_m, adj, self.weights)

    @functools.cached_property
    def edge_cost(self) -> EdgeCost:
        """The :class:`~skyroute.graph.cost.EdgeCost` of :attr:`leaf_graph`: each leaf's scale, the
        consistent ``h_scale``; ``form="paper"`` marks it not symmetric (climbing and descending cost
        differently), so no bidirectional search runs on it."""
        return EdgeCost(self.scale, form="paper", h_scale=self.h_scale)

    def __repr__(self) -> str:
        return (
            f"LevelGraph({len(self.altitudes_m)} levels, {len(self)} nodes, {self.n_edges} edges, "
            f"{self.transitions} transitions)"
        )


def _overlaps(da: Decomposition, db: Decomposition) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Pairs (leaf of ``da``, leaf of ``db``) of free leaves that overlap (one holds the other)."""
    out_a, out_b = [], []
    for small, big, flip in ((da, db, False), (db, da, True)):
        free = np.flatnonzero(small.zones > 0)
        host = big.locate_cells(small.ix[free].astype(np.int64), small.iy[free].astype(np.int64))
        ok = host >= 0
        free, host = free[ok], host[ok]
        ok = (big.zones[host] > 0) & (big.span[host] >= small.span[free])
        if flip:  # equal spans are found from both sides: keep them once
            ok &= big.span[host] > small.span[free]
        free, host = free[ok], host[ok]
        out_a.append(host if flip else free)
        out_b.append(free if flip else host)
    return np.concatenate(out_a), np.concatenate(out_b)


def level_graph(
    decompositions: Sequence[Decomposition],
    altitudes_m: Sequence[float],
    solids: Solids,
    *,
    clearance_m: float = 0.0,
    risk_weight: float = DEFAULT_RISK_WEIGHT,
    vertical: VerticalCost = DEFAULT_VERTICAL_COST,
) -> LevelGraph:
    """Build the :class:`LevelGraph` of one decomposition per level (module notes).

    Parameters
    ----------
    decompositions
        One per level, in the order of ``altitudes_m``, all with the same root square and depth
        (decompose every level's field over the same extent and ``min_cell_m``).
    altitudes_m
        The levels [m above ground], strictly increasing.
    solids
        The exact 3D obstacles the transitions' columns are checked against.
    clearance_m
        Clearance [m] kept from every solid (horizontally and vertically).
    risk_weight
        ``w`` of the objective.
    vertical
        Climb and descent costs.

    Raises
    ------
    InvalidInputError
        For a level count that does not match, unsorted altitudes, or decompositions over
        different root squares.
    """
    t0 = time.perf_counter()
    decs = tuple(decompositions)
    z = np.asarray(altitudes_m, dtype=np.float64)
    if len(decs) != len(z) or not len(decs):
        raise InvalidInputError(f"need one decomposition per level: {len(decs)} for {len(z)} levels")
    if (np.diff(z) <= 0).any():
        raise InvalidInputError(f"altitudes_m must be strictly increasing, got {z.tolist()!r}")
    d0 = decs[0]
    for k, d in enumerate(decs):
        if not isinstance(d, Decomposition):
            raise InvalidInputError(f"decompositions[{k}] must be a Decomposition, got {type(d).__name__}")
        if d.origin != d0.origin or d.root_size != d0.root_size or d.depth != d0.depth:
            raise InvalidInputError(
                f"decompositions[{k}] has another root square or depth than level 0: decompose every "
                "level over the same extent with the same min_cell_m"
            )
    if not isinstance(vertical, VerticalCost):
        raise InvalidInputError(f"vertical must be a VerticalCost, got {type(vertical).__name__}")
    w = check_risk_weight(risk_weight)
    c = float(clearance_m)
    sizes = np.array([len(d) for d in decs], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    n = int(offsets[-1])
    if n >= 2**31 - 1:
        raise InvalidInputError(f"{n} leaves over all levels do not fit int32 indices")
    centers = np.concatenate([d.centers for d in decs])
    node_z = np.repeat(z, sizes)
    scales = [objective_scale(d, risk_weight=w) for d in decs]
    scale = np.concatenate(scales)
    max_risk = np.concatenate([d.max_risk for d in decs])
    free = np.concatenate([d.zones > 0 for d in decs])
    src, dst, wt = [], [], []
    for k, d in enumerate(decs):
        adj = adjacency(d)
        rows = np.repeat(np.arange(len(d), dtype=np.int64), np.diff(adj.indptr))
        src.append(rows + offsets[k])
        dst.append(adj.indices.astype(np.int64) + offsets[k])
        wt.append(objective_edge_weights(d, adj, scales[k]))
    transitions = 0
    for k in range(len(decs) - 1):
        a, b = _overlaps(decs[k], decs[k + 1])
        if not len(a):
            continue
        na, nb = a + offsets[k], b + offsets[k + 1]
        small_is_a = decs[k].span[a] <= decs[k + 1].span[b]
        p = np.where(small_is_a[:, None], centers[na], centers[nb])
        ok = solids.column_clear(p, float(z[k]), float(z[k + 1]), clearance_m=c)
        na, nb, p, small_is_a = na[ok], nb[ok], p[ok], small_is_a[ok]
        big = np.where(small_is_a, nb, na)
        horiz = scale[big] * np.hypot(*(centers[big] - p).T)
        dz = float(z[k + 1] - z[k])
        risk = w * dz * np.maximum(max_risk[na], max_risk[nb])
        src += [na, nb]
        dst += [nb, na]
        wt += [horiz + vertical.climb_cost * dz + risk, horiz + vertical.descent_cost * dz + risk]
        transitions += len(na)
    s = np.concatenate(src)
    t = np.concatenate(dst)
    wts = np.concatenate(wt)
    order = np.argsort(s, kind="stable")  # rows in node order; each level's row order kept
    s, t, wts = s[order], t[order], wts[order]
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(s, minlength=n), out=indptr[1:])
    indices = t.astype(np.int32)
    for arr in (indptr, indices, wts, centers, node_z, scale, max_risk, free, offsets, z):
        arr.setflags(write=False)
    h = float(np.min(scale, where=free, initial=np.inf)) if free.any() else 1.0
    graph = LevelGraph(
        decompositions=decs,
        altitudes_m=z,
        offsets=offsets,
        indptr=indptr,
        indices=indices,
        weights=wts,
        centers=centers,
        node_z=node_z,
        scale=scale,
        max_risk=max_risk,
        free=free,
        transitions=transitions,
        h_scale=h,
        vertical=vertical,
        risk_weight=w,
        clearance_m=c,
        build_s=time.perf_counter() - t0,
    )
    log.info("level graph: %s, %.3f s", graph, graph.build_s)
    return graph


@dataclasses.dataclass(frozen=True)
class EndpointEdges:
    """The vertical legs between the ground at one point and its leaf at each level it can reach.

    ``nodes`` (M,) the leaves' nodes, ``costs`` (M,) each leg's cost (horizontal move to the
    leaf centre, vertical cost, risk along the column), ``vertical`` (M,) the part of it that is
    not the horizontal move, ``blocked`` the levels that cannot be
    reached from this point on the ground, with why (``"cell"``: the point's leaf there may
    hold an obstacle; ``"column"``: the column to it meets a solid).
    """

    point: tuple[float, float]
    nodes: NDArray[np.int64]
    costs: NDArray[np.float64]
    vertical: NDArray[np.float64]
    blocked: tuple[tuple[float, str], ...]


def endpoint_edges(
    graph: LevelGraph, point_xy: ArrayLike, solids: Solids, *, side: str, ground_risk: float = 0.0
) -> EndpointEdges:
    """Take-off (``side="start"``) or landing (``side="goal"``) legs at ``point_xy`` [m] (module notes).

    ``ground_risk`` is the map's risk at the point (every building, the low ones included); the
    leg's risk per metre is the largest of it and the point's leaf bounds at the levels it crosses.
    """
    if side not in ("start", "goal"):
        raise InvalidInputError(f"side must be 'start' or 'goal', got {side!r}")
    p = np.asarray(point_xy, dtype=np.float64).reshape(2)
    per_metre = graph.vertical.climb_cost if side == "start" else graph.vertical.descent_cost
    nodes, costs, vert, blocked = [], [], [], []
    r_col = float(ground_risk)
    column_ok = True
    for k, d in enumerate(graph.decompositions):
        zk = float(graph.altitudes_m[k])
        leaf = int(d.locate(p))
        if leaf < 0:
            blocked.append((zk, "cell"))
            column_ok = False
            continue
        node = int(graph.offsets[k]) + leaf
        r_col = max(r_col, float(graph.max_risk[node]))
        if column_ok:
            z_lo = 0.0 if k == 0 else float(graph.altitudes_m[k - 1])
            column_ok = bool(solids.column_clear(p, z_lo, zk, clearance_m=graph.clearance_m)[0])
        if not column_ok:
            blocked.append((zk, "column"))
            continue
        if not graph.free[node]:
            blocked.append((zk, "cell"))
            continue
        horiz = float(graph.scale[node] * math.hypot(*(graph.centers[node] - p)))
        nodes.append(node)
        vert.append(per_metre * zk + graph.risk_weight * zk * r_col)
        costs.append(horiz + vert[-1])
    return EndpointEdges(
        (float(p[0]), float(p[1])),
        np.array(nodes, dtype=np.int64),
        np.array(costs, dtype=np.float64),
        np.array(vert, dtype=np.float64),
        tuple(blocked),
    )


@dataclasses.dataclass(frozen=True)
class LevelCost:
    """The heuristic of a ground-to-ground search over a :class:`LevelGraph` (the cost owns it).

    ``h(n) = h_scale |c_n - goal| + h_down z_n``: the horizontal distance to the landing point at
    the smallest cost per metre of a free leaf, plus the descent still to come at the descent
    cost; consistent for the graph's weights (module notes). ``h_scale = h_down = 0`` is Dijkstra.
    """

    h_scale: float
    h_down: float

    def __post_init__(self) -> None:
        for name in ("h_scale", "h_down"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and v >= 0):
                raise InvalidInputError(f"{name} must be a finite number >= 0, got {v!r}")

    @classmethod
    def of(cls, graph: LevelGraph) -> LevelCost:
        """The consistent heuristic of ``graph``: its ``h_scale`` and its descent cost."""
        return cls(graph.h_scale, graph.vertical.descent_cost)


def level_search(
    graph: LevelGraph,
    source: EndpointEdges,
    target: EndpointEdges,
    *,
    cost: LevelCost | None = None,
    workspace: SearchWorkspace | None = None,
) -> tuple[NDArray[np.int64], float, int]:
    """Optimal path from the ground at ``source`` to the ground at ``target`` over ``graph``.

    The shape of :func:`~skyroute.graph.astar.astar` (graph, source, target, cost=): the source
    and the target are the take-off and landing legs (:func:`endpoint_edges`, per query), the
    cost the heuristic (:class:`LevelCost`, default :meth:`LevelCost.of` the graph). Leaf-to-leaf
    searches over the same edges run through :func:`~skyroute.graph.astar.astar` itself
    (:attr:`LevelGraph.leaf_graph`, :attr:`LevelGraph.edge_cost`); the ground endpoints are
    edges that change with every query, which a leaf-indexed search would need a copy of the
    whole CSR for, so this search takes them as its source and target.

    Returns ``(nodes, cost, expanded)``: the path's nodes from the take-off leaf to the landing
    leaf, its objective ``J`` (take-off and landing included) and the nodes expanded; an empty
    path and ``inf`` when no landing is reachable. ``workspace`` (a
    :class:`~skyroute.graph.astar.SearchWorkspace` of ``len(graph)`` nodes) is reused.
    """
    h = cost if cost is not None else LevelCost.of(graph)
    if not isinstance(h, LevelCost):
        raise InvalidInputError(f"cost must be a LevelCost, got {type(h).__name__}")
    ws = workspace if workspace is not None else SearchWorkspace(len(graph))
    if len(ws.g) != len(graph):
        raise InvalidInputError(f"workspace is for {len(ws.g)} nodes, the graph has {len(graph)}")
    if not len(source.nodes) or not len(target.nodes):
        return np.empty(0, np.int64), math.inf, 0
    ro = readonly  # one compiled signature: every array the kernel only reads is read-only
    path, cost, expanded = level_astar_kernel(
        ro(graph.indptr, np.int64),
        ro(graph.indices, np.int32),
        ro(graph.weights, np.float64),
        ro(graph.centers, np.float64),
        ro(graph.node_z, np.float64),
        ro(source.nodes, np.int64),
        ro(source.costs, np.float64),
        ro(target.nodes, np.int64),
        ro(target.costs, np.float64),
        float(target.point[0]),
        float(target.point[1]),
        float(h.h_scale),
        float(h.h_down),
        ws.g,
        ws.parent,
        ws.seen,
        ws.next_stamp(),
    )
    return path, float(cost), int(expanded)
