"""The route value object: waypoints in local metric coordinates [m] and how they were found."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.validate import as_waypoints

__all__ = ["Route", "Snap", "polyline_length"]


@dataclass(frozen=True)
class Snap:
    """One endpoint moved out of an obstacle cell by the planner's ``snap_m``.

    Attributes
    ----------
    point
        Index of the point in the planned sequence (0 = start, then the vias,
        last = goal).
    from_xy, to_xy
        Where it was given and where it was moved to (x, y) [m].
    distance_m
        How far it moved [m] (> 0).
    """

    point: int
    from_xy: tuple[float, float]
    to_xy: tuple[float, float]
    distance_m: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.distance_m) and self.distance_m >= 0):
            raise InvalidInputError(f"Snap.distance_m must be finite and >= 0, got {self.distance_m!r}")


@dataclass(frozen=True, eq=False)
class Route:
    """A planned route in local metric coordinates [m].

    Attributes
    ----------
    waypoints : (K, 2) float array
        Start, intermediate waypoints, goal [m].
    length_m : float
        Polyline length [m].
    cost : float
        Graph cost of the cell path: its objective ``J`` on the leaf graph (default cost
        model), or the sum of ``s(q_b) |c_a - c_b|`` (paper or callable cost).
    cells : (M,) int array
        Leaf indices of the cell path, start leaf first.
    smoothed : bool
        Whether line-of-sight smoothing was applied.
    search_s, smooth_s, refine_s : float
        Wall time of the graph search, the smoothing and the refinement [s].
    start, goal : (2,) float arrays
        The points actually planned from and to (after snapping, if any).
    snapped_m : tuple of float
        How far start and goal were moved by ``snap_m`` (0 if not moved) [m].
    refined : bool
        Whether the route was refined against the field (:mod:`skyroute.route.refine`).
    snaps : tuple of Snap
        Every point that was moved (start, vias and goal), in order; empty
        when nothing was snapped.
    """

    waypoints: NDArray[np.float64]
    length_m: float
    cost: float
    cells: NDArray[np.int64]
    smoothed: bool
    search_s: float = 0.0
    smooth_s: float = 0.0
    start: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))
    goal: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))
    snapped_m: tuple[float, float] = (0.0, 0.0)
    expanded: int = 0
    refined: bool = False
    refine_s: float = 0.0
    snaps: tuple[Snap, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "snaps", tuple(self.snaps))
        w = as_waypoints(self.waypoints)
        if len(w) < 2:
            raise InvalidInputError(f"a route needs at least 2 waypoints, got {len(w)}")
        for name, value in (
            ("waypoints", w),
            ("cells", np.array(self.cells, dtype=np.int64)),
            ("start", np.array(self.start, dtype=np.float64)),
            ("goal", np.array(self.goal, dtype=np.float64)),
        ):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        if not (math.isfinite(self.length_m) and self.length_m >= 0):
            raise InvalidInputError(f"length_m must be finite and >= 0, got {self.length_m!r}")

    @property
    def time_s(self) -> float:
        """Search, smoothing and refinement time [s]."""
        return self.search_s + self.smooth_s + self.refine_s


def polyline_length(waypoints: NDArray[np.float64]) -> float:
    """Length [m] of a polyline (K, 2)."""
    return float(np.hypot(*np.diff(waypoints, axis=0).T).sum()) if len(waypoints) > 1 else 0.0
