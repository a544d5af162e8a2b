"""The graph a search runs over: the leaves as nodes, their edges, and (optionally) stored weights.

A :class:`LeafGraph` carries what the search kernels read of the graph and nothing of the
cost: each leaf's centre [m] (the heuristic's Euclidean distance) and quadtree ``level``
with the tree's ``depth`` and finest cell ``unit_m`` [m] (the objective's half-edges), and
the edges, either stored (:class:`~skyroute.graph.adjacency.Adjacency`, CSR) or found during
the search (:class:`~skyroute.graph.adjacency.ImplicitAdjacency`, Morton lookups). ``weights``,
when given, are the edge weights of the search's cost on this graph, aligned with the CSR
indices (what :meth:`~skyroute.graph.cost.EdgeCost.edge_weights` stores); without them the
search computes each weight from the cost's per-leaf scale (the same bits).

A new kind of graph plugs in as a new ``LeafGraph``, not as new search arguments: a
multi-level graph (issue 24) is a CSR over the union of the per-level leaves whose stored
``weights`` include the vertical transition edges; the 2D centres keep the Euclidean heuristic
a lower bound of any 3D path. Every array is kept read-only with one dtype per field, so each
search kernel is compiled once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.decomposition.quadtree import Decomposition
from skyroute.graph.adjacency import Adjacency, ImplicitAdjacency
from skyroute.graph.adjacency import adjacency as build_adjacency

__all__ = ["LeafGraph"]


def _frozen(a: object, dtype: type) -> NDArray:
    """``a`` as a C-contiguous read-only array of ``dtype`` (a view when it already is one)."""
    arr = np.ascontiguousarray(a, dtype=dtype)
    if arr.flags.writeable:
        arr = arr.view()
        arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class LeafGraph:
    """Leaves and edges of a search: geometry, CSR or implicit adjacency, optional stored weights.

    Parameters
    ----------
    centers
        (L, 2) leaf centres [m] (local metric coordinates).
    level
        (L,) quadtree level of each leaf (int8).
    depth
        Depth of the tree (the finest level).
    unit_m
        Side of a finest-level cell [m].
    adjacency
        The edges: an :class:`~skyroute.graph.adjacency.Adjacency` (a CSR row per leaf) or an
        :class:`~skyroute.graph.adjacency.ImplicitAdjacency` of ``L`` leaves.
    weights
        (E,) float64 edge weights aligned with ``adjacency.indices`` (CSR only), or None to
        have the search compute them from the cost.

    Examples
    --------
    >>> from skyroute import synthetic_city, decompose
    >>> g = LeafGraph.from_decomposition(decompose(synthetic_city(n_buildings=5, size_m=200), min_cell_m=8.0))
    >>> g.implicit, g.n_leaves == len(g.centers), g.weights is None
    (False, True, True)
    """

    centers: NDArray[np.float64]
    level: NDArray[np.int8]
    depth: int
    unit_m: float
    adjacency: Adjacency | ImplicitAdjacency
    weights: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        centers = _frozen(self.centers, np.float64)
        n = len(centers)
        if centers.shape != (n, 2):
            raise InvalidInputError(f"centers must have shape (L, 2), got {centers.shape}")
        level = _frozen(self.level, np.int8)
        if level.shape != (n,):
            raise InvalidInputError(f"level must have one entry per leaf ({n}), got shape {level.shape}")
        adj = self.adjacency
        if isinstance(adj, Adjacency):
            if len(adj.indptr) != n + 1:
                raise InvalidInputError(
                    f"adjacency must have a row per leaf ({n}), got {len(adj.indptr) - 1} rows"
                )
            # one dtype per kernel argument: int64 rows, int32 neighbours (from_keys gives int64)
            if (
                adj.indptr.dtype != np.int64
                or adj.indices.dtype != np.int32
                or adj.indptr.flags.writeable
                or adj.indices.flags.writeable
            ):
                adj = Adjacency(indptr=_frozen(adj.indptr, np.int64), indices=_frozen(adj.indices, np.int32))
        elif isinstance(adj, ImplicitAdjacency):
            if adj.n_leaves != n:
                raise InvalidInputError(f"adjacency must cover the {n} leaves, got {adj.n_leaves}")
            if self.weights is not None:
                raise InvalidInputError("an implicit graph stores no edges: weights must be None")
        else:
            raise InvalidInputError(
                f"adjacency must be an Adjacency or ImplicitAdjacency, got {type(adj).__name__}"
            )
        weights = None
        if self.weights is not None:
            assert isinstance(adj, Adjacency)
            weights = _frozen(self.weights, np.float64)
            if weights.shape != (adj.n_edges,):
                raise InvalidInputError(
                    f"weights must align with the graph's {adj.n_edges} edges, got shape {weights.shape}"
                )
        object.__setattr__(self, "centers", centers)
        object.__setattr__(self, "level", level)
        object.__setattr__(self, "depth", int(self.depth))
        object.__setattr__(self, "unit_m", float(self.unit_m))
        object.__setattr__(self, "adjacency", adj)
        object.__setattr__(self, "weights", weights)

    @classmethod
    def from_decomposition(
        cls,
        dec: Decomposition,
        adjacency: Adjacency | ImplicitAdjacency | None = None,
        *,
        weights: NDArray[np.float64] | None = None,
    ) -> LeafGraph:
        """The graph of ``dec``'s leaves over ``adjacency`` (default: the CSR adjacency, built here)."""
        if adjacency is None:
            adjacency = build_adjacency(dec)
        return cls(dec.centers, dec.level, dec.depth, dec.unit_m, adjacency, weights)

    @property
    def n_leaves(self) -> int:
        """Number of nodes ``L``."""
        return int(self.centers.shape[0])

    @property
    def implicit(self) -> bool:
        """Whether the edges are found during the search (no CSR arrays)."""
        return isinstance(self.adjacency, ImplicitAdjacency)

    def with_weights(self, weights: NDArray[np.float64] | None) -> LeafGraph:
        """The same graph with ``weights`` stored (or none)."""
        return LeafGraph(self.centers, self.level, self.depth, self.unit_m, self.adjacency, weights)
