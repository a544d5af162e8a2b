"""``POST /v1/maps/{id}/flights`` over HTTP: a flight deconflicted against the airspace store.

A small map (300 m radius) on uvicorn (127.0.0.1) with an SQLite store: a submitted flight is
stored and blocks the same flight at the same time (409 naming it), is seen by the InterUSS
interface (an equal-priority plan over it is rejected), and a flight allowed to wait departs
later instead.
"""

from __future__ import annotations

import json
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import skyroute
from skyroute import DEFAULT_MAP_ALTITUDE_M, default_map_path, load_city

pytest.importorskip("uvicorn", reason="needs the serve extra (uvicorn)")
from live_helpers import LiveServer
from skyroute.serve import ServedMap
from skyroute.serve.app import create_app
from skyroute.store import open_store, parse_volumes

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def served() -> ServedMap:
    city = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=300.0)
    return ServedMap("small", city, skyroute.decompose(city.field, min_cell_m=8.0))


@pytest.fixture(scope="module")
def live(served: ServedMap, tmp_path_factory: Any) -> Iterator[tuple[str, Path]]:
    db = tmp_path_factory.mktemp("flights") / "airspace.db"
    with LiveServer(create_app([served], store=open_store(f"sqlite:///{db}"), page=False)) as srv:
        yield srv.url, db


def free_point(served: ServedMap, near: tuple[float, float]) -> list[float]:
    """The (lon, lat) of the free cell nearest ``near`` [m] in the safest zone (searched outward)."""
    dec = served.decomposition
    rng = np.random.default_rng(3)
    for r in np.linspace(0, 80, 200):
        xy = np.asarray(near) + rng.uniform(-r, r, 2)
        leaf = int(dec.locate(xy))
        if leaf >= 0 and dec.zones[leaf] == dec.safest_zone:
            return [float(v) for v in served.geo.to_lonlat(xy)]
    raise AssertionError(f"no free cell near {near}")


def post(url: str, body: Any, method: str = "POST") -> tuple[int, Any]:
    req = urllib.request.Request(
        url, data=json.dumps(body).encode(), headers={"Content-Type": "application/json"}, method=method
    )
    try:
        with urllib.request.urlopen(req, timeout=600) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def test_submitted_flight_is_stored_and_blocks_others(live: tuple[str, Path], served: ServedMap) -> None:
    url, db = live
    a, b = free_point(served, (-200.0, -120.0)), free_point(served, (200.0, 120.0))
    flight = {"from": a, "to": b, "ground_wgs84_m": 20.0, "flight_plan_id": "own-1"}
    status, dry = post(f"{url}/v1/maps/small/flights", flight)
    assert status == 200 and not dry["properties"]["submitted"], dry
    status, f = post(f"{url}/v1/maps/small/flights", {**flight, "submit": True})
    assert status == 201 and f["properties"]["submitted"] and f["properties"]["version"] == 1, f
    xy = served.geo.to_local(np.array(f["geometry"]["coordinates"]))
    assert not skyroute.route_collides(xy, served.field)
    with open_store(f"sqlite:///{db}") as store:
        stored = store.get("own-1")
    assert stored is not None and len(stored.volumes) == len(f["properties"]["operational_intent"]["volumes"])
    status, again = post(
        f"{url}/v1/maps/small/flights", {**flight, "flight_plan_id": "own-2", "submit": True}
    )
    assert status == 409 and "own-1" in again["detail"], again
    # the InterUSS interface sees the stored intent: an equal-priority plan over it is rejected
    area = f["properties"]["operational_intent"]["volumes"][:1]
    parse_volumes(area, "area", problems := [])
    assert not problems
    body = {
        "flight_plan": {
            "basic_information": {"usage_state": "Planned", "uas_state": "Nominal", "area": area}
        },
        "execution_style": "IfAllowed",
        "request_id": "r-1",
    }
    status, fp = post(f"{url}/flight_planning/v1/flight_plans/other-1", body, method="PUT")
    assert status == 200 and fp["planning_result"] == "Rejected" and "own-1" in fp["notes"], fp
    status, later = post(
        f"{url}/v1/maps/small/flights",
        {**flight, "flight_plan_id": "own-3", "submit": True, "depart_within_s": 3600},
    )
    props = later["properties"]
    assert status == 201 and props["strategy"] != "none" and props["version"] == 1, later
    with urllib.request.urlopen(f"{url}/v1/maps/small/intents", timeout=60) as r:
        intents = json.loads(r.read())
    from skyroute.airspace.intent import read_intents

    assert {i.id for i in read_intents(intents).intents} == {"own-1", "own-3"}  # part 1 reads them
    status, bad = post(f"{url}/v1/maps/small/flights", {**flight, "depart": "tomorrow"})
    assert status == 422 and bad["errors"][0]["field"] == "depart", bad
