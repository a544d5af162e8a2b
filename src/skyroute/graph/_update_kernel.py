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

from skyroute.graph._adjacency_kernel import _YES, free_neighbours

__all__ = ["patch_fill_kernel", "patch_rows_kernel"]


@njit(cache=True, nogil=True)
def patch_rows_kernel(  # type: ignore[no-untyped-def]
    old_indptr, old_indices, kept, added, ix, iy, level, zones, codes, depth, table, shift2
):
    """Row offsets of the new leaf graph and what :func:`patch_fill_kernel` needs to fill the rows.

    ``kept[j]`` is the new index of old leaf ``j`` (-1 if replaced; increasing where
    kept); ``added`` the new indices of the other leaves; ``ix`` ... ``codes`` the new
    leaf arrays with the bucket ``table`` of :func:`skyroute.graph.adjacency.adjacency`.
    Returns ``(indptr, old_of_new, removed, row_at, row_len, buf, n_dirty)``: the rows found
    again are ``buf[row_at[i]:row_at[i] + row_len[i]]``; ``n_dirty`` counts them.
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
    todo = np.empty(n, np.int64)  # the dirty kept leaves, in the order they were found
    n_todo = 0
    for t in range(added.shape[0]):
        dirty[added[t]] = True
    # kept leaves that lost a neighbour (a replaced free leaf lists them)
    for j in range(n_old):
        if kept[j] < 0:
            for a in range(old_indptr[j], old_indptr[j + 1]):
                v = kept[old_indices[a]]
                if v >= 0 and not dirty[v]:
                    dirty[v] = True
                    todo[n_todo] = v
                    n_todo += 1
    # rows found again (each once), in a scratch CSR: added free leaves first, as they also
    # mark the kept leaves that gain a neighbour
    row_at = np.full(n, -1, np.int64)
    row_len = np.zeros(n, np.int64)
    buf = np.empty(1024, np.int32)
    used = np.int64(0)  # an int64 from the start: free_neighbours' one signature (not a literal 0)
    n_dirty = 0
    for phase in range(2):
        for t in range(added.shape[0] if phase == 0 else n_todo):
            i = added[t] if phase == 0 else todo[t]
            if zones[i] == 0 or row_at[i] >= 0:
                continue
            need = used + 4 * (np.int64(1) << (depth - np.int64(level[i]))) + 4
            if need > buf.shape[0]:
                grown = np.empty(max(2 * buf.shape[0], need), np.int32)
                grown[:used] = buf[:used]
                buf = grown
            c = free_neighbours(i, ix, iy, level, zones, codes, depth, table, shift2, buf, used, _YES)
            row_at[i] = used
            row_len[i] = c
            if phase == 0:
                for q in range(used, used + c):
                    v = buf[q]
                    if not dirty[v]:
                        dirty[v] = True
                        todo[n_todo] = v
                        n_todo += 1
            used += c
            n_dirty += 1
    # row offsets
    indptr = np.zeros(n + 1, np.int64)
    for i in range(n):
        c = 0
        if zones[i] > 0:
            if row_at[i] >= 0:
                c = row_len[i]
            else:
                j = old_of_new[i]
                c = old_indptr[j + 1] - old_indptr[j]
        indptr[i + 1] = indptr[i] + c
    return indptr, old_of_new, removed, row_at, row_len, buf[:used], n_dirty


@njit(cache=True, nogil=True, inline="always")
def _row_shift(a, b, old_indices, removed, kept):  # type: ignore[no-untyped-def]
    """``(uniform, d)`` for the non-empty old row ``old_indices[a:b]`` (sorted): ``uniform`` when no
    replaced leaf lies between its first and last neighbour, so one shift ``d`` renumbers it all."""
    first = old_indices[a]
    if removed[first] == removed[old_indices[b - 1]]:
        return True, np.int32(kept[first] - first)
    return False, np.int32(0)


@njit(cache=True, nogil=True)
def patch_fill_kernel(  # type: ignore[no-untyped-def]
    i0, i1, indptr, indices, old_indptr, old_indices, kept, zones, old_of_new, removed, row_at, row_len, buf
):
    """Write rows ``[i0, i1)`` of the new CSR ``indices`` (the outputs of :func:`patch_rows_kernel`).

    Rows found again are copied from ``buf``; the others are old rows renumbered (by one
    shift when no replaced leaf lies between their first and last neighbour). Rows are
    independent, so ranges may be written by concurrent threads.
    """
    # consecutive rows renumbered by the same shift, from consecutive old rows, are copied as
    # one block (run_* : the pending block: new rows from run_i, old entries from run_a)
    run_i = i0
    run_a = np.int64(0)
    run_d = np.int32(0)
    run_j = np.int64(-2)  # old row of the block's last row (-2: no block)
    for i in range(i0, i1 + 1):
        j = old_of_new[i] if i < i1 else np.int64(-1)
        plain = i < i1 and row_at[i] < 0 and j >= 0
        d = np.int32(0)
        if plain:
            a = old_indptr[j]
            b = old_indptr[j + 1]
            if b > a:
                plain, d = _row_shift(a, b, old_indices, removed, kept)
            else:
                d = run_d  # an empty row joins any block
        if plain and run_j >= 0 and j == run_j + 1 and d == run_d:
            run_j = j
            continue
        if run_j >= 0:  # flush the block
            p0 = indptr[run_i]
            n_entries = indptr[i] - p0
            for q in range(n_entries):
                indices[p0 + q] = old_indices[run_a + q] + run_d
            run_j = np.int64(-2)
        if i == i1:
            break
        if plain:
            run_i = i
            run_a = old_indptr[j]
            run_d = d
            run_j = j
            continue
        if zones[i] == 0:
            continue
        p = indptr[i]
        if row_at[i] >= 0:
            a = row_at[i]
            for q in range(row_len[i]):
                indices[p + q] = buf[a + q]
        else:
            j = old_of_new[i]
            a = old_indptr[j]
            b = old_indptr[j + 1]
            if b > a:
                uniform, d = _row_shift(a, b, old_indices, removed, kept)
                if uniform:
                    for q in range(b - a):
                        indices[p + q] = old_indices[a + q] + d
                else:
                    for q in range(b - a):
                        indices[p + q] = kept[old_indices[a + q]]
