"""Admission control of planning requests: a bounded queue and per-client token buckets.

An SRE puts a service behind a load balancer expecting it to say "not now" at once
when it is full, rather than letting latency grow without bound. The planning pool
has ``threads`` threads; :class:`Admission` admits at most ``threads + max_queue``
planning requests at a time (running or waiting for a thread), and once every thread
is busy only while the expected wait of the newcomer, its place in the queue times
the measured time per request (a moving average) over the threads, stays within
``max_wait_s``: the queue is sized from the measured cost and the cores, and shrinks
when the machine is slower (other jobs, long routes). A request beyond that is shed
at once: a 503 problem (``overloaded``) with ``Retry-After``. An admitted request that
still waits longer than ``max_wait_s`` for a thread (a batch ahead of it, a slow route)
is shed when its turn comes, before it plans (``queue-timeout``, 503), so no admitted
request waits behind an unbounded backlog.

:class:`RateLimiter` is a token bucket per client (API key and peer address):
``rate_per_s`` requests a second on average, bursts of ``burst``; beyond it a
429 problem (``rate-limited``) with ``Retry-After``. The service applies it
to ``/v1`` requests when it has one (``skyroute serve --rate-limit``).

Notes
-----
``Retry-After`` is whole seconds (RFC 9110, section 10.2.3), at least 1 and at most 30: the
time to serve the requests admitted and those shed in the last second or so, at the measured
cost per request, so that clients turned away come back spread over the time it takes.
The token bucket is the classic one (RFC 2698's single-rate form, without colours).
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from typing import Any, TypeVar

from skyroute._errors import InvalidInputError
from skyroute.serve.problem import ServiceProblem

__all__ = ["DEFAULT_MAX_WAIT_S", "Admission", "AdmissionTicket", "RateLimiter", "default_max_queue"]

T = TypeVar("T")

_QUEUE_PER_THREAD = 4
"""Default waiting requests per planning thread: with routes of ~10-20 ms [s] of CPU a full
queue drains in ~40-80 ms, within the latency an admitted request is promised."""
DEFAULT_MAX_WAIT_S = 0.1
"""Default longest wait [s] of an admitted request for a planning thread (expected at admission,
and checked again when a thread takes it)."""
_MAX_RETRY_AFTER_S = 30.0  # [s] the longest Retry-After told to a shed client
_MAX_CLIENTS = 10_000  # token buckets kept (least recently used dropped first)


def default_max_queue(threads: int) -> int:
    """The default queue bound for ``threads`` planning threads (:data:`_QUEUE_PER_THREAD` each).

    Examples
    --------
    >>> default_max_queue(2)
    8
    """
    return _QUEUE_PER_THREAD * max(1, int(threads))


def _retry_after_s(seconds: float) -> str:
    return str(max(1, math.ceil(seconds)))


class AdmissionTicket:
    """One admitted request: when it was admitted, and whether it holds a slot still."""

    __slots__ = ("admitted_at", "held")

    def __init__(self) -> None:
        self.admitted_at = time.perf_counter()
        self.held = True


class Admission:
    """The bounded queue in front of the planning pool (thread-safe).

    Parameters
    ----------
    threads
        Planning threads (> 0).
    max_queue
        Requests that may wait for a thread beyond those running (>= 0).
    max_wait_s
        Longest wait [s] for a thread of an admitted request (> 0); longer, and it is shed.
    on_change
        Called with ``(running, waiting)`` after every change (the metrics' gauges), or None.
    on_shed
        Called with the reason (``queue-full``, ``queue-timeout``) of every shed request, or None.

    Examples
    --------
    >>> a = Admission(1, max_queue=0)
    >>> t = a.admit()
    >>> try:
    ...     a.admit()
    ... except ServiceProblem as shed:
    ...     print(shed.status, shed.headers)
    503 {'Retry-After': '1'}
    >>> a.release(t); a.depth()
    (0, 0)
    """

    def __init__(
        self,
        threads: int,
        *,
        max_queue: int,
        max_wait_s: float = DEFAULT_MAX_WAIT_S,
        on_change: Callable[[int, int], None] | None = None,
        on_shed: Callable[[str], None] | None = None,
    ) -> None:
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise InvalidInputError(f"threads must be an integer >= 1, got {threads!r}")
        if isinstance(max_queue, bool) or not isinstance(max_queue, int) or max_queue < 0:
            raise InvalidInputError(f"max_queue must be an integer >= 0, got {max_queue!r}")
        if not (isinstance(max_wait_s, int | float) and math.isfinite(max_wait_s) and max_wait_s > 0):
            raise InvalidInputError(f"max_wait_s must be a finite number > 0, got {max_wait_s!r}")
        self.threads = threads
        self.max_queue = max_queue
        self.max_wait_s = float(max_wait_s)
        self._on_change = on_change
        self._on_shed = on_shed
        self._lock = threading.Lock()
        self._admitted = 0  # running + waiting
        self._running = 0
        self._cost_s = 0.02  # moving average of a request's time in a thread [s], for Retry-After
        self._shed_second, self._shed_now, self._shed_last = 0, 0, 0  # sheds in this and the last second

    @property
    def capacity(self) -> int:
        """Most requests admitted at once (running or waiting)."""
        return self.threads + self.max_queue

    def depth(self) -> tuple[int, int]:
        """(running, waiting) now."""
        with self._lock:
            return self._running, self._admitted - self._running

    def _changed(self, running: int, waiting: int) -> None:
        if self._on_change is not None:
            self._on_change(running, waiting)

    def _shed(self, reason: str, detail: str) -> ServiceProblem:
        if self._on_shed is not None:
            self._on_shed(reason)
        second = math.floor(time.monotonic())
        with self._lock:
            if second != self._shed_second:  # a new one-second window of shed counts
                self._shed_last = self._shed_now if second == self._shed_second + 1 else 0
                self._shed_now, self._shed_second = 0, second
            self._shed_now += 1
            # Retry-After: time to serve what is admitted and what was turned away in about a
            # second, so that the clients told to come back spread over the time it takes
            turned_away = max(self._shed_now, self._shed_last)
            drain_s = self._cost_s * (max(1, self._admitted) + turned_away) / self.threads
        retry = _retry_after_s(min(drain_s, _MAX_RETRY_AFTER_S))
        return ServiceProblem(503, "overloaded", detail, headers={"Retry-After": retry})

    def admit(self) -> AdmissionTicket:
        """Admit one request, or raise the 503 problem at once when the queue is full.

        Full: ``threads + max_queue`` admitted, or every thread busy and the newcomer's
        expected wait (:meth:`expected_wait_s`) longer than ``max_wait_s``.
        """
        with self._lock:
            expected = self._expected_wait_locked()
            admitted = self._admitted < self.capacity and expected <= self.max_wait_s
            if admitted:
                self._admitted += 1
                running, waiting = self._running, self._admitted - self._running
        if not admitted:
            raise self._shed(
                "queue-full",
                f"the service is at capacity (planning requests running or queued, at most {self.capacity}; "
                f"expected wait {expected:.3f} s, limit {self.max_wait_s:g} s); retry later",
            )
        self._changed(running, waiting)
        return AdmissionTicket()

    def refuse_early(self) -> ServiceProblem | None:
        """The 503 problem :meth:`admit` would raise now (counted as shed), or None if it would admit.

        For the service's outermost middleware: a full service answers before the request is
        routed and its body validated (the cheapest answer); :meth:`admit` still decides.
        """
        with self._lock:
            expected = self._expected_wait_locked()
            full = self._admitted >= self.capacity or expected > self.max_wait_s
        if not full:
            return None
        return self._shed(
            "queue-full",
            f"the service is at capacity (planning requests running or queued, at most {self.capacity}; "
            f"expected wait {expected:.3f} s, limit {self.max_wait_s:g} s); retry later",
        )

    def _expected_wait_locked(self) -> float:
        queued = self._admitted - self.threads + 1  # the newcomer's place in the queue (<= 0: a free thread)
        return 0.0 if queued <= 0 else queued * self._cost_s / self.threads

    def expected_wait_s(self) -> float:
        """The expected wait [s] for a thread of a request admitted now (0 while a thread is free)."""
        with self._lock:
            return self._expected_wait_locked()

    def start(self, ticket: AdmissionTicket) -> float:
        """A thread takes ``ticket``'s request: its wait [s]; the 503 problem if it waited too long."""
        waited = time.perf_counter() - ticket.admitted_at
        if waited > self.max_wait_s:
            self.release(ticket)
            raise self._shed(
                "queue-timeout",
                f"the request waited {waited:.3f} s for a planning thread, longer than the "
                f"limit of {self.max_wait_s:g} s; retry later",
            )
        with self._lock:
            self._running += 1
            running, waiting = self._running, self._admitted - self._running
        self._changed(running, waiting)
        return waited

    def finish(self, ticket: AdmissionTicket, seconds: float) -> None:
        """``ticket``'s request ran ``seconds`` [s] in a thread and is done."""
        with self._lock:
            self._running -= 1
            self._cost_s += 0.1 * (float(seconds) - self._cost_s)
        self.release(ticket)

    def release(self, ticket: AdmissionTicket) -> None:
        """Give back ``ticket``'s slot (idempotent)."""
        with self._lock:
            if not ticket.held:
                return
            ticket.held = False
            self._admitted -= 1
            running, waiting = self._running, self._admitted - self._running
        self._changed(running, waiting)


class RateLimiter:
    """Token buckets per client: ``rate_per_s`` requests a second, bursts of ``burst`` (thread-safe).

    Parameters
    ----------
    rate_per_s
        Sustained requests a second per client (> 0).
    burst
        Bucket size (>= 1; default: ``max(1, ceil(rate_per_s))``, one second's worth).

    Examples
    --------
    >>> r = RateLimiter(1.0, burst=2)
    >>> r.check("k", now=0.0), r.check("k", now=0.0), r.check("k", now=0.0)
    (None, None, 1.0)
    >>> r.check("k", now=1.0) is None
    True
    """

    def __init__(self, rate_per_s: float, *, burst: int | None = None) -> None:
        if not (isinstance(rate_per_s, int | float) and math.isfinite(rate_per_s) and rate_per_s > 0):
            raise InvalidInputError(f"rate_per_s must be a finite number > 0, got {rate_per_s!r}")
        burst = max(1, math.ceil(rate_per_s)) if burst is None else burst
        if isinstance(burst, bool) or not isinstance(burst, int) or burst < 1:
            raise InvalidInputError(f"burst must be an integer >= 1, got {burst!r}")
        self.rate_per_s = float(rate_per_s)
        self.burst = burst
        self._lock = threading.Lock()
        self._buckets: OrderedDict[Any, tuple[float, float]] = OrderedDict()

    def check(self, client: Any, *, now: float | None = None) -> float | None:
        """Take a token of ``client``'s bucket: None if there was one, else the wait [s] for the next."""
        t = time.monotonic() if now is None else float(now)
        with self._lock:
            tokens, last = self._buckets.pop(client, (float(self.burst), t))
            tokens = min(float(self.burst), tokens + (t - last) * self.rate_per_s)
            wait = None
            if tokens >= 1.0:
                tokens -= 1.0
            else:
                wait = (1.0 - tokens) / self.rate_per_s
            self._buckets[client] = (tokens, t)
            while len(self._buckets) > _MAX_CLIENTS:
                self._buckets.popitem(last=False)
        return wait

    def problem(self, wait_s: float) -> ServiceProblem:
        """The 429 problem of a client that must wait ``wait_s`` [s]."""
        return ServiceProblem(
            429,
            "rate-limited",
            f"this client is limited to {self.rate_per_s:g} requests/s (bursts of {self.burst}); "
            f"retry in {wait_s:.2f} s",
            headers={"Retry-After": _retry_after_s(wait_s)},
        )
