"""The service guard names every request in the metrics by its route template, whichever router holds it."""

from __future__ import annotations

import warnings

import pytest

import skyroute
from skyroute import DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M, default_map_path, load_city
from skyroute.serve import ServedMap

pytest.importorskip("fastapi", reason="needs the serve extra (fastapi)")
with warnings.catch_warnings():  # starlette's test client warns about its httpx dependency on import
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

from skyroute.serve.app import create_app


@pytest.fixture(scope="module")
def served() -> ServedMap:
    city = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=DEFAULT_MAP_RADIUS_M)
    return ServedMap("helsinki", city, skyroute.decompose(city.field, min_cell_m=16.0))


def _counts(text: str) -> dict[tuple[str, str, str], int]:
    out = {}
    for line in text.splitlines():
        if line.startswith("skyroute_http_requests_total{"):
            labels, value = line[len("skyroute_http_requests_total{") :].rsplit("} ", 1)
            parts = dict(p.split("=", 1) for p in labels.split('",'))
            key = tuple(parts[k].strip('"') for k in ("method", "route", "status"))
            out[key] = int(value)  # type: ignore[index]
    return out


def test_requests_are_counted_by_route_template(served: ServedMap) -> None:
    with TestClient(create_app([served])) as c:
        for path in (
            "/healthz",
            "/v1/maps",
            "/v1/maps/helsinki/zones",
            "/v1/maps/nowhere/cells",
            "/",
            "/no/such/path",
        ):
            c.get(path)
        c.post("/v1/maps/helsinki/routes", json={})
        c.delete("/v1/maps/helsinki/zones/a/b")
        c.post("/healthz")
        counts = _counts(c.get("/metrics").text)
    expected = {
        ("GET", "/healthz", "200"),
        ("GET", "/v1/maps", "200"),
        ("GET", "/v1/maps/{map_id}/zones", "200"),
        ("GET", "/v1/maps/{map_id}/cells", "404"),
        ("GET", "/", "200"),
        ("GET", "unmatched", "404"),
        ("POST", "/v1/maps/{map_id}/routes", "422"),
        ("DELETE", "/v1/maps/{map_id}/zones/{zone_id:path}", "404"),
        ("POST", "unmatched", "405"),  # a path without that method is no route's request
    }
    assert set(counts) == expected, counts
    assert all(n == 1 for n in counts.values())
