"""Building records and the footprint GeoJSON reader/writer (WGS84 lon/lat)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely

from skyroute import InvalidInputError
from skyroute.map.footprint import (
    BuildingRecords,
    feature_list,
    geojson_geometry,
    polygonal_part,
    read_geojson_buildings,
    write_buildings_geojson,
)

SQUARE = [[24.94, 60.17], [24.941, 60.17], [24.941, 60.1705], [24.94, 60.1705], [24.94, 60.17]]
HOLE = [[24.9403, 60.1701], [24.9407, 60.1701], [24.9407, 60.1703], [24.9403, 60.1701]]


def _fc(*geoms, props=None):
    return {
        "type": "FeatureCollection",
        "features": [
            {"type": "Feature", "geometry": g, "properties": dict(props or {}, name=f"b{i}")}
            for i, g in enumerate(geoms)
        ],
    }


def test_records_are_read_only_and_checked_for_length():
    r = BuildingRecords(
        np.array([shapely.box(0, 0, 1, 1)], dtype=object), ["way/1"], [{"height": "12"}], "geojson"
    )
    assert len(r) == 1
    assert not r.geometries.flags.writeable
    with pytest.raises(TypeError):
        r.tags[0]["height"] = "99"  # type: ignore[index]
    with pytest.raises(InvalidInputError, match="one entry per building"):
        BuildingRecords(np.array([shapely.box(0, 0, 1, 1)], dtype=object), [], [{}], "geojson")


def test_polygon_with_a_hole_keeps_the_hole():
    g = geojson_geometry({"type": "Polygon", "coordinates": [SQUARE, HOLE]})
    assert len(g.interiors) == 1
    assert g.area < shapely.Polygon(SQUARE).area


def test_feature_list_accepts_collection_feature_and_geometry_and_names_the_source():
    poly = {"type": "Polygon", "coordinates": [SQUARE]}
    assert len(feature_list(_fc(poly, poly), "x")) == 2
    assert len(feature_list({"type": "Feature", "geometry": poly, "properties": {}}, "x")) == 1
    assert len(feature_list(poly, "x")) == 1
    with pytest.raises(InvalidInputError, match=r"^my\.json: not GeoJSON"):
        feature_list({"type": "Topology"}, "my.json")


def test_polygonal_part_of_a_collection():
    mixed = shapely.GeometryCollection([shapely.box(0, 0, 1, 1), shapely.LineString([(0, 0), (5, 5)])])
    assert polygonal_part(mixed).equals(shapely.box(0, 0, 1, 1))
    assert polygonal_part(shapely.LineString([(0, 0), (1, 1)])) is None


def test_reader_keeps_ids_and_tags_and_skips_non_polygons():
    doc = _fc(
        {"type": "Polygon", "coordinates": [SQUARE]},
        {"type": "Point", "coordinates": [24.9, 60.1]},
        props={"building:levels": "5"},
    )
    doc["features"][0]["id"] = "way/7"
    r = read_geojson_buildings(doc, source="t.geojson")
    assert len(r) == 1 and r.skipped == 1
    assert r.ids[0] == "way/7"
    assert r.tags[0]["building:levels"] == "5"


def test_reader_refuses_metric_coordinates_with_the_source_name():
    far = [[500.0, 500.0], [510.0, 500.0], [510.0, 510.0], [500.0, 500.0]]
    with pytest.raises(InvalidInputError, match=r"t\.geojson"):
        read_geojson_buildings(_fc({"type": "Polygon", "coordinates": [far]}), source="t.geojson")


def test_write_then_read_is_the_identity_on_geometry_and_properties(tmp_path):
    poly = shapely.Polygon(SQUARE, [HOLE])
    path = tmp_path / "b.geojson"
    write_buildings_geojson(path, [poly], [{"name": "<b>x</b>", "height": 30.5}])
    doc = json.loads(path.read_text(encoding="utf-8"))
    back = read_geojson_buildings(doc, source=str(path))
    assert shapely.normalize(back.geometries[0]).equals_exact(shapely.normalize(poly), 1e-7)
    assert back.tags[0]["name"] == "<b>x</b>"
    assert back.tags[0]["height"] == 30.5
