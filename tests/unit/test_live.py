"""LiveAirspace: add / remove / set_time / authorisations, planning and check_route."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely

import skyroute
from skyroute import InvalidInputError
from skyroute.airspace import LiveAirspace, read_zones
from skyroute.route.metrics import route_collides

DATA = Path(__file__).resolve().parents[1] / "data" / "zones"


@pytest.fixture(scope="module")
def city():
    # unknown heights assumed 12 m: the scene the route-diversion checks below were written for
    return skyroute.load_city(
        skyroute.default_map_path(), altitude_m=20.0, radius_m=450.0, unknown_height="default"
    )


def circle(ident, lonlat, radius_m, **props):
    return read_zones(
        {
            "type": "FeatureCollection",
            "features": [
                {
                    "type": "Feature",
                    "properties": {"id": ident, "radius_m": radius_m, **props},
                    "geometry": {"type": "Point", "coordinates": list(lonlat)},
                }
            ],
        }
    )[0]


def test_add_plan_check_remove(city):
    live = LiveAirspace(city, min_cell_m=3.0, at="2026-12-20T10:00Z")
    start, goal = (-300.0, -20.0), (300.0, -20.0)
    before = live.plan(start, goal)
    assert live.check_route(before).clear
    # a fire right on the planned route
    mid = before.waypoints[len(before.waypoints) // 2]
    fire = circle("fire", city.to_lonlat(mid), 60.0)
    assert live.add(fire) == "fire"
    assert live.active == ("fire",) and live.last_update.mode == "patch"
    alert = live.check_route(before)
    assert not alert.clear and alert.zones == ("fire",)
    v = alert.violations[0]
    assert v.length_m > 100.0 and v.blocking
    assert np.hypot(*(np.asarray(v.entry_m) - mid)) <= 60.0 * 1.01 + 1e-6  # the entry point is on the circle
    after = live.plan(start, goal)
    assert live.check_route(after).clear
    assert not route_collides(after.waypoints, live.field)
    assert after.length_m > before.length_m  # diverted around the fire
    assert "fire" in alert.summary() and "VIOLATES" in alert.summary()
    live.remove("fire")
    assert live.active == () and live.check_route(before).clear
    again = live.plan(start, goal)
    assert np.allclose(again.waypoints, before.waypoints)  # same state, same route


def test_time_and_authorisations(city):
    zones = read_zones(DATA / "ed269_helsinki.json")
    live = LiveAirspace(city, zones=zones, min_cell_m=4.0, at="2026-12-21T10:00Z")  # a Monday
    assert set(live.active) == {"HEL001", "HEL002", "HEL003"}
    assert live.set_time("2026-12-20T10:00Z") == ("HEL002",)  # Sunday: the helipad zone is off
    assert "HEL002" not in live.active
    assert live.set_time("2026-12-21T10:00Z") == ("HEL002",)
    assert live.set_authorisations({"HEL002"}) == ("HEL002",)
    assert "HEL002" not in live.active
    assert live.set_authorisations(()) == ("HEL002",)
    assert live.set_time("2026-12-21T10:30Z") == ()
    assert live.last_update.mode == "none"
    dec, adj = live.rebuild()
    assert np.array_equal(dec.zones, live.decomposition.zones)
    assert np.array_equal(adj.indices, live.adjacency.indices)


def test_conditional_zone_is_an_advisory(city):
    live = LiveAirspace(city, min_cell_m=4.0, at="2026-12-20T10:00Z")
    park = read_zones(
        {
            "type": "FeatureCollection",
            "features": [
                {
                    "type": "Feature",
                    "properties": {"id": "park", "restriction": "CONDITIONAL"},
                    "geometry": {
                        "type": "Polygon",
                        "coordinates": [
                            [[24.940, 60.170], [24.948, 60.170], [24.948, 60.173], [24.940, 60.170]]
                        ],
                    },
                }
            ],
        }
    )[0]
    live.add(park)
    shape = live.zone_shape("park")
    c = shape.centroid
    line = [(c.x - 400.0, c.y), (c.x + 400.0, c.y)]
    check = live.check_route(line)
    assert check.clear and check.advisories[0].zone == "park" and not check.advisories[0].blocking


def test_bad_updates(city):
    live = LiveAirspace(city, min_cell_m=4.0, at="2026-12-20T10:00Z")
    z = circle("a", city.center, 30.0)
    live.add(z)
    with pytest.raises(InvalidInputError, match="already"):
        live.add(circle("a", city.center, 10.0))
    with pytest.raises(InvalidInputError, match="no zone 'b'"):
        live.remove("b")
    amsl = read_zones(
        {
            "UASZoneList": [
                {
                    "identifier": "HIGH",
                    "restriction": "PROHIBITED",
                    "geometry": [
                        {
                            "uomDimensions": "M",
                            "lowerLimit": 400,
                            "lowerVerticalReference": "AMSL",
                            "upperLimit": 600,
                            "upperVerticalReference": "AMSL",
                            "horizontalProjection": {
                                "type": "Circle",
                                "center": list(city.center),
                                "radius": 50,
                            },
                        }
                    ],
                }
            ]
        }
    )[0]
    with pytest.raises(InvalidInputError, match="ground_amsl_m"):
        live.add(amsl)
    assert [x.identifier for x in live.zones] == ["a"]  # the refused zone is not kept
    with pytest.raises(InvalidInputError, match="ISO 8601"):
        live.set_time("tomorrow")
    with pytest.raises(InvalidInputError, match="waypoints"):
        live.check_route([[0.0, np.nan]])


def test_amsl_zone_with_ground_elevation(city):
    zones = read_zones(DATA / "ed269_features_bom.json")  # one volume 0-120 m AGL, one 400-600 m AMSL
    with pytest.raises(InvalidInputError, match="ground_amsl_m"):
        LiveAirspace(city, zones=zones, min_cell_m=4.0, at="2026-12-20T10:00Z")
    live = LiveAirspace(city, zones=zones, min_cell_m=4.0, at="2026-12-20T10:00Z", ground_amsl_m=10.0)
    assert live.active == ("BOM01",)
    # only the volume that meets the 20 m flight band counts (the AMSL one is 390-590 m AGL)
    assert live.zone_shape("BOM01").area < 3.2 * 60.0**2 * 1.1
    assert shapely.get_num_geometries(live.zone_shape("BOM01")) == 1


def test_rgeojson_maps_are_refused(tmp_path):
    field = skyroute.synthetic_city(n_buildings=3, size_m=100)
    path = tmp_path / "m.rgeojson"
    skyroute.write_rgeojson(field, path)
    city = skyroute.load_city(path, altitude_m=10.0)
    with pytest.raises(InvalidInputError, match="geographic reference"):
        LiveAirspace(city, min_cell_m=2.0)
