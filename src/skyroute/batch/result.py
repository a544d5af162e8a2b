"""The outcome of one batch request."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError

__all__ = ["STATUSES", "BatchResult", "Status"]

Status = Literal["ok", "invalid", "no_route", "unsafe", "error"]
STATUSES: tuple[str, ...] = ("ok", "invalid", "no_route", "unsafe", "error")
"""``ok``: planned and verified; ``invalid``: the request is malformed, off the map or
in a building; ``no_route``: no collision-free route; ``unsafe``: a route was found but
failed the exact verification against the blocking geometry (never written as a route);
``error``: an unexpected failure (retried on resume)."""


@dataclass(frozen=True, eq=False)
class BatchResult:
    """One request's outcome.

    Attributes
    ----------
    index : int
        Position of the request in the batch (results come back in this order).
    id : str
        The request's id.
    status : str
        One of :data:`STATUSES`.
    error : str
        Why the request failed ("" when ``status == "ok"``).
    waypoints_m : (K, 2) float array or None
        The verified route in the map's local metric coordinates [m].
    lonlat : (K, 2) float array or None
        The same waypoints as WGS84 (lon, lat) [degrees].
    length_m, peak_risk, cumulative_risk, min_clearance_m : float
        Route metrics (:func:`skyroute.evaluate_route`); NaN when there is no route.
    time_s : float
        Planning time of the request (search and smoothing) [s].
    properties : dict or None
        Further facts the route's output carries (a deconflicted fleet's schedule:
        ``depart``, ``arrive``, ``times``..., and ``deconfliction``); None for a plain batch.
    """

    index: int
    id: str
    status: Status
    error: str = ""
    waypoints_m: NDArray[np.float64] | None = None
    lonlat: NDArray[np.float64] | None = None
    length_m: float = math.nan
    peak_risk: float = math.nan
    cumulative_risk: float = math.nan
    min_clearance_m: float = math.nan
    time_s: float = 0.0
    properties: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise InvalidInputError(f"status must be one of {STATUSES}, got {self.status!r}")
        if (self.status == "ok") != (self.waypoints_m is not None):
            raise InvalidInputError("a result has waypoints exactly when its status is 'ok'")
        for name in ("waypoints_m", "lonlat"):
            arr = getattr(self, name)
            if arr is not None:
                arr = np.array(arr, dtype=np.float64)
                arr.setflags(write=False)
                object.__setattr__(self, name, arr)

    @property
    def ok(self) -> bool:
        """Whether a verified route was planned."""
        return self.status == "ok"
