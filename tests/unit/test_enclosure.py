"""Why there is no route (skyroute.route.enclosure): points the exact free space does not join."""

from __future__ import annotations

import shapely

from skyroute import RiskField, Unit
from skyroute.route.enclosure import Enclosure, find_enclosure

EXTENT = (-100.0, -100.0, 200.0, 200.0)


def _field(*geoms: shapely.Geometry) -> RiskField:
    props = [{"osm_id": f"way/{i}", "height_source": "tagged"} for i in range(len(geoms))]
    units = [Unit(g, 20.0, properties=p) for g, p in zip(geoms, props, strict=True)]
    return RiskField(units, extent=EXTENT)


def test_a_courtyard_goal_is_enclosed_and_its_walls_are_named():
    west = shapely.box(0, 0, 10, 100)
    east = shapely.box(90, 0, 100, 100)
    north = shapely.box(10, 90, 90, 100)
    south = shapely.box(10, 0, 90, 10)
    far = shapely.box(150, 150, 160, 160)
    e = find_enclosure([(-50, -50), (50, 50)], _field(west, east, north, south, far))
    assert isinstance(e, Enclosure) and e.point == 1 and e.other == 0 and e.enclosed
    assert sorted(e.labels) == ["building way/0", "building way/1", "building way/2", "building way/3"]
    assert e.bounding == 4 and abs(e.area_m2 - 80 * 80) < 1e-6
    assert "is enclosed by buildings (" in e.describe(["--from", "--to"])
    # the start may be the enclosed one
    assert find_enclosure([(50, 50), (-50, -50)], _field(west, east, north, south)).point == 0


def test_an_opening_wider_than_the_clearance_is_a_way_out():
    west, east, north = shapely.box(0, 0, 10, 100), shapely.box(90, 0, 100, 100), shapely.box(10, 90, 90, 100)
    south = [shapely.box(10, 0, 48, 10), shapely.box(52, 0, 90, 10)]  # a 4 m gate
    field = _field(west, east, north, *south)
    assert find_enclosure([(-50, -50), (50, 50)], field) is None
    # with 2.5 m of clearance on each side the gate is closed
    e = find_enclosure([(-50, -50), (50, 50)], field, clearance_m=2.5)
    assert e is not None and e.point == 1 and e.enclosed


def test_a_wall_across_the_map_cuts_it_in_two():
    wall = shapely.box(-100, 40, 200, 50)
    e = find_enclosure([(0, 0), (0, 100)], _field(wall))
    assert e is not None and not e.enclosed and e.labels == ("building way/0",)
    assert e.point == 0 and e.area_m2 == 300 * 140  # the smaller side is the one reported
    assert "is cut off from --to by buildings (building way/0)" in e.describe(["--from", "--to"])


def test_points_in_one_region_or_inside_obstacles_give_none():
    field = _field(shapely.box(0, 0, 10, 10))
    assert find_enclosure([(-50, -50), (50, 50), (150, -50)], field) is None
    assert find_enclosure([(5, 5), (50, 50)], field) is None  # inside: check_not_in_building's case
