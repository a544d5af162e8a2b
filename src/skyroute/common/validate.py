"""Validation of numbers and point arrays shared by every public API and reader."""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError

__all__ = ["as_point", "as_waypoints", "as_xy", "is_finite_number", "is_number"]


def is_number(value: Any) -> bool:
    """True for a real number (int, float, numpy scalar), not a bool; NaN and inf included."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def is_finite_number(value: Any) -> bool:
    """True for a finite real number that is not a bool."""
    return is_number(value) and math.isfinite(value)


def as_xy(values: ArrayLike, name: str) -> tuple[NDArray[np.float64], bool]:
    """``values`` as an (N, 2) float array, and whether it was a single (2,) point."""
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be an (N, 2) array of numbers, got {values!r}") from exc
    single = arr.shape == (2,)
    if single:
        arr = arr.reshape(1, 2)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InvalidInputError(f"{name} must have shape (N, 2) or (2,), got {arr.shape}")
    if not np.isfinite(arr).all():
        row = int(np.flatnonzero(~np.isfinite(arr).all(axis=1))[0])
        raise InvalidInputError(f"{name} must be finite; row {row} is {arr[row].tolist()!r}")
    return arr, single


def as_point(value: ArrayLike, name: str) -> NDArray[np.float64]:
    """``value`` as a read-only finite (2,) float array (x, y) [m], or raise InvalidInputError."""
    try:
        p = np.array(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be an (x, y) point in metres, got {value!r}") from exc
    if p.shape != (2,) or not np.isfinite(p).all():
        raise InvalidInputError(f"{name} must be a finite (x, y) point in metres, got {value!r}")
    p.setflags(write=False)
    return p


def as_waypoints(waypoints: ArrayLike, name: str = "waypoints") -> NDArray[np.float64]:
    """``waypoints`` as a new finite (K, 2) float array, K >= 1; else InvalidInputError naming ``name``."""
    try:
        w = np.array(waypoints, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a (K, 2) array of numbers, got {waypoints!r}") from exc
    if w.ndim != 2 or w.shape[1] != 2 or len(w) < 1:
        raise InvalidInputError(f"{name} must have shape (K, 2) with K >= 1, got {w.shape}")
    if not np.isfinite(w).all():
        raise InvalidInputError(f"{name} must be finite")
    return w
