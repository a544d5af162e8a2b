"""Compiled kernels of :mod:`skyroute.graph.adjacency` (numba).

Leaves are located by Morton code with a bucket table: ``table[b]`` is the last
leaf whose code is at most ``b << shift2``, so the leaf holding a finest cell of
bucket ``b`` lies in ``[table[b], table[b + 1]]`` (a few entries), found by bisection.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from skyroute.decomposition.morton import morton_code

__all__ = ["adjacency_kernel", "bucket_table", "free_neighbours", "locate_cell"]

_ZERO = np.int64(0)
_NO = np.bool_(False)
_YES = np.bool_(True)
"""``0``, ``False`` and ``True`` typed as ``int64`` and ``bool`` for calls of :func:`free_neighbours`
(a compiled function of its own): literals would be typed ``Literal[...]`` and compile it again
for each (another specialisation)."""


@njit(cache=True, nogil=True)
def bucket_table(codes, shift2, n_buckets):  # type: ignore[no-untyped-def]
    """``t[b]`` = index of the last leaf with code <= ``b << shift2`` (-1 if none), b in [0, n_buckets]."""
    t = np.empty(n_buckets + 1, np.int64)
    i = -1
    n = codes.shape[0]
    for b in range(n_buckets + 1):
        c = np.int64(b) << shift2
        while i + 1 < n and codes[i + 1] <= c:
            i += 1
        t[b] = i
    return t


@njit(cache=True, nogil=True, inline="always")
def locate_cell(cx, cy, codes, level, depth, table, shift2):  # type: ignore[no-untyped-def]
    """Index of the leaf holding finest cell ``(cx, cy)`` (inside the root square), or -1."""
    code = morton_code(cx, cy)
    b = code >> shift2
    lo = table[b]
    hi = table[b + 1]
    if hi < 0:
        return -1
    if lo < 0:
        lo = 0
    while lo < hi:  # last index in [lo, hi] with codes[index] <= code
        mid = (lo + hi + 1) >> 1
        if codes[mid] <= code:
            lo = mid
        else:
            hi = mid - 1
    if codes[lo] > code:
        return -1
    s = np.int64(1) << (depth - np.int64(level[lo]))
    if code >= codes[lo] + s * s:
        return -1
    return lo


@njit(cache=True, nogil=True)
def free_neighbours(i, ix, iy, level, zones, codes, depth, table, shift2, out, pos, write):  # type: ignore[no-untyped-def]
    """Free neighbours of leaf ``i``: leaves along each edge (walked), then the 4 corners.

    Written sorted at ``out[pos:]`` when ``write``; returns their number. Compiled once and
    called by the adjacency and the implicit search (inlined into both, it was compiled four
    times: about a third of a first run's graph and search compile time).
    """
    side = np.int64(1) << depth
    x0 = np.int64(ix[i])
    y0 = np.int64(iy[i])
    s = np.int64(1) << (depth - np.int64(level[i]))
    n = 0
    for e in range(4):
        vertical = e < 2
        if e == 0:
            fx, fy = x0 - 1, y0
        elif e == 1:
            fx, fy = x0 + s, y0
        elif e == 2:
            fx, fy = x0, y0 - 1
        else:
            fx, fy = x0, y0 + s
        if fx < 0 or fy < 0 or fx >= side or fy >= side:
            continue
        t = np.int64(0)
        while t < s:
            px = fx if vertical else x0 + t
            py = y0 + t if vertical else fy
            j = locate_cell(px, py, codes, level, depth, table, shift2)
            if j < 0:  # a cell outside every leaf (the grid's cropped margin)
                t += 1
                continue
            if zones[j] > 0:
                if write:
                    out[pos + n] = j
                n += 1
            sj = np.int64(1) << (depth - np.int64(level[j]))
            t = (np.int64(iy[j]) if vertical else np.int64(ix[j])) + sj - (y0 if vertical else x0)
    for c in range(4):
        px = x0 - 1 if (c & 1) == 0 else x0 + s
        py = y0 - 1 if (c >> 1) == 0 else y0 + s
        if px < 0 or py < 0 or px >= side or py >= side:
            continue
        j = locate_cell(px, py, codes, level, depth, table, shift2)
        if j < 0 or zones[j] == 0:
            continue
        jx = np.int64(ix[j])
        jy = np.int64(iy[j])
        sj = np.int64(1) << (depth - np.int64(level[j]))
        # a corner leaf that reaches along one of the corner's two edges was found by that walk
        if (jx < x0 + s and jx + sj > x0) or (jy < y0 + s and jy + sj > y0):
            continue
        if write:
            out[pos + n] = j
        n += 1
    if write and n > 1:
        if n <= 16:
            for a in range(1, n):
                v = out[pos + a]
                b = a - 1
                while b >= 0 and out[pos + b] > v:
                    out[pos + b + 1] = out[pos + b]
                    b -= 1
                out[pos + b + 1] = v
        else:  # Shell sort (Ciura's gaps): ``out[pos:pos + n].sort()`` compiled numba's quicksort
            for gap in (701, 301, 132, 57, 23, 10, 4, 1):
                for a in range(gap, n):
                    v = out[pos + a]
                    b = a
                    while b >= gap and out[pos + b - gap] > v:
                        out[pos + b] = out[pos + b - gap]
                        b -= gap
                    out[pos + b] = v
    return n


@njit(cache=True, nogil=True, parallel=True)
def adjacency_kernel(ix, iy, level, zones, codes, depth, table, shift2):  # type: ignore[no-untyped-def]
    """CSR adjacency of the free leaves: ``(indptr int64 (L + 1,), indices int32 (E,))``.

    Two passes over the leaves (count, then fill), each row independent of the
    others, so the result does not depend on the number of threads; rows are sorted.
    """
    n_leaves = ix.shape[0]
    indptr = np.zeros(n_leaves + 1, np.int64)
    none = np.empty(0, np.int32)
    for i in prange(n_leaves):
        if zones[i] > 0:
            indptr[i + 1] = free_neighbours(  # prange's index is a uint64: one int64 signature
                np.int64(i), ix, iy, level, zones, codes, depth, table, shift2, none, _ZERO, _NO
            )
    for i in range(n_leaves):
        indptr[i + 1] += indptr[i]
    indices = np.empty(indptr[n_leaves], np.int32)
    for i in prange(n_leaves):
        if zones[i] > 0:
            free_neighbours(
                np.int64(i), ix, iy, level, zones, codes, depth, table, shift2, indices, indptr[i], _YES
            )
    return indptr, indices
