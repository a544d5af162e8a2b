"""Incremental leaf graph: patch the adjacency after an incremental decomposition update.

Edges between two kept leaves are unchanged (their squares and zones are); every
other edge has an added leaf at one end, so the rows to find again are those of the
added leaves and of the kept leaves that touch one or lost a neighbour. The result is
identical to :func:`skyroute.graph.adjacency` of the new decomposition.
"""

from __future__ import annotations

import numpy as np

from skyroute._errors import InvalidInputError
from skyroute.common.pool import shared_pool
from skyroute.decomposition.update import LeafPatch
from skyroute.graph._adjacency_kernel import bucket_table
from skyroute.graph._update_kernel import patch_fill_kernel, patch_rows_kernel
from skyroute.graph.adjacency import Adjacency

__all__ = ["patch_adjacency"]


_TABLE_LEVEL = 8
"""Quadtree level of the bucket table the patch locates leaves with (4**8 + 1 entries: cheap to
build for each update, and a few bisection steps per lookup)."""


def patch_adjacency(old: Adjacency, patch: LeafPatch, *, threads: int | None = None) -> Adjacency:
    """The adjacency of ``patch.decomposition`` from ``old``, the adjacency of the old one.

    Compiled passes (:func:`patch_rows_kernel`, then :func:`patch_fill_kernel` over ranges of
    rows on ``threads`` worker threads, default 1, as in
    :func:`~skyroute.decomposition.update.update_decomposition`): rows of kept leaves
    that neither lost nor gained a neighbour are their old rows renumbered; the rows of
    added leaves and of the kept leaves around them are found again as
    :func:`skyroute.graph.adjacency` finds them. Equal to ``adjacency(patch.decomposition)``,
    whatever the thread count.
    """
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
        raise InvalidInputError(f"threads must be a positive integer, got {threads!r}")
    n_threads = 1 if threads is None else threads
    dec = patch.decomposition
    level = min(dec.depth, _TABLE_LEVEL)
    shift2 = 2 * (dec.depth - level)
    codes = dec.codes
    table = bucket_table(codes, shift2, 1 << (2 * level))
    table.setflags(write=False)  # as the full build's: one signature of the neighbour routine
    kept = np.ascontiguousarray(patch.kept, dtype=np.int64)
    indptr, old_of_new, removed, row_at, row_len, buf, _ = patch_rows_kernel(
        old.indptr,
        old.indices,
        kept,
        np.ascontiguousarray(patch.added, dtype=np.int64),
        dec.ix,
        dec.iy,
        dec.level,
        dec.zones,
        codes,
        dec.depth,
        table,
        shift2,
    )
    indices = np.empty(int(indptr[-1]), dtype=np.int32)
    rest = (old.indptr, old.indices, kept, dec.zones, old_of_new, removed, row_at, row_len, buf)
    n = len(dec)
    if n_threads > 1 and n > 1:
        # ranges of about equal numbers of entries
        cuts = np.searchsorted(indptr, np.linspace(0, indptr[-1], n_threads + 1)[1:-1])
        bounds = [0, *(int(c) for c in cuts), n]

        def run(t: int) -> None:
            patch_fill_kernel(bounds[t], bounds[t + 1], indptr, indices, *rest)

        list(shared_pool(n_threads).map(run, range(n_threads)))
    else:
        patch_fill_kernel(0, n, indptr, indices, *rest)
    indptr.setflags(write=False)
    indices.setflags(write=False)
    return Adjacency(indptr=indptr, indices=indices)
