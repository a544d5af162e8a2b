"""Tests of skyroute.export: every format parsed back, validation, atomicity."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skyroute._errors import InvalidInputError
from skyroute.airspace import Ground
from skyroute.export import (
    route_geojson,
    route_gpx,
    route_kml,
    route_plan,
    routes_geojson,
    routes_gpx,
    routes_kml,
    write_route,
    write_routes,
)
from skyroute.export import writer as route_export
from skyroute.export.gpx import SKYROUTE_GPX_NS

KML = "{http://www.opengis.net/kml/2.2}"
GPX = "{http://www.topografix.com/GPX/1/1}"

# Singapore: lon 103.85 vs lat 1.29, so a lon/lat swap is always detectable.
WAYPOINTS = [(103.85, 1.29), (103.8512, 1.2907), (103.8531, 1.2921), (103.8547, 1.2933)]
ALT = 60.0
PROPS = {
    "length_m": 812.25,
    "peak_risk": np.float32(0.125),
    "cumulative_risk": np.float64(3.5),
    "altitude_m": 60.0,
    "bound": "zone",
    "min_cell_m": np.int64(5),
    "planner_version": "0.1.0",
}
EXPECTED_PROPS = {
    "length_m": 812.25,
    "peak_risk": 0.125,
    "cumulative_risk": 3.5,
    "altitude_m": 60.0,
    "bound": "zone",
    "min_cell_m": 5,
    "planner_version": "0.1.0",
}


def _kml_coordinates(placemark: ET.Element) -> list[tuple[float, float, float]]:
    text = placemark.findtext(f"{KML}LineString/{KML}coordinates")
    assert text is not None
    return [
        (float(lon), float(lat), float(alt)) for lon, lat, alt in (tup.split(",") for tup in text.split())
    ]


# --------------------------------------------------------------------------- GeoJSON


def test_geojson_feature_lon_lat_order_altitude_and_properties() -> None:
    doc = route_geojson(WAYPOINTS, altitude_m=ALT, properties=PROPS, name="SG demo")
    doc = json.loads(json.dumps(doc, allow_nan=False))  # JSON-clean (numpy scalars converted)
    assert doc["type"] == "Feature"
    assert "crs" not in doc
    geometry = doc["geometry"]
    assert geometry["type"] == "LineString"
    coords = geometry["coordinates"]
    assert len(coords) == len(WAYPOINTS)
    assert coords[0] == [103.85, 1.29]  # lon first; no z: RFC 7946 z is above the ellipsoid
    assert coords[-1] == list(WAYPOINTS[-1])
    assert [tuple(c) for c in coords] == WAYPOINTS
    assert doc["properties"] == {**EXPECTED_PROPS, "name": "SG demo"}  # altitude above take-off


def test_geojson_z_is_the_ellipsoidal_height_when_the_ground_is_known() -> None:
    doc = route_geojson(WAYPOINTS, altitude_m=ALT, ground=Ground(amsl_m=5.0, wgs84_m=21.5))
    assert [c[2] for c in doc["geometry"]["coordinates"]] == [21.5 + ALT] * len(WAYPOINTS)
    assert doc["properties"]["ground_wgs84_m"] == 21.5 and doc["properties"]["altitude_m"] == ALT
    # a height above sea level alone does not give RFC 7946's z
    doc = route_geojson(WAYPOINTS, altitude_m=ALT, ground=Ground(amsl_m=5.0))
    assert all(len(c) == 2 for c in doc["geometry"]["coordinates"])
    with pytest.raises(InvalidInputError, match=r"ground must be a skyroute\.airspace\.Ground"):
        route_geojson(WAYPOINTS, altitude_m=ALT, ground=12.0)  # type: ignore[arg-type]


def test_geojson_always_has_altitude_and_copies_properties() -> None:
    props: dict[str, Any] = {"length_m": 10.0, "nested": {"a": [np.float64(1.5), 2]}}
    before = json.dumps(props, default=str)
    doc = route_geojson(np.array(WAYPOINTS), altitude_m=45, properties=props)
    assert doc["properties"]["altitude_m"] == 45.0
    assert doc["properties"]["nested"] == {"a": [1.5, 2]}
    assert json.dumps(props, default=str) == before  # caller's mapping untouched
    assert "altitude_m" not in props


def test_geojson_does_not_alias_or_mutate_the_input_array() -> None:
    arr = np.array(WAYPOINTS)
    copy = arr.copy()
    route_geojson(arr, altitude_m=ALT)
    np.testing.assert_array_equal(arr, copy)
    assert arr.flags.writeable


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_geojson_rejects_non_finite_property(bad: float) -> None:
    with pytest.raises(InvalidInputError, match=r"properties\['peak_risk'\] must be a finite"):
        route_geojson(WAYPOINTS, altitude_m=ALT, properties={"peak_risk": bad})


def test_geojson_rejects_non_json_property_and_non_string_key() -> None:
    props: dict[Any, Any] = {"obj": object(), 3: "x"}
    with pytest.raises(InvalidInputError) as info:
        route_geojson(WAYPOINTS, altitude_m=ALT, properties=props)
    message = str(info.value)
    assert "properties['obj'] must be a JSON value" in message
    assert "keys must be strings, got 3" in message
    assert "2 problems" in message


def test_properties_altitude_must_agree_with_argument() -> None:
    with pytest.raises(InvalidInputError, match=r"properties\['altitude_m'\] is 80.0 but altitude_m"):
        route_geojson(WAYPOINTS, altitude_m=ALT, properties={"altitude_m": 80.0})


def test_properties_name_must_agree_with_argument() -> None:
    with pytest.raises(InvalidInputError, match=r"pass name='A'"):
        route_geojson(WAYPOINTS, altitude_m=ALT, properties={"name": "A"})
    doc = route_geojson(WAYPOINTS, altitude_m=ALT, properties={"name": "A"}, name="A")
    assert doc["properties"]["name"] == "A"


def test_routes_geojson_feature_collection_in_order() -> None:
    routes = [
        {"waypoints_lonlat": WAYPOINTS, "altitude_m": 60.0, "name": "first"},
        {"waypoints_lonlat": WAYPOINTS[::-1], "altitude_m": 90.0, "properties": {"k": 1}},
    ]
    fc = routes_geojson(routes)
    assert fc["type"] == "FeatureCollection"
    assert "crs" not in fc
    first, second = fc["features"]
    assert first["properties"] == {"name": "first", "altitude_m": 60.0}
    assert second["properties"] == {"k": 1, "name": "skyroute route 2", "altitude_m": 90.0}
    assert second["geometry"]["coordinates"][0] == list(WAYPOINTS[-1])
    fc = routes_geojson(routes, ground=Ground(wgs84_m=-3.0))
    assert [f["geometry"]["coordinates"][0][2] for f in fc["features"]] == [57.0, 87.0]


# --------------------------------------------------------------------------- QGC plan


def test_plan_document_structure() -> None:
    plan = json.loads(json.dumps(route_plan(WAYPOINTS, altitude_m=ALT), allow_nan=False))
    assert plan["fileType"] == "Plan"
    assert plan["version"] == 1
    assert plan["groundStation"] == "skyroute"
    assert plan["geoFence"] == {"circles": [], "polygons": [], "version": 2}
    assert plan["rallyPoints"] == {"points": [], "version": 2}
    mission = plan["mission"]
    assert mission["version"] == 2
    assert mission["firmwareType"] == 12
    assert mission["vehicleType"] == 2
    assert mission["cruiseSpeed"] == 15
    assert mission["hoverSpeed"] == 5
    assert mission["plannedHomePosition"] == [1.29, 103.85, 0]  # lat first


def test_plan_items_commands_frames_params() -> None:
    items = route_plan(WAYPOINTS, altitude_m=ALT)["mission"]["items"]
    k = len(WAYPOINTS)
    assert [it["command"] for it in items] == [22] + [16] * k + [21]
    assert [it["doJumpId"] for it in items] == list(range(1, k + 3))
    for it in items:
        assert it["type"] == "SimpleItem"
        assert it["autoContinue"] is True
        assert it["frame"] == 3
        assert it["AltitudeMode"] == 1
        assert it["AMSLAltAboveTerrain"] is None
        assert it["params"][3] is None  # yaw NaN -> null
        assert it["Altitude"] == it["params"][6]
    takeoff, waypoints, land = items[0], items[1:-1], items[-1]
    assert takeoff["params"] == [0, 0, 0, None, 1.29, 103.85, ALT]
    for it, (lon, lat) in zip(waypoints, WAYPOINTS, strict=True):
        assert it["params"] == [0, 0, 0, None, lat, lon, ALT]  # lat, lon order
    assert land["params"][4:] == [WAYPOINTS[-1][1], WAYPOINTS[-1][0], 0.0]


def test_plan_without_takeoff_or_land_numbers_waypoints_from_one() -> None:
    items = route_plan(WAYPOINTS, altitude_m=ALT, takeoff=False, land=False)["mission"]["items"]
    assert [it["command"] for it in items] == [16] * len(WAYPOINTS)
    assert [it["doJumpId"] for it in items] == [i + 1 for i in range(len(WAYPOINTS))]
    assert items[0]["params"][4:6] == [1.29, 103.85]
    assert items[-1]["params"][4:6] == [WAYPOINTS[-1][1], WAYPOINTS[-1][0]]


def test_plan_return_to_launch_and_ardupilot() -> None:
    plan = route_plan(WAYPOINTS, altitude_m=ALT, firmware="ardupilot", land=False, return_to_launch=True)
    assert plan["mission"]["firmwareType"] == 3
    last = plan["mission"]["items"][-1]
    assert last["command"] == 20
    assert last["frame"] == 2
    assert "Altitude" not in last


def test_plan_option_errors_collected() -> None:
    with pytest.raises(InvalidInputError) as info:
        route_plan(
            WAYPOINTS,
            altitude_m=ALT,
            firmware="apm",  # type: ignore[arg-type]
            takeoff=1,  # type: ignore[arg-type]
            return_to_launch=True,
            hover_speed_m_s=0,
        )
    message = str(info.value)
    assert "firmware must be one of 'px4', 'ardupilot', got 'apm'" in message
    assert "takeoff must be True or False, got 1" in message
    assert "land and return_to_launch cannot both be True" in message
    assert "hover_speed_m_s must be a finite number > 0, got 0" in message


def test_write_plan_file_parsed_back(tmp_path: Path) -> None:
    out = tmp_path / "mission.plan"
    write_route(out, WAYPOINTS, altitude_m=ALT, properties=PROPS, name="ignored by plan")
    text = out.read_text(encoding="utf-8")
    assert "NaN" not in text
    assert json.loads(text) == route_plan(WAYPOINTS, altitude_m=ALT)


def test_write_routes_plan_rejects_several_routes(tmp_path: Path) -> None:
    route = {"waypoints_lonlat": WAYPOINTS, "altitude_m": ALT}
    out = tmp_path / "two.plan"
    with pytest.raises(InvalidInputError, match="a QGroundControl plan holds one mission, got 2"):
        write_routes(out, [route, route])
    assert not out.exists()
    write_routes(out, [route])
    assert json.loads(out.read_text())["mission"]["items"][1]["params"][4:6] == [1.29, 103.85]


# --------------------------------------------------------------------------- KML


def test_kml_document_parsed_back() -> None:
    name = 'Marina & <Bay> "route"'
    text = route_kml(WAYPOINTS, altitude_m=ALT, properties=PROPS, name=name)
    assert text.startswith('<?xml version="1.0" encoding="UTF-8"?>')
    assert "&amp;" in text and "&lt;Bay&gt;" in text
    root = ET.fromstring(text)
    assert root.tag == f"{KML}kml"
    document = root.find(f"{KML}Document")
    assert document is not None
    assert document.findtext(f"{KML}name") == name
    placemarks = document.findall(f"{KML}Placemark")
    assert len(placemarks) == 1
    placemark = placemarks[0]
    assert placemark.findtext(f"{KML}name") == name
    mode = placemark.findtext(f"{KML}LineString/{KML}altitudeMode")
    assert mode == "relativeToGround"
    coords = _kml_coordinates(placemark)
    assert coords[0] == (103.85, 1.29, ALT)  # lon,lat,alt
    assert coords[-1] == (*WAYPOINTS[-1], ALT)
    assert [c[:2] for c in coords] == WAYPOINTS
    data = {
        d.get("name"): d.findtext(f"{KML}value") for d in placemark.findall(f"{KML}ExtendedData/{KML}Data")
    }
    assert data == {
        key: value if isinstance(value, str) else json.dumps(value) for key, value in EXPECTED_PROPS.items()
    }
    description = placemark.findtext(f"{KML}description")
    assert description is not None
    assert "length_m: 812.25" in description
    assert "altitude_m: 60.0" in description


def test_kml_rejects_characters_xml_cannot_hold() -> None:
    with pytest.raises(InvalidInputError, match="which XML cannot represent"):
        route_kml(WAYPOINTS, altitude_m=ALT, name="bad\x00name")
    # JSON can hold it: GeoJSON accepts the same name.
    assert route_geojson(WAYPOINTS, altitude_m=ALT, name="bad\x00name")


def test_routes_kml_one_placemark_per_route() -> None:
    routes = [
        {"waypoints_lonlat": WAYPOINTS, "altitude_m": 60.0, "name": "a"},
        {"waypoints_lonlat": WAYPOINTS[:2], "altitude_m": 75.5, "name": "b"},
    ]
    root = ET.fromstring(routes_kml(routes, name="two & more"))
    assert root.findtext(f"{KML}Document/{KML}name") == "two & more"
    placemarks = root.findall(f"{KML}Document/{KML}Placemark")
    assert [p.findtext(f"{KML}name") for p in placemarks] == ["a", "b"]
    assert _kml_coordinates(placemarks[1]) == [(*w, 75.5) for w in WAYPOINTS[:2]]


# --------------------------------------------------------------------------- GPX


def test_gpx_document_parsed_back() -> None:
    text = route_gpx(WAYPOINTS, altitude_m=ALT, properties=PROPS, name="A & B")
    root = ET.fromstring(text)
    assert root.tag == f"{GPX}gpx"
    assert root.get("version") == "1.1"
    assert root.get("creator") == "skyroute"
    routes = root.findall(f"{GPX}rte")
    assert len(routes) == 1
    rte = routes[0]
    assert rte.findtext(f"{GPX}name") == "A & B"
    desc = rte.findtext(f"{GPX}desc")
    assert desc is not None
    assert "peak_risk: 0.125" in desc
    points = rte.findall(f"{GPX}rtept")
    got = [(float(p.get("lon", "nan")), float(p.get("lat", "nan"))) for p in points]
    assert got == WAYPOINTS
    assert points[0].get("lat") == "1.29"
    assert points[0].get("lon") == "103.85"
    # <ele> is above mean sea level: unknown here, so absent; the relative altitude is an extension
    assert all(p.find(f"{GPX}ele") is None for p in points)
    assert rte.findtext(f"{GPX}extensions/{{{SKYROUTE_GPX_NS}}}altitude_above_takeoff_m") == f"{ALT:g}"
    assert list(rte).index(rte.find(f"{GPX}extensions")) < list(rte).index(points[0])  # rteType order


def test_gpx_ele_is_above_sea_level_when_the_ground_is_known() -> None:
    root = ET.fromstring(route_gpx(WAYPOINTS, altitude_m=ALT, ground=Ground(amsl_m=12.5, wgs84_m=30.0)))
    points = root.findall(f"{GPX}rte/{GPX}rtept")
    assert [float(p.findtext(f"{GPX}ele", "nan")) for p in points] == [12.5 + ALT] * len(WAYPOINTS)
    assert root.findtext(f"{GPX}rte/{GPX}extensions/{{{SKYROUTE_GPX_NS}}}ground_amsl_m") == "12.5"
    root = ET.fromstring(
        routes_gpx([{"waypoints_lonlat": WAYPOINTS, "altitude_m": 30.0}], ground=Ground(amsl_m=1.0))
    )
    assert {p.findtext(f"{GPX}ele") for p in root.iter(f"{GPX}rtept")} == {"31"}


def test_write_route_passes_the_ground_on(tmp_path: Path) -> None:
    out = tmp_path / "r.geojson"
    write_route(out, WAYPOINTS, altitude_m=ALT, ground=Ground(wgs84_m=10.0))
    assert json.loads(out.read_text())["geometry"]["coordinates"][0] == [103.85, 1.29, 10.0 + ALT]
    out = tmp_path / "r.gpx"
    write_routes(out, [{"waypoints_lonlat": WAYPOINTS, "altitude_m": ALT}], ground=Ground(amsl_m=2.0))
    assert f"<ele>{2.0 + ALT:g}</ele>" in out.read_text()


def test_gpx_writes_lon_180_as_minus_180_and_never_exponents() -> None:
    root = ET.fromstring(route_gpx([(180.0, 1e-7), (179.9, 1.0)], altitude_m=0.5))
    first = root.findall(f"{GPX}rte/{GPX}rtept")[0]
    assert first.get("lon") == "-180"
    assert first.get("lat") == "0.0000001"  # xsd:decimal has no exponent form


def test_routes_gpx_one_rte_per_route() -> None:
    routes = [
        {"waypoints_lonlat": WAYPOINTS, "altitude_m": 60.0},
        {"waypoints_lonlat": WAYPOINTS[:2], "altitude_m": 30.0},
    ]
    root = ET.fromstring(routes_gpx(routes))
    names = [r.findtext(f"{GPX}name") for r in root.findall(f"{GPX}rte")]
    assert names == ["skyroute route 1", "skyroute route 2"]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(-180, 180, allow_nan=False), st.floats(-90, 90, allow_nan=False)),
        min_size=2,
        max_size=6,
    ),
    st.floats(0.001, 10_000.0),
)
def test_every_format_round_trips_coordinates_exactly(
    waypoints: list[tuple[float, float]], altitude_m: float
) -> None:
    coords = route_geojson(waypoints, altitude_m=altitude_m)["geometry"]["coordinates"]
    assert [(c[0], c[1]) for c in coords] == [(lon + 0.0, lat + 0.0) for lon, lat in waypoints]
    items = route_plan(waypoints, altitude_m=altitude_m, takeoff=False, land=False)
    params = [it["params"] for it in items["mission"]["items"]]
    assert [(p[5], p[4]) for p in params] == [(float(lon), float(lat)) for lon, lat in waypoints]
    placemark = ET.fromstring(route_kml(waypoints, altitude_m=altitude_m)).find(
        f"{KML}Document/{KML}Placemark"
    )
    assert placemark is not None
    assert _kml_coordinates(placemark) == [(lon, lat, altitude_m) for lon, lat in waypoints]
    points = ET.fromstring(route_gpx(waypoints, altitude_m=altitude_m)).findall(f"{GPX}rte/{GPX}rtept")
    expected = [(-180.0 if lon == 180.0 else lon, lat) for lon, lat in waypoints]
    assert [(float(p.get("lon", "")), float(p.get("lat", ""))) for p in points] == expected


# --------------------------------------------------------------------------- validation


def test_bad_latitude_reports_index_and_value() -> None:
    bad = [*WAYPOINTS[:2], (103.86, 95.5), *WAYPOINTS[2:]]
    with pytest.raises(InvalidInputError, match=r"waypoints_lonlat\[2\] = \(103.86, 95.5\): lat 95.5"):
        route_geojson(bad, altitude_m=ALT)


def test_bad_longitude_reports_index_and_value() -> None:
    with pytest.raises(InvalidInputError, match=r"waypoints_lonlat\[1\].*lon -180.5 is outside"):
        route_gpx([(103.85, 1.29), (-180.5, 1.0)], altitude_m=ALT)


def test_swapped_lat_lon_gets_a_hint() -> None:
    swapped = [(lat, lon) for lon, lat in WAYPOINTS]
    with pytest.raises(InvalidInputError) as info:
        route_kml(swapped, altitude_m=ALT)
    message = str(info.value)
    assert f"{len(WAYPOINTS)} problems" in message  # every bad waypoint, raised once
    assert "waypoints_lonlat[0] = (1.29, 103.85)" in message
    assert "looks like (lat, lon) order" in message


def test_local_metres_get_a_hint() -> None:
    with pytest.raises(InvalidInputError, match="looks like local metres"):
        route_geojson([(350.0, 120.0), (900.0, 400.0)], altitude_m=ALT)


@pytest.mark.parametrize("waypoints", [[(103.85, 1.29)], np.empty((0, 2))])
def test_fewer_than_two_waypoints(waypoints: Any) -> None:
    with pytest.raises(InvalidInputError, match="needs at least 2 waypoints"):
        route_plan(waypoints, altitude_m=ALT)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_waypoint(bad: float) -> None:
    with pytest.raises(
        InvalidInputError, match=r"waypoints_lonlat\[1\] = \(.*\): lon and lat must be finite"
    ):
        route_geojson([(103.85, 1.29), (bad, 1.3)], altitude_m=ALT)


@pytest.mark.parametrize(
    ("waypoints", "fragment"),
    [
        ([(103.85, 1.29, 60.0), (103.86, 1.3, 60.0)], "give the altitude with altitude_m"),
        ([103.85, 1.29], "must have shape (K, 2)"),
        ([("103.85", "1.29"), ("103.86", "1.3")], "must hold real numbers"),
        ([(103.85, None), (103.86, 1.3)], "must hold real numbers"),
        ([(103.85, 1.29), (103.86,)], "waypoints_lonlat must"),
    ],
)
def test_malformed_waypoints(waypoints: Any, fragment: str) -> None:
    with pytest.raises(InvalidInputError, match="waypoints_lonlat") as info:
        route_geojson(waypoints, altitude_m=ALT)
    assert fragment in str(info.value)


@pytest.mark.parametrize("altitude", [0.0, -5.0, math.nan, math.inf, True, "60"])
def test_bad_altitude(altitude: Any) -> None:
    with pytest.raises(InvalidInputError, match=r"altitude_m must be a finite number > 0, got"):
        route_gpx(WAYPOINTS, altitude_m=altitude)


def test_unknown_extension_names_path_and_formats(tmp_path: Path) -> None:
    out = tmp_path / "route.shp"
    with pytest.raises(InvalidInputError) as info:
        write_route(out, WAYPOINTS, altitude_m=ALT)
    message = str(info.value)
    assert str(out) in message
    assert "'.shp'" in message
    for fmt in ("'geojson'", "'plan'", "'kml'", "'gpx'", ".geojson", ".json"):
        assert fmt in message
    assert not out.exists()


def test_unknown_format_argument(tmp_path: Path) -> None:
    with pytest.raises(InvalidInputError, match="format must be one of 'geojson', 'plan'"):
        write_route(tmp_path / "r.json", WAYPOINTS, altitude_m=ALT, format="shp")  # type: ignore[arg-type]


def test_routes_problems_are_prefixed_and_collected(tmp_path: Path) -> None:
    routes = [
        {"waypoints_lonlat": WAYPOINTS, "altitude_m": ALT, "props": {}},
        {"altitude_m": ALT},
        {"waypoints_lonlat": [(1.29, 103.85), (1.3, 103.86)], "altitude_m": -1},
    ]
    with pytest.raises(InvalidInputError) as info:
        write_routes(tmp_path / "r.geojson", routes)
    message = str(info.value)
    assert "routes[0]: unknown key(s) 'props'" in message
    assert "routes[1]: waypoints_lonlat is missing" in message
    assert "routes[2]: waypoints_lonlat[1] = (1.3, 103.86)" in message
    assert "routes[2]: altitude_m must be a finite number > 0, got -1" in message


@pytest.mark.parametrize("routes", [[], {"waypoints_lonlat": WAYPOINTS, "altitude_m": ALT}])
def test_routes_must_be_a_non_empty_sequence(routes: Any) -> None:
    with pytest.raises(InvalidInputError, match="routes"):
        routes_geojson(routes)


# --------------------------------------------------------------------------- writing


@pytest.mark.parametrize(
    ("filename", "fmt"),
    [
        ("r.geojson", "geojson"),
        ("r.json", "geojson"),
        ("R.GEOJSON", "geojson"),
        ("r.plan", "plan"),
        ("r.kml", "kml"),
        ("r.gpx", "gpx"),
    ],
)
def test_write_route_picks_format_from_extension(tmp_path: Path, filename: str, fmt: str) -> None:
    out = tmp_path / filename
    write_route(out, WAYPOINTS, altitude_m=ALT, properties=PROPS, name="n")
    text = out.read_text(encoding="utf-8")
    if fmt == "geojson":
        assert json.loads(text) == route_geojson(WAYPOINTS, altitude_m=ALT, properties=PROPS, name="n")
    elif fmt == "plan":
        assert json.loads(text) == route_plan(WAYPOINTS, altitude_m=ALT)
    elif fmt == "kml":
        assert text == route_kml(WAYPOINTS, altitude_m=ALT, properties=PROPS, name="n")
    else:
        assert text == route_gpx(WAYPOINTS, altitude_m=ALT, properties=PROPS, name="n")


def test_explicit_format_overrides_extension(tmp_path: Path) -> None:
    out = tmp_path / "route.txt"
    write_route(out, WAYPOINTS, altitude_m=ALT, format="gpx")
    assert ET.fromstring(out.read_text()).tag == f"{GPX}gpx"


@dataclass
class _RouteObject:
    waypoints_lonlat: Any
    altitude_m: float
    properties: dict[str, Any] | None = None
    name: str = "object route"


def test_write_routes_accepts_objects_and_writes_a_collection(tmp_path: Path) -> None:
    out = tmp_path / "many.geojson"
    write_routes(out, [_RouteObject(WAYPOINTS, 50.0), _RouteObject(WAYPOINTS[:2], 70.0, {"k": 2})])
    fc = json.loads(out.read_text())
    assert fc["type"] == "FeatureCollection"
    assert [f["properties"]["altitude_m"] for f in fc["features"]] == [50.0, 70.0]
    assert fc["features"][1]["properties"]["k"] == 2


def test_write_routes_single_route_geojson_is_still_a_collection(tmp_path: Path) -> None:
    out = tmp_path / "one.json"
    write_routes(out, [{"waypoints_lonlat": WAYPOINTS, "altitude_m": ALT}])
    assert json.loads(out.read_text())["type"] == "FeatureCollection"


@pytest.mark.parametrize("suffix", [".geojson", ".plan", ".kml", ".gpx"])
def test_failed_export_leaves_existing_file_untouched(tmp_path: Path, suffix: str) -> None:
    out = tmp_path / f"route{suffix}"
    out.write_text("previous content\n", encoding="utf-8")
    bad = [*WAYPOINTS[:2], (math.nan, 1.3)]
    with pytest.raises(InvalidInputError, match=r"waypoints_lonlat\[2\]"):
        write_route(out, bad, altitude_m=ALT)
    with pytest.raises(InvalidInputError, match="peak_risk"):
        write_routes(
            out,
            [
                {
                    "waypoints_lonlat": WAYPOINTS,
                    "altitude_m": ALT,
                    "properties": {"peak_risk": math.nan},
                }
            ],
        )
    assert out.read_text(encoding="utf-8") == "previous content\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]  # no temp file left


def test_error_during_write_leaves_existing_file_untouched(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "route.kml"
    out.write_text("previous content\n", encoding="utf-8")

    def fail(*args: Any, **kwargs: Any) -> str:
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(route_export, "_kml", fail)
    with pytest.raises(RuntimeError, match="disk on fire"):
        write_route(out, WAYPOINTS, altitude_m=ALT)
    assert out.read_text(encoding="utf-8") == "previous content\n"


def test_every_write_goes_through_atomic_write_text(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[tuple[Any, str]] = []
    monkeypatch.setattr(route_export, "atomic_write_text", lambda p, t: calls.append((p, t)))
    for suffix in (".geojson", ".plan", ".kml", ".gpx"):
        write_route(tmp_path / f"r{suffix}", WAYPOINTS, altitude_m=ALT)
        write_routes(tmp_path / f"rs{suffix}", [{"waypoints_lonlat": WAYPOINTS, "altitude_m": ALT}])
    assert len(calls) == 8
    assert list(tmp_path.iterdir()) == []  # nothing written behind its back
