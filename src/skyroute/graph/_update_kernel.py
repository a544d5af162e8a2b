"""Compiled kernel of :mod:`skyroute.graph.update`: the patched CSR rows in one pass (numba).

A kept leaf (same square, same zone) whose old neighbours were all kept and which
no added free leaf touches has the same neighbours as before, so its row is its old
row renumbered (by one shift when no replaced leaf lies between its first and last
neighbour); every other free leaf's row is found again with the adjacency kernel's own
routine (:func:`free_neighbours`), so rows equal those of a full build.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from skyroute.graph._adjacency_kernel import free_neighbours

__all__ = ["patch_rows_kernel"]


@njit(cache=True)
def patch_rows_kernel(  # type: ignore[no-untyped-def]
    old_indptr, old_indices, kept, added, ix, iy, level, zones, codes, depth, table, shift2
):
    """CSR ``(indptr int64, indices int32, n_dirty)`` of the new leaf graph.

    ``kept[j]`` is the new index of old leaf ``j`` (-1 if replaced; increasing where
    kept); ``added`` the new indices of the other leaves; ``ix`` ... ``codes`` the new
    leaf arrays with the bucket ``table`` of :func:`skyroute.graph.adjacency.adjacency`.
    ``n_dirty`` is the number of rows found again.
    """
    n = ix.shape[0]
    n_old = kept.shape[0]
    old_of_new = np.full(n, -1, np.int64)
    # removed[j]: old leaves replaced before j; kept leaves with equal counts are renumbered
    # by the same shift (new leaves only stand where old ones were replaced)
    removed = np.empty(n_old, np.int64)
    r = 0
    for j in range(n_old):
        removed[j] = r
        if kept[j] >= 0:
            old_of_new[kept[j]] = j
        else:
            r += 1
    dirty = np.zeros(n, np.bool_)
    for t in range(added.shape[0]):
        dirty[added[t]] = True
    # kept leaves that lost a neighbour (a replaced free leaf lists them)
    for j in range(n_old):
        if kept[j] < 0:
            for a in range(old_indptr[j], old_indptr[j + 1]):
                v = kept[old_indices[a]]
                if v >= 0:
                    dirty[v] = True
    # rows found again (each once), in a scratch CSR: added free leaves first, as they also
    # mark the kept leaves that gain a neighbour
    row_at = np.full(n, -1, np.int64)
    row_len = np.zeros(n, np.int64)
    buf = np.empty(1024, np.int32)
    used = 0
    n_dirty = 0
    for phase in range(2):
        for t in range(added.shape[0] if phase == 0 else n):
            i = added[t] if phase == 0 else t
            if zones[i] == 0 or row_at[i] >= 0 or (phase == 1 and not dirty[i]):
                continue
            need = used + 4 * (np.int64(1) << (depth - np.int64(level[i]))) + 4
            if need > buf.shape[0]:
                grown = np.empty(max(2 * buf.shape[0], need), np.int32)
                grown[:used] = buf[:used]
                buf = grown
            c = free_neighbours(i, ix, iy, level, zones, codes, depth, table, shift2, buf, used, True)
            row_at[i] = used
            row_len[i] = c
            if phase == 0:
                for q in range(used, used + c):
                    dirty[buf[q]] = True
            used += c
            n_dirty += 1
    # one pass: offsets and rows (into an array sized for the old edges plus the rows found again)
    indptr = np.zeros(n + 1, np.int64)
    indices = np.empty(old_indices.shape[0] + used, np.int32)
    p = 0
    for i in range(n):
        if zones[i] > 0:
            if row_at[i] >= 0:
                a = row_at[i]
                for q in range(row_len[i]):
                    indices[p + q] = buf[a + q]
                p += row_len[i]
            else:
                j = old_of_new[i]
                a = old_indptr[j]
                b = old_indptr[j + 1]
                if b > a:
                    first = old_indices[a]
                    if removed[first] == removed[old_indices[b - 1]]:  # one shift for the whole (sorted) row
                        d = np.int32(kept[first] - first)
                        for q in range(b - a):
                            indices[p + q] = old_indices[a + q] + d
                    else:
                        for q in range(b - a):
                            indices[p + q] = kept[old_indices[a + q]]
                    p += b - a
        indptr[i + 1] = p
    indices = indices[:p]
    return indptr, indices, n_dirty
