"""``POST /v1/maps/{id}/flights`` over HTTP: flights deconflicted against the airspace store.

A small map (300 m radius) served by two uvicorn replicas (127.0.0.1) on one store, an SQLite
file and a throw-away PostgreSQL cluster: a submitted flight is stored and at once blocks the
same flight on the other replica (409 naming it), is seen by the InterUSS interface (an
equal-priority plan over it is rejected), a flight allowed to wait departs later instead, both
replicas list the same intents (F3548 ``OperationalIntent`` models), and two flights submitted
at once on the two replicas are both stored without meeting: each was planned in the store
transaction that read the other's.
"""

from __future__ import annotations

import json
import threading
import urllib.error
import urllib.request
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

import skyroute
from skyroute import DEFAULT_MAP_ALTITUDE_M, default_map_path, load_city

pytest.importorskip("uvicorn", reason="needs the serve extra (uvicorn)")
pytest.importorskip("psycopg", reason="needs the uss extra (psycopg)")
from implicitdict import ImplicitDict
from uas_standards.astm.f3548.v21.api import OperationalIntent

from live_helpers import LiveServer
from pg_helpers import PostgresCluster, pg_bin
from skyroute.serve import ServedMap
from skyroute.serve.app import create_app
from skyroute.store import open_store, parse_volumes, volumes_meet

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def served() -> ServedMap:
    city = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=300.0)
    return ServedMap("small", city, skyroute.decompose(city.field, min_cell_m=8.0))


@pytest.fixture(scope="module", params=["sqlite", "postgresql"])
def replicas(request: pytest.FixtureRequest, served: ServedMap, tmp_path_factory: Any) -> Iterator[tuple]:
    """(URLs of two replicas, the store URL)."""
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path_factory.mktemp('flights') / 'airspace.db'}"
        cluster = None
    else:
        cluster = PostgresCluster(pg_bin()).start()
        url = cluster.dsn
    servers = [LiveServer(create_app([served], store=open_store(url), page=False)) for _ in range(2)]
    try:
        for s in servers:
            s.__enter__()
        yield [s.url for s in servers], url
    finally:
        for s in servers:
            s.__exit__(None, None, None)
        if cluster is not None:
            cluster.__exit__(None, None, None)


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


def call(url: str, body: Any = None, method: str = "POST") -> tuple[int, Any]:
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, headers={"Content-Type": "application/json"}, method=method)
    try:
        with urllib.request.urlopen(req, timeout=600) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def published(feature: dict) -> list:
    problems: list[str] = []
    vols = parse_volumes(feature["properties"]["operational_intent"]["volumes"], "volumes", problems)
    assert not problems, problems
    return vols


def test_flights_are_stored_seen_by_every_replica_and_avoided(replicas: tuple, served: ServedMap) -> None:
    (one, two), store_url = replicas
    a, b = free_point(served, (-200.0, -120.0)), free_point(served, (200.0, 120.0))
    flight = {"from": a, "to": b, "ground_wgs84_m": 20.0, "flight_plan_id": "own-1"}
    status, dry = call(f"{one}/v1/maps/small/flights", flight)
    assert status == 200 and not dry["properties"]["submitted"], dry
    status, f = call(f"{one}/v1/maps/small/flights", {**flight, "submit": True})
    assert status == 201 and f["properties"]["submitted"] and f["properties"]["version"] == 1, f
    assert f["properties"]["verified"] and f["properties"]["deconfliction"]["strategy"] == "none", f
    xy = served.geo.to_local(np.array(f["geometry"]["coordinates"]))
    assert not skyroute.route_collides(xy, served.field)
    with open_store(store_url) as store:
        stored = store.get("own-1")
    assert stored is not None and len(stored.volumes) == len(published(f))
    # the other replica sees it at once: the same flight at the same time has no way out
    again_body = {**flight, "flight_plan_id": "own-2", "submit": True}
    status, again = call(f"{two}/v1/maps/small/flights", again_body)
    assert status == 409 and "own-1" in json.dumps(again), again
    # the InterUSS interface sees the stored intent: an equal-priority plan over it is rejected
    area = f["properties"]["operational_intent"]["volumes"][:1]
    body = {
        "flight_plan": {
            "basic_information": {"usage_state": "Planned", "uas_state": "Nominal", "area": area}
        },
        "execution_style": "IfAllowed",
        "request_id": "r-1",
    }
    status, fp = call(f"{two}/flight_planning/v1/flight_plans/other-1", body, method="PUT")
    assert status == 200 and fp["planning_result"] == "Rejected" and "own-1" in fp["notes"], fp
    wait = {**flight, "flight_plan_id": "own-3", "submit": True, "depart_within_s": 3600}
    status, later = call(f"{two}/v1/maps/small/flights", wait)
    props = later["properties"]
    assert status == 201 and props["deconfliction"]["strategy"] != "none" and props["version"] == 1, later
    assert not any(volumes_meet(u, v) for u in published(f) for v in published(later)), "double booking"
    lists = []
    for url in (one, two):
        status, intents = call(f"{url}/v1/maps/small/intents", method="GET")
        assert status == 200, intents
        lists.append(sorted(json.dumps(i, sort_keys=True) for i in intents))
        for i in intents:
            ImplicitDict.parse(i, OperationalIntent)  # the F3548 model
    assert lists[0] == lists[1], "every replica lists the same intents"
    from skyroute.airspace.intent import read_intents

    listed = json.loads("[" + ",".join(lists[0]) + "]")
    assert {i.id for i in read_intents(listed).intents} == {"own-1", "own-3"}
    status, bad = call(f"{one}/v1/maps/small/flights", {**flight, "depart": "tomorrow"})
    assert status == 422 and bad["errors"][0]["field"] == "depart", bad
    window = "time_start=2026-01-02T00:00:00Z&time_end=2026-01-01T00:00:00Z"
    status, bad = call(f"{one}/v1/maps/small/intents?{window}", method="GET")
    assert status == 422 and bad["errors"][0]["field"] == "time_end", bad


def test_flights_submitted_at_once_on_two_replicas_never_meet(replicas: tuple, served: ServedMap) -> None:
    (one, two), _ = replicas
    a, b = free_point(served, (-200.0, -120.0)), free_point(served, (200.0, 120.0))
    depart = "2030-06-01T12:00:00Z"  # a window no other test uses
    out: dict[int, tuple[int, Any]] = {}

    def submit(k: int, url: str) -> None:
        body = {"from": a, "to": b, "ground_wgs84_m": 20.0, "depart": depart, "depart_within_s": 3600,
                "submit": True, "flight_plan_id": f"race-{k}"}  # fmt: skip
        out[k] = call(f"{url}/v1/maps/small/flights", body)

    threads = [threading.Thread(target=submit, args=(k, url)) for k, url in enumerate((one, two))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(status == 201 for status, _ in out.values()), out  # the second planned around the first
    strategies = sorted(f["properties"]["deconfliction"]["strategy"] for _, f in out.values())
    assert strategies.count("none") == 1, strategies  # one flew as asked, the other around it
    u, v = (published(f) for _, f in out.values())
    assert not any(volumes_meet(x, y) for x in u for y in v), "double booking"
