"""Flight levels in the service over HTTP (issue 24): levels per map and per request, on uvicorn.

A 40 m wall runs across the whole map, so at 30 m there is no way round it and every route from
one side to the other climbs over it at 60 m; the map is served with the levels 30, 60 m
(``ServedMap(levels=...)``, ``skyroute serve --levels``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import urllib.error
import urllib.request
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("uvicorn", reason="needs the serve extra (uvicorn)")
pytest.importorskip("fastapi", reason="needs the serve extra (fastapi)")

from level_helpers import box_city, violates_3d
from live_helpers import LiveServer, free_port
from skyroute import decompose
from skyroute.map.level import FlightLevels
from skyroute.map.projection import LocalProjection
from skyroute.serve import ServedMap, ServiceLimits
from skyroute.serve.app import create_app

PROJ = LocalProjection.from_center(24.94, 60.17)
WALL = [(90.0, 0.0, 110.0, 200.0)]
SRC = Path(__file__).resolve().parents[2] / "src"


def _lonlat(x: float, y: float) -> list[float]:
    return [float(v) for v in PROJ.to_lonlat(np.array([x, y]))]


A, B = _lonlat(20.0, 100.0), _lonlat(180.0, 100.0)


def request(url: str, body: object | None = None, *, raw: bytes | None = None) -> tuple[int, dict, bytes]:
    data = raw if raw is not None else (None if body is None else json.dumps(body).encode())
    req = urllib.request.Request(url, data=data, headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=120) as resp:
            return resp.status, dict(resp.headers), resp.read()
    except urllib.error.HTTPError as err:
        return err.code, dict(err.headers), err.read()


@pytest.fixture(scope="module")
def live() -> Iterator[LiveServer]:
    city = box_city(WALL, [40.0], projection=PROJ, clearance_m=1.0)
    flat = box_city(WALL, [40.0], projection=PROJ, clearance_m=1.0)
    maps = [
        ServedMap("wall", city, decompose(city.field, min_cell_m=4.0), levels=FlightLevels((30.0, 60.0))),
        ServedMap("plain", flat, decompose(flat.field, min_cell_m=4.0)),
    ]
    with LiveServer(create_app(maps, limits=ServiceLimits(planning_threads=2))) as srv:
        yield srv


def _xyz(feature: dict) -> np.ndarray:
    lonlat = np.array(feature["geometry"]["coordinates"], dtype=float)[:, :2]
    xy = np.asarray(PROJ.to_local(lonlat), dtype=float)
    return np.column_stack([xy, feature["properties"]["altitudes_m"]])


def test_maps_list_their_levels(live: LiveServer) -> None:
    code, _, body = request(f"{live.url}/v1/maps")
    assert code == 200
    levels = {m["id"]: m["levels_m"] for m in json.loads(body)["maps"]}
    assert levels == {"wall": [30.0, 60.0], "plain": None}


def test_a_request_without_levels_flies_the_maps_levels(live: LiveServer) -> None:
    code, head, body = request(f"{live.url}/v1/maps/wall/routes", {"from": A, "to": B})
    assert code == 200, body
    assert head["content-type"].startswith("application/geo+json")
    feat = json.loads(body)
    props = feat["properties"]
    assert props["flight_levels_m"] == [30.0, 60.0] and props["levels_m"] == [60.0]
    assert props["climb_m"] == props["descent_m"] == 60.0 and props["verified"] is True
    assert props["objective"] <= props["search_cost"] + 1e-6
    assert violates_3d(_xyz(feat), WALL, [40.0], 1.0) is None  # independent extrusion check
    # the same map without levels plans at its altitude: the wall across it leaves no way
    code, _, body = request(f"{live.url}/v1/maps/plain/routes", {"from": A, "to": B})
    assert code == 409, body
    # a request's own stack overrides the map's: 30 m alone cannot cross the wall
    code, _, body = request(f"{live.url}/v1/maps/wall/routes", {"from": A, "to": B, "levels": [30]})
    assert code == 409, body
    code, _, body = request(f"{live.url}/v1/maps/plain/routes", {"from": A, "to": B, "levels": [30, 60]})
    assert code == 200 and json.loads(body)["properties"]["levels_m"] == [60.0]


@pytest.mark.parametrize(
    ("levels", "needle"),
    [
        ([], "at least one"),
        ([60, 30], "strictly increasing"),
        ([-10, 30], "> 0"),
        ([30, 600], "at most 500"),
        ([0.5, 30], "clearance 1 m"),
        (list(range(10, 100, 10)), "at most 8"),
    ],
)
def test_bad_levels_get_422_naming_the_field(live: LiveServer, levels: list[float], needle: str) -> None:
    code, head, body = request(f"{live.url}/v1/maps/wall/routes", {"from": A, "to": B, "levels": levels})
    assert code == 422, body
    problem = json.loads(body)
    assert head["content-type"].startswith("application/problem+json")
    assert needle in problem["detail"] and "\n" not in problem["detail"]
    assert [e["field"] for e in problem["errors"]] == ["levels"]


def test_nan_levels_get_422(live: LiveServer) -> None:
    raw = b'{"from": %s, "to": %s, "levels": [30, NaN]}' % (json.dumps(A).encode(), json.dumps(B).encode())
    code, _, body = request(f"{live.url}/v1/maps/wall/routes", raw=raw)
    assert code == 422, body
    assert "Traceback" not in body.decode()


def test_exports_of_the_maps_levels_carry_per_waypoint_altitudes(live: LiveServer) -> None:
    code, _, body = request(f"{live.url}/v1/maps/wall/routes?format=plan", {"from": A, "to": B})
    assert code == 200, body
    items = json.loads(body)["mission"]["items"]
    assert items[0]["command"] == 22 and items[-1]["command"] == 21
    assert all(i["frame"] == 3 for i in items) and {i["params"][6] for i in items[1:-1]} == {60.0}
    code, _, body = request(f"{live.url}/v1/maps/wall/routes?format=kml", {"from": A, "to": B})
    assert code == 200 and b"relativeToGround" in body
    code, _, body = request(f"{live.url}/v1/maps/wall/routes?format=gpx", {"from": A, "to": B})
    assert code == 200
    ns = {"s": "urn:skyroute:gpx-extensions:1"}
    alts = [float(e.text or "") for e in ET.fromstring(body).iter(f"{{{ns['s']}}}altitude_above_takeoff_m")]
    assert alts[0] == alts[-1] == 0.0 and max(alts) == 60.0


def test_batch_on_the_levels_map_plans_3d_routes(live: LiveServer) -> None:
    pairs = [{"from": A, "to": B}, {"from": _lonlat(20, 40), "to": _lonlat(60, 160)},
             {"from": _lonlat(100, 100), "to": B}]  # fmt: skip
    code, _, body = request(f"{live.url}/v1/maps/wall/routes:batch", {"pairs": pairs})
    assert code == 200, body
    res = json.loads(body)["results"]
    assert [r["status"] for r in res] == [200, 200, 422]
    assert res[0]["route"]["properties"]["levels_m"] == [60.0]
    assert res[1]["route"]["properties"]["climb_m"] == 30.0  # stays on one side, at 30 m
    assert res[2]["problem"]["errors"][0]["field"] == "pairs.2.from"  # on the wall's roof
    for r in res[:2]:
        assert violates_3d(_xyz(r["route"]), WALL, [40.0], 1.0) is None


def test_a_shown_3d_route_exports_verified_and_a_tampered_one_is_refused(live: LiveServer) -> None:
    code, _, body = request(f"{live.url}/v1/maps/wall/routes", {"from": A, "to": B})
    assert code == 200
    feat = json.loads(body)
    code, _, body = request(f"{live.url}/v1/maps/wall/routes:export?format=plan", feat)
    assert code == 200, body
    items = json.loads(body)["mission"]["items"]
    assert [i["params"][6] for i in items[1:-1]] == [a for a in feat["properties"]["altitudes_m"][1:-1]]
    low = json.loads(json.dumps(feat))
    low["properties"]["altitudes_m"] = [min(a, 30.0) for a in low["properties"]["altitudes_m"]]
    code, _, body = request(f"{live.url}/v1/maps/wall/routes:export?format=kml", low)
    assert code == 422 and json.loads(body)["errors"][0]["field"] == "geometry"  # through the wall at 30 m
    short = json.loads(json.dumps(feat))
    short["properties"]["altitudes_m"] = short["properties"]["altitudes_m"][:-1]
    code, _, body = request(f"{live.url}/v1/maps/wall/routes:export?format=gpx", short)
    assert code == 422 and json.loads(body)["errors"][0]["field"] == "properties.altitudes_m"


def test_intents_on_the_levels_map_deconflict_the_3d_route(live: LiveServer) -> None:
    code, _, body = request(f"{live.url}/v1/maps/wall/routes", {"from": A, "to": B, "intents": []})
    assert code == 200, body
    feat = json.loads(body)
    assert feat["properties"]["deconfliction"]["strategy"] == "none"
    assert feat["properties"]["deconfliction"]["intents"] == 0
    assert violates_3d(_xyz(feat), WALL, [40.0], 1.0) is None
    code, _, body = request(f"{live.url}/v1/maps/wall/routes", {"from": A, "to": B, "intents": {"a": 1}})
    assert code == 422 and "intents" in json.loads(body)["errors"][0]["field"]


def _wall_file(tmp_path: Path) -> Path:
    def ring(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
        return [_lonlat(x, y) for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0))]

    boxes = [((90, 0, 110, 200), 40.0), ((0, 0, 2, 2), 5.0), ((198, 198, 200, 200), 5.0)]
    feats = [
        {
            "type": "Feature",
            "properties": {"height": h, "osm_id": f"way/{i}"},
            "geometry": {"type": "Polygon", "coordinates": [ring(*b)]},
        }
        for i, (b, h) in enumerate(boxes)
    ]
    path = tmp_path / "wall.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": feats}), encoding="utf-8")
    return path


def test_skyroute_serve_levels_serves_the_map_with_its_levels(tmp_path: Path) -> None:
    path = _wall_file(tmp_path)
    port = free_port()
    env = {**os.environ, "PYTHONPATH": str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    env["SKYROUTE_STATE_DIR"] = str(tmp_path)
    cmd = [sys.executable, "-m", "skyroute", "serve", str(path), "--levels", "30,60", "--port", str(port),
           "--store", "none", "-q"]  # fmt: skip
    log = tmp_path / "serve.log"
    with log.open("w") as err:
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=err)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 240
        while True:
            try:
                with urllib.request.urlopen(f"{url}/healthz", timeout=2):
                    break
            except OSError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    proc.kill()
                    proc.wait(timeout=10)
                    pytest.fail(f"skyroute serve did not come up: {log.read_text()[-2000:]}")
                time.sleep(0.3)
        code, _, body = request(f"{url}/v1/maps")
        info = json.loads(body)["maps"][0]
        assert info["levels_m"] == [30.0, 60.0] and info["altitude_m"] == 30.0  # the lowest level's layer
        code, _, body = request(f"{url}/v1/maps/{info['id']}/routes", {"from": A, "to": B})
        assert code == 200, body
        assert json.loads(body)["properties"]["levels_m"] == [60.0]
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    bad = subprocess.run(
        [*cmd[:5], "--levels", "60,30", "--port", str(port)],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and "strictly increasing" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1


def _zone(ident: str, box: tuple[float, float, float, float], lower_m: float, upper_m: float) -> dict:
    x0, y0, x1, y1 = box
    ring = [_lonlat(x, y) for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0))]
    return {
        "type": "Feature",
        "properties": {"id": ident, "lower_m": lower_m, "upper_m": upper_m},
        "geometry": {"type": "Polygon", "coordinates": [ring]},
    }


def _send(method: str, url: str, body: object | None = None) -> tuple[int, dict]:
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, method=method, headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=120) as resp:
            return resp.status, json.loads(resp.read())
    except urllib.error.HTTPError as err:
        return err.code, json.loads(err.read())


def test_live_zones_apply_at_the_levels_their_bands_cover() -> None:
    city = box_city(WALL, [40.0], projection=PROJ, clearance_m=1.0)
    stack = FlightLevels((30.0, 60.0))
    served = ServedMap("zoned", city, decompose(city.field, min_cell_m=4.0), levels=stack)
    with LiveServer(create_app([served], limits=ServiceLimits(planning_threads=2))) as srv:
        base = f"{srv.url}/v1/maps/zoned"
        status, before = _send("POST", f"{base}/routes", {"from": A, "to": B})
        assert status == 200 and before["properties"]["zones_applied"] == []
        # a zone up to 50 m on the way: the route at 60 m flies over it, unchanged
        status, _ = _send("POST", f"{base}/zones", _zone("LOW", (130, 60, 150, 140), 0.0, 50.0))
        assert status == 201
        status, over = _send("POST", f"{base}/routes", {"from": A, "to": B})
        assert status == 200, over
        assert over["properties"]["zones_applied"] == ["LOW"]  # at the 30 m level
        assert over["geometry"]["coordinates"] == before["geometry"]["coordinates"]
        # a zone up to 100 m: the route goes round it (independent check of its extruded band)
        status, _ = _send("POST", f"{base}/zones", _zone("TFR", (140, 70, 160, 130), 0.0, 100.0))
        assert status == 201
        status, around = _send("POST", f"{base}/routes", {"from": A, "to": B})
        assert status == 200, around
        assert around["properties"]["zones_applied"] == ["LOW", "TFR"]
        xyz = _xyz(around)
        assert violates_3d(xyz, [(140, 70, 160, 130)], [100.0], 1.0) is None
        assert violates_3d(xyz, WALL, [40.0], 1.0) is None
        assert around["properties"]["length_m"] > before["properties"]["length_m"] + 1.0
        # the route of before, sent back for export, now crosses the zone: refused
        status, problem = _send("POST", f"{base}/routes:export?format=plan", before)
        assert status == 422 and problem["errors"][0]["field"] == "geometry"
        status, _ = _send("DELETE", f"{base}/zones/TFR")
        assert status == 200
        status, again = _send("POST", f"{base}/routes", {"from": A, "to": B})
        assert status == 200 and again["geometry"]["coordinates"] == before["geometry"]["coordinates"]
