"""Flight levels: the stack of altitudes above ground a 3D route may cruise at (issue 24).

A :class:`FlightLevels` is a validated, sorted tuple of altitudes [m above ground]. A route
over a stack takes off vertically at its start, cruises at one or more levels (changing level
by vertical legs), and lands vertically at its goal; a stack of one level is the classic
single-altitude route with its take-off and landing.

The default stack, :data:`DEFAULT_LEVELS_M` = 30, 45, 60, 90, 120 m, spans the open category's
120 m ceiling (EU 2019/947 UAS.OPEN.010, FAA 14 CFR 107.51) with finer steps low down, where
most city buildings end and most of the choice is.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from skyroute._errors import InvalidInputError
from skyroute.common.validate import is_number

__all__ = ["DEFAULT_LEVELS_M", "MAX_LEVEL_M", "FlightLevels", "parse_levels"]

DEFAULT_LEVELS_M = (30.0, 45.0, 60.0, 90.0, 120.0)
"""Default stack [m above ground]: finer steps low down, up to the usual 120 m ceiling."""

MAX_LEVEL_M = 500.0
"""Highest level accepted [m above ground] (far above any small-drone ceiling: a typo guard)."""


@dataclass(frozen=True)
class FlightLevels:
    """A stack of flight levels [m above ground], strictly increasing.

    Attributes
    ----------
    altitudes_m
        The levels [m above ground], strictly increasing, each > 0 and <= :data:`MAX_LEVEL_M`.

    Raises
    ------
    InvalidInputError
        When the stack is empty, a level is not a finite number, is <= 0 or above
        :data:`MAX_LEVEL_M`, or the levels are unsorted or repeated (one line says which).

    Examples
    --------
    >>> FlightLevels([30, 60, 90]).altitudes_m
    (30.0, 60.0, 90.0)
    >>> FlightLevels([60, 30])
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: flight levels must be strictly increasing, got [60, 30]
    """

    altitudes_m: tuple[float, ...] = DEFAULT_LEVELS_M

    def __post_init__(self) -> None:
        raw = self.altitudes_m
        if isinstance(raw, str | bytes) or not isinstance(raw, Iterable):
            raise InvalidInputError(f"flight levels must be a list of altitudes [m], got {raw!r}")
        values = list(raw)
        shown = _show(values)
        if not values:
            raise InvalidInputError("flight levels must hold at least one altitude [m], got none")
        for v in values:
            if not is_number(v) or not math.isfinite(v):
                raise InvalidInputError(f"flight levels must be finite numbers [m], got {v!r} in {shown}")
            if v <= 0:
                raise InvalidInputError(f"flight levels must be > 0 m above ground, got {v!r} in {shown}")
            if v > MAX_LEVEL_M:
                raise InvalidInputError(
                    f"flight levels must be at most {MAX_LEVEL_M:g} m above ground, got {v!r} in {shown}"
                )
        for a, b in zip(values[:-1], values[1:], strict=True):
            if a == b:
                raise InvalidInputError(f"flight levels must not repeat, got {a!r} twice in {shown}")
            if b < a:
                raise InvalidInputError(f"flight levels must be strictly increasing, got {shown}")
        object.__setattr__(self, "altitudes_m", tuple(float(v) for v in values))

    @classmethod
    def single(cls, altitude_m: float) -> FlightLevels:
        """A stack of one level (the classic ``--altitude``)."""
        return cls((altitude_m,))

    def check_clearance(self, clearance_m: float) -> FlightLevels:
        """This stack, or InvalidInputError when its lowest level is within ``clearance_m`` of the ground.

        The ground is the lowest obstacle of all: a level must keep the same clearance [m] from
        it as from a building's roof.
        """
        low = self.altitudes_m[0]
        if low <= clearance_m:
            raise InvalidInputError(
                f"flight level {low:g} m is not above the clearance {clearance_m:g} m from the ground; "
                f"give levels above {clearance_m:g} m"
            )
        return self

    @property
    def lowest_m(self) -> float:
        return self.altitudes_m[0]

    @property
    def highest_m(self) -> float:
        return self.altitudes_m[-1]

    def __len__(self) -> int:
        return len(self.altitudes_m)

    def __iter__(self) -> Iterator[float]:
        return iter(self.altitudes_m)

    def __getitem__(self, i: int) -> float:
        return self.altitudes_m[i]

    def text(self) -> str:
        """``"30,45,60"``: the stack as ``--levels`` takes it."""
        return ",".join(f"{a:g}" for a in self.altitudes_m)


def _show(values: list[Any]) -> str:
    return (
        "["
        + ", ".join(repr(v) if not isinstance(v, float) or not v.is_integer() else f"{v:g}" for v in values)
        + "]"
    )


def parse_levels(text: str) -> FlightLevels:
    """``"30,60,90"`` (metres above ground, comma-separated) -> :class:`FlightLevels`.

    Raises
    ------
    InvalidInputError
        For an empty list, a part that is not a number, or a stack :class:`FlightLevels` refuses.

    Examples
    --------
    >>> parse_levels("30, 60,90").altitudes_m
    (30.0, 60.0, 90.0)
    >>> parse_levels("30,abc")
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: --levels must be altitudes [m] separated by commas, got '30,abc'
    """
    parts = [p.strip() for p in str(text).split(",")]
    if not any(parts):
        raise InvalidInputError(f"--levels must hold at least one altitude [m], got {text!r}")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise InvalidInputError(f"--levels must be altitudes [m] separated by commas, got {text!r}") from None
    return FlightLevels(tuple(values))
