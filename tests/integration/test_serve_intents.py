"""The route endpoint with a schedule and others' F3548 intents, on a real uvicorn server over HTTP."""

from __future__ import annotations

import datetime as dt
import json
import urllib.error
import urllib.request
from collections.abc import Iterator

import pytest

import skyroute
from skyroute import default_map_path, load_city
from skyroute.serve import ServedMap, ServiceLimits

pytest.importorskip("uvicorn", reason="needs the serve extra (uvicorn)")
pytest.importorskip("fastapi", reason="needs the serve extra (fastapi)")
from intent_helpers import box_outline, operational_intent, rfc3339
from live_helpers import LiveServer
from skyroute.serve.app import create_app

FROM, TO = [24.9405, 60.1705], [24.9475, 60.1705]
DEPART = "2026-12-22T10:00:00Z"
T0 = dt.datetime(2026, 12, 22, 10, tzinfo=dt.UTC)


def _t(s: float) -> dict:
    return rfc3339(T0, s)


def box(ident: str, center: tuple[float, float], half_deg: float, t0: float, t1: float, **over) -> dict:
    return operational_intent(ident, box_outline(center, half_deg), T0, t0, t1, **over)


def post(url: str, body: object) -> tuple[int, dict]:
    req = urllib.request.Request(
        url, data=json.dumps(body).encode(), headers={"Content-Type": "application/json"}
    )
    try:
        with urllib.request.urlopen(req, timeout=300) as resp:
            return resp.status, json.loads(resp.read())
    except urllib.error.HTTPError as err:
        return err.code, json.loads(err.read())


@pytest.fixture(scope="module")
def live() -> Iterator[str]:
    city = load_city(default_map_path(), altitude_m=20.0, radius_m=300.0)
    served = ServedMap("helsinki", city, skyroute.decompose(city.field, min_cell_m=4.0))
    with LiveServer(create_app([served], limits=ServiceLimits(planning_threads=1))) as srv:
        yield f"{srv.url}/v1/maps/helsinki/routes"


def test_every_route_carries_its_schedule(live):
    status, doc = post(live, {"from": FROM, "to": TO, "snap_m": 25, "depart": DEPART, "speed_m_s": 10.0})
    assert status == 200, doc
    p = doc["properties"]
    assert p["depart"] == "2026-12-22T10:00:00.000Z" and p["speed_m_s"] == 10.0
    assert len(p["times"]) == len(doc["geometry"]["coordinates"]) and p["times"] == sorted(p["times"])


def test_an_intent_on_the_way_is_detoured_around(live):
    body = {"from": FROM, "to": TO, "snap_m": 25, "depart": DEPART, "ground_wgs84_m": 0.0, "intents": []}
    status, plain = post(live, body)
    assert status == 200 and plain["properties"]["deconfliction"]["strategy"] == "none", plain
    coords = plain["geometry"]["coordinates"]
    lon, lat = coords[len(coords) * 2 // 5]  # a waypoint on the way (a vertex of the free route)
    crane = box("crane-lift", (lon, lat), 0.0001, -3600, 3 * 3600)
    body = {"from": FROM, "to": TO, "snap_m": 25, "depart": DEPART, "ground_wgs84_m": 0.0, "intents": [crane]}
    status, doc = post(live, body)
    assert status == 200, doc
    d = doc["properties"]["deconfliction"]
    assert d["strategy"] in ("detour", "delay+detour") and d["avoided"] == ["crane-lift"]
    assert doc["properties"]["verified"] is True


def test_no_way_out_is_409_with_the_conflicting_intents(live):
    goal = box("goal-block", tuple(TO), 0.0004, -3600, 3 * 3600)
    body = {"from": FROM, "to": TO, "snap_m": 25, "depart": DEPART, "ground_wgs84_m": 0.0, "intents": [goal]}
    status, doc = post(live, body)
    assert status == 409 and doc["code"] == "intent-conflict"
    assert {c["intent_id"] for c in doc["conflicts"]} == {"goal-block"} and "goal-block" in doc["detail"]


def test_malformed_intents_are_422_naming_the_field(live):
    bad = box("broken", (24.944, 60.1705), 0.0001, 3600, 0)
    status, doc = post(live, {"from": FROM, "to": TO, "snap_m": 25, "depart": DEPART, "intents": [bad]})
    assert status == 422 and "broken" in doc["detail"] and "time_end" in doc["detail"]


def test_a_level_route_is_timed_and_deconflicted(live):
    """``levels`` with ``intents``: a 3D route, a time per waypoint, the intent avoided (issue 25 + 24)."""
    body = {
        "from": FROM,
        "to": TO,
        "levels": [20, 40],
        "depart": DEPART,
        "ground_wgs84_m": 0.0,
        "intents": [],
    }
    status, plain = post(live, body)
    assert status == 200, plain
    p = plain["properties"]
    assert p["deconfliction"]["strategy"] == "none" and len(p["times"]) == len(p["altitudes_m"])
    assert p["times"][0] == p["depart"] == "2026-12-22T10:00:00.000Z"
    coords = plain["geometry"]["coordinates"]
    mid = (FROM[0] + TO[0]) / 2  # the cruise waypoint nearest the middle of the way
    lon, lat = min((c[:2] for c in coords), key=lambda c: abs(c[0] - mid))
    crane = box("crane-lift", (lon, lat), 0.0001, -3600, 3 * 3600)
    status, doc = post(live, {**body, "intents": [crane]})
    assert status == 200, doc
    d = doc["properties"]["deconfliction"]
    assert (
        d["strategy"] in ("level", "detour", "delay", "delay+detour")
        and doc["properties"]["verified"] is True
    )
    goal = box("goal-block", tuple(TO), 0.0004, -3600, 3 * 3600)
    status, doc = post(live, {**body, "intents": [goal]})
    assert status == 409 and {c["intent_id"] for c in doc["conflicts"]} == {"goal-block"}
    bad = box("broken", (24.944, 60.1705), 0.0001, 3600, 0)
    status, doc = post(live, {**body, "intents": [bad]})
    assert status == 422 and "broken" in doc["detail"] and "time_end" in doc["detail"]
