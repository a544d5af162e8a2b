"""Admission control (bounded queue sized by the measured cost) and per-client token buckets."""

from __future__ import annotations

import pytest

pytest.importorskip("fastapi")

from skyroute import InvalidInputError
from skyroute.serve.admission import Admission, RateLimiter, default_max_queue
from skyroute.serve.limits import ServiceLimits
from skyroute.serve.problem import ServiceProblem


def _shed(a: Admission) -> ServiceProblem:
    with pytest.raises(ServiceProblem) as info:
        a.admit()
    return info.value


def test_full_queue_is_503_at_once_with_retry_after() -> None:
    seen: list[tuple[int, int]] = []
    reasons: list[str] = []
    a = Admission(
        2, max_queue=1, max_wait_s=10.0, on_change=lambda r, w: seen.append((r, w)), on_shed=reasons.append
    )
    tickets = [a.admit() for _ in range(3)]
    for t in tickets[:2]:
        a.start(t)
    assert a.depth() == (2, 1)
    shed = _shed(a)
    assert shed.status == 503 and shed.code == "overloaded" and int(shed.headers["Retry-After"]) >= 1
    assert reasons == ["queue-full"]
    a.finish(tickets[0], 0.01)
    assert a.depth() == (1, 1)
    a.admit()  # a slot again
    assert seen[-1] == (1, 2)


def test_retry_after_grows_with_the_clients_turned_away() -> None:
    a = Admission(1, max_queue=0)
    a.start(a.admit())
    first = int(_shed(a).headers["Retry-After"])
    for _ in range(200):
        last = int(_shed(a).headers["Retry-After"])
    # 20 ms a request, ~200 turned away within about a second: ~4 s to serve them
    assert first == 1 and 3 <= last <= 30


def test_queue_is_sized_by_the_measured_cost() -> None:
    # one thread, 20 ms a request (the initial estimate), at most 50 ms of expected wait: the
    # newcomer at place 1 waits ~20 ms, at place 2 ~40 ms, at place 3 ~60 ms -> shed
    a = Admission(1, max_queue=100, max_wait_s=0.05)
    a.start(a.admit())
    a.admit(), a.admit()
    assert a.expected_wait_s() == pytest.approx(0.06)
    assert "expected wait" in _shed(a).detail
    # requests measured slower (1 s each) shrink the queue: one running, none may wait
    b = Admission(1, max_queue=100, max_wait_s=0.5)
    for _ in range(60):
        t = b.admit()
        b.start(t)
        b.finish(t, 1.0)
    b.start(b.admit())
    assert b.expected_wait_s() > 0.5
    _shed(b)


def test_a_request_that_waited_too_long_is_shed_before_it_runs() -> None:
    reasons: list[str] = []
    a = Admission(1, max_queue=1, max_wait_s=0.01, on_shed=reasons.append)
    t = a.admit()
    t.admitted_at -= 1.0  # it waited a second for a thread
    with pytest.raises(ServiceProblem) as info:
        a.start(t)
    assert info.value.status == 503 and "waited" in info.value.detail and reasons == ["queue-timeout"]
    assert a.depth() == (0, 0) and not t.held
    a.release(t)  # idempotent
    assert a.depth() == (0, 0)


def test_rate_limiter_buckets_per_client() -> None:
    r = RateLimiter(2.0, burst=2)
    assert [r.check("a", now=0.0) for _ in range(3)] == [None, None, 0.5]
    assert r.check("b", now=0.0) is None  # another client has its own bucket
    assert r.check("a", now=0.5) is None and r.check("a", now=0.5) == 0.5
    p = r.problem(0.5)
    assert p.status == 429 and p.code == "rate-limited" and p.headers["Retry-After"] == "1"


def test_bad_settings_are_refused() -> None:
    with pytest.raises(InvalidInputError, match="threads"):
        Admission(0, max_queue=1)
    with pytest.raises(InvalidInputError, match="max_queue"):
        Admission(1, max_queue=-1)
    with pytest.raises(InvalidInputError, match="max_wait_s"):
        Admission(1, max_queue=1, max_wait_s=0)
    with pytest.raises(InvalidInputError, match="rate_per_s"):
        RateLimiter(float("nan"))
    with pytest.raises(InvalidInputError, match="max_queue must be"):
        ServiceLimits(max_queue=-2)
    with pytest.raises(InvalidInputError, match="rate_limit_per_s"):
        ServiceLimits(rate_limit_per_s=-1.0)
    assert default_max_queue(3) == 12


def test_every_kernel_releases_the_gil_and_threads_default_to_the_cores() -> None:
    from skyroute.kernel_cache import kernel_dispatchers
    from skyroute.serve.deps import PlanningPool, _threadsafe_numba, cpu_cores

    holding = [
        name
        for name, d in kernel_dispatchers(include_inline=True).items()
        if not d.targetoptions.get("nogil")
    ]
    assert holding == [], f"kernels holding the GIL (planning threads would not run in parallel): {holding}"
    pool = PlanningPool.for_limits(ServiceLimits())
    try:
        assert pool.threads == (cpu_cores() if _threadsafe_numba() else 1)
        assert pool.admission.capacity == pool.threads + default_max_queue(pool.threads)
    finally:
        pool.shutdown()
