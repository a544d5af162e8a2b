"""The search queue (skyroute.graph._heap_kernel) pops what heapq pops, entry for entry."""

from __future__ import annotations

import heapq

import numpy as np
import pytest
from numba import njit

from skyroute.graph._heap_kernel import heap_grow, heap_pop, heap_push


@njit(cache=False)
def _drain(keys, pops_every):  # type: ignore[no-untyped-def]
    """Push keys (counter = index, node = 2 * index, g = -key), popping every ``pops_every`` pushes."""
    hp = np.empty((2, 4, 4), np.float64)  # tiny: forces several growths
    size = 0
    out = np.empty((keys.shape[0], 4), np.float64)
    n_out = 0
    for i in range(keys.shape[0]):
        if size == hp.shape[1]:
            hp = heap_grow(hp)
        heap_push(hp, 1, size, keys[i], float(i), float(2 * i), -keys[i])
        size += 1
        if (i + 1) % pops_every == 0:
            for c in range(4):
                out[n_out, c] = hp[1, 0, c]
            heap_pop(hp, 1, size)
            size -= 1
            n_out += 1
    while size > 0:
        for c in range(4):
            out[n_out, c] = hp[1, 0, c]
        heap_pop(hp, 1, size)
        size -= 1
        n_out += 1
    return out, hp.shape[1]


@pytest.mark.parametrize("pops_every", [1, 2, 3, 1000])
def test_pop_order_is_heapq_order(pops_every):
    rng = np.random.default_rng(pops_every)
    keys = np.round(rng.normal(size=500), 1)  # many equal keys: the counter breaks the ties
    got, cap = _drain(keys, pops_every)
    ref: list[tuple[float, int]] = []
    want = []
    for i, k in enumerate(keys):
        heapq.heappush(ref, (float(k), i))
        if (i + 1) % pops_every == 0:
            want.append(heapq.heappop(ref))
    while ref:
        want.append(heapq.heappop(ref))
    assert [(float(k), int(c)) for k, c in got[:, :2]] == want
    assert (got[:, 2] == 2 * got[:, 1]).all() and (got[:, 3] == -got[:, 0]).all()  # rows move whole
    assert cap >= 4 and (pops_every != 1000 or cap >= 500)


def test_grow_keeps_every_plane():
    hp = np.arange(2 * 3 * 4, dtype=np.float64).reshape(2, 3, 4)
    out = heap_grow(hp)
    assert out.shape == (2, 6, 4) and np.array_equal(out[:, :3], hp)
