"""Leaf adjacency of a decomposition, as compact CSR arrays (paper Section III-B.1).

Two leaves are adjacent when their closed squares touch, along an edge segment
or at a single corner (8-connectivity across sizes). Zone-0 leaves have no
edges. Built by a compiled kernel in two parallel passes (count, fill) without
temporaries larger than the result: every free leaf walks the finest-grid cells
just outside each of its edges (one Morton lookup per neighbour met) and probes
its 4 corners. Rows are sorted, so the arrays do not depend on the thread count.

Memory: ``indptr`` is int64 (L + 1), ``indices`` int32 (one per directed edge);
about 7.5 directed edges per free leaf on city maps, so ~38 bytes per free leaf.
Edge weights are not stored (see :mod:`skyroute.graph.cost`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from skyroute.decomposition.quadtree import Decomposition
from skyroute.graph._adjacency_kernel import adjacency_kernel, bucket_table

__all__ = ["Adjacency", "adjacency"]

_BUCKET_LEVEL = 11
"""Quadtree level of the Morton bucket table used to locate leaves (4**11 + 1 int64 entries at most)."""


@dataclass(frozen=True, eq=False)
class Adjacency:
    """Symmetric leaf adjacency in CSR form: neighbours of ``i`` are ``indices[indptr[i]:indptr[i+1]]``.

    ``indptr`` is int64 (L + 1,), ``indices`` int32 (E,), both read-only; each row is sorted.
    """

    indptr: NDArray[np.int64]
    indices: NDArray[np.int32]

    @property
    def n_edges(self) -> int:
        """Number of directed edges (twice the number of adjacent pairs)."""
        return int(self.indices.shape[0])

    @property
    def nbytes(self) -> int:
        """Memory held by the two arrays [bytes]."""
        return int(self.indptr.nbytes + self.indices.nbytes)


def adjacency(dec: Decomposition) -> Adjacency:
    """Adjacency of the free (zone > 0) leaves of ``dec``.

    Examples
    --------
    >>> from skyroute import synthetic_city, decompose
    >>> from skyroute.graph import adjacency
    >>> adj = adjacency(decompose(synthetic_city(n_buildings=5, size_m=200), min_cell_m=8.0))
    >>> adj.indices.dtype.name, bool(adj.n_edges > 0)
    ('int32', True)
    """
    if len(dec) >= 2**31 - 1:
        raise ValueError(f"{len(dec)} leaves do not fit int32 indices")
    level = min(dec.depth, _BUCKET_LEVEL)
    shift2 = 2 * (dec.depth - level)
    codes = dec.codes
    table = bucket_table(codes, shift2, 1 << (2 * level))
    indptr, indices = adjacency_kernel(dec.ix, dec.iy, dec.level, dec.zones, codes, dec.depth, table, shift2)
    indptr.setflags(write=False)
    indices.setflags(write=False)
    return Adjacency(indptr=indptr, indices=indices)
