"""``skyroute serve`` as users run it: a subprocess on 127.0.0.1, and its refusals."""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import shapely

from skyroute import default_map_path, load_city
from skyroute.cli import main as cli_main
from skyroute.cli.serve import is_loopback

pytest.importorskip("uvicorn", reason="needs the serve extra (uvicorn)")
from live_helpers import free_port

SRC = Path(__file__).resolve().parents[2] / "src"


@contextlib.contextmanager
def _serve(args: list[str], tmp_path: Path) -> Iterator[str]:
    """``python -m skyroute serve ARGS`` on a free 127.0.0.1 port until healthy; yields its URL."""
    port = free_port()
    env = {**os.environ, "PYTHONPATH": str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    env["SKYROUTE_STATE_DIR"] = str(tmp_path)  # the default airspace store file goes there
    cmd = [sys.executable, "-m", "skyroute", "serve", "--port", str(port), *args, "-q"]
    log = tmp_path / "serve.log"
    with log.open("w") as err_file:
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=err_file)
    try:
        deadline = time.monotonic() + 180
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/healthz", timeout=2) as r:
                    assert json.loads(r.read())["status"] == "ok"
                break
            except OSError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    proc.kill()
                    proc.wait(timeout=10)
                    err = log.read_text()[-2000:]
                    pytest.fail(f"skyroute serve did not come up (exit {proc.returncode}): {err}")
                time.sleep(0.3)
        yield f"http://127.0.0.1:{port}"
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def _post(url: str, body: object, key: str | None = None) -> tuple[int, dict]:
    headers = {"Content-Type": "application/json", **({"X-API-Key": key} if key else {})}
    req = urllib.request.Request(url, data=json.dumps(body).encode(), headers=headers)
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as err:
        return err.code, json.loads(err.read())


def test_serve_command_serves_the_default_map_with_the_routes_of_skyroute_plan(tmp_path: Path) -> None:
    with _serve(["--min-cell", "6"], tmp_path) as url:
        with urllib.request.urlopen(f"{url}/v1/maps", timeout=10) as r:
            maps = json.loads(r.read())["maps"]
        assert [m["id"] for m in maps] == ["helsinki"] and maps[0]["altitude_m"] == 20.0
        assert maps[0]["radius_m"] == 500.0
        # the same request to the service and to `skyroute plan` (same map options): the same route
        a, b = (24.938886, 60.171586), (24.949694, 60.171586)  # (lon, lat): open air, >= 14 m from buildings
        routes = {}
        for weight in (None, 25.0):
            body = {"from": list(a), "to": list(b), **({} if weight is None else {"risk_weight": weight})}
            status, feature = _post(f"{url}/v1/maps/helsinki/routes", body)
            assert status == 200, feature
            routes[weight] = feature
    for weight, feature in routes.items():
        served = np.array(feature["geometry"]["coordinates"])[:, :2]
        out = tmp_path / f"plan-{weight}.geojson"
        argv = ["plan", str(default_map_path()), "--altitude", "20", "--radius", "500", "--min-cell", "6",
                "--from", f"{a[1]},{a[0]}", "--to", f"{b[1]},{b[0]}", "-o", str(out), "-q",
                *([] if weight is None else ["--risk-weight", str(weight)])]  # fmt: skip
        assert cli_main(argv) == 0
        written = json.loads(out.read_text())
        cli = np.array(written["geometry"]["coordinates"])[:, :2]
        # both write the waypoints rounded to 1e-8 degrees, verify and measure those: the same numbers
        np.testing.assert_array_equal(served, cli)
        assert feature["geometry"] == written["geometry"]  # one GeoJSON writer: the same document
        for key in ("length_m", "peak_risk", "cumulative_risk", "min_clearance_m"):
            assert feature["properties"][key] == written["properties"][key], key
    a_line, b_line = (routes[w]["geometry"]["coordinates"] for w in (None, 25.0))
    assert a_line != b_line  # and the weight matters


def test_serve_a_build_with_landmarks_gives_the_routes_of_skyroute_plan_on_it(tmp_path: Path) -> None:
    """A saved build with landmarks (``skyroute build --landmarks``): service and CLI plan with them."""
    build = tmp_path / "lm.skyroute"
    argv = ["build", str(default_map_path()), "--altitude", "20", "--radius", "500", "--min-cell", "6",
            "--landmarks", "4", "-o", str(build), "-q"]  # fmt: skip
    assert cli_main(argv) == 0
    a, b = (24.938886, 60.171586), (24.949694, 60.171586)  # (lon, lat), as above
    with _serve([str(build)], tmp_path) as url:
        status, feature = _post(f"{url}/v1/maps/lm/routes", {"from": list(a), "to": list(b)})
    assert status == 200, feature
    out = tmp_path / "plan.geojson"
    assert (
        cli_main(
            ["plan", str(build), "--from", f"{a[1]},{a[0]}", "--to", f"{b[1]},{b[0]}", "-o", str(out), "-q"]
        )
        == 0
    )
    written = json.loads(out.read_text())
    assert feature["geometry"] == written["geometry"]
    for key in ("length_m", "peak_risk", "cumulative_risk", "min_clearance_m"):
        assert feature["properties"][key] == written["properties"][key], key


def _get(url: str, key: str | None = None) -> dict:
    req = urllib.request.Request(url, headers={"X-API-Key": key} if key else {})
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.loads(r.read())


def test_serve_workers_share_live_zones(tmp_path: Path) -> None:
    a, b = (24.938886, 60.171586), (24.949694, 60.171586)  # (lon, lat), as above
    key = "workers-share-this-key"
    with _serve(["--min-cell", "6", "--workers", "2", "--api-key", key], tmp_path) as url:
        pids: set[int] = set()
        for _ in range(200):  # each request on a new connection: the kernel hands them to either worker
            pids.add(_get(f"{url}/healthz")["pid"])
            if len(pids) == 2:
                break
        assert len(pids) == 2, pids
        # every worker holds the key (it reaches them outside the arguments' JSON): no key, no plan
        for _ in range(20):
            assert _post(f"{url}/v1/maps/helsinki/routes", {"from": list(a), "to": list(b)})[0] == 401
        status, free = _post(f"{url}/v1/maps/helsinki/routes", {"from": list(a), "to": list(b)}, key)
        assert status == 200
        coords = free["geometry"]["coordinates"]
        centre = coords[len(coords) // 2][:2]
        zone = {"type": "Feature", "properties": {"id": "crane", "radius_m": 40},
                "geometry": {"type": "Point", "coordinates": centre}}  # fmt: skip
        status, added = _post(f"{url}/v1/maps/helsinki/zones", zone, key)
        assert status == 201, added
        # whichever worker answers, plans after the change know the zone and go around it
        seen = {}
        for _ in range(24):
            status, route = _post(f"{url}/v1/maps/helsinki/routes", {"from": list(a), "to": list(b)}, key)
            assert status == 200 and route["properties"]["zones_applied"] == ["crane"], route
            seen[tuple(map(tuple, route["geometry"]["coordinates"]))] = route
            assert _get(f"{url}/v1/maps/helsinki/zones", key)["features"][0]["id"] == "crane"
        assert len(seen) == 1  # every worker plans the same route on the same airspace
        # the same identifier is refused by any worker
        assert _post(f"{url}/v1/maps/helsinki/zones", zone, key)[0] == 409
        req = urllib.request.Request(
            f"{url}/v1/maps/helsinki/zones/crane", method="DELETE", headers={"X-API-Key": key}
        )
        with urllib.request.urlopen(req, timeout=60) as r:
            assert r.status == 200
        for _ in range(12):
            status, route = _post(f"{url}/v1/maps/helsinki/routes", {"from": list(a), "to": list(b)}, key)
            assert status == 200 and route["properties"]["zones_applied"] == []
            assert route["geometry"]["coordinates"] == free["geometry"]["coordinates"]
    # the zone-aware route keeps out of the 40 m circle (its polygon is within 1 % of it)
    city = load_city(default_map_path(), altitude_m=20.0, radius_m=500.0)
    line = shapely.LineString(city.to_local(np.array(next(iter(seen)))[:, :2]))
    assert line.distance(shapely.Point(city.to_local(np.array(centre)))) >= 0.99 * 40.0


def test_serve_refuses_an_open_bind_without_a_key(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("SKYROUTE_API_KEY", raising=False)
    assert cli_main(["serve", "--host", "0.0.0.0", "--port", "9"]) == 2
    err = capsys.readouterr().err
    assert "API key" in err and "0.0.0.0" in err
    assert cli_main(["serve", "--host", "0.0.0.0", "--api-key", "short"]) == 2
    assert "at least 8" in capsys.readouterr().err
    assert cli_main(["serve", "nowhere.geojson", "--altitude", "20"]) == 2
    assert "no such file" in capsys.readouterr().err
    assert cli_main(["serve", "--port", "70000"]) == 2


def test_loopback_addresses() -> None:
    assert is_loopback("127.0.0.1") and is_loopback("127.8.0.1") and is_loopback("::1")
    assert is_loopback("[::1]") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.4") and not is_loopback("::")
    assert not is_loopback("example.org")
