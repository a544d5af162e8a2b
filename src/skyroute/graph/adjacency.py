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

__all__ = [
    "Adjacency",
    "ImplicitAdjacency",
    "adjacency",
    "edge_keys",
    "from_keys",
    "implicit_adjacency",
    "probe_edges",
]


@dataclass(frozen=True, eq=False)
class Adjacency:
    """Symmetric leaf adjacency in CSR form: neighbours of ``i`` are ``indices[indptr[i]:indptr[i+1]]``.

    ``indptr`` is int64 (L + 1,), ``indices`` int32 (E,), both read-only; each row is sorted.
    """

    indptr: NDArray[np.int64]
    indices: NDArray[np.integer]  # int32 from adjacency(), int64 from from_keys()

    @property
    def n_edges(self) -> int:
        """Number of directed edges (twice the number of adjacent pairs)."""
        return int(self.indices.shape[0])

    @property
    def nbytes(self) -> int:
        """Memory held by the two arrays [bytes]."""
        return int(self.indptr.nbytes + self.indices.nbytes)


def probe_edges(
    dec: Decomposition, sources: NDArray[np.int64]
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Directed edges ``(src, dst)`` found by probing around the free leaves ``sources``.

    Every adjacency of two free leaves is found from its smaller (or equal) side, so
    probing from all free leaves finds every edge once or twice.
    """
    free = sources[dec.zones[sources] > 0]
    x0 = dec.ix[free]
    y0 = dec.iy[free]
    s = dec.span[free]
    h = s // 2
    side = np.int64(1) << dec.depth
    probes_x = np.stack([x0 - 1, x0 + s, x0 + h, x0 + h, x0 - 1, x0 + s, x0 - 1, x0 + s], axis=1)
    probes_y = np.stack([y0 + h, y0 + h, y0 - 1, y0 + s, y0 - 1, y0 - 1, y0 + s, y0 + s], axis=1)
    src = np.repeat(free, 8)
    px = probes_x.ravel()
    py = probes_y.ravel()
    ok = (px >= 0) & (py >= 0) & (px < side) & (py < side)
    src, px, py = src[ok], px[ok], py[ok]
    dst = dec.locate_cells(px, py)
    ok = dst >= 0
    src, dst = src[ok], dst[ok]
    ok = dec.zones[dst] > 0
    return src[ok], dst[ok]


def edge_keys(src: NDArray[np.int64], dst: NDArray[np.int64], n_leaves: int) -> NDArray[np.int64]:
    """Sorted unique keys ``row * n_leaves + col`` of the symmetric closure of the edges."""
    a = np.concatenate([src, dst])
    b = np.concatenate([dst, src])
    key = np.sort(a * np.int64(n_leaves) + b)
    if len(key):
        key = key[np.concatenate([[True], key[1:] != key[:-1]])]
    return key


def from_keys(key: NDArray[np.int64], n_leaves: int) -> Adjacency:
    """The CSR adjacency of sorted unique edge keys (see :func:`edge_keys`)."""
    rows = key // n_leaves
    cols = key % n_leaves
    indptr = np.zeros(n_leaves + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n_leaves), out=indptr[1:])
    return Adjacency(indptr=indptr, indices=cols.astype(np.int64))


_BUCKET_LEVEL = 11
"""Quadtree level of the Morton bucket table used to locate leaves (4**11 + 1 int64 entries at most)."""


def adjacency(dec: Decomposition) -> Adjacency:
    """Adjacency of the free (zone > 0) leaves of ``dec`` (compiled kernel, issue 12).

    Two parallel passes (count, fill): every free leaf walks the finest cells just
    outside each of its edges and probes its 4 corners; rows are sorted, so the arrays
    equal :func:`from_keys` of :func:`probe_edges` (tested) and do not depend on the
    thread count. ``indices`` are int32 (4 bytes per directed edge).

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
    table.setflags(write=False)  # as the implicit graph's: one signature of the neighbour routine
    indptr, indices = adjacency_kernel(dec.ix, dec.iy, dec.level, dec.zones, codes, dec.depth, table, shift2)
    indptr.setflags(write=False)
    indices.setflags(write=False)
    return Adjacency(indptr=indptr, indices=indices)


@dataclass(frozen=True, eq=False)
class ImplicitAdjacency:
    """The leaf graph of ``decomposition`` without stored edges (for metro-size maps).

    The search finds an expanded leaf's free neighbours with the adjacency kernel's own
    routine (Morton lookups through the bucket ``table``), in the order :func:`adjacency`
    stores them, so A* over it returns what it returns over the CSR arrays. Memory: the
    bucket table (at most ``4**11 + 1`` int64, 32 MiB), none per edge; each expansion
    costs a few lookups more than reading a CSR row.
    """

    decomposition: Decomposition
    table: NDArray[np.int64]
    shift2: int

    @property
    def n_leaves(self) -> int:
        return len(self.decomposition)

    @property
    def nbytes(self) -> int:
        """Memory held [bytes] (the bucket table; the leaf arrays belong to the decomposition)."""
        return int(self.table.nbytes)


def implicit_adjacency(dec: Decomposition) -> ImplicitAdjacency:
    """The :class:`ImplicitAdjacency` of ``dec`` (builds the bucket table)."""
    level = min(dec.depth, _BUCKET_LEVEL)
    shift2 = 2 * (dec.depth - level)
    table = bucket_table(np.ascontiguousarray(dec.codes), shift2, 1 << (2 * level))
    table.setflags(write=False)
    return ImplicitAdjacency(decomposition=dec, table=table, shift2=shift2)
