"""Morton (Z-order) codes of integer cell coordinates, used to locate leaves."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["MAX_DEPTH", "morton_decode", "morton_encode"]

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


def _compact(x: NDArray[np.uint64]) -> NDArray[np.int64]:
    x = x & np.uint64(0x5555555555555555)
    x = (x | (x >> np.uint64(1))) & np.uint64(0x3333333333333333)
    x = (x | (x >> np.uint64(2))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    x = (x | (x >> np.uint64(4))) & np.uint64(0x00FF00FF00FF00FF)
    x = (x | (x >> np.uint64(8))) & np.uint64(0x0000FFFF0000FFFF)
    x = (x | (x >> np.uint64(16))) & np.uint64(0x00000000FFFFFFFF)
    return x.astype(np.int64)


def morton_encode(ix: NDArray[np.int64], iy: NDArray[np.int64]) -> NDArray[np.int64]:
    """Interleave the bits of non-negative ``ix`` (even bits) and ``iy`` (odd bits)."""
    code = _spread(np.asarray(ix)) | (_spread(np.asarray(iy)) << np.uint64(1))
    return code.astype(np.int64)


def morton_decode(code: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Inverse of :func:`morton_encode`."""
    c = np.asarray(code).astype(np.uint64)
    return _compact(c), _compact(c >> np.uint64(1))
