"""Zone file readers: GeoJSON no-fly areas, ED-269, ED-318 (and their quirks)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely

from skyroute import InvalidInputError
from skyroute.airspace import read_zone_file, read_zones
from skyroute.map.geozone import FEET_M

DATA = Path(__file__).resolve().parents[1] / "data" / "zones"


def by_id(zones):
    return {z.identifier: z for z in zones}


def test_ed269_sample_fields():
    zf = read_zone_file(DATA / "ed269_helsinki.json")
    assert zf.format == "ed269"
    z = by_id(zf.zones)
    assert list(z) == ["HEL001", "HEL002", "HEL003", "HEL004", "HEL005"]
    assert [z[k].restriction for k in z] == [
        "PROHIBITED",
        "REQ_AUTHORISATION",
        "CONDITIONAL",
        "NO_RESTRICTION",
        "PROHIBITED",
    ]
    hel1 = z["HEL001"]
    # "0" (a string) and null upper limit are accepted: ground to unlimited
    assert hel1.volumes[0].lower.value_m == 0.0 and hel1.volumes[0].upper.value_m is None
    assert hel1.permanent and hel1.name == "Government quarter" and hel1.reasons == ("SENSITIVE",)
    assert hel1.volumes[0].shape.geom_type == "Polygon"
    # feet are converted; a circle keeps its exact centre and radius in metres
    hel2 = z["HEL002"].volumes[0]
    assert hel2.upper.value_m == pytest.approx(400 * FEET_M)
    assert hel2.circle == pytest.approx((24.9390, 60.1690, 300 * FEET_M))
    # 99999 means unlimited
    assert z["HEL005"].volumes[0].upper.value_m is None
    assert z["HEL005"].volumes[0].lower.value_m == 100.0


def test_ed269_features_wrapper_and_byte_order_mark():
    raw = (DATA / "ed269_features_bom.json").read_bytes()
    assert raw.startswith(b"\xef\xbb\xbf")
    zf = read_zone_file(DATA / "ed269_features_bom.json")
    assert zf.format == "ed269"
    (zone,) = zf.zones
    assert zone.identifier == "BOM01" and len(zone.volumes) == 2
    assert zone.volumes[0].circle[2] == 60.0  # radius given as a string
    assert zone.volumes[1].lower.reference == "AMSL"


def test_ed318_sample_fields():
    zf = read_zone_file(DATA / "ed318_helsinki.geojson")
    assert zf.format == "ed318"
    z = by_id(zf.zones)
    a, b = z["E318A"], z["E318B"]
    assert a.restriction == "REQ_AUTHORISATION"  # REQ_AUTHORIZATION spelling
    assert a.name == "Stadium event"  # the English text of the multilingual name
    assert a.kind == "COMMON" and a.reasons == ("POPULATION",)
    assert a.volumes[0].upper.value_m == 120.0
    (period,) = a.periods
    assert len(period.daily) == 1 and period.daily[0].days == frozenset(range(7))
    assert b.volumes[0].circle == pytest.approx((24.94, 60.1705, 70.0))
    assert b.volumes[0].upper.value_m == pytest.approx(400 * FEET_M)
    assert b.permanent


def test_plain_geojson_no_fly():
    zf = read_zone_file(DATA / "nofly.geojson")
    assert zf.format == "geojson"
    z = by_id(zf.zones)
    assert set(z) == {"tfr-market", "crane", "rooftops"}  # feature id, then properties.id
    assert z["tfr-market"].volumes[0].upper.value_m == 120.0
    assert z["crane"].volumes[0].circle[2] == 40.0 and z["crane"].restriction == "PROHIBITED"
    assert z["rooftops"].restriction == "CONDITIONAL" and np.array_equal(
        z["rooftops"].repulsion, 400 * np.eye(2)
    )
    assert z["rooftops"].volumes[0].shape.geom_type == "MultiPolygon"


def test_circle_display_polygon_contains_the_circle():
    z = by_id(read_zones(DATA / "nofly.geojson"))["crane"]
    lon, lat, r = z.volumes[0].circle
    poly = z.volumes[0].shape
    # every point of the true circle (on a local metric scale) is inside the display polygon
    k = math.cos(math.radians(lat))
    pts = [
        (lon + r * math.cos(a) / (111_320.0 * k), lat + r * math.sin(a) / 111_320.0)
        for a in [2 * math.pi * i / 720 for i in range(720)]
    ]
    assert all(poly.covers(shapely.Point(p)) for p in pts)


def test_ed269_bad_file_reports_every_zone():
    with pytest.raises(InvalidInputError) as info:
        read_zone_file(DATA / "ed269_bad.json")
    problems = info.value.problems
    text = "\n".join(problems)
    assert len(problems) == 8, text
    for ident, why in [
        ("BAD01", "unknown restriction 'FORBIDDEN'"),
        ("BAD02", "radius > 0"),
        ("BAD03", "fewer than 3 distinct points"),
        ("BAD04", "before it starts"),
        ("BAD05", "not an ISO 8601"),
        ("BAD06", "unknown unit 'YARDS'"),
        ("BAD07", "unknown vertical reference 'QNH'"),
    ]:
        assert any(f"'{ident}'" in p and why in p for p in problems), (ident, text)
    assert any("#7" in p and "identifier" in p for p in problems)
    assert "GOOD1" not in text
    assert str(DATA / "ed269_bad.json") in str(info.value)


def _fc(*features):
    return {"type": "FeatureCollection", "features": list(features)}


def _feature(geometry, **props):
    return {"type": "Feature", "properties": props, "geometry": geometry}


CIRCLE = {"type": "Point", "coordinates": [24.94, 60.17]}


def test_geojson_bad_zones_reported_together():
    doc = _fc(
        _feature(CIRCLE, id="no-radius"),
        _feature(CIRCLE, id="neg-radius", radius_m=-5),
        _feature(CIRCLE, id="late", radius_m=10, start="2026-12-20T12:00Z", end="2026-12-20T11:00Z"),
        _feature(CIRCLE, id="bad-time", radius_m=10, start="noon"),
        _feature(CIRCLE, id="bad-band", radius_m=10, lower_m=100, upper_m=50),
        _feature(CIRCLE, id="bad-restriction", radius_m=10, restriction="MAYBE"),
        _feature({"type": "LineString", "coordinates": [[24.9, 60.1], [24.91, 60.1]]}, id="line"),
        _feature(
            {"type": "Polygon", "coordinates": [[[240, 60.0], [241, 60.0], [241, 61.0], [240, 60.0]]]},
            id="metres",
        ),
        _feature(CIRCLE, id="dup", radius_m=10),
        _feature(CIRCLE, id="dup", radius_m=10),
        _feature(CIRCLE, id="fine", radius_m=10),
    )
    with pytest.raises(InvalidInputError) as info:
        read_zone_file(doc)
    problems = info.value.problems
    text = "\n".join(problems)
    for ident in (
        "no-radius",
        "neg-radius",
        "late",
        "bad-time",
        "bad-band",
        "bad-restriction",
        "metres",
        "dup",
    ):
        assert any(f"'{ident}'" in p for p in problems), (ident, text)
    assert any("'no-radius'" in p and "radius_m missing" in p for p in problems), text
    assert any("features[6]" in p and "LineString" in p for p in problems), text
    assert "fine" not in text
    assert len(problems) == 9, text


RING = [[[24.9, 60.1], [24.91, 60.1], [24.91, 60.11], [24.9, 60.1]]]


def test_ed318_wrong_unit_and_missing_identifier():
    doc = _fc(
        {
            "type": "Feature",
            "properties": {"identifier": "U1", "type": "PROHIBITED"},
            "geometry": {
                "type": "Polygon",
                "coordinates": RING,
                "layer": {"upper": 1, "upperReference": "AGL", "lower": 0, "uom": "km"},
            },
        },
        {
            "type": "Feature",
            "properties": {"type": "PROHIBITED", "name": "x"},
            "geometry": {
                "type": "Polygon",
                "coordinates": RING,
                "layer": {"upper": 1, "upperReference": "AGL", "lower": 0, "lowerReference": "AGL"},
            },
        },
    )
    with pytest.raises(InvalidInputError) as info:
        read_zone_file(doc, format="ed318")
    text = "\n".join(info.value.problems)
    assert "'U1'" in text and "unknown unit 'km'" in text
    assert "feature 1" in text and "identifier" in text


def test_not_a_zone_file_and_missing_file(tmp_path):
    with pytest.raises(InvalidInputError, match="not a zone file"):
        read_zone_file(5)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="file not found"):
        read_zone_file(tmp_path / "missing.json")
    bad = tmp_path / "broken.json"
    bad.write_text('{"UASZoneList": [', encoding="utf-8")
    with pytest.raises(InvalidInputError, match="JSON syntax error"):
        read_zone_file(bad)


def test_empty_zone_lists_are_valid():
    assert read_zones({"UASZoneList": []}) == ()
    assert read_zones({"type": "FeatureCollection", "features": []}) == ()


def test_roundtrip_through_a_file(tmp_path):
    doc = json.loads((DATA / "ed269_helsinki.json").read_text(encoding="utf-8"))
    p = tmp_path / "z.json"
    p.write_text(json.dumps(doc), encoding="utf-8")
    assert [z.identifier for z in read_zones(p)] == [z["identifier"] for z in doc["UASZoneList"]]


def test_geozone_file_keeps_its_public_names_after_the_split():
    import skyroute.map.geozone_file as geozone_file
    import skyroute.map.zone_reader as zone_reader

    names = ["ZONE_FORMATS", "ZoneFile", "circle_polygon", "read_zone_file", "read_zones"]
    assert geozone_file.__all__ == names
    assert all(hasattr(geozone_file, name) for name in geozone_file.__all__)
    assert geozone_file.circle_polygon is zone_reader.circle_polygon
