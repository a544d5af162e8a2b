"""The planning service through FastAPI's test client: endpoints, every error status, limits, security."""

from __future__ import annotations

import json
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import shapely

import skyroute
from skyroute import DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M, default_map_path, load_city
from skyroute.serve import ServedMap, ServiceLimits
from skyroute.serve.metrics import Metrics

pytest.importorskip("fastapi", reason="needs the serve extra (fastapi)")
with warnings.catch_warnings():  # starlette's test client warns about its httpx dependency on import
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

from skyroute.serve.app import create_app

PROBLEM = "application/problem+json"


@pytest.fixture(scope="module")
def served() -> ServedMap:
    city = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=DEFAULT_MAP_RADIUS_M)
    return ServedMap("helsinki", city, skyroute.decompose(city.field, min_cell_m=4.0))


@pytest.fixture(scope="module")
def client(served: ServedMap) -> TestClient:
    limits = ServiceLimits(max_body_bytes=20_000, max_via=3, max_batch=5, max_cells=5_000)
    with TestClient(create_app([served], limits=limits)) as c:
        yield c


def _free_points(served: ServedMap, n: int, seed: int = 0) -> list[list[float]]:
    """(lon, lat) points in open air: safest-zone leaves well inside the clip circle."""
    rng = np.random.default_rng(seed)
    dec = served.decomposition
    out = []
    while len(out) < n:
        xy = rng.uniform(-350, 350, 2)
        leaf = int(dec.locate(xy))
        if leaf >= 0 and dec.zones[leaf] == dec.safest_zone and np.hypot(*xy) < 400:
            out.append([float(v) for v in served.geo.to_lonlat(xy)])
    return out


def _problem(resp, status: int, code: str) -> dict:
    assert resp.status_code == status, resp.text
    assert resp.headers["content-type"].startswith(PROBLEM)
    body = resp.json()
    assert body["status"] == status and body["code"] == code and body["type"] == "about:blank"
    assert body["title"] and body["detail"]
    assert "Traceback" not in resp.text
    return body


def _fields(body: dict) -> list[str]:
    return [e["field"] for e in body.get("errors", [])]


# -- endpoints -------------------------------------------------------------------------------------
def test_health_and_maps(client: TestClient, served: ServedMap) -> None:
    assert client.get("/healthz").json()["status"] == "ok"
    maps = client.get("/v1/maps").json()["maps"]
    assert [m["id"] for m in maps] == ["helsinki"]
    m = maps[0]
    assert m["altitude_m"] == DEFAULT_MAP_ALTITUDE_M
    lon0, lat0, lon1, lat1 = m["extent"]
    clon, clat = m["center"]
    assert lon0 < clon < lon1 and lat0 < clat < lat1
    assert m["leaves"]["count"] == len(served.decomposition)
    assert sum(m["leaves"]["per_zone"].values()) == len(served.decomposition)
    assert m["blocking_buildings"] == int(served.geo.buildings.blocking.sum())
    doc = client.get("/openapi.json").json()
    assert {
        "/v1/maps",
        "/v1/maps/{map_id}/routes",
        "/v1/maps/{map_id}/routes:batch",
        "/v1/maps/{map_id}/cells",
        "/healthz",
        "/metrics",
        "/v1/maps/{map_id}/zones",
        "/v1/maps/{map_id}/zones/{zone_id}",
    } <= set(doc["paths"])
    assert {"get", "post"} <= set(doc["paths"]["/v1/maps/{map_id}/zones"])
    assert "delete" in doc["paths"]["/v1/maps/{map_id}/zones/{zone_id}"]


def test_route_is_a_verified_geojson_feature(client: TestClient, served: ServedMap) -> None:
    a, b = _free_points(served, 2, seed=1)
    resp = client.post("/v1/maps/helsinki/routes", json={"from": a, "to": b})
    assert resp.status_code == 200, resp.text
    assert resp.headers["content-type"].startswith("application/geo+json")
    f = resp.json()
    assert f["type"] == "Feature" and f["geometry"]["type"] == "LineString"
    coords = np.array(f["geometry"]["coordinates"])
    # RFC 7946 positions (no ellipsoidal height known); the altitude above ground is a property
    assert coords.shape[1] == 2 and f["properties"]["altitude_m"] == DEFAULT_MAP_ALTITUDE_M
    assert np.allclose(coords[0, :2], a, atol=1e-6) and np.allclose(coords[-1, :2], b, atol=1e-6)
    # the route, projected back, is clear of every building and its metrics are the library's
    xy = served.geo.to_local(coords[:, :2])
    assert not skyroute.route_collides(xy, served.field)
    m = skyroute.evaluate_route(xy, served.field)
    p = f["properties"]
    assert p["verified"] is True
    assert p["length_m"] == pytest.approx(m.length_m, abs=0.05)
    assert p["peak_risk"] == pytest.approx(m.peak_risk, abs=1e-3)
    assert p["min_clearance_m"] == pytest.approx(m.min_clearance_m, abs=0.05)
    assert p["flight_time_s"] == pytest.approx(p["length_m"] / p["cruise_speed_m_s"], abs=0.1)


def test_route_through_via_points_and_risk_weight(client: TestClient, served: ServedMap) -> None:
    a, v, b = _free_points(served, 3, seed=2)
    f = client.post("/v1/maps/helsinki/routes", json={"from": a, "via": [v], "to": b}).json()
    coords = np.array(f["geometry"]["coordinates"])[:, :2]
    assert np.abs(coords - v).max(axis=1).min() < 1e-6  # passes exactly through the via point
    cautious = client.post("/v1/maps/helsinki/routes", json={"from": a, "to": b, "risk_weight": 50}).json()
    direct = client.post("/v1/maps/helsinki/routes", json={"from": a, "to": b, "risk_weight": 0}).json()
    assert cautious["properties"]["risk_weight"] == 50.0
    assert direct["properties"]["length_m"] <= cautious["properties"]["length_m"] + 1e-6
    assert cautious["properties"]["cumulative_risk"] <= direct["properties"]["cumulative_risk"] + 1e-6


def test_weighted_search_is_offered_and_stays_within_its_bound(client: TestClient, served: ServedMap) -> None:
    """``suboptimality`` e runs weighted A*, and the Feature says which search ran. The bound
    1 + e holds for the leaf paths; the verified routes (both smoothed and refined the same way)
    are checked against it too, as a sanity check of what reaches the client."""
    url = "/v1/maps/helsinki/routes"
    done = 0
    for seed in range(20, 40):
        a, b = _free_points(served, 2, seed=seed)
        exact = client.post(url, json={"from": a, "to": b})
        fast = client.post(url, json={"from": a, "to": b, "suboptimality": 0.5})
        if exact.status_code != 200:
            assert fast.status_code == exact.status_code
            continue
        p0, p1 = exact.json()["properties"], fast.json()["properties"]
        assert p0["suboptimality"] == 0.0 and p1["suboptimality"] == 0.5 and p1["verified"] is True
        w = p0["risk_weight"]
        j0 = p0["length_m"] + w * p0["cumulative_risk"]
        j1 = p1["length_m"] + w * p1["cumulative_risk"]
        assert j1 <= 1.5 * j0 + 1e-6
        done += 1
    assert done >= 10


def test_route_file_formats(client: TestClient, served: ServedMap) -> None:
    a, b = _free_points(served, 2, seed=3)
    body = {"from": a, "to": b}
    plan = client.post("/v1/maps/helsinki/routes?format=plan", json=body)
    assert (
        plan.status_code == 200 and 'filename="skyroute-helsinki.plan"' in plan.headers["content-disposition"]
    )
    items = plan.json()["mission"]["items"]
    assert items[1]["params"][4:6] == pytest.approx([a[1], a[0]], abs=1e-6)  # lat, lon
    kml = client.post("/v1/maps/helsinki/routes?format=kml", json=body)
    assert kml.headers["content-type"].startswith("application/vnd.google-earth.kml+xml")
    assert ET.fromstring(kml.content).tag.endswith("kml")
    gpx = client.post("/v1/maps/helsinki/routes?format=gpx", json=body)
    assert ET.fromstring(gpx.content).tag.endswith("gpx")
    bad = _problem(client.post("/v1/maps/helsinki/routes?format=shp", json=body), 422, "invalid-input")
    assert _fields(bad) == ["format"]


def test_batch(client: TestClient, served: ServedMap) -> None:
    a, b, c = _free_points(served, 3, seed=4)
    inside = served.geo.to_lonlat(np.asarray(served.field[0].geometry.representative_point().coords)[0])
    pairs = [{"from": a, "to": b}, {"from": [float(v) for v in inside], "to": c}, {"from": c, "to": a}]
    resp = client.post("/v1/maps/helsinki/routes:batch", json={"pairs": pairs})
    assert resp.status_code == 200
    doc = resp.json()
    assert [r["status"] for r in doc["results"]] == [200, 422, 200]
    assert doc["ok"] == 2 and doc["failed"] == 1
    assert doc["results"][1]["problem"]["errors"][0]["field"] == "pairs.1.from"
    assert doc["results"][0]["route"]["properties"]["verified"] is True
    too_many = _problem(
        client.post("/v1/maps/helsinki/routes:batch", json={"pairs": pairs * 2}), 422, "invalid-input"
    )
    assert _fields(too_many) == ["pairs"]
    assert _fields(
        _problem(client.post("/v1/maps/helsinki/routes:batch", json={"pairs": []}), 422, "invalid-input")
    ) == ["pairs"]


def test_cells_in_a_box(client: TestClient, served: ServedMap) -> None:
    geo = served.geo
    (lon0, lat0), (lon1, lat1) = geo.to_lonlat(np.array([[-60.0, -40.0], [20.0, 30.0]]))
    resp = client.get("/v1/maps/helsinki/cells", params={"bbox": f"{lon0},{lat0},{lon1},{lat1}"})
    assert resp.status_code == 200
    feats = resp.json()["features"]
    box = shapely.box(lon0, lat0, lon1, lat1)
    assert feats and all(
        shapely.intersects(shapely.Polygon(f["geometry"]["coordinates"][0]), box) for f in feats
    )
    # every leaf whose centre lies in the box is there
    dec = served.decomposition
    c = dec.centers
    lonlat = geo.to_lonlat(c)
    inside = shapely.contains_xy(box, lonlat[:, 0], lonlat[:, 1])
    assert len(feats) >= int(inside.sum()) > 0
    assert {f["properties"]["zone"] for f in feats} <= set(range(dec.n_zones))
    compact = client.get("/v1/maps/helsinki/cells", params={"format": "compact"}).json()
    assert len(compact["zone"]) == len(dec) and compact["grid_error_m"] < 0.01
    for bbox in ("1,2,3", "a,b,c,d", f"{lon1},{lat0},{lon0},{lat1}"):
        assert _fields(
            _problem(client.get("/v1/maps/helsinki/cells", params={"bbox": bbox}), 422, "invalid-input")
        ) == ["bbox"]
    whole = _problem(client.get("/v1/maps/helsinki/cells"), 422, "invalid-input")  # more than max_cells
    assert "smaller box" in whole["detail"] and _fields(whole) == ["bbox"]


def test_buildings_layer(client: TestClient, served: ServedMap) -> None:
    doc = client.get("/v1/maps/helsinki/buildings").json()
    assert len(doc["features"]) == len(served.geo.buildings)
    blocking = [f["properties"]["blocking"] for f in doc["features"]]
    assert sum(blocking) == int(served.geo.buildings.blocking.sum())


# -- errors --------------------------------------------------------------------------------------------
def test_invalid_input_names_the_field(client: TestClient, served: ServedMap) -> None:
    a, b = _free_points(served, 2, seed=5)
    url = "/v1/maps/helsinki/routes"
    assert _fields(_problem(client.post(url, json={"from": a}), 422, "invalid-input")) == ["to"]
    assert _fields(
        _problem(client.post(url, json={"from": [200.0, 60.0], "to": b}), 422, "invalid-input")
    ) == ["from.0"]
    assert _fields(_problem(client.post(url, json={"from": a, "to": [b[0]]}), 422, "invalid-input")) == [
        "to.1"
    ]
    assert (
        "from"
        in _fields(_problem(client.post(url, json={"from": ["24.9", 60.1], "to": b}), 422, "invalid-input"))[
            0
        ]
    )
    assert _fields(
        _problem(client.post(url, json={"from": a, "to": b, "speed": 3}), 422, "invalid-input")
    ) == ["speed"]
    assert _fields(
        _problem(client.post(url, json={"from": a, "to": b, "snap_m": -1}), 422, "invalid-input")
    ) == ["snap_m"]
    assert _fields(
        _problem(client.post(url, json={"from": a, "to": b, "risk_weight": 1e6}), 422, "invalid-input")
    ) == ["risk_weight"]
    for bad in (-0.5, 3.0, "0.5"):
        assert _fields(
            _problem(client.post(url, json={"from": a, "to": b, "suboptimality": bad}), 422, "invalid-input")
        ) == ["suboptimality"]
    assert _fields(
        _problem(client.post(url, json={"from": a, "to": b, "via": [a] * 4}), 422, "invalid-input")
    ) == ["via"]
    assert _fields(_problem(client.post(url, json=[1, 2]), 422, "invalid-input")) == ["body"]
    # swapped coordinates: on the map when swapped back, and the message says so
    swapped = _problem(client.post(url, json={"from": a, "to": [b[1], b[0]]}), 422, "invalid-input")
    assert _fields(swapped) == ["to"] and "swap" in swapped["detail"]
    off = _problem(client.post(url, json={"from": a, "to": [0.0, 0.0]}), 422, "invalid-input")
    assert _fields(off) == ["to"] and "outside the map" in off["detail"]
    # a point inside a blocking building, without snap_m
    pt = served.field[0].geometry.representative_point()
    inside = [float(v) for v in served.geo.to_lonlat(np.array([pt.x, pt.y]))]
    body = _problem(client.post(url, json={"from": a, "via": [inside], "to": b}), 422, "invalid-input")
    assert _fields(body) == ["via.0"] and "inside building " in body["detail"]
    assert client.post(url, json={"from": a, "to": inside, "snap_m": 60}).status_code == 200


def test_malformed_json_is_400(client: TestClient) -> None:
    resp = client.post(
        "/v1/maps/helsinki/routes", content=b'{"from": [24.9, ', headers={"content-type": "application/json"}
    )
    body = _problem(resp, 400, "malformed-json")
    assert _fields(body) == ["body"]


def test_unknown_map_and_path_are_404(client: TestClient, served: ServedMap) -> None:
    a, b = _free_points(served, 2, seed=6)
    body = _problem(client.post("/v1/maps/berlin/routes", json={"from": a, "to": b}), 404, "unknown-map")
    assert "berlin" in body["detail"] and "helsinki" in body["detail"]
    _problem(client.get("/v1/maps/berlin/cells"), 404, "unknown-map")
    _problem(client.get("/v1/nothing"), 404, "not-found")
    assert (
        "root:"
        not in _problem(client.get("/v1/maps/..%2F..%2Fetc%2Fpasswd/buildings"), 404, "not-found")["detail"]
    )
    _problem(client.get("/v1/maps/etc.passwd/buildings"), 404, "unknown-map")
    _problem(client.delete("/v1/maps"), 405, "method-not-allowed")


XSS = "<script>alert(1)</script>"


def _courtyard_map(tmp_path: Path) -> ServedMap:
    """A square block with a closed courtyard (a hole), 40 m tall, around (24.0, 60.0)."""
    proj = skyroute.LocalProjection.from_center(24.0, 60.0)
    outer = [(-50, -50), (50, -50), (50, 50), (-50, 50), (-50, -50)]
    hole = [(-20, -20), (-20, 20), (20, 20), (20, -20), (-20, -20)]
    ring = lambda pts: proj.to_lonlat(np.array(pts, dtype=float)).tolist()  # noqa: E731
    doc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"building": "yes", "height": 40, "name": XSS},
         "geometry": {"type": "Polygon", "coordinates": [ring(outer), ring(hole)]}}]}  # fmt: skip
    path = tmp_path / "courtyard.geojson"
    path.write_text(json.dumps(doc), encoding="utf-8")
    city = load_city(path, altitude_m=20.0, center=(24.0, 60.0), radius_m=200.0)
    return ServedMap("courtyard", city, skyroute.decompose(city.field, min_cell_m=2.0))


def test_no_route_is_409(tmp_path: Path) -> None:
    m = _courtyard_map(tmp_path)
    with TestClient(create_app([m])) as c:
        start = [float(v) for v in m.geo.to_lonlat(np.array([-120.0, 0.0]))]
        yard = [float(v) for v in m.geo.to_lonlat(np.array([0.0, 0.0]))]
        body = _problem(
            c.post("/v1/maps/courtyard/routes", json={"from": start, "to": yard}), 409, "no-route"
        )
        assert "no way joins A and B" in body["detail"]  # the user's words (serve/wording.py)
        # the building's name is data: returned as a JSON string, and the page's data block escapes it
        names = [f["properties"]["name"] for f in c.get("/v1/maps/courtyard/buildings").json()["features"]]
        assert names == ["<script>alert(1)</script>"]
        page = c.get("/").text
        assert "<script>alert(1)" not in page
        assert c.get("/static/planner.js").status_code == 200


def test_body_too_large_is_413(client: TestClient, served: ServedMap) -> None:
    a, b = _free_points(served, 2, seed=7)
    big = json.dumps({"from": a, "to": b, "via": [a] * 3000}).encode()
    assert len(big) > 20_000
    json_type = {"content-type": "application/json"}
    _problem(client.post("/v1/maps/helsinki/routes", content=big, headers=json_type), 413, "body-too-large")

    def chunks():  # no Content-Length: the limit is enforced while reading
        for i in range(0, len(big), 4096):
            yield big[i : i + 4096]

    _problem(
        client.post("/v1/maps/helsinki/routes", content=chunks(), headers=json_type), 413, "body-too-large"
    )
    assert client.get("/healthz").status_code == 200  # the service is fine afterwards


def _across(served: ServedMap) -> tuple[int, list[np.ndarray]]:
    """A large blocking building and two open-air points facing each other across it [m]."""
    field = served.field
    for i in sorted(range(len(field)), key=lambda i: -field[i].geometry.area)[:20]:
        g = field[i].geometry
        x0, y0, x1, y1 = g.bounds
        for y in np.linspace(y0, y1, 9)[1:-1]:
            for off in (3.0, 6.0, 10.0, 15.0):
                ends = [np.array([x0 - off, y]), np.array([x1 + off, y])]
                try:
                    for p in ends:
                        served.to_local(served.geo.to_lonlat(p), "from")
                        served.check_point(p, "from")
                except skyroute.InvalidInputError:
                    continue
                if shapely.LineString(ends).intersection(g).length < 0.5 * (x1 - x0):
                    continue
                try:
                    served.planner(6.0).plan(*ends)  # the two points are joined on the true map
                except (skyroute.NoRouteError, skyroute.InvalidInputError):
                    continue  # walled in, or in a cell the decomposition closes
                return i, ends
    raise AssertionError("no building with open air on both sides")


def test_refuses_a_route_that_fails_verification(served: ServedMap) -> None:
    # a tampered map: its decomposition lacks one building, which the exact check still has
    city = served.geo
    big, ends = _across(served)
    footprint = city.field[big].geometry
    hidden = city.field.replace(units=[u for i, u in enumerate(city.field.units) if i != big])
    dec = skyroute.decompose(hidden, min_cell_m=4.0)
    tampered = ServedMap("tampered", city, dec)
    route = tampered.planner(6.0).plan(*ends)
    assert shapely.LineString(route.waypoints).intersects(footprint)  # the planner flies through it
    with TestClient(create_app([tampered])) as c:
        body = _problem(
            c.post(
                "/v1/maps/tampered/routes",
                json={
                    "from": [float(v) for v in city.to_lonlat(ends[0])],
                    "to": [float(v) for v in city.to_lonlat(ends[1])],
                },
            ),
            500,
            "route-failed-verification",
        )
    assert "geometry" not in body and "refused" in body["detail"] and "enters building" in body["detail"]


def test_internal_errors_carry_no_traceback(
    client: TestClient, served: ServedMap, monkeypatch: pytest.MonkeyPatch
) -> None:
    a, b = _free_points(served, 2, seed=9)

    def boom(*args, **kwargs):
        raise RuntimeError("secret internal detail /etc/skyroute")

    monkeypatch.setattr(served, "plan", boom)
    resp = client.post("/v1/maps/helsinki/routes", json={"from": a, "to": b})
    _problem(resp, 500, "internal-error")
    assert "secret" not in resp.text and "/etc" not in resp.text


# -- security and metrics ---------------------------------------------------------------------------
def test_api_key(served: ServedMap) -> None:
    with TestClient(create_app([served], api_key="k3y-for-tests")) as c:
        assert c.get("/healthz").status_code == 200
        _problem(c.get("/v1/maps"), 401, "unauthorized")
        _problem(c.get("/v1/maps", headers={"X-API-Key": "wrong-key"}), 401, "unauthorized")
        _problem(c.get("/metrics"), 401, "unauthorized")
        assert c.get("/v1/maps", headers={"X-API-Key": "k3y-for-tests"}).status_code == 200
    with pytest.raises(skyroute.InvalidInputError):
        create_app([served], api_key="short")


def test_cors_is_off_by_default(client: TestClient, served: ServedMap) -> None:
    h = {"Origin": "https://example.org"}
    assert "access-control-allow-origin" not in client.get("/v1/maps", headers=h).headers
    pre = client.options("/v1/maps", headers={**h, "Access-Control-Request-Method": "GET"})
    assert "access-control-allow-origin" not in pre.headers
    with TestClient(create_app([served], cors_origins=["https://example.org"])) as c:
        assert c.get("/v1/maps", headers=h).headers["access-control-allow-origin"] == "https://example.org"


def test_metrics(client: TestClient, served: ServedMap) -> None:
    a, b = _free_points(served, 2, seed=10)
    client.post("/v1/maps/helsinki/routes", json={"from": a, "to": b})
    text = client.get("/metrics").text
    lines = dict(line.rsplit(" ", 1) for line in text.splitlines() if line and not line.startswith("#"))
    ok = 'skyroute_http_requests_total{method="POST",route="/v1/maps/{map_id}/routes",status="200"}'
    assert int(lines[ok]) >= 1
    assert int(lines['skyroute_routes_planned_total{map="helsinki",outcome="ok"}']) >= 1
    assert int(lines['skyroute_planning_duration_seconds_count{map="helsinki"}']) >= 1
    inf = ok.replace("requests_total", "request_duration_seconds_bucket").replace('"200"', '"+Inf"')
    inf = inf.replace("status=", "le=")
    assert int(lines[inf]) >= int(lines[ok])


def test_metrics_histogram_buckets_are_cumulative() -> None:
    m = Metrics(buckets_s=(0.01, 0.1))
    for s in (0.005, 0.05, 0.05, 3.0):
        m.observe_plan("x", "ok", s)
    text = m.render()
    assert 'skyroute_planning_duration_seconds_bucket{map="x",le="0.01"} 1' in text
    assert 'skyroute_planning_duration_seconds_bucket{map="x",le="0.1"} 3' in text
    assert 'skyroute_planning_duration_seconds_bucket{map="x",le="+Inf"} 4' in text
    with pytest.raises(ValueError):
        Metrics(buckets_s=(0.1, 0.01))


def test_service_setup_errors(served: ServedMap, tmp_path: Path) -> None:
    with pytest.raises(skyroute.InvalidInputError, match="at least one map"):
        create_app([])
    with pytest.raises(skyroute.InvalidInputError, match="two maps"):
        create_app([served, served])
    with pytest.raises(skyroute.InvalidInputError, match="map id"):
        ServedMap("../etc", served.geo, served.decomposition)
    field = skyroute.synthetic_city(n_buildings=3, size_m=100, seed=0)
    with pytest.raises(skyroute.InvalidInputError, match="geographic reference"):
        ServedMap("local", field, skyroute.decompose(field, min_cell_m=5.0))
    with pytest.raises(skyroute.InvalidInputError, match="max_via"):
        ServiceLimits(max_via=-1)


def test_a_timed_zone_switches_on_and_off_with_the_clock() -> None:
    import datetime as dt
    import time

    from skyroute.cli.common import fence_clip_circle

    city = fence_clip_circle(load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=250.0))
    m = ServedMap("timed", city, skyroute.decompose(city.field, min_cell_m=8.0))
    dec = m.decomposition
    free = np.flatnonzero((dec.zones == dec.safest_zone) & (np.hypot(*dec.centers.T) < 200))
    a = [float(v) for v in city.to_lonlat(dec.centers[free[0]])]
    b = [float(v) for v in city.to_lonlat(dec.centers[free[-1]])]
    start = dt.datetime.now(dt.UTC).replace(microsecond=0) + dt.timedelta(seconds=2)
    end = start + dt.timedelta(seconds=2)
    props = {"id": "event", "radius_m": 20, "start": start.isoformat(), "end": end.isoformat()}
    zone = {"type": "Feature", "geometry": {"type": "Point", "coordinates": a}, "properties": props}
    with TestClient(create_app([m])) as c:
        added = c.post("/v1/maps/timed/zones", json=zone)
        assert added.status_code == 201 and added.json()["zones"][0]["properties"]["applies"] is False
        assert c.post("/v1/maps/timed/routes", json={"from": a, "to": b}).status_code == 200  # not yet
        time.sleep(max(0.0, (start - dt.datetime.now(dt.UTC)).total_seconds()) + 1.2)
        inside = c.post("/v1/maps/timed/routes", json={"from": a, "to": b})  # in force: `from` is inside
        assert inside.status_code == 422 and "event" in inside.json()["detail"], inside.text
        time.sleep(max(0.0, (end - dt.datetime.now(dt.UTC)).total_seconds()) + 1.2)
        after = c.post("/v1/maps/timed/routes", json={"from": a, "to": b})  # expired
        assert after.status_code == 200 and after.json()["properties"]["zones_applied"] == []
