"""The planning service on a real uvicorn server bound to 127.0.0.1 (a free port), over HTTP."""

from __future__ import annotations

import json
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import shapely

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


# -- live zones over HTTP ------------------------------------------------------------------------
def _send(method: str, url: str, body: object | None = None, *, raw: bytes | None = None) -> tuple[int, dict]:
    data = raw if raw is not None else (None if body is None else json.dumps(body).encode())
    req = urllib.request.Request(url, data=data, method=method, headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=120) as resp:
            return resp.status, json.loads(resp.read())
    except urllib.error.HTTPError as err:
        return err.code, json.loads(err.read())


@pytest.fixture(scope="module")
def zoned() -> Iterator[tuple[LiveServer, ServedMap]]:
    """A map as `skyroute serve` loads it (fenced at its clip circle), on its own server."""
    from skyroute.cli.common import fence_clip_circle

    city = fence_clip_circle(
        load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=DEFAULT_MAP_RADIUS_M)
    )
    served = ServedMap("helsinki", city, skyroute.decompose(city.field, min_cell_m=4.0))
    with LiveServer(create_app([served], limits=ServiceLimits(planning_threads=4))) as srv:
        yield srv, served


def _crane(lonlat: list[float], ident: str = "crane", radius_m: float = 40.0) -> dict:
    return {
        "type": "Feature",
        "properties": {"id": ident, "name": "Tower crane", "radius_m": radius_m},
        "geometry": {"type": "Point", "coordinates": lonlat},
    }


def _line_m(served: ServedMap, feature: dict) -> shapely.LineString:
    return shapely.LineString(served.geo.to_local(np.array(feature["geometry"]["coordinates"])[:, :2]))


def test_zones_are_added_avoided_verified_and_removed(zoned: tuple[LiveServer, ServedMap]) -> None:
    srv, served = zoned
    base = srv.url + "/v1/maps/helsinki"
    a, b = ([float(v) for v in served.geo.to_lonlat(np.array(p))] for p in ([-300.0, 0.0], [300.0, 0.0]))
    status, before = _send("POST", base + "/routes", {"from": a, "to": b})
    assert status == 200 and before["properties"]["zones_applied"] == []
    # a 40 m crane zone centred on the route's middle vertex
    coords = before["geometry"]["coordinates"]
    centre = coords[len(coords) // 2][:2]
    centre_m = shapely.Point(served.geo.to_local(np.array(centre)))
    assert _line_m(served, before).distance(centre_m) < 1e-3
    status, added = _send("POST", base + "/zones", _crane(centre))
    assert status == 201, added
    assert [f["id"] for f in added["zones"]] == ["crane"] and added["zones"][0]["properties"]["applies"]
    status, listing = _send("GET", base + "/zones")
    assert status == 200 and [f["id"] for f in listing["features"]] == ["crane"]
    assert listing["version"] == added["version"] >= 1
    # the next plan goes around it (the zone's polygon is within 1 % of the circle)
    status, after = _send("POST", base + "/routes", {"from": a, "to": b})
    assert status == 200 and after["properties"]["zones_applied"] == ["crane"]
    assert after["properties"]["airspace_version"] == added["version"]
    assert _line_m(served, after).distance(centre_m) >= 0.99 * 40.0
    assert after["properties"]["length_m"] > before["properties"]["length_m"]
    # a point inside the zone is refused, naming the field (with or without snap_m)
    for extra in ({}, {"snap_m": 50.0}):
        status, problem = _send("POST", base + "/routes", {"from": centre, "to": b, **extra})
        assert status == 422 and problem["errors"][0]["field"] == "from"
        assert "no-fly restriction crane (Tower crane)" in problem["detail"]
    # the same identifier again: 409, nothing changes
    status, problem = _send("POST", base + "/zones", _crane(a))
    assert status == 409 and problem["code"] == "zone-exists" and "crane" in problem["detail"]
    # removed: the route is the one before the zone again
    status, removed = _send("DELETE", base + "/zones/crane")
    assert status == 200 and removed["zones"][0]["id"] == "crane" and removed["version"] > added["version"]
    status, again = _send("POST", base + "/routes", {"from": a, "to": b})
    assert status == 200 and again["properties"]["zones_applied"] == []
    np.testing.assert_allclose(again["geometry"]["coordinates"], before["geometry"]["coordinates"], atol=1e-7)
    assert _send("GET", base + "/zones")[1]["features"] == []


def test_bad_zones_get_4xx_naming_the_field(zoned: tuple[LiveServer, ServedMap]) -> None:
    srv, served = zoned
    base = srv.url + "/v1/maps/helsinki"
    centre = [float(v) for v in served.geo.to_lonlat(np.array([0.0, 0.0]))]
    bad = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"id": "ok-1", "radius_m": 30}, "geometry": {"type": "Point",
                                                                                    "coordinates": centre}},
        {"type": "Feature", "properties": {"id": "late", "radius_m": -5, "start": "tomorrow"},
         "geometry": {"type": "Point", "coordinates": centre}},
    ]}  # fmt: skip
    status, problem = _send("POST", base + "/zones", bad)
    assert status == 422 and problem["code"] == "invalid-zone"
    fields = [e["field"] for e in problem["errors"]]
    assert "features.1.properties.start" in fields and "features.1.geometry.radius" in fields
    assert _send("GET", base + "/zones")[1]["features"] == []  # nothing of a bad document is added
    restriction = _crane(centre, "odd")
    restriction["properties"]["restriction"] = "FORBIDDEN"
    status, problem = _send("POST", base + "/zones", restriction)
    assert status == 422 and [e["field"] for e in problem["errors"]] == ["properties.restriction"]
    status, problem = _send("POST", base + "/zones", {"type": "FeatureCollection", "features": []})
    assert status == 422 and problem["errors"][0]["field"] == "features"
    assert _send("POST", base + "/zones", raw=b"{not json")[0] == 400
    status, problem = _send("POST", base + "/zones", "a string")
    assert status == 422 and problem["errors"][0]["field"] == "body"
    status, problem = _send("DELETE", base + "/zones/nothing-here")
    assert status == 404 and problem["code"] == "unknown-zone"
    assert _send("POST", srv.url + "/v1/maps/nowhere/zones", _crane(centre))[0] == 404


def test_saved_builds_take_no_live_zones(tmp_path: Path) -> None:
    from skyroute.build import load_build, save_build

    city = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=200.0)
    save_build(tmp_path / "b.skyroute", city, skyroute.decompose(city.field, min_cell_m=8.0))
    build = load_build(tmp_path / "b.skyroute")
    with LiveServer(create_app([ServedMap("built", build, build.decomposition)])) as srv:
        centre = [float(v) for v in build.to_lonlat(np.array([0.0, 0.0]))]
        status, problem = _send("POST", srv.url + "/v1/maps/built/zones", _crane(centre))
        assert status == 409 and problem["code"] == "zones-unavailable" and "saved build" in problem["detail"]


def test_concurrent_plans_see_a_consistent_airspace(zoned: tuple[LiveServer, ServedMap]) -> None:
    srv, served = zoned
    base = srv.url + "/v1/maps/helsinki"
    a, b = ([float(v) for v in served.geo.to_lonlat(np.array(p))] for p in ([-300.0, 0.0], [300.0, 0.0]))
    status, free = _send("POST", base + "/routes", {"from": a, "to": b})
    coords = free["geometry"]["coordinates"]
    centre = coords[len(coords) // 2][:2]
    centre_m = shapely.Point(served.geo.to_local(np.array(centre)))
    stop = threading.Event()
    answers: list[tuple[int, dict]] = []

    def planner_client() -> None:
        while not stop.is_set():
            answers.append(_send("POST", base + "/routes", {"from": a, "to": b}))

    with ThreadPoolExecutor(max_workers=3) as pool:
        clients = [pool.submit(planner_client) for _ in range(3)]
        try:
            for k in range(3):  # add and remove the zone while plans run
                status, added = _send("POST", base + "/zones", _crane(centre, f"crane-{k}"))
                assert status == 201
                # a plan that starts after the answer avoids the zone
                status, after = _send("POST", base + "/routes", {"from": a, "to": b})
                assert status == 200 and f"crane-{k}" in after["properties"]["zones_applied"]
                assert after["properties"]["airspace_version"] >= added["version"]
                time.sleep(0.3)
                assert _send("DELETE", base + f"/zones/crane-{k}")[0] == 200
                time.sleep(0.3)
        finally:
            stop.set()
            for c in clients:
                c.result()
    assert len(answers) >= 6
    seen = set()
    for status, feature in answers:
        assert status == 200, feature
        props = feature["properties"]
        seen.add(tuple(props["zones_applied"]))
        clear = _line_m(served, feature).distance(centre_m)
        if props["zones_applied"]:  # planned on an airspace with the zone: around it
            assert clear >= 0.99 * 40.0, (props["airspace_version"], clear)
        else:  # planned before it (or after its removal): the free route, through its centre
            assert clear < 1e-3
    assert () in seen
