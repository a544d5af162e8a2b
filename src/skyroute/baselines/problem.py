"""The shape every baseline shares: a :class:`Problem` and a :class:`Result` (local metres [m])."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.validate import as_point

__all__ = ["STATUSES", "Problem", "Result"]

STATUSES = (
    "success",
    "local minimum",
    "oscillation",
    "left map",
    "iteration budget",
    "time budget",
    "collision",
    "invalid start",
    "invalid goal",
    "no solution",
)
"""Values of :attr:`Result.status` (``"success"`` or the failure reason)."""


@dataclass(frozen=True)
class Problem:
    """A single-query planning problem in local metric coordinates [m].

    Attributes
    ----------
    start, goal : (2,) float arrays
        Start and goal (x, y) [m].
    extent : (xmin, ymin, xmax, ymax)
        The map area [m]; a planner may not leave it.
    goal_tolerance_m : float
        A path ends within this distance of ``goal`` [m] (baselines append the
        goal itself, so their paths end exactly on it).
    """

    start: NDArray[np.float64]
    goal: NDArray[np.float64]
    extent: tuple[float, float, float, float]
    goal_tolerance_m: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", as_point(self.start, "start"))
        object.__setattr__(self, "goal", as_point(self.goal, "goal"))
        try:
            ext = tuple(float(v) for v in self.extent)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(
                f"extent must be (xmin, ymin, xmax, ymax) [m], got {self.extent!r}"
            ) from exc
        if len(ext) != 4 or not all(map(math.isfinite, ext)) or ext[0] >= ext[2] or ext[1] >= ext[3]:
            raise InvalidInputError(
                f"extent must be (xmin, ymin, xmax, ymax) with min < max, got {self.extent!r}"
            )
        object.__setattr__(self, "extent", ext)
        if not (math.isfinite(self.goal_tolerance_m) and self.goal_tolerance_m > 0):
            raise InvalidInputError(f"goal_tolerance_m must be > 0, got {self.goal_tolerance_m!r}")

    def inside(self, xy: NDArray[np.float64]) -> bool:
        """Whether the point (x, y) [m] lies in the extent (closed)."""
        x0, y0, x1, y1 = self.extent
        return bool(x0 <= xy[0] <= x1 and y0 <= xy[1] <= y1)


@dataclass(frozen=True, eq=False)
class Result:
    """Outcome of one ``solve`` call.

    Attributes
    ----------
    status : str
        ``"success"`` or the failure reason, one of :data:`STATUSES`.
    waypoints : (K, 2) float array or None
        The path [m] on success (start first, goal last); None otherwise.
    time_s : float
        Wall time of the solve [s].
    iterations : int
        Steps (M-APF) or planner iterations (RRT*) used.
    message : str
        A human-readable detail.
    info : dict
        Planner-specific figures (for example the best cost).
    """

    status: str
    waypoints: NDArray[np.float64] | None
    time_s: float
    iterations: int = 0
    message: str = ""
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise InvalidInputError(f"status must be one of {STATUSES}, got {self.status!r}")
        if self.waypoints is not None:
            w = np.array(self.waypoints, dtype=np.float64)
            if w.ndim != 2 or w.shape[1] != 2 or len(w) < 2:
                raise InvalidInputError(f"waypoints must have shape (K, 2) with K >= 2, got {w.shape}")
            w.setflags(write=False)
            object.__setattr__(self, "waypoints", w)
        if self.status == "success" and self.waypoints is None:
            raise InvalidInputError("a successful result needs waypoints")

    @property
    def success(self) -> bool:
        return self.status == "success"
