"""What the web planner asks of the route endpoints (issues 24, 25, 29), over HTTP on uvicorn at 127.0.0.1:
a route's own 4D volumes in its properties, and the export of a 3D route as it was returned
(verified again in 3D, never planned again; a tampered one refused)."""

from __future__ import annotations

import datetime as dt
import json
import urllib.error
import urllib.request
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import shapely

pytest.importorskip("uvicorn", reason="needs the serve extra (uvicorn)")

from level_helpers import box_city
from live_helpers import LiveServer
from skyroute import decompose
from skyroute.map.projection import LocalProjection
from skyroute.serve.app import create_app
from skyroute.serve.catalog import ServedMap

PROJ = LocalProjection.from_center(24.94, 60.17)


@pytest.fixture(scope="module")
def live() -> Iterator[LiveServer]:
    wall = box_city([(90, 0, 110, 200)], [40.0], projection=PROJ, clearance_m=1.0)
    block = box_city([(90, 0, 110, 120)], [40.0], projection=PROJ, clearance_m=1.0)
    maps = [
        ServedMap(name, c, decompose(c.field, min_cell_m=4.0))
        for name, c in (("wall", wall), ("block", block))
    ]
    with LiveServer(create_app(maps)) as srv:
        yield srv


def _post(live: LiveServer, path: str, body: Any) -> tuple[int, Any]:
    req = urllib.request.Request(
        live.url + path, data=json.dumps(body).encode(), headers={"Content-Type": "application/json"}
    )
    try:
        with urllib.request.urlopen(req, timeout=120) as r:
            text = r.read().decode()
            return r.status, json.loads(text) if "json" in r.headers.get("Content-Type", "") else text
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def _lonlat(*xy: tuple[float, float]) -> list[list[float]]:
    return [[float(v) for v in PROJ.to_lonlat(np.array(p))] for p in xy]


def test_a_route_carries_its_own_volumes(live: LiveServer) -> None:
    a, b = _lonlat((20.0, 170.0), (180.0, 170.0))
    depart = "2030-01-01T10:00:00Z"
    status, feat = _post(
        live, "/v1/maps/block/routes", {"from": a, "to": b, "depart": depart, "speed_m_s": 10}
    )
    assert status == 200, feat
    p = feat["properties"]
    vols = p["volumes"]
    legs = len(feat["geometry"]["coordinates"]) - 1
    assert [v["leg"] for v in vols] == list(range(legs + 2))  # take-off, each leg, landing
    t0 = dt.datetime.fromisoformat(depart)
    starts = [dt.datetime.fromisoformat(v["start"]) for v in vols]
    ends = [dt.datetime.fromisoformat(v["end"]) for v in vols]
    assert min(starts) < t0 < max(ends) and dt.datetime.fromisoformat(p["arrive"]) < max(ends)
    # every cruise leg lies inside its volume's outline, between its altitudes
    line = np.array(feat["geometry"]["coordinates"])[:, :2]
    for v in vols[1:-1]:
        k = v["leg"] - 1
        outline = shapely.Polygon(PROJ.to_local(np.array(v["outline"])))
        leg = shapely.LineString(PROJ.to_local(line[k : k + 2]))
        assert outline.buffer(1e-6).contains(leg)
        assert v["altitude_m"][0] < p["altitude_m"] < v["altitude_m"][1]


def test_a_3d_route_exports_as_returned_and_a_tampered_one_is_refused(live: LiveServer) -> None:
    a, b = _lonlat((20.0, 100.0), (180.0, 100.0))
    status, feat = _post(live, "/v1/maps/wall/routes", {"from": a, "to": b, "levels": [30, 60]})
    assert status == 200, feat
    p = feat["properties"]
    assert p["flight_levels_m"] == [30.0, 60.0] and max(p["altitudes_m"]) == 60.0
    assert len(p["volumes"]) == len(p["altitudes_m"]) - 1 and p["points"][-1]["label"] == "B"
    status, plan = _post(live, "/v1/maps/wall/routes:export?format=plan", feat)
    assert status == 200, plan
    items = [it for it in plan["mission"]["items"] if it.get("command") == 16]  # a .plan is JSON
    assert sorted({round(it["params"][6]) for it in items}) == sorted(
        {round(h) for h in p["altitudes_m"] if h > 0}
    )
    # the same route, lowered to 30 m where it crosses the 40 m wall: refused, nothing written
    low = json.loads(json.dumps(feat))
    low["properties"]["altitudes_m"] = [min(h, 30.0) for h in p["altitudes_m"]]
    status, problem = _post(live, "/v1/maps/wall/routes:export?format=gpx", low)
    assert status == 422 and problem["errors"][0]["field"] == "geometry", problem
    bad = json.loads(json.dumps(feat))
    bad["properties"]["altitudes_m"] = p["altitudes_m"][:-1]
    status, problem = _post(live, "/v1/maps/wall/routes:export?format=kml", bad)
    assert status == 422 and "altitudes_m" in problem["detail"], problem


def test_a_clear_straight_leg_is_two_waypoints_and_a_0_m_route_is_refused(live: LiveServer) -> None:
    a, b = _lonlat((10.0, 185.0), (190.0, 185.0))  # over open air, 74 m from the block's top
    status, feat = _post(live, "/v1/maps/block/routes", {"from": a, "to": b})
    assert status == 200, feat
    assert len(feat["geometry"]["coordinates"]) == 2 and feat["properties"]["waypoints"] == 2
    status, problem = _post(live, "/v1/maps/block/routes", {"from": a, "to": a})
    assert status == 422, problem
    assert "same place" in problem["detail"] and "B" in problem["detail"], problem
