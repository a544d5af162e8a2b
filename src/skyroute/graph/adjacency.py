"""Leaf adjacency of a decomposition, as CSR arrays (paper Section III-B.1).

Two leaves are adjacent when their closed squares touch, along an edge segment
or at a single corner (8-connectivity across sizes). Zone-0 leaves have no
edges. Built in O(L log L): every free leaf probes the 8 finest-grid cells
just outside its edge midpoints and corners and locates them by Morton code;
each adjacency is found from its smaller (or equal) side, because quadtree
leaves are dyadic squares.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from skyroute.decomposition.quadtree import Decomposition

__all__ = ["Adjacency", "adjacency", "edge_keys", "from_keys", "probe_edges"]


@dataclass(frozen=True, eq=False)
class Adjacency:
    """Symmetric leaf adjacency in CSR form: neighbours of ``i`` are ``indices[indptr[i]:indptr[i+1]]``."""

    indptr: NDArray[np.int64]
    indices: NDArray[np.int64]

    @property
    def n_edges(self) -> int:
        """Number of directed edges (twice the number of adjacent pairs)."""
        return int(self.indices.shape[0])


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


def adjacency(dec: Decomposition) -> Adjacency:
    """Adjacency of the free (zone > 0) leaves of ``dec``."""
    n_leaves = len(dec)
    src, dst = probe_edges(dec, np.arange(n_leaves, dtype=np.int64))
    return from_keys(edge_keys(src, dst, n_leaves), n_leaves)
