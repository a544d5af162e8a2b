"""Request limits of the planning service (body size, via points, batch size, cells)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from skyroute._errors import InvalidInputError

__all__ = ["ServiceLimits"]


@dataclass(frozen=True)
class ServiceLimits:
    """Limits the service enforces on every request; validated on construction.

    Attributes
    ----------
    max_body_bytes
        Largest request body [bytes]; larger bodies get 413.
    max_via
        Most ``via`` points in one route request (422 above).
    max_batch
        Most pairs in one ``routes:batch`` request (422 above).
    max_cells
        Most leaves one ``cells`` response holds (422 above: ask for a smaller box).
    max_snap_m
        Largest ``snap_m`` a request may ask for [m].
    max_risk_weight
        Largest ``risk_weight`` a request may ask for (the objective is
        ``J = integral of (1 + risk_weight * r) ds``; the planner's default is 6).
    max_suboptimality
        Largest ``suboptimality`` (weighted A*: the leaf path costs at most ``1 + e`` times
        the optimum) a request may ask for.
    planning_threads
        Threads of the planning pool (0: one per CPU core, at least 2).

    Examples
    --------
    >>> ServiceLimits().max_batch
    100
    >>> ServiceLimits(max_batch=0)
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: invalid service limits
      - max_batch must be an integer >= 1, got 0
    """

    max_body_bytes: int = 1_000_000
    max_via: int = 25
    max_batch: int = 100
    max_cells: int = 60_000
    max_snap_m: float = 500.0
    max_risk_weight: float = 1000.0
    max_suboptimality: float = 2.0
    planning_threads: int = 0

    def __post_init__(self) -> None:
        problems = []
        for name in ("max_body_bytes", "max_via", "max_batch", "max_cells"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                problems.append(f"{name} must be an integer >= 1, got {v!r}")
        t = self.planning_threads
        if isinstance(t, bool) or not isinstance(t, int) or t < 0:
            problems.append(f"planning_threads must be an integer >= 0, got {t!r}")
        for name in ("max_snap_m", "max_risk_weight", "max_suboptimality"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and v > 0):
                problems.append(f"{name} must be a finite number > 0, got {v!r}")
        if problems:
            raise InvalidInputError("invalid service limits", problems=problems)
