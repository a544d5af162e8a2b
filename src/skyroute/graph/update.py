"""Incremental leaf graph: patch the adjacency after an incremental decomposition update.

Edges between two kept leaves are unchanged (their squares and zones are); every
other edge has an added leaf, or a kept leaf touching a replaced region, on its
smaller side, so probing from those leaves (:func:`skyroute.graph.adjacency.probe_edges`)
finds it. The result is identical to :func:`skyroute.graph.adjacency` of the new
decomposition.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from skyroute.decomposition.morton import morton_encode
from skyroute.decomposition.quadtree import Decomposition
from skyroute.decomposition.update import LeafPatch, cell_ranges, expand_ranges
from skyroute.graph._adjacency_kernel import merge_rows_kernel
from skyroute.graph.adjacency import Adjacency, edge_keys, from_keys, probe_edges

__all__ = ["patch_adjacency", "touching_leaves"]


def touching_leaves(dec: Decomposition, regions: NDArray[np.int64]) -> NDArray[np.int64]:
    """Indices of the leaves of ``dec`` whose closed squares touch one of the cells ``regions``.

    ``regions`` is (R, 3): (ix, iy, level) of dyadic cells; the leaves inside the
    cells themselves are not included unless they also touch another region.
    """
    if len(regions) == 0:
        return np.empty(0, dtype=np.int64)
    depth = dec.depth
    side = np.int64(1) << depth
    rx, ry, rk = regions[:, 0], regions[:, 1], regions[:, 2]
    s = np.int64(1) << (depth - rk)
    offs = np.array([(-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)], dtype=np.int64)
    nx = (rx[:, None] + offs[None, :, 0] * s[:, None]).ravel()
    ny = (ry[:, None] + offs[None, :, 1] * s[:, None]).ravel()
    ns = np.repeat(s, 8)
    reg = np.repeat(np.arange(len(rx)), 8)
    ok = (nx >= 0) & (ny >= 0) & (nx < side) & (ny < side)
    nx, ny, ns, reg = nx[ok], ny[ok], ns[ok], reg[ok]
    codes = dec.codes
    lo, hi = cell_ranges(codes, morton_encode(nx, ny), ns)
    cand = expand_ranges(lo, hi)
    creg = np.repeat(reg, hi - lo)
    # a leaf containing a neighbour cell (larger than it) touches the region too
    big = dec.locate_cells(nx, ny)
    big = big[(big >= 0) & (dec.span[np.maximum(big, 0)] > ns)]
    x0, y0, sp = dec.ix[cand], dec.iy[cand], dec.span[cand]
    qx, qy, qs = rx[creg], ry[creg], s[creg]
    touch = (x0 <= qx + qs) & (x0 + sp >= qx) & (y0 <= qy + qs) & (y0 + sp >= qy)
    return np.unique(np.concatenate([cand[touch], big]))


def patch_adjacency(old: Adjacency, patch: LeafPatch) -> Adjacency:
    """The adjacency of ``patch.decomposition`` from ``old``, the adjacency of the old one.

    Old rows are renumbered and merged with the edges probed around the changed region
    in one compiled pass; no per-edge temporaries.
    """
    dec = patch.decomposition
    n = len(dec)
    kept = np.ascontiguousarray(patch.kept, dtype=np.int64)
    old_of_new = np.full(n, -1, dtype=np.int64)
    k = np.flatnonzero(kept >= 0)
    old_of_new[kept[k]] = k
    sources = np.union1d(patch.added, touching_leaves(dec, patch.regions))
    src, dst = probe_edges(dec, sources)
    add = from_keys(edge_keys(src, dst, n), n)
    indptr, indices = merge_rows_kernel(
        old.indptr, old.indices, kept, old_of_new, add.indptr, np.ascontiguousarray(add.indices)
    )
    indptr.setflags(write=False)
    indices.setflags(write=False)
    return Adjacency(indptr=indptr, indices=indices)
