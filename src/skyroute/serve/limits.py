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
        Threads of the planning pool (0: one per CPU core this process may use).
    max_queue
        Planning requests that may wait for a thread beyond those running; more are shed
        at once with 503 and ``Retry-After`` (None: 4 per planning thread; see
        :mod:`skyroute.serve.admission`).
    max_queue_wait_s
        Longest wait [s] of a planning request for a thread: a request whose expected wait
        (its place in the queue times the measured time per request, over the threads) is
        longer is shed at once (503), and an admitted one that waited longer is shed before
        it plans.
    rate_limit_per_s
        Requests a second each client (API key and address) may send to ``/v1`` on average,
        in bursts of one second's worth; more get 429 with ``Retry-After`` (0: no limit).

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
    max_queue: int | None = None
    max_queue_wait_s: float = 0.1
    rate_limit_per_s: float = 0.0

    def __post_init__(self) -> None:
        problems = []
        for name in ("max_body_bytes", "max_via", "max_batch", "max_cells"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                problems.append(f"{name} must be an integer >= 1, got {v!r}")
        t = self.planning_threads
        if isinstance(t, bool) or not isinstance(t, int) or t < 0:
            problems.append(f"planning_threads must be an integer >= 0, got {t!r}")
        q = self.max_queue
        if q is not None and (isinstance(q, bool) or not isinstance(q, int) or q < 0):
            problems.append(f"max_queue must be None or an integer >= 0, got {q!r}")
        r = self.rate_limit_per_s
        if isinstance(r, bool) or not isinstance(r, int | float) or not (math.isfinite(r) and r >= 0):
            problems.append(f"rate_limit_per_s must be a finite number >= 0, got {r!r}")
        for name in ("max_queue_wait_s", "max_snap_m", "max_risk_weight", "max_suboptimality"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and v > 0):
                problems.append(f"{name} must be a finite number > 0, got {v!r}")
        if problems:
            raise InvalidInputError("invalid service limits", problems=problems)
