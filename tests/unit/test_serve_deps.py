"""The service's injected dependencies: settings, the API key check, the planning pool, overrides."""

from __future__ import annotations

import threading
import warnings

import numpy as np
import pytest

import skyroute
from skyroute import DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M, default_map_path, load_city
from skyroute.serve import ServedMap, ServiceLimits

pytest.importorskip("fastapi", reason="needs the serve extra (fastapi)")
with warnings.catch_warnings():  # starlette's test client warns about its httpx dependency on import
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

from skyroute.serve.app import create_app
from skyroute.serve.deps import (
    API_KEY_HEADER,
    PlanningPool,
    Service,
    ServiceSettings,
    api_key_problem,
    get_limits,
    served_map,
)
from skyroute.serve.problem import ServiceProblem


@pytest.fixture(scope="module")
def served() -> ServedMap:
    city = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=DEFAULT_MAP_RADIUS_M)
    return ServedMap("helsinki", city, skyroute.decompose(city.field, min_cell_m=16.0))


def test_settings_validate_like_create_app() -> None:
    with pytest.raises(skyroute.InvalidInputError, match="limits must be a ServiceLimits, got dict"):
        ServiceSettings({})  # type: ignore[arg-type]
    with pytest.raises(skyroute.InvalidInputError, match="api_key must be a string of at least 8"):
        ServiceSettings(ServiceLimits(), api_key="short")
    s = ServiceSettings.from_options(None, api_key=None, cors_origins=["https://a.org"], page=False)
    assert s.limits == ServiceLimits()
    assert s.cors_origins == ("https://a.org",)
    assert s.page is False and s.api_key is None


def test_api_key_problem() -> None:
    key = "k3y-for-tests"
    assert api_key_problem({API_KEY_HEADER.lower().encode(): key.encode()}, key) is None
    missing = api_key_problem({}, key)
    wrong = api_key_problem({b"x-api-key": b"k3y-for-test"}, key)
    for problem, what in ((missing, "missing"), (wrong, "wrong")):
        assert isinstance(problem, ServiceProblem)
        assert problem.status == 401 and problem.code == "unauthorized"
        assert f"header is {what}" in problem.detail
        assert problem.headers["WWW-Authenticate"] == f'ApiKey header="{API_KEY_HEADER}"'


def test_planning_pool_runs_off_the_event_loop() -> None:
    import asyncio

    pool = PlanningPool(1)
    try:
        name = asyncio.run(pool.run(lambda: threading.current_thread().name))
    finally:
        pool.shutdown()
    assert name.startswith("skyroute-plan")
    assert name != threading.current_thread().name


def test_served_map_lookup(served: ServedMap) -> None:
    from skyroute.serve.catalog import MapCatalog

    catalog = MapCatalog([served])
    assert served_map(catalog, "helsinki") is served
    with pytest.raises(ServiceProblem) as err:
        served_map(catalog, "nowhere")
    assert err.value.status == 404 and err.value.code == "unknown-map"
    assert "'nowhere'" in err.value.detail and "helsinki" in err.value.detail


def test_app_holds_one_service_and_overrides_reach_the_routers(served: ServedMap) -> None:
    app = create_app([served], limits=ServiceLimits(max_via=3))
    service = app.state.service
    assert isinstance(service, Service)
    assert service.settings.limits.max_via == 3 and len(service.catalog) == 1
    assert app.state.catalog is service.catalog and app.state.metrics is service.metrics
    lon, lat = (float(v) for v in served.geo.to_lonlat(np.array([0.0, 0.0])))
    body = {"from": [lon, lat], "to": [lon, lat], "via": [[lon, lat]] * 2}
    app.dependency_overrides[get_limits] = lambda: ServiceLimits(max_via=1)
    with TestClient(app) as c:
        r = c.post("/v1/maps/helsinki/routes", json=body)
        assert r.status_code == 422, r.text
        assert r.json()["errors"] == [{"field": "via", "message": "at most 1 points, got 2"}]


def test_input_errors_come_before_an_unknown_map(served: ServedMap) -> None:
    with TestClient(create_app([served], page=False)) as c:
        bad = c.post("/v1/maps/nowhere/routes", json={"from": "here"})
        assert bad.status_code == 422 and bad.json()["code"] == "invalid-input"
        fmt = c.get("/v1/maps/nowhere/cells", params={"format": "svg"})
        assert fmt.status_code == 422 and fmt.json()["code"] == "invalid-input"
        lon, lat = (float(v) for v in served.geo.to_lonlat(np.array([0.0, 0.0])))
        unknown = c.post("/v1/maps/nowhere/routes", json={"from": [lon, lat], "to": [lon, lat]})
        assert unknown.status_code == 404 and unknown.json()["code"] == "unknown-map"
