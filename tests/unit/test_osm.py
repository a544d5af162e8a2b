"""OSM readers: XML (.osm, .bz2, .gz), PBF and Overpass JSON (both forms); sniffing; fetch."""

from __future__ import annotations

import bz2
import gzip
import json
import sys
import types
from pathlib import Path

import numpy as np
import osmium
import pytest
import shapely

from skyroute import InvalidInputError, MapDataError, MissingDependencyError, SkyrouteError
from skyroute.map import load_city, read_buildings, sniff_format
from skyroute.map.osm import assemble_rings, read_osm, read_overpass_json
from skyroute.map.projection import LocalProjection

CENTER = (24.94, 60.17)
PROJ = LocalProjection.from_center(*CENTER)

# Shapes in local metres (x east, y north) around CENTER.
L_SHAPE = [(0, 0), (40, 0), (40, 20), (20, 20), (20, 40), (0, 40)]  # area 1200, hull 1400
COURT_OUTER_A = [(100, 0), (160, 0), (160, 60)]  # the outer ring, split into two open ways
COURT_OUTER_B = [(160, 60), (100, 60), (100, 0)]
COURT_INNER = [(120, 20), (140, 20), (140, 40), (120, 40)]  # 20 x 20 courtyard
TOWER = [(0, 100), (20, 100), (20, 120), (0, 120)]
OPEN_WAY = [(200, 0), (220, 0), (220, 20)]
ROAD = [(-50, -50), (300, -50)]
NOT_BUILDING = [(0, 200), (10, 200), (10, 210), (0, 210)]
L_AREA = 1200.0
COURT_AREA = 60 * 60 - 20 * 20


class _Ids:
    def __init__(self) -> None:
        self.next = 1
        self.nodes: dict[int, tuple[float, float]] = {}

    def node(self, xy: tuple[float, float]) -> int:
        lon, lat = np.round(PROJ.to_lonlat(np.array(xy, dtype=float)), 7)
        nid = self.next
        self.next += 1
        self.nodes[nid] = (float(lon), float(lat))
        return nid


def _scene():
    """Nodes, ways (id, node ids, tags) and relations (id, members, tags) of the test map."""
    ids = _Ids()

    def ring(points, *, closed=True):
        refs = [ids.node(p) for p in points]
        return [*refs, refs[0]] if closed else refs

    outer_a = ring(COURT_OUTER_A, closed=False)
    outer_b = ring(COURT_OUTER_B[1:-1], closed=False)
    outer_b = [outer_a[-1], *outer_b, outer_a[0]]
    ways = [
        (10, ring(L_SHAPE), {"building": "yes", "height": "45 m", "name": "L block"}),
        (11, outer_a, {}),
        (12, outer_b, {}),
        (13, ring(COURT_INNER), {}),
        (14, ring(TOWER), {"building:part": "yes", "building:levels": "10", "min_height": "5"}),
        (15, ring(OPEN_WAY, closed=False), {"building": "yes"}),
        (16, ring(ROAD, closed=False), {"highway": "primary"}),
        (17, ring(NOT_BUILDING), {"building": "no", "amenity": "parking"}),
    ]
    relations = [
        (
            20,
            [("w", 11, "outer"), ("w", 12, "outer"), ("w", 13, "inner")],
            {"type": "multipolygon", "building": "apartments", "building:levels": "6"},
        )
    ]
    return ids.nodes, ways, relations


def _osm_xml() -> str:
    nodes, ways, relations = _scene()
    out = ['<?xml version="1.0" encoding="UTF-8"?>', '<osm version="0.6" generator="skyroute-tests">']
    for nid, (lon, lat) in nodes.items():
        out.append(f'  <node id="{nid}" version="1" lat="{lat:.7f}" lon="{lon:.7f}"/>')
    for wid, refs, tags in ways:
        out.append(f'  <way id="{wid}" version="1">')
        out += [f'    <nd ref="{r}"/>' for r in refs]
        out += [f'    <tag k="{k}" v="{v}"/>' for k, v in tags.items()]
        out.append("  </way>")
    for rid, members, tags in relations:
        out.append(f'  <relation id="{rid}" version="1">')
        kinds = {"w": "way", "n": "node", "r": "relation"}
        out += [f'    <member type="{kinds[t]}" ref="{r}" role="{role}"/>' for t, r, role in members]
        out += [f'    <tag k="{k}" v="{v}"/>' for k, v in tags.items()]
        out.append("  </relation>")
    out.append("</osm>")
    return "\n".join(out) + "\n"


def _overpass(form: str) -> dict:
    nodes, ways, relations = _scene()

    def geometry(refs):
        return [{"lat": nodes[r][1], "lon": nodes[r][0]} for r in refs]

    elements: list[dict] = []
    if form == "ids":
        elements += [{"type": "node", "id": n, "lat": lat, "lon": lon} for n, (lon, lat) in nodes.items()]
    for wid, refs, tags in ways:
        el = {"type": "way", "id": wid, "nodes": refs}
        if tags:
            el["tags"] = tags
        if form == "geom":
            el["geometry"] = geometry(refs)
            if not tags:
                continue  # out geom of a tag query lists only the tagged ways
        elements.append(el)
    for rid, members, tags in relations:
        ms = []
        for _, ref, role in members:
            m = {"type": "way", "ref": ref, "role": role}
            if form == "geom":
                m["geometry"] = geometry(next(w[1] for w in ways if w[0] == ref))
            ms.append(m)
        elements.append({"type": "relation", "id": rid, "members": ms, "tags": tags})
    return {"version": 0.6, "generator": "Overpass API (test)", "elements": elements}


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("osm")
    xml = _osm_xml()
    paths = {
        "osm": d / "map.osm",
        "bz2": d / "map.osm.bz2",
        "gz": d / "map.osm.gz",
        "pbf": d / "map.osm.pbf",
        "pbf_renamed": d / "buildings.dat",
        "geom": d / "overpass_geom.json",
        "ids": d / "overpass_ids.json",
    }
    paths["osm"].write_text(xml, encoding="utf-8")
    paths["bz2"].write_bytes(bz2.compress(xml.encode()))
    paths["gz"].write_bytes(gzip.compress(xml.encode()))
    writer = osmium.SimpleWriter(str(paths["pbf"]))
    try:
        for obj in osmium.FileProcessor(str(paths["osm"])):
            writer.add(obj)
    finally:
        writer.close()
    paths["pbf_renamed"].write_bytes(paths["pbf"].read_bytes())
    paths["geom"].write_text(json.dumps(_overpass("geom")), encoding="utf-8")
    paths["ids"].write_text(json.dumps(_overpass("ids")), encoding="utf-8")
    return paths


EXPECTED_FORMAT = {
    "osm": "osm-xml",
    "bz2": "osm-xml",
    "gz": "osm-xml",
    "pbf": "osm-pbf",
    "pbf_renamed": "osm-pbf",
    "geom": "overpass-json",
    "ids": "overpass-json",
}


@pytest.mark.parametrize("kind", sorted(EXPECTED_FORMAT))
def test_format_is_sniffed_from_content(files, kind):
    assert sniff_format(files[kind]) == EXPECTED_FORMAT[kind]


def _local_by_id(records) -> dict[str, shapely.Geometry]:
    local = PROJ.project_geometries(records.geometries)
    return dict(zip(records.ids, local, strict=True))


@pytest.mark.parametrize("kind", sorted(EXPECTED_FORMAT))
def test_readers_keep_exact_footprints(files, kind):
    records = read_buildings(files[kind])
    assert records.format == EXPECTED_FORMAT[kind]
    by_id = _local_by_id(records)
    # the L-shaped way, the courtyard multipolygon and the building:part; not the road,
    # the unclosed way, the untagged member ways or building=no
    assert sorted(by_id) == ["relation/20", "way/10", "way/14"]
    assert records.skipped >= 1  # the unclosed building way
    l_block = by_id["way/10"]
    assert l_block.geom_type == "Polygon"
    assert l_block.area == pytest.approx(L_AREA, rel=1e-4)
    assert l_block.convex_hull.area == pytest.approx(1400.0, rel=1e-4)  # so not the hull
    court = by_id["relation/20"]
    assert court.geom_type == "Polygon"
    assert len(court.interiors) == 1
    assert court.area == pytest.approx(COURT_AREA, rel=1e-4)
    assert not court.contains(shapely.Point(130, 30))  # the courtyard is open air
    assert court.contains(shapely.Point(110, 30))
    tags = dict(zip(records.ids, records.tags, strict=True))
    assert tags["way/10"]["height"] == "45 m" and tags["way/10"]["name"] == "L block"
    assert tags["relation/20"]["building:levels"] == "6"
    assert tags["way/14"]["min_height"] == "5"


def test_read_osm_checks_the_content(files, tmp_path):
    assert len(read_osm(files["pbf_renamed"])) == 3
    other = tmp_path / "x.osm"
    other.write_text('{"type": "FeatureCollection", "features": []}', encoding="utf-8")
    with pytest.raises(InvalidInputError, match="expected OpenStreetMap XML or PBF"):
        read_osm(other)


@pytest.mark.parametrize("kind", ["osm", "pbf", "geom", "ids"])
def test_load_city_from_osm_files(files, kind):
    city = load_city(files[kind], altitude_m=20.0, center=CENTER)
    assert city.format == EXPECTED_FORMAT[kind]
    b = city.buildings
    got = dict(zip(b.ids, range(len(b)), strict=True))
    i, j, k = got["way/10"], got["relation/20"], got["way/14"]
    assert b.heights[i] == 45.0 and b.height_source[i] == "tagged"
    assert b.heights[j] == 21.0 and b.height_source[j] == "levels"
    assert b.heights[k] == 35.0 and b.bottoms[k] == 5.0
    assert b.blocking.all()
    assert b.footprints[i].area == pytest.approx(L_AREA, rel=1e-4)
    assert b.footprints[j].area == pytest.approx(COURT_AREA, rel=1e-4)
    assert city.field.risk([130.0, 30.0]) < 1.0  # courtyard centre is outside the obstacle
    assert city.field.risk([110.0, 30.0]) == 1.0
    assert city.attribution and "OpenStreetMap" in city.attribution


def test_relation_without_roles_uses_even_odd_rule():
    outer = np.array([(0, 0), (10, 0), (10, 10), (0, 10), (0, 0)], dtype=float)
    inner = np.array([(3, 3), (7, 3), (7, 7), (3, 7), (3, 3)], dtype=float)
    island = np.array([(4, 4), (6, 4), (6, 6), (4, 6), (4, 4)], dtype=float)
    area = assemble_rings([outer, inner, island])
    assert area is not None and area.area == pytest.approx(100 - 16 + 4)
    # open pieces in any direction join into rings
    pieces = [outer[:3], outer[2:][::-1]]
    assert assemble_rings(pieces).area == pytest.approx(100.0)
    assert assemble_rings([outer[:3]]) is None


def test_overpass_skips_incomplete_ways():
    data = {
        "elements": [
            {"type": "way", "id": 1, "nodes": [1, 2, 3, 1], "tags": {"building": "yes"}},
            {"type": "node", "id": 1, "lat": 60.0, "lon": 24.0},
            {"type": "node", "id": 2, "lat": 60.0, "lon": 24.001},
        ]
    }
    records = read_overpass_json(data)
    assert len(records) == 0 and records.skipped == 1


def test_overpass_reports_malformed_elements_by_index():
    data = {"elements": [{"type": "node", "id": 1, "lat": "x", "lon": 24.0}, "junk"]}
    with pytest.raises(InvalidInputError) as info:
        read_overpass_json(data, source="bad.json")
    assert "bad.json" in str(info.value)
    assert any("element 0" in p for p in info.value.problems)
    assert any("element 1" in p for p in info.value.problems)


def test_broken_osm_xml_is_an_input_error(tmp_path):
    path = tmp_path / "broken.osm"
    path.write_text('<?xml version="1.0"?>\n<osm version="0.6"><node id="1" lat=', encoding="utf-8")
    with pytest.raises(InvalidInputError, match=r"broken\.osm"):
        read_buildings(path)


# -- fetch (no network in tests) ---------------------------------------------------
def test_fetch_without_osmnx_names_the_extra(monkeypatch, tmp_path):
    from skyroute.map.fetch import fetch_buildings

    monkeypatch.setitem(sys.modules, "osmnx", None)  # makes `import osmnx` raise ImportError
    with pytest.raises(MissingDependencyError) as info:
        fetch_buildings((24.94, 60.17), 300.0, tmp_path / "out.geojson")
    assert "skyroute[fetch]" in str(info.value) and info.value.extra == "fetch"
    assert not (tmp_path / "out.geojson").exists()


def test_fetch_validates_before_importing(monkeypatch, tmp_path):
    from skyroute.map.fetch import fetch_buildings

    monkeypatch.setitem(sys.modules, "osmnx", None)
    with pytest.raises(InvalidInputError, match="radius_m"):
        fetch_buildings((24.94, 60.17), -1.0, tmp_path / "out.geojson")
    with pytest.raises(InvalidInputError, match="lat"):
        fetch_buildings((24.94, 160.17), 100.0, tmp_path / "out.geojson")


def _fake_osmnx(behaviour):
    mod = types.ModuleType("osmnx")
    mod.__version__ = "0.0-test"
    mod.settings = types.SimpleNamespace(requests_timeout=180)
    mod.features_from_point = behaviour
    return mod


def test_fetch_without_network_says_so(monkeypatch, tmp_path):
    from skyroute.map.fetch import fetch_buildings

    def offline(*args, **kwargs):
        raise ConnectionError("Failed to establish a new connection: Name or service not known")

    monkeypatch.setitem(sys.modules, "osmnx", _fake_osmnx(offline))
    with pytest.raises(SkyrouteError, match="no network"):
        fetch_buildings((24.94, 60.17), 300.0, tmp_path / "out.geojson")
    assert not (tmp_path / "out.geojson").exists()


class _FakeFrame:
    """The little of a GeoDataFrame that fetch_buildings uses."""

    def __init__(self, rows):
        self.rows = rows

    def iterrows(self):
        return iter(self.rows)


def test_fetch_writes_the_shared_layout(monkeypatch, tmp_path):
    from skyroute.map.fetch import fetch_buildings

    near = PROJ.project_geometries(shapely.Polygon(L_SHAPE), inverse=True)
    cut = PROJ.project_geometries(shapely.box(90, -10, 130, 10), inverse=True)
    far = PROJ.project_geometries(shapely.box(500, 500, 520, 520), inverse=True)
    calls = {}

    def features(center, tags, dist):
        calls.update(center=center, tags=tags, dist=dist)
        return _FakeFrame(
            [
                (("way", 1), {"geometry": near, "height": "45 m", "name": "L", "building": "yes"}),
                (("way", 2), {"geometry": cut, "building:levels": "3", "height": float("nan")}),
                (("way", 3), {"geometry": far, "building": "yes"}),
                (("node", 4), {"geometry": shapely.Point(CENTER), "building": "yes"}),
            ]
        )

    monkeypatch.setitem(sys.modules, "osmnx", _fake_osmnx(features))
    out = fetch_buildings((CENTER[0], CENTER[1]), 100.0, tmp_path / "fetched.geojson")
    assert calls["center"] == (CENTER[1], CENTER[0]) and calls["dist"] == 100.0
    doc = json.loads(out.read_text(encoding="utf-8"))
    assert doc["center_lonlat"] == list(CENTER) and "OpenStreetMap" in doc["attribution"]
    props = [f["properties"] for f in doc["features"]]
    assert [p["osm_id"] for p in props] == ["way/1", "way/2"]
    assert props[0]["height"] == 45.0 and props[0]["height_tag"] == "45 m"
    assert props[1]["height"] is None and props[1]["building:levels"] == 3.0 and props[1]["clipped"]
    city = load_city(out, altitude_m=5.0)
    assert len(city.buildings) == 2 and city.center == CENTER


def test_fetch_with_no_buildings_is_a_map_error(monkeypatch, tmp_path):
    from skyroute.map.fetch import fetch_buildings

    class InsufficientResponseError(Exception):
        pass

    def nothing(*args, **kwargs):
        raise InsufficientResponseError("No matching features")

    monkeypatch.setitem(sys.modules, "osmnx", _fake_osmnx(nothing))
    with pytest.raises(MapDataError, match="no buildings"):
        fetch_buildings((0.0, 0.0), 100.0, tmp_path / "x.geojson")
