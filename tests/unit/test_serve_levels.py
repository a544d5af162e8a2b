"""The service's 3D routes over flight levels (issue 24), through the served map."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("fastapi")

from level_helpers import box_city
from skyroute import decompose
from skyroute._errors import InvalidInputError
from skyroute.map.projection import LocalProjection
from skyroute.serve.catalog import ServedMap
from skyroute.serve.levels import plan_levels

PROJ = LocalProjection.from_center(24.94, 60.17)


def _served() -> ServedMap:
    city = box_city([(90, 0, 110, 200)], [40.0], projection=PROJ, clearance_m=1.0)
    return ServedMap("wall", city, decompose(city.field, min_cell_m=4.0))


def test_a_levels_request_climbs_over_the_wall_and_is_verified() -> None:
    m = _served()
    a, b = (tuple(float(v) for v in PROJ.to_lonlat(np.array(p))) for p in ((20.0, 100.0), (180.0, 100.0)))
    route = plan_levels(m, [a, b], levels=[30, 60])
    feat = route.feature()
    assert feat["properties"]["levels_m"] == [60.0] and feat["properties"]["verified"] is True
    assert feat["properties"]["altitudes_m"][0] == 0.0 and max(feat["properties"]["altitudes_m"]) == 60.0
    assert "relativeToGround" in route.document("kml")
    again = plan_levels(m, [a, b], levels=[30, 45, 60])  # reuses the cached 30 m decomposition
    assert again.properties["search_cost"] <= route.properties["search_cost"] + 1e-9


@pytest.mark.parametrize(
    ("levels", "needle"), [([60, 30], "strictly increasing"), (list(range(10, 100, 10)), "at most 8")]
)
def test_bad_level_requests_are_refused(levels, needle) -> None:  # type: ignore[no-untyped-def]
    m = _served()
    a, b = (tuple(float(v) for v in PROJ.to_lonlat(np.array(p))) for p in ((20.0, 100.0), (180.0, 100.0)))
    with pytest.raises(InvalidInputError, match=needle):
        plan_levels(m, [a, b], levels=levels)


def test_the_routes_endpoint_takes_levels() -> None:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from fastapi.testclient import TestClient

    from skyroute.serve.app import create_app

    m = _served()
    a, b = ([float(v) for v in PROJ.to_lonlat(np.array(p))] for p in ((20.0, 100.0), (180.0, 100.0)))
    with TestClient(create_app([m])) as client:
        r = client.post("/v1/maps/wall/routes", json={"from": a, "to": b, "levels": [30, 60]})
        assert r.status_code == 200, r.text
        props = r.json()["properties"]
        assert props["levels_m"] == [60.0] and props["climb_m"] == 60.0
        r = client.post("/v1/maps/wall/routes?format=gpx", json={"from": a, "to": b, "levels": [30, 60]})
        assert r.status_code == 200 and "altitude_above_takeoff_m>60<" in r.text
        r = client.post("/v1/maps/wall/routes", json={"from": a, "to": b, "levels": [60, 30]})
        assert r.status_code == 422 and "strictly increasing" in r.text
        r = client.post("/v1/maps/wall/routes", json={"from": a, "to": b})  # without levels: the 2D plan,
        assert r.status_code == 409  # where the wall across the map leaves no way


def test_a_point_on_the_roof_is_named_by_its_field() -> None:
    from skyroute.serve.catalog import PointError

    m = _served()
    a, b = (tuple(float(v) for v in PROJ.to_lonlat(np.array(p))) for p in ((100.0, 100.0), (180.0, 100.0)))
    with pytest.raises(PointError) as info:
        plan_levels(m, [a, b], levels=[30, 60])
    assert (
        info.value.field == "from"
        and info.value.reason == "obstacle"
        and info.value.obstacle == "building b0"
    )
