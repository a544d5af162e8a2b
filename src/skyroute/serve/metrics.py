"""Request and planning counters and timings, rendered as Prometheus text (format 0.0.4)."""

from __future__ import annotations

import bisect
import math
import threading
from collections import defaultdict
from collections.abc import Sequence

__all__ = ["DEFAULT_BUCKETS_S", "Metrics"]

DEFAULT_BUCKETS_S: tuple[float, ...] = (
    0.001,
    0.0025,
    0.005,
    0.01,
    0.025,
    0.05,
    0.1,
    0.25,
    0.5,
    1.0,
    2.5,
    5.0,
)
"""Upper bounds [s] of the latency histogram buckets."""


class _Histogram:
    __slots__ = ("buckets", "count", "counts", "total")

    def __init__(self, buckets: Sequence[float]) -> None:
        self.buckets = tuple(buckets)
        self.counts = [0] * (len(self.buckets) + 1)
        self.count = 0
        self.total = 0.0

    def observe(self, value: float) -> None:
        self.counts[bisect.bisect_left(self.buckets, value)] += 1
        self.count += 1
        self.total += value


def _labels(**labels: str) -> str:
    def esc(v: str) -> str:
        return v.replace("\\", "\\\\").replace("\n", "\\n").replace('"', '\\"')

    if not labels:
        return ""
    return "{" + ",".join(f'{k}="{esc(v)}"' for k, v in labels.items()) + "}"


class Metrics:
    """Thread-safe counters and latency histograms of the service.

    ``observe_request`` counts every request by method, route template and
    status, and times it; ``observe_plan`` counts planned routes by map and
    outcome and times the planning (search, smoothing, metrics, verification).

    Examples
    --------
    >>> m = Metrics()
    >>> m.observe_request("GET", "/healthz", 200, 0.002)
    >>> 'skyroute_http_requests_total{method="GET",route="/healthz",status="200"} 1' in m.render()
    True
    """

    def __init__(self, *, buckets_s: Sequence[float] = DEFAULT_BUCKETS_S) -> None:
        b = [float(v) for v in buckets_s]
        if not b or any(not math.isfinite(v) or v <= 0 for v in b) or b != sorted(set(b)):
            raise ValueError(f"buckets_s must be increasing finite numbers > 0, got {buckets_s!r}")
        self._buckets = tuple(b)
        self._lock = threading.Lock()
        self._requests: dict[tuple[str, str, str], int] = defaultdict(int)
        self._latency: dict[tuple[str, str], _Histogram] = {}
        self._plans: dict[tuple[str, str], int] = defaultdict(int)
        self._plan_time: dict[str, _Histogram] = {}
        self._in_flight = 0
        self._planning = (0, 0)  # (running, waiting) planning requests
        self._shed: dict[str, int] = defaultdict(int)
        self._queue_wait = _Histogram(self._buckets)

    def request_started(self) -> None:
        with self._lock:
            self._in_flight += 1

    def observe_request(self, method: str, route: str, status: int, seconds: float) -> None:
        with self._lock:
            self._requests[(method, route, str(status))] += 1
            h = self._latency.get((method, route))
            if h is None:
                h = self._latency[(method, route)] = _Histogram(self._buckets)
            h.observe(seconds)

    def request_finished(self) -> None:
        with self._lock:
            self._in_flight -= 1

    def observe_plan(self, map_id: str, outcome: str, seconds: float) -> None:
        with self._lock:
            self._plans[(map_id, outcome)] += 1
            h = self._plan_time.get(map_id)
            if h is None:
                h = self._plan_time[map_id] = _Histogram(self._buckets)
            h.observe(seconds)

    def set_planning_depth(self, running: int, waiting: int) -> None:
        """The planning requests running in a thread and waiting for one now."""
        with self._lock:
            self._planning = (int(running), int(waiting))

    def observe_shed(self, reason: str) -> None:
        """Count a request answered at once without planning (``queue-full``, ``rate-limited``...)."""
        with self._lock:
            self._shed[reason] += 1

    def observe_queue_wait(self, seconds: float) -> None:
        """Time an admitted planning request waited for a thread [s]."""
        with self._lock:
            self._queue_wait.observe(seconds)

    def render(self) -> str:
        """All metrics as Prometheus text exposition (``text/plain; version=0.0.4``)."""
        out: list[str] = []
        with self._lock:
            out += [
                "# HELP skyroute_http_requests_total HTTP requests by method, route and status.",
                "# TYPE skyroute_http_requests_total counter",
            ]
            for (method, route, status), n in sorted(self._requests.items()):
                out.append(
                    f"skyroute_http_requests_total{_labels(method=method, route=route, status=status)} {n}"
                )
            out += [
                "# HELP skyroute_http_requests_in_flight Requests being handled now.",
                "# TYPE skyroute_http_requests_in_flight gauge",
                f"skyroute_http_requests_in_flight {self._in_flight}",
            ]
            out += [
                "# HELP skyroute_http_request_duration_seconds Time to answer a request [s].",
                "# TYPE skyroute_http_request_duration_seconds histogram",
            ]
            for (method, route), h in sorted(self._latency.items()):
                out += self._histogram(
                    "skyroute_http_request_duration_seconds", h, {"method": method, "route": route}
                )
            out += [
                "# HELP skyroute_routes_planned_total Routes planned by map and outcome.",
                "# TYPE skyroute_routes_planned_total counter",
            ]
            for (map_id, outcome), n in sorted(self._plans.items()):
                out.append(f"skyroute_routes_planned_total{_labels(map=map_id, outcome=outcome)} {n}")
            out += [
                "# HELP skyroute_planning_duration_seconds Time to plan and verify one route [s].",
                "# TYPE skyroute_planning_duration_seconds histogram",
            ]
            for map_id, h in sorted(self._plan_time.items()):
                out += self._histogram("skyroute_planning_duration_seconds", h, {"map": map_id})
            running, waiting = self._planning
            out += [
                "# HELP skyroute_planning_in_flight Planning requests running in a planning thread now.",
                "# TYPE skyroute_planning_in_flight gauge",
                f"skyroute_planning_in_flight {running}",
                "# HELP skyroute_planning_queue_depth Planning requests waiting for a thread now.",
                "# TYPE skyroute_planning_queue_depth gauge",
                f"skyroute_planning_queue_depth {waiting}",
                "# HELP skyroute_requests_shed_total Requests refused at once (503/429) by reason.",
                "# TYPE skyroute_requests_shed_total counter",
            ]
            for reason in sorted({"queue-full", "queue-timeout", "rate-limited", *self._shed}):
                out.append(
                    f"skyroute_requests_shed_total{_labels(reason=reason)} {self._shed.get(reason, 0)}"
                )
            out += [
                "# HELP skyroute_planning_queue_wait_seconds Wait of planning requests for a thread [s].",
                "# TYPE skyroute_planning_queue_wait_seconds histogram",
            ]
            out += self._histogram("skyroute_planning_queue_wait_seconds", self._queue_wait, {})
        return "\n".join(out) + "\n"

    def _histogram(self, name: str, h: _Histogram, labels: dict[str, str]) -> list[str]:
        lines = []
        cum = 0
        for le, n in zip((*self._buckets, math.inf), h.counts, strict=True):
            cum += n
            le_text = "+Inf" if math.isinf(le) else f"{le:g}"
            lines.append(f"{name}_bucket{_labels(**labels, le=le_text)} {cum}")
        lines.append(f"{name}_sum{_labels(**labels)} {h.total:.6f}")
        lines.append(f"{name}_count{_labels(**labels)} {h.count}")
        return lines
