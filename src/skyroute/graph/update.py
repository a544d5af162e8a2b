"""Incremental leaf graph: patch the adjacency after an incremental decomposition update.

Edges between two kept leaves are unchanged (their squares and zones are); every
other edge has an added leaf at one end, so the rows to find again are those of the
added leaves and of the kept leaves that touch one or lost a neighbour. The result is
identical to :func:`skyroute.graph.adjacency` of the new decomposition.
"""

from __future__ import annotations

import numpy as np

from skyroute.decomposition.update import LeafPatch
from skyroute.graph._adjacency_kernel import bucket_table
from skyroute.graph._update_kernel import patch_rows_kernel
from skyroute.graph.adjacency import Adjacency

__all__ = ["patch_adjacency"]


_TABLE_LEVEL = 8
"""Quadtree level of the bucket table the patch locates leaves with (4**8 + 1 entries: cheap to
build for each update, and a few bisection steps per lookup)."""


def patch_adjacency(old: Adjacency, patch: LeafPatch) -> Adjacency:
    """The adjacency of ``patch.decomposition`` from ``old``, the adjacency of the old one.

    One compiled pass (:func:`patch_rows_kernel`): rows of kept leaves that neither lost
    nor gained a neighbour are their old rows renumbered; the rows of added leaves and
    of the kept leaves around them are found again as :func:`skyroute.graph.adjacency`
    finds them. Equal to ``adjacency(patch.decomposition)``.
    """
    dec = patch.decomposition
    level = min(dec.depth, _TABLE_LEVEL)
    shift2 = 2 * (dec.depth - level)
    codes = dec.codes
    table = bucket_table(codes, shift2, 1 << (2 * level))
    indptr, indices, _ = patch_rows_kernel(
        old.indptr, old.indices, np.ascontiguousarray(patch.kept, dtype=np.int64),
        np.ascontiguousarray(patch.added, dtype=np.int64), dec.ix, dec.iy, dec.level, dec.zones, codes,
        dec.depth, table, shift2,
    )  # fmt: skip
    indptr.setflags(write=False)
    indices.setflags(write=False)
    return Adjacency(indptr=indptr, indices=indices)
