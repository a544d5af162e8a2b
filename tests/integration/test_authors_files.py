"""The paper authors' RGeoJSON dialect, on our own files shaped like theirs (issue 17).

``tests/data/authors/data.rgj`` and ``walled_room.rgj`` were written for skyroute from
the facts stated in the issue (no code or data of the authors' package): an Ellipse
with a ``shape`` matrix, a single-ring Polygon with two levels of arrays (unclosed),
Rectangles with their corners in either order and ``"crs": null``.
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import numpy as np
import pytest
import shapely

from skyroute import (
    InvalidInputError,
    Planner,
    RiskField,
    Unit,
    decompose,
    read_geojson,
    read_rgeojson,
    route_collides,
    write_rgeojson,
)

AUTHORS = Path(__file__).resolve().parents[1] / "data" / "authors"
FILES = ["data.rgj", "walled_room.rgj"]


# -- the authors' field tests, as facts ---------------------------------------------------


def _points_and_line() -> RiskField:
    return RiskField(
        [
            Unit(shapely.Point(50, 50), [[100, 0], [0, 25]]),
            Unit(shapely.Point(60, 55), 144.0),
            Unit(shapely.Point(55, 48), [[64, 0], [0, 100]]),
            Unit(shapely.LineString([(62, 53), (62, 60), (65, 65), (60, 60)]), 25.0),
        ]
    )


def test_risk_is_exactly_one_on_the_units_and_exp_minus_one_five_metres_out() -> None:
    field = _points_and_line()
    assert field.risk([[60, 60], [63, 63], [50, 50]]).tolist() == [1.0, 1.0, 1.0]
    assert field.risk([65.0, 70.0]) == math.exp(-1.0)
    assert (field.risk([[50, 65], [70, 60]]) < 1.0).all()


def test_same_facts_hold_for_the_units_read_from_data_rgj() -> None:
    field = read_rgeojson(AUTHORS / "data.rgj")
    assert field.risk([[60, 60], [63, 63], [50, 50]]).tolist() == [1.0, 1.0, 1.0]
    assert field.risk([65.0, 70.0]) == math.exp(-1.0)
    assert (field.risk([[50, 65], [70, 60]]) < 1.0).all()


# -- reading the dialect --------------------------------------------------------------------


def test_data_rgj_reads_with_every_dialect_feature(caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.INFO, logger="skyroute"):
        field = read_rgeojson(AUTHORS / "data.rgj")
    assert [u.kind for u in field.units] == [
        "Point",
        "Point",
        "Point",
        "LineString",
        "Rectangle",
        "Ellipse",
        "Polygon",
        "Rectangle",
    ]
    assert field.metadata == {"name": "data", "crs": None}
    block, pond, crown, pad = field.units[4], field.units[5], field.units[6], field.units[7]
    assert block.geometry.bounds == (68.0, 0.0, 85.0, 22.0)  # corners [[68, 22], [85, 0]]
    assert pad.geometry.bounds == (-1.0, -1.0, 1.0, 1.0)  # corners [[1, 1], [-1, -1]]
    assert pond.center == (20.0, 75.0) and pond.shape.tolist() == [[8.0, 0.0], [0.0, 4.0]]
    assert list(crown.geometry.exterior.coords) == [
        (75.0, 75.0),
        (75.0, 85.0),
        (80.0, 80.0),
        (85.0, 85.0),
        (85.0, 75.0),
        (75.0, 75.0),
    ]
    notes = [r for r in caplog.records if "single outer ring" in r.getMessage()]
    assert len(notes) == 1 and notes[0].levelno == logging.INFO
    assert "features[6].geometry.coordinates" in notes[0].getMessage()
    assert field.risk([27.9, 75.0]) == 1.0 and field.risk([28.0 + 4.0, 75.0]) == pytest.approx(math.exp(-1.0))


def test_the_issue_errors_are_gone() -> None:
    for name in FILES:
        read_rgeojson(AUTHORS / name)  # raised "unknown geometry type 'Ellipse'" and "wrong nesting"


def test_plain_geojson_stays_strict() -> None:
    doc = json.loads((AUTHORS / "data.rgj").read_text())
    with pytest.raises(InvalidInputError) as info:
        read_geojson(doc)
    problems = "\n".join(info.value.problems)
    assert (
        "features[5].geometry.type: unknown geometry type 'Ellipse' (Ellipse is an RGeoJSON extension"
        in problems
    )
    assert "features[6].geometry.coordinates: wrong nesting: a Polygon needs 3 levels" in problems
    assert "features[4].geometry.type: unknown geometry type 'Rectangle'" in problems


def test_strict_rgeojson_accepts_the_nesting_but_not_the_unclosed_ring() -> None:
    with pytest.raises(InvalidInputError, match=r"features\[6\].geometry.coordinates: ring 0 is not closed"):
        read_rgeojson(AUTHORS / "data.rgj", strict=True)
    doc = json.loads((AUTHORS / "data.rgj").read_text())
    ring = doc["features"][6]["geometry"]["coordinates"]
    ring.append(ring[0])
    assert read_rgeojson(doc, strict=True).units[6].kind == "Polygon"


def test_ellipse_inside_a_geometry_collection_becomes_its_own_unit() -> None:
    doc = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"name": "kiosk"},
                "geometry": {
                    "type": "GeometryCollection",
                    "repulsion": [[4, 0], [0, 4]],
                    "geometries": [
                        {"type": "Point", "coordinates": [0, 0]},
                        {"type": "Ellipse", "coordinates": [10, 0], "shape": [[3, 0], [0, 1]]},
                    ],
                },
            }
        ],
    }
    field = read_rgeojson(doc)
    assert [u.kind for u in field.units] == ["Point", "Ellipse"]
    assert all(dict(u.properties) == {"name": "kiosk"} for u in field.units)
    assert field.risk([12.5, 0.0]) == 1.0


# -- writing keeps the dialect readable ---------------------------------------------------


@pytest.mark.parametrize("name", FILES)
def test_round_trip_is_exact_and_writes_standard_nesting(name: str, tmp_path: Path) -> None:
    field = read_rgeojson(AUTHORS / name)
    out = tmp_path / name
    write_rgeojson(field, out)
    back = read_rgeojson(out)
    assert back.metadata == field.metadata and "crs" in json.loads(out.read_text())
    assert len(back) == len(field)
    for u, v in zip(field.units, back.units, strict=True):
        assert (u.kind, dict(u.properties)) == (v.kind, dict(v.properties))
        assert u.repulsion.tobytes() == v.repulsion.tobytes()
        assert shapely.get_coordinates(u.geometry).tobytes() == shapely.get_coordinates(v.geometry).tobytes()
        if u.kind == "Ellipse":
            assert u.center == v.center and u.shape.tobytes() == v.shape.tobytes()
    doc = json.loads(out.read_text())
    for f, unit in zip(doc["features"], field.units, strict=True):
        g = f["geometry"]
        assert g["type"] == unit.kind
        if unit.kind == "Polygon":
            assert isinstance(g["coordinates"][0][0], list)  # rings of positions: 3 levels
            assert g["coordinates"][0][0] == g["coordinates"][0][-1]
        if unit.kind == "Ellipse":
            assert g["coordinates"] == list(unit.center)
            assert g["shape"] == unit.shape.tolist()
        if unit.kind == "Rectangle":
            assert len(g["coordinates"]) == 2
    # writing the read-back field gives the same bytes
    again = tmp_path / ("again-" + name)
    write_rgeojson(back, again)
    assert again.read_bytes() == out.read_bytes()
    pts = np.random.default_rng(0).uniform(-5.0, 105.0, (2000, 2))
    np.testing.assert_array_equal(back.risk(pts), field.risk(pts))


# -- load, decompose and plan ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "start", "goal"),
    [("data.rgj", (5.0, 95.0), (95.0, 40.0)), ("walled_room.rgj", (20.0, 20.0), (80.0, 15.0))],
)
def test_both_files_decompose_and_plan_a_collision_free_route(name, start, goal) -> None:
    field = read_rgeojson(AUTHORS / name)
    dec = decompose(field, extent=(-10.0, -10.0, 110.0, 110.0), min_cell_m=0.5)
    assert (dec.zones == 0).any() and (dec.zones == dec.safest_zone).any()
    for u in field.units:  # every obstacle's interior is zone 0
        inside = shapely.get_coordinates(
            u.geometry.representative_point() if u.kind != "Ellipse" else shapely.Point(u.center)
        )
        assert dec.zones[dec.locate(inside)[0]] == 0
    route = Planner(dec).plan(start, goal)
    assert tuple(route.waypoints[0]) == start and tuple(route.waypoints[-1]) == goal
    assert not route_collides(route.waypoints, field)
    if name == "walled_room.rgj":  # around the partition (x 48..52, y 0..60)
        assert route.waypoints[:, 1].max() > 60.0
