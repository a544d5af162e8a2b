"""The planning service on a real uvicorn server bound to 127.0.0.1 (a free port), over HTTP."""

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

uvicorn = pytest.importorskip("uvicorn", reason="needs the serve extra (uvicorn)")
pytest.importorskip("fastapi", reason="needs the serve extra (fastapi)")
from live_helpers import LiveServer  # noqa: E402
from skyroute.serve.app import create_app  # noqa: E402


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


@pytest.fixture(scope="module")
def served() -> ServedMap:
    city = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=DEFAULT_MAP_RADIUS_M)
    return ServedMap("helsinki", city, skyroute.decompose(city.field, min_cell_m=4.0))


@pytest.fixture(scope="module")
def live(served: ServedMap) -> Iterator[LiveServer]:
    app = create_app([served], limits=ServiceLimits(max_batch=400, planning_threads=2))
    with LiveServer(app) as srv:
        yield srv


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


def test_health_route_and_errors_over_http(live: LiveServer, served: ServedMap) -> None:
    status, _, body = request(live.url + "/healthz")
    assert status == 200 and json.loads(body)["status"] == "ok"
    pair = _pairs(served, 1, seed=11)[0]
    status, headers, body = request(live.url + "/v1/maps/helsinki/routes", pair)
    assert status == 200 and headers["content-type"].startswith("application/geo+json")
    feature = json.loads(body)
    xy = served.geo.to_local(np.array(feature["geometry"]["coordinates"])[:, :2])
    assert not skyroute.route_collides(xy, served.field)
    status, headers, body = request(live.url + "/v1/maps/nowhere/routes", pair)
    assert status == 404 and headers["content-type"].startswith("application/problem+json")
    status, _, body = request(live.url + "/v1/maps/helsinki/routes", {"from": pair["from"]})
    assert status == 422 and json.loads(body)["errors"][0]["field"] == "to"
    status, _, page = request(live.url + "/")
    assert status == 200 and b"/static/vendor/maplibre-gl/maplibre-gl.js" in page
    status, _, lib = request(live.url + "/static/vendor/maplibre-gl/maplibre-gl.js")
    assert status == 200 and lib.startswith(b"/**\n * MapLibre GL JS")


def test_requests_are_answered_while_a_large_batch_runs(live: LiveServer, served: ServedMap) -> None:
    pairs = _pairs(served, 400, seed=12)
    with ThreadPoolExecutor(max_workers=1) as pool:
        t0 = time.perf_counter()
        batch = pool.submit(
            request, live.url + "/v1/maps/helsinki/routes:batch", {"pairs": pairs}, timeout=300
        )
        time.sleep(0.2)  # let the batch start
        answered_during_batch = 0
        while not batch.done():
            status, _, _ = request(live.url + "/healthz", timeout=30)
            assert status == 200
            if not batch.done():
                answered_during_batch += 1
            time.sleep(0.02)
        status, _, body = batch.result()
        batch_s = time.perf_counter() - t0
    assert status == 200
    doc = json.loads(body)
    assert doc["count"] == 400 and doc["ok"] + doc["failed"] == 400 and doc["ok"] > 300
    # the event loop kept answering while the batch was planned in the thread pool
    assert answered_during_batch >= 3, (answered_during_batch, batch_s)
