"""The 3D route value object: waypoints (x, y, altitude) [m] and how they were found (issue 24)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError

__all__ = ["Route3D", "vertical_profile"]


def vertical_profile(waypoints_xyz: ArrayLike) -> tuple[float, float, float]:
    """(horizontal length, metres climbed, metres descended) [m] of a 3D polyline (K, 3)."""
    w = np.asarray(waypoints_xyz, dtype=np.float64)
    if len(w) < 2:
        return 0.0, 0.0, 0.0
    d = np.diff(w, axis=0)
    dz = d[:, 2]
    return float(np.hypot(d[:, 0], d[:, 1]).sum()), float(dz[dz > 0].sum()), float(-dz[dz < 0].sum())


@dataclass(frozen=True, eq=False)
class Route3D:
    """A planned route over a stack of flight levels, in local metres [m] and metres above ground.

    It takes off vertically at :attr:`start`, cruises at one or more levels (each change of level
    a vertical leg), and lands vertically at :attr:`goal`. Legs are either horizontal (at a
    level) or vertical.

    Attributes
    ----------
    waypoints : (K, 3) float array
        (x, y, altitude above ground) [m]; the first and last are on the ground (altitude 0).
    cost : float
        The objective ``J`` [m] of the path the search found over the multi-level graph (take-off,
        climbs, descents and landing included): the value the search minimised.
    objective : float
        ``J`` of the waypoints as returned (after smoothing; never above :attr:`cost`).
    nodes : (M,) int array
        The search's path in the multi-level graph (take-off leaf first).
    levels_m : tuple of float
        The levels flown, in order (one per level stretch).
    smoothed : bool
        Whether each level stretch was smoothed.
    start, goal : (2,) float arrays
        Take-off and landing points (x, y) [m].
    search_s, smooth_s : float
        Wall times [s].
    expanded : int
        Nodes the search expanded.
    """

    waypoints: NDArray[np.float64]
    cost: float
    objective: float
    nodes: NDArray[np.int64]
    levels_m: tuple[float, ...]
    smoothed: bool
    start: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))
    goal: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))
    search_s: float = 0.0
    smooth_s: float = 0.0
    expanded: int = 0

    def __post_init__(self) -> None:
        w = np.array(self.waypoints, dtype=np.float64)
        if w.ndim != 2 or w.shape[1] != 3 or len(w) < 2:
            raise InvalidInputError(f"a 3D route needs (K, 3) waypoints with K >= 2, got shape {w.shape}")
        if not np.isfinite(w).all():
            raise InvalidInputError("a 3D route's waypoints must be finite")
        d = np.diff(w, axis=0)
        sloped = (np.hypot(d[:, 0], d[:, 1]) > 1e-9) & (np.abs(d[:, 2]) > 1e-9)
        if sloped.any():
            raise InvalidInputError(
                "a 3D route's legs are horizontal or vertical; "
                f"leg {int(np.flatnonzero(sloped)[0])} is sloped"
            )
        for name, value in (
            ("waypoints", w),
            ("nodes", np.array(self.nodes, dtype=np.int64)),
            ("start", np.array(self.start, dtype=np.float64)),
            ("goal", np.array(self.goal, dtype=np.float64)),
        ):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "levels_m", tuple(float(z) for z in self.levels_m))
        for name in ("cost", "objective"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InvalidInputError(f"{name} must be finite and >= 0, got {v!r}")

    @property
    def xy(self) -> NDArray[np.float64]:
        """(K, 2) horizontal positions [m]."""
        return self.waypoints[:, :2]

    @property
    def altitudes_m(self) -> NDArray[np.float64]:
        """(K,) altitudes above ground [m]."""
        return self.waypoints[:, 2]

    @property
    def length_m(self) -> float:
        """Horizontal length [m] (vertical legs count 0)."""
        return vertical_profile(self.waypoints)[0]

    @property
    def climb_m(self) -> float:
        """Metres climbed, take-off included."""
        return vertical_profile(self.waypoints)[1]

    @property
    def descent_m(self) -> float:
        """Metres descended, landing included."""
        return vertical_profile(self.waypoints)[2]

    @property
    def time_s(self) -> float:
        return self.search_s + self.smooth_s

    def cruise_waypoints(self) -> NDArray[np.float64]:
        """The waypoints without the ground points (take-off and landing legs dropped): (K - 2, 3)."""
        return self.waypoints[1:-1]

    def __repr__(self) -> str:
        levels = "/".join(f"{z:g}" for z in self.levels_m)
        return (
            f"Route3D({len(self.waypoints)} waypoints, {self.length_m:.1f} m at {levels} m, "
            f"climb {self.climb_m:g} m, J {self.objective:.1f})"
        )
