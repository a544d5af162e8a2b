"""Morton (Z-order) codes of integer cell coordinates, used to locate leaves."""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = ["MAX_DEPTH", "locate_leaf", "morton_code", "morton_encode"]

MAX_DEPTH = 30
"""Deepest supported quadtree level (codes fit in 60 bits)."""


def _spread(v: NDArray[np.int64]) -> NDArray[np.uint64]:
    x = v.astype(np.uint64) & np.uint64(0xFFFFFFFF)
    x = (x | (x << np.uint64(16))) & np.uint64(0x0000FFFF0000FFFF)
    x = (x | (x << np.uint64(8))) & np.uint64(0x00FF00FF00FF00FF)
    x = (x | (x << np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    x = (x | (x << np.uint64(2))) & np.uint64(0x3333333333333333)
    x = (x | (x << np.uint64(1))) & np.uint64(0x5555555555555555)
    return x


def morton_encode(ix: NDArray[np.int64], iy: NDArray[np.int64]) -> NDArray[np.int64]:
    """Interleave the bits of non-negative ``ix`` (even bits) and ``iy`` (odd bits)."""
    code = _spread(np.asarray(ix)) | (_spread(np.asarray(iy)) << np.uint64(1))
    return code.astype(np.int64)


@njit(cache=True, nogil=True, inline="always")
def _spread_scalar(v):  # type: ignore[no-untyped-def]
    x = np.uint64(v) & np.uint64(0xFFFFFFFF)
    x = (x | (x << np.uint64(16))) & np.uint64(0x0000FFFF0000FFFF)
    x = (x | (x << np.uint64(8))) & np.uint64(0x00FF00FF00FF00FF)
    x = (x | (x << np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    x = (x | (x << np.uint64(2))) & np.uint64(0x3333333333333333)
    x = (x | (x << np.uint64(1))) & np.uint64(0x5555555555555555)
    return x


@njit(cache=True, nogil=True, inline="always")
def morton_code(cx, cy):  # type: ignore[no-untyped-def]
    """Compiled scalar :func:`morton_encode` of one finest-grid cell (cx, cy)."""
    return np.int64(_spread_scalar(cx) | (_spread_scalar(cy) << np.uint64(1)))


@njit(cache=True, nogil=True, inline="always")
def locate_leaf(cx, cy, codes, span):  # type: ignore[no-untyped-def]
    """Compiled: index of the leaf (Morton-sorted ``codes``, side ``span``) holding cell (cx, cy), or -1.

    The scalar twin of :meth:`skyroute.decomposition.Decomposition.locate_cells`.
    """
    code = morton_code(cx, cy)
    i = np.searchsorted(codes, code, side="right") - 1
    if i < 0:
        return -1
    s = span[i]
    if code >= codes[i] + s * s:
        return -1
    return i
