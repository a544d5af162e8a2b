"""Overload over HTTP (uvicorn on 127.0.0.1): shed at once with Retry-After, rate limits, /metrics."""

from __future__ import annotations

import json
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import skyroute
from skyroute import DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M, default_map_path, load_city
from skyroute.serve import ServedMap, ServiceLimits

pytest.importorskip("uvicorn", reason="needs the serve extra (uvicorn)")
pytest.importorskip("fastapi", reason="needs the serve extra (fastapi)")
from live_helpers import LiveServer
from skyroute.serve.app import create_app

KEY = "k" * 16


def request(
    url: str, body: object | None = None, *, timeout: float = 30.0
) -> tuple[int, dict[str, str], bytes]:
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=timeout) as resp:
            return resp.status, dict(resp.headers), resp.read()
    except urllib.error.HTTPError as err:
        return err.code, dict(err.headers), err.read()


def _pairs(served: ServedMap, n: int, seed: int) -> list[dict[str, list[float]]]:
    rng = np.random.default_rng(seed)
    dec = served.decomposition
    pts: list[list[float]] = []
    while len(pts) < 2 * n:
        xy = rng.uniform(-380, 380, 2)
        leaf = int(dec.locate(xy))
        if leaf >= 0 and dec.zones[leaf] == dec.safest_zone and np.hypot(*xy) < 450:
            pts.append([float(v) for v in served.geo.to_lonlat(xy)])
    return [{"from": pts[2 * i], "to": pts[2 * i + 1]} for i in range(n)]


@pytest.fixture(scope="module")
def served() -> ServedMap:
    city = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=DEFAULT_MAP_RADIUS_M)
    return ServedMap("helsinki", city, skyroute.decompose(city.field, min_cell_m=4.0))


@pytest.fixture(scope="module")
def one_slot(served: ServedMap) -> Iterator[LiveServer]:
    """One planning thread and no queue: a running batch fills the service."""
    app = create_app([served], limits=ServiceLimits(max_batch=400, planning_threads=1, max_queue=0))
    with LiveServer(app) as srv:
        yield srv


def _metric(text: str, name: str) -> float:
    return sum(float(line.rsplit(" ", 1)[1]) for line in text.splitlines() if line.startswith(name))


def test_a_full_service_sheds_at_once_with_retry_after(one_slot: LiveServer, served: ServedMap) -> None:
    pairs = _pairs(served, 300, seed=21)
    url = one_slot.url + "/v1/maps/helsinki/routes"
    with ThreadPoolExecutor(max_workers=1) as pool:
        batch = pool.submit(request, url + ":batch", {"pairs": pairs}, timeout=600)
        deadline = time.monotonic() + 120
        while "skyroute_planning_in_flight 1" not in request(one_slot.url + "/metrics")[2].decode():
            assert not batch.done() and time.monotonic() < deadline, "the batch did not start"
            time.sleep(0.01)
        shed = []
        while not batch.done() and not shed and time.monotonic() < deadline:
            t0 = time.perf_counter()
            status, headers, body = request(url, pairs[0])
            if status == 503:
                shed.append((time.perf_counter() - t0, headers, json.loads(body)))
            time.sleep(0.05)
        assert batch.result()[0] == 200
    assert shed, "no request was shed while the only planning slot ran a batch"
    _, raw, problem = shed[0]
    headers = {k.lower(): v for k, v in raw.items()}
    assert int(headers["retry-after"]) >= 1 and headers["content-type"].startswith("application/problem+json")
    assert problem["status"] == 503 and problem["code"] == "overloaded" and "retry" in problem["detail"]
    # free again: the same request is planned
    assert request(url, pairs[0])[0] == 200
    status, _, text = request(one_slot.url + "/metrics")
    metrics = text.decode()
    assert status == 200
    assert _metric(metrics, 'skyroute_requests_shed_total{reason="queue-full"}') >= 1
    assert "skyroute_planning_queue_depth 0" in metrics and "skyroute_planning_in_flight 0" in metrics
    assert _metric(metrics, "skyroute_planning_queue_wait_seconds_count") >= 2
    assert _metric(metrics, 'skyroute_planning_duration_seconds_count{map="helsinki"}') >= 1


def test_rate_limit_per_client_is_429_with_retry_after(served: ServedMap) -> None:
    limits = ServiceLimits(rate_limit_per_s=1.0)
    with LiveServer(create_app([served], limits=limits, api_key=KEY)) as srv:

        def get(path: str) -> tuple[int, dict[str, str], bytes]:
            req = urllib.request.Request(srv.url + path, headers={"X-API-Key": KEY})
            try:
                with urllib.request.urlopen(req, timeout=30) as resp:
                    return resp.status, dict(resp.headers), resp.read()
            except urllib.error.HTTPError as err:
                return err.code, dict(err.headers), err.read()

        assert get("/v1/maps")[0] == 200
        status, headers, body = get("/v1/maps")  # a second within the second: over the limit
        assert status == 429 and int({k.lower(): v for k, v in headers.items()}["retry-after"]) >= 1
        assert json.loads(body)["code"] == "rate-limited"
        assert get("/healthz")[0] == 200  # only /v1 is limited
        time.sleep(1.1)
        assert get("/v1/maps")[0] == 200  # the bucket refilled
        metrics = get("/metrics")[2].decode()
        assert _metric(metrics, 'skyroute_requests_shed_total{reason="rate-limited"}') == 1
