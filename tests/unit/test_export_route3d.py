"""3D route exports: per-waypoint altitudes in each format's own reference."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import pytest

from skyroute._errors import InvalidInputError
from skyroute.export.route3d import (
    route3d_geojson,
    route3d_gpx,
    route3d_kml,
    route3d_plan,
    write_route_3d,
)
from skyroute.map.geozone import Ground

LONLAT = [(24.90, 60.10), (24.90, 60.10), (24.91, 60.10), (24.91, 60.10), (24.92, 60.10), (24.92, 60.10)]
ALT = [0.0, 30.0, 30.0, 60.0, 60.0, 0.0]


def test_geojson_z_is_above_the_ellipsoid_only_with_the_ground() -> None:
    doc = route3d_geojson(LONLAT, ALT, ground=Ground(wgs84_m=18.5), properties={"climb_m": 60.0})
    assert [c[2] for c in doc["geometry"]["coordinates"]] == [18.5 + a for a in ALT]
    assert doc["properties"]["ground_wgs84_m"] == 18.5 and doc["properties"]["climb_m"] == 60.0
    flat = route3d_geojson(LONLAT, ALT)
    assert all(len(c) == 2 for c in flat["geometry"]["coordinates"])
    assert flat["properties"]["altitudes_m"] == ALT


def test_plan_items_carry_their_own_altitude_above_home() -> None:
    plan = route3d_plan(LONLAT, ALT)
    items = plan["mission"]["items"]
    assert [i["command"] for i in items] == [22, 16, 16, 16, 16, 21]
    assert [i["params"][6] for i in items] == [30.0, 30.0, 30.0, 60.0, 60.0, 0.0]
    assert all(i["frame"] == 3 and i["AltitudeMode"] == 1 for i in items)
    assert [i["doJumpId"] for i in items] == list(range(1, 7))
    json.dumps(plan, allow_nan=True)


def test_kml_coordinates_are_relative_to_ground() -> None:
    root = ET.fromstring(route3d_kml(LONLAT, ALT))
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    assert root.find(".//k:altitudeMode", ns).text == "relativeToGround"  # type: ignore[union-attr]
    coords = root.find(".//k:coordinates", ns).text.split()  # type: ignore[union-attr]
    assert [float(c.split(",")[2]) for c in coords] == ALT


def test_gpx_ele_is_above_sea_level_with_the_ground() -> None:
    ns = {"g": "http://www.topografix.com/GPX/1/1", "s": "urn:skyroute:gpx-extensions:1"}
    root = ET.fromstring(route3d_gpx(LONLAT, ALT, ground=Ground(amsl_m=12.0)))
    assert [float(e.text) for e in root.findall(".//g:ele", ns)] == [12.0 + a for a in ALT]  # type: ignore[arg-type]
    assert [float(e.text) for e in root.findall(".//s:altitude_above_takeoff_m", ns)] == ALT  # type: ignore[arg-type]
    assert not ET.fromstring(route3d_gpx(LONLAT, ALT)).findall(".//g:ele", ns)


@pytest.mark.parametrize(
    ("alt", "needle"),
    [(ALT[:-1], "one altitude per waypoint"), ([0.0] * 6, "never leaves"), ([0, -1, 30, 30, 30, 0], ">= 0")],
)
def test_bad_altitudes_are_refused(alt, needle) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InvalidInputError, match=needle):
        route3d_geojson(LONLAT, alt)


def test_write_route_3d_picks_the_format_from_the_extension(tmp_path) -> None:  # type: ignore[no-untyped-def]
    for ext in ("geojson", "plan", "kml", "gpx"):
        out = tmp_path / f"r.{ext}"
        write_route_3d(out, LONLAT, ALT)
        assert out.stat().st_size > 100
    with pytest.raises(InvalidInputError, match="export format"):
        write_route_3d(tmp_path / "r.shp", LONLAT, ALT)
