"""InterUSS flight_planning v1 over HTTP: two uvicorn replicas (127.0.0.1) on one real store.

The scenarios follow InterUSS ``uss_qualifier``'s flight-planning checks, one requirement per
step (named in the assertion message): nominal planning, equal-priority conflict rejected,
higher priority accepted, non-overlapping accepted, delete frees the airspace, invalid plans
rejected (never a 5xx), scopes enforced, and no double booking when clients race on two
replicas. Each runs on SQLite (two servers on one file) and PostgreSQL (a throw-away cluster).
"""

from __future__ import annotations

import datetime as dt
import json
import threading
import time
import urllib.error
import urllib.request
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

import skyroute
from skyroute import DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M, default_map_path, load_city

pytest.importorskip("uvicorn", reason="needs the serve extra (uvicorn)")
jwt = pytest.importorskip("jwt", reason="needs the uss extra (pyjwt)")
pytest.importorskip("psycopg", reason="needs the uss extra (psycopg)")
from cryptography.hazmat.primitives import serialization  # noqa: E402
from cryptography.hazmat.primitives.asymmetric import rsa  # noqa: E402
from implicitdict import ImplicitDict  # noqa: E402
from uas_standards.interuss.automated_testing.flight_planning.v1 import api  # noqa: E402

from live_helpers import LiveServer  # noqa: E402
from pg_helpers import PostgresCluster, pg_bin  # noqa: E402
from skyroute.serve import ServedMap  # noqa: E402
from skyroute.serve.app import create_app  # noqa: E402
from skyroute.serve.auth import SCOPE_DIRECT_AUTOMATED_TEST, SCOPE_PLAN, TokenVerifier  # noqa: E402
from skyroute.store import open_store, parse_volumes, volumes_meet  # noqa: E402

FP = "/flight_planning/v1"


@pytest.fixture(scope="module")
def served() -> ServedMap:
    city = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=DEFAULT_MAP_RADIUS_M)
    return ServedMap("helsinki", city, skyroute.decompose(city.field, min_cell_m=8.0))


@pytest.fixture(scope="module")
def signing_key() -> rsa.RSAPrivateKey:
    return rsa.generate_private_key(public_exponent=65537, key_size=2048)


def token(key: rsa.RSAPrivateKey, *scopes: str, exp_s: float = 600, sub: str = "uss_qualifier") -> str:
    claims = {"sub": sub, "scope": " ".join(scopes), "exp": int(time.time() + exp_s), "iss": "dummy-oauth"}
    return jwt.encode(claims, key, algorithm="RS256")


@pytest.fixture(scope="module")
def postgres() -> Iterator[PostgresCluster]:
    with PostgresCluster(pg_bin()) as pg:
        yield pg


@pytest.fixture(scope="module", params=["sqlite", "postgresql"])
def replicas(
    request: pytest.FixtureRequest, served: ServedMap, signing_key: rsa.RSAPrivateKey, tmp_path_factory: Any
) -> Iterator[list[str]]:
    """The URLs of two service replicas on one store."""
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path_factory.mktemp('uss') / 'airspace.db'}"
    else:
        url = request.getfixturevalue("postgres").dsn
    pem = signing_key.public_key().public_bytes(
        serialization.Encoding.PEM, serialization.PublicFormat.SubjectPublicKeyInfo
    )
    servers = [
        LiveServer(create_app([served], store=open_store(url), auth=TokenVerifier(pem.decode()), page=False))
        for _ in range(2)
    ]
    for s in servers:
        s.__enter__()
    yield [s.url for s in servers]
    for s in servers:
        s.__exit__(None, None, None)


def call(method: str, url: str, body: Any = None, *, bearer: str | None = None) -> tuple[int, Any]:
    headers = {"Content-Type": "application/json"}
    if bearer:
        headers["Authorization"] = f"Bearer {bearer}"
    data = None if body is None else (body if isinstance(body, bytes) else json.dumps(body).encode())
    req = urllib.request.Request(url, data=data, headers=headers, method=method)
    try:
        with urllib.request.urlopen(req, timeout=60) as resp:
            return resp.status, json.loads(resp.read() or b"null")
    except urllib.error.HTTPError as err:
        return err.code, json.loads(err.read() or b"null")


def rfc3339(offset_s: float) -> str:
    return (dt.datetime.now(dt.UTC) + dt.timedelta(seconds=offset_s)).isoformat().replace("+00:00", "Z")


def volume(
    lon: float, lat: float, *, w: float = 0.001, alt=(50.0, 120.0), t=(60.0, 1800.0), vertices: int = 4
) -> dict:
    corners = [(lon, lat), (lon + w, lat), (lon + w, lat + w), (lon, lat + w)][:vertices]
    return {
        "volume": {
            "outline_polygon": {"vertices": [{"lng": x, "lat": y} for x, y in corners]},
            "altitude_lower": {"value": alt[0], "reference": "W84", "units": "M"},
            "altitude_upper": {"value": alt[1], "reference": "W84", "units": "M"},
        },
        "time_start": {"value": rfc3339(t[0]), "format": "RFC3339"},
        "time_end": {"value": rfc3339(t[1]), "format": "RFC3339"},
    }


def upsert_body(area: list[dict], *, priority: int = 0, style: str = "IfAllowed") -> dict:
    body = {
        "flight_plan": {
            "basic_information": {"usage_state": "Planned", "uas_state": "Nominal", "area": area},
            "astm_f3548_21": {"priority": priority},
        },
        "execution_style": style,
        "request_id": str(uuid.uuid4()),
    }
    ImplicitDict.parse(body, api.UpsertFlightPlanRequest)  # the test's own requests are valid models
    return body


class Client:
    def __init__(self, urls: list[str], key: rsa.RSAPrivateKey) -> None:
        self.urls, self.bearer = urls, token(key, SCOPE_PLAN)

    def put(self, replica: int, plan_id: str, body: dict) -> tuple[int, Any]:
        return call("PUT", f"{self.urls[replica]}{FP}/flight_plans/{plan_id}", body, bearer=self.bearer)

    def delete(self, replica: int, plan_id: str) -> tuple[int, Any]:
        return call("DELETE", f"{self.urls[replica]}{FP}/flight_plans/{plan_id}", bearer=self.bearer)


def fresh(prefix: str) -> str:
    return f"{prefix}-{uuid.uuid4().hex[:8]}"


def spot(k: int) -> tuple[float, float]:
    """A separate patch of sky for each test (so module-scoped servers never mix scenarios)."""
    return 24.90 + 0.01 * (k % 10), 60.15 + 0.01 * (k // 10)


def check(step: str, status: int, body: Any, result: str, plan_status: str) -> None:
    assert status == 200, f"{step}: HTTP {status} {body}"
    ImplicitDict.parse(body, api.UpsertFlightPlanResponse)
    assert (body["planning_result"], body["flight_plan_status"]) == (result, plan_status), f"{step}: {body}"


def test_status_and_scopes(replicas: list[str], signing_key: rsa.RSAPrivateKey) -> None:
    url = replicas[0] + FP
    status, body = call("GET", url + "/status")
    assert status == 401 and body["code"] == "unauthorized", "no token: 401"
    status, _ = call("GET", url + "/status", bearer="not.a.jwt")
    assert status == 401, "malformed token: 401"
    status, _ = call("GET", url + "/status", bearer=token(signing_key, SCOPE_PLAN, exp_s=-60))
    assert status == 401, "expired token: 401"
    other = rsa.generate_private_key(public_exponent=65537, key_size=2048)
    status, _ = call("GET", url + "/status", bearer=token(other, SCOPE_PLAN))
    assert status == 401, "token signed by another key: 401"
    status, body = call("GET", url + "/status", bearer=token(signing_key, "some.other.scope"))
    assert status == 403 and body["code"] == "forbidden", "wrong scope: 403"
    status, body = call("GET", url + "/status", bearer=token(signing_key, SCOPE_PLAN))
    assert status == 200 and ImplicitDict.parse(body, api.StatusResponse).status == "Ready"
    clear = {"request_id": "r1", "extent": volume(*spot(99))}
    status, _ = call("POST", url + "/clear_area_requests", clear, bearer=token(signing_key, SCOPE_PLAN))
    assert status == 403, "clear_area_requests needs direct_automated_test"
    status, body = call(
        "POST", url + "/clear_area_requests", clear, bearer=token(signing_key, SCOPE_DIRECT_AUTOMATED_TEST)
    )
    assert status == 200 and ImplicitDict.parse(body, api.ClearAreaResponse).outcome.success


def test_nominal_conflict_priority_and_delete_across_replicas(
    replicas: list[str], signing_key: rsa.RSAPrivateKey
) -> None:
    c = Client(replicas, signing_key)
    lon, lat = spot(1)
    a, b, hi, above = fresh("a"), fresh("b"), fresh("hi"), fresh("above")
    check("nominal planning", *c.put(0, a, upsert_body([volume(lon, lat)])), "Completed", "Planned")
    status, body = c.put(1, b, upsert_body([volume(lon + 0.0005, lat + 0.0005, t=(600, 2400))]))
    check("equal priority conflict rejected (other replica)", status, body, "Rejected", "NotPlanned")
    assert a in body["notes"], body
    status, body = c.put(1, above, upsert_body([volume(lon, lat, alt=(121, 200))]))
    check("not meeting in altitude accepted", status, body, "Completed", "Planned")
    later = upsert_body([volume(lon, lat, t=(1900, 2500))])
    check("not meeting in time accepted", *c.put(0, fresh("later"), later), "Completed", "Planned")
    check(
        "higher priority accepted over lower",
        *c.put(1, hi, upsert_body([volume(lon, lat)], priority=10)),
        "Completed",
        "Planned",
    )
    status, body = c.put(0, fresh("eq-hi"), upsert_body([volume(lon, lat)], priority=10))
    check("equal (high) priority conflict rejected", status, body, "Rejected", "NotPlanned")
    status, body = c.delete(1, hi)
    assert status == 200 and body["flight_plan_status"] == "Closed", body
    assert c.delete(0, hi)[0] == 404, "a closed plan is gone on every replica"
    status, body = c.delete(1, a)
    assert status == 200 and body["planning_result"] == "Completed", body
    freed = upsert_body([volume(lon + 0.0005, lat + 0.0005, t=(600, 1800))])
    check("delete frees the airspace", *c.put(0, b, freed), "Completed", "Planned")
    hypothetical = upsert_body([volume(lon, lat)], style="Hypothetical")
    status, body = c.put(1, fresh("hyp"), hypothetical)
    check("a hypothetical conflicting plan is rejected", status, body, "Rejected", "NotPlanned")
    moved = upsert_body([volume(lon + 0.0005, lat + 0.0005, t=(600, 1850))])  # "later" starts at 1900
    check("an update never conflicts with its own plan", *c.put(1, b, moved), "Completed", "Planned")


@pytest.mark.parametrize(
    ("case", "area", "field"),
    [
        ("time_end before time_start", [volume(24.5, 60.5, t=(900, 300))], "time_end"),
        ("fewer than 3 vertices", [volume(24.5, 60.5, vertices=2)], "outline_polygon"),
        ("lower above upper altitude", [volume(24.5, 60.5, alt=(200, 100))], "altitude_lower"),
        ("ended in the past", [volume(24.5, 60.5, t=(-3600, -60))], "in the past"),
        ("no area", [], "area"),
    ],
)
def test_invalid_plans_are_rejected_never_5xx(
    replicas: list[str], signing_key: rsa.RSAPrivateKey, case: str, area: list[dict], field: str
) -> None:
    c = Client(replicas, signing_key)
    pid = fresh("bad")
    status, body = c.put(0, pid, upsert_body(area))
    check(f"invalid plan ({case}) rejected", status, body, "Rejected", "NotPlanned")
    assert field in body["notes"], body
    assert c.delete(1, pid)[0] == 404, f"{case}: nothing stored"


def test_odd_plans_are_rejected_naming_the_field_never_5xx(
    replicas: list[str], signing_key: rsa.RSAPrivateKey
) -> None:
    c = Client(replicas, signing_key)
    lon, lat = spot(21)
    bowtie, sfc = volume(lon, lat), volume(lon, lat)
    bowtie["volume"]["outline_polygon"]["vertices"] = [
        {"lng": lon, "lat": lat}, {"lng": lon + 0.001, "lat": lat + 0.001},
        {"lng": lon + 0.001, "lat": lat}, {"lng": lon, "lat": lat + 0.001},
    ]  # fmt: skip
    sfc["volume"]["altitude_lower"]["reference"] = "SFC"
    cases = {
        "priority beyond a 32-bit integer": (upsert_body([volume(lon, lat)], priority=2**40), "priority"),
        "self-intersecting outline": (upsert_body([bowtie]), "outline_polygon"),
        "altitude not W84": (upsert_body([sfc]), "reference"),
    }
    for case, (body, field) in cases.items():
        pid = fresh("odd")
        status, answer = c.put(0, pid, body)
        check(f"{case} rejected", status, answer, "Rejected", "NotPlanned")
        assert field in answer["notes"], (case, answer)
        assert c.delete(1, pid)[0] == 404, f"{case}: nothing stored"


def test_malformed_requests_are_400(replicas: list[str], signing_key: rsa.RSAPrivateKey) -> None:
    c = Client(replicas, signing_key)
    url = f"{replicas[0]}{FP}/flight_plans/{fresh('m')}"
    assert call("PUT", url, b"{not json", bearer=c.bearer)[0] == 400
    status, body = call("PUT", url, {"flight_plan": {}}, bearer=c.bearer)
    assert status == 400 and "UpsertFlightPlanRequest" in body["detail"], body
    status, _ = call("GET", f"{replicas[0]}{FP}/user_notifications", bearer=c.bearer)
    assert status == 400, "user_notifications needs after and before"
    q = f"?after={rfc3339(-60)}&before={rfc3339(60)}".replace("+", "%2B")
    status, body = call("GET", f"{replicas[1]}{FP}/user_notifications{q}", bearer=c.bearer)
    assert (
        status == 200
        and ImplicitDict.parse(body, api.QueryUserNotificationsResponse).user_notifications == []
    )


def test_racing_clients_on_two_replicas_book_each_cell_once(
    replicas: list[str], signing_key: rsa.RSAPrivateKey
) -> None:
    c = Client(replicas, signing_key)
    cells, clients = 4, 6
    outcome: dict[tuple[int, int], tuple[int, Any]] = {}
    bodies = {}
    for g in range(cells):
        lon, lat = spot(10 + g)
        for k in range(clients):
            bodies[g, k] = upsert_body([volume(lon + 0.0001 * k, lat, t=(60 + 10 * k, 1800))])

    def client(g: int, k: int) -> None:
        outcome[g, k] = c.put(k % 2, f"race-{g}-{k}-{uuid.uuid4().hex[:6]}", bodies[g, k])

    threads = [threading.Thread(target=client, args=key) for key in bodies]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(status == 200 for status, _ in outcome.values()), outcome
    for g in range(cells):
        won = [k for k in range(clients) if outcome[g, k][1]["planning_result"] == "Completed"]
        assert len(won) == 1, f"cell {g}: exactly one of {clients} racing plans accepted, got {won}"
    accepted = [bodies[key] for key, (_, b) in outcome.items() if b["planning_result"] == "Completed"]
    vols = [parse_volumes(b["flight_plan"]["basic_information"]["area"], "area", []) for b in accepted]
    for i, u in enumerate(vols):
        for v in vols[i + 1 :]:
            assert not any(volumes_meet(x, y) for x in u for y in v), "double booking"


def test_cli_keeps_uss_interfaces_on_loopback_without_a_key(tmp_path: Path) -> None:
    import argparse

    from skyroute.cli.serve import uss_parts

    store, auth = uss_parts(argparse.Namespace(host="0.0.0.0", store=None, auth_public_key=None))
    assert store is None and auth is None
    args = argparse.Namespace(host="127.0.0.1", store=f"sqlite:///{tmp_path / 'a.db'}", auth_public_key=None)
    store, auth = uss_parts(args)
    assert store is not None and auth is None and (tmp_path / "a.db").exists()
    store.close()


def test_postgres_restart_is_503_then_resumes_with_nothing_lost(
    served: ServedMap, signing_key: rsa.RSAPrivateKey
) -> None:
    pem = signing_key.public_key().public_bytes(
        serialization.Encoding.PEM, serialization.PublicFormat.SubjectPublicKeyInfo
    )
    with PostgresCluster(pg_bin()) as pg:
        app = create_app([served], store=open_store(pg.dsn), auth=TokenVerifier(pem.decode()), page=False)
        with LiveServer(app) as srv:
            c = Client([srv.url], signing_key)
            lon, lat = spot(30)
            first = fresh("before")
            check(
                "accepted before the restart",
                *c.put(0, first, upsert_body([volume(lon, lat)])),
                "Completed",
                "Planned",
            )
            pg.stop()
            req = urllib.request.Request(
                f"{srv.url}{FP}/flight_plans/{fresh('down')}",
                method="PUT",
                data=json.dumps(upsert_body([volume(lon + 0.01, lat)])).encode(),
                headers={"Content-Type": "application/json", "Authorization": f"Bearer {c.bearer}"},
            )
            with pytest.raises(urllib.error.HTTPError) as err:
                urllib.request.urlopen(req, timeout=60)
            body = json.loads(err.value.read())
            assert err.value.code == 503 and body["code"] == "store-unavailable", body
            assert err.value.headers["Retry-After"] == "1" and "Traceback" not in json.dumps(body)
            pg.start()
            status, again = c.put(0, fresh("after"), upsert_body([volume(lon, lat)]))
            check("the plan accepted before is still there", status, again, "Rejected", "NotPlanned")
            assert first in again["notes"], again
            status, resumed = c.put(0, fresh("after"), upsert_body([volume(lon + 0.01, lat)]))
            check("resumes without a restart of the service", status, resumed, "Completed", "Planned")
