"""The searches' priority queues: binary min-heaps in one float64 array (compiled, inlined).

A queue is a plane ``hp[side]`` of a ``(sides, capacity, 4)`` float64 array whose rows are
``(key, counter, node, g)``; rows are ordered by ``(key, counter)``, a total order (counters
are unique), so the pop sequence is that of :mod:`heapq` over the same tuples, entry for
entry. ``counter`` and ``node`` are integers below 2**53, exact in a float64. Keeping the
rows in one array (32 B each) instead of a list of tuples makes a push or pop about a third
cheaper (``benchmarks/bench_scale.py`` queries; the issue-12 notes).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["heap_grow", "heap_pop", "heap_push"]


@njit(cache=True, nogil=True)
def heap_grow(hp):  # type: ignore[no-untyped-def]
    """A copy of ``hp`` with twice the capacity (every plane's rows kept)."""
    cap = hp.shape[1]
    out = np.empty((hp.shape[0], 2 * cap, 4), np.float64)
    # element loops, not ``out[:, :cap] = hp``: the slice assignment's shape check formats its
    # error message in compiled code (numba's str and join), seconds of a first run's compile
    for s in range(hp.shape[0]):
        for r in range(cap):
            for c in range(4):
                out[s, r, c] = hp[s, r, c]
    return out


@njit(cache=True, nogil=True, inline="always")
def heap_push(hp, side, size, key, counter, node, g):  # type: ignore[no-untyped-def]
    """Insert ``(key, counter, node, g)`` into plane ``side`` holding ``size`` rows (capacity > size)."""
    pos = size
    while pos > 0:
        par = (pos - 1) >> 1
        pk = hp[side, par, 0]
        if key < pk or (key == pk and counter < hp[side, par, 1]):
            hp[side, pos, 0] = pk
            hp[side, pos, 1] = hp[side, par, 1]
            hp[side, pos, 2] = hp[side, par, 2]
            hp[side, pos, 3] = hp[side, par, 3]
            pos = par
        else:
            break
    hp[side, pos, 0] = key
    hp[side, pos, 1] = counter
    hp[side, pos, 2] = node
    hp[side, pos, 3] = g


@njit(cache=True, nogil=True, inline="always")
def heap_pop(hp, side, size):  # type: ignore[no-untyped-def]
    """Drop the top row of plane ``side`` holding ``size`` rows (read ``hp[side, 0]`` first)."""
    size -= 1
    if size == 0:
        return
    lk = hp[side, size, 0]
    lc = hp[side, size, 1]
    ln = hp[side, size, 2]
    lg = hp[side, size, 3]
    pos = 0
    while True:
        ch = 2 * pos + 1
        if ch >= size:
            break
        if ch + 1 < size:
            a = hp[side, ch + 1, 0]
            b = hp[side, ch, 0]
            if a < b or (a == b and hp[side, ch + 1, 1] < hp[side, ch, 1]):
                ch += 1
        ck = hp[side, ch, 0]
        if ck < lk or (ck == lk and hp[side, ch, 1] < lc):
            hp[side, pos, 0] = ck
            hp[side, pos, 1] = hp[side, ch, 1]
            hp[side, pos, 2] = hp[side, ch, 2]
            hp[side, pos, 3] = hp[side, ch, 3]
            pos = ch
        else:
            break
    hp[side, pos, 0] = lk
    hp[side, pos, 1] = lc
    hp[side, pos, 2] = ln
    hp[side, pos, 3] = lg
