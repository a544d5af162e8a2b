"""LevelPlanner: climbs over what it can, zones by their vertical band, take-off and landing, open levels."""

from __future__ import annotations

import numpy as np
import pytest

from level_helpers import box_city, local_zone, violates_3d
from skyroute._errors import InvalidInputError, NoRouteError
from skyroute.graph.vertical import VerticalCost
from skyroute.map.level import FlightLevels
from skyroute.map.level_airspace import level_airspace
from skyroute.map.projection import LocalProjection
from skyroute.route.level_planner import LevelPlanner, tidy_waypoints
from skyroute.route.verify3d import evaluate_route_3d, verify_route_3d

WALL = [(90, 0, 110, 200)]  # across the whole map: no way around at a low level
PROJ = LocalProjection.from_center(24.94, 60.17)
AT = "2026-12-20T10:00Z"


def test_a_wall_is_climbed_over_and_the_route_is_safe() -> None:
    city = box_city(WALL, [40.0], clearance_m=1.0)
    air = level_airspace(city, FlightLevels((30.0, 45.0, 60.0)))
    route = LevelPlanner(air, min_cell_m=2.0).plan((20.0, 100.0), (180.0, 100.0))
    assert 45.0 in route.levels_m and 30.0 not in route.levels_m[1:-1]
    assert violates_3d(route.waypoints, WALL, [40.0], 1.0) is None
    assert verify_route_3d(route, air).ok
    m = evaluate_route_3d(route, air)
    assert m.climb_m == m.descent_m == route.climb_m
    assert m.length_m == pytest.approx(160.0, rel=1e-6)
    assert m.min_clearance_m >= 1.0
    assert m.objective <= m.cost


def test_a_single_level_stack_takes_off_and_lands() -> None:
    city = box_city([(90, 0, 110, 60)], [40.0])
    air = level_airspace(city, FlightLevels((30.0,)))
    route = LevelPlanner(air, min_cell_m=2.0).plan((20.0, 30.0), (180.0, 30.0))
    assert route.levels_m == (30.0,)
    assert route.waypoints[0].tolist() == [20.0, 30.0, 0.0] and route.waypoints[1].tolist() == [
        20.0,
        30.0,
        30.0,
    ]
    assert route.climb_m == route.descent_m == 30.0
    assert route.length_m > 160.0  # around the building
    assert violates_3d(route.waypoints, [(90, 0, 110, 60)], [40.0], 0.0) is None


def test_levels_beat_one_level_when_climbing_is_cheap_and_going_around_is_long() -> None:
    boxes = [(90, 0, 110, 190)]
    city = box_city(boxes, [40.0])
    air = level_airspace(city, FlightLevels((30.0, 60.0)))
    planner = LevelPlanner(air, min_cell_m=2.0, vertical=VerticalCost(climb_cost=1.0, descent_cost=1.0))
    multi = planner.plan((20.0, 20.0), (180.0, 20.0))
    low = planner.plan_single_level((20.0, 20.0), (180.0, 20.0), 30.0)
    high = planner.plan_single_level((20.0, 20.0), (180.0, 20.0), 60.0)
    assert multi.cost <= min(low.cost, high.cost) * (1 + 1e-9)
    assert low.length_m > multi.length_m  # the low route goes around the block's end


def test_a_zone_blocks_the_levels_its_band_covers_only() -> None:
    city = box_city([(190, 190, 195, 195)], [10.0], projection=PROJ)
    zone = local_zone(PROJ, (90, 0, 110, 200), lower_m=0.0, upper_m=50.0)
    air = level_airspace(city, FlightLevels((30.0, 45.0, 90.0)), zones=[zone], at=AT)
    assert air.zones_applied == (("Z1",), ("Z1",), ())
    route = LevelPlanner(air, min_cell_m=4.0).plan((20.0, 100.0), (180.0, 100.0))
    assert 90.0 in route.levels_m
    assert verify_route_3d(route, air).ok
    low = violates_3d(route.waypoints, [(90, 0, 110, 200)], [50.0], 0.0)
    assert low is None


def test_zones_on_a_map_where_nothing_reaches_the_levels_plan_around_the_zone() -> None:
    city = box_city([(190, 190, 195, 195)], [10.0], projection=PROJ)  # lower than every level
    zone = local_zone(PROJ, (90, 40, 110, 160))
    air = level_airspace(city, FlightLevels((30.0,)), zones=[zone], at=AT)
    route = LevelPlanner(air, min_cell_m=4.0).plan((20.0, 100.0), (180.0, 100.0))
    assert route.length_m > 160.0 + 1.0  # around the zone, not through it
    assert verify_route_3d(route, air).ok
    plain = level_airspace(city, FlightLevels((30.0,)))
    assert plain.fields == (None,)  # an open level: straight
    straight = LevelPlanner(plain, min_cell_m=4.0).plan((20.0, 100.0), (180.0, 100.0))
    assert straight.length_m == pytest.approx(160.0) and len(straight.waypoints) == 4


def test_endpoints_on_a_roof_or_outside_are_refused() -> None:
    city = box_city(WALL, [40.0])
    planner = LevelPlanner(level_airspace(city, FlightLevels((30.0, 60.0))), min_cell_m=2.0)
    with pytest.raises(InvalidInputError, match="column meets building b0"):
        planner.plan((100.0, 100.0), (180.0, 100.0))
    with pytest.raises(InvalidInputError, match="outside the map"):
        planner.plan((-5.0, 100.0), (180.0, 100.0))


def test_no_route_when_every_level_is_walled() -> None:
    city = box_city(WALL, [200.0])
    planner = LevelPlanner(level_airspace(city, FlightLevels((30.0, 60.0))), min_cell_m=2.0)
    with pytest.raises(NoRouteError, match="levels 30,60 m"):
        planner.plan((20.0, 100.0), (180.0, 100.0))


def test_smoothing_keeps_vertical_legs_vertical_and_never_raises_j() -> None:
    boxes = [(40, 40, 60, 60), (100, 80, 130, 200), (140, 0, 160, 90)]
    heights = [70.0, 35.0, 50.0]
    city = box_city(boxes, heights, clearance_m=1.0)
    planner = LevelPlanner(level_airspace(city, FlightLevels((30.0, 45.0, 60.0))), min_cell_m=2.0)
    rng = np.random.default_rng(3)
    for _ in range(10):
        s, g = rng.uniform(5, 195, 2), rng.uniform(5, 195, 2)
        try:
            raw = planner.plan(s, g, smooth=False)
            smooth = planner.plan(s, g)
        except (InvalidInputError, NoRouteError):
            continue
        assert smooth.objective <= raw.objective + 1e-9
        assert smooth.cost == pytest.approx(raw.cost)
        assert violates_3d(smooth.waypoints, boxes, heights, 1.0) is None  # also asserts no sloped leg


def test_tidy_waypoints_merges_vertical_legs() -> None:
    w = np.array([[0, 0, 0], [0, 0, 30], [0, 0, 30], [0, 0, 60], [5, 0, 60], [5, 0, 0]], dtype=float)
    assert tidy_waypoints(w).tolist() == [[0, 0, 0], [0, 0, 60], [5, 0, 60], [5, 0, 0]]


def test_refinement_keeps_the_ends_of_each_stretch_and_the_route_safe() -> None:
    boxes = [(60, 60, 100, 140), (120, 0, 140, 90)]
    heights = [38.0, 70.0]
    city = box_city(boxes, heights, clearance_m=1.0)
    air = level_airspace(city, FlightLevels((30.0, 45.0)))
    planner = LevelPlanner(air, min_cell_m=2.0)
    plain = planner.plan((10.0, 100.0), (190.0, 100.0))
    refined = planner.plan((10.0, 100.0), (190.0, 100.0), refine=True)
    assert refined.cost == plain.cost and refined.levels_m == plain.levels_m
    assert not np.array_equal(refined.waypoints, plain.waypoints)  # it did move something
    vertical = lambda w: [tuple(w[i, :2]) for i in range(len(w) - 1) if w[i, 2] != w[i + 1, 2]]  # noqa: E731
    assert vertical(refined.waypoints) == vertical(plain.waypoints)  # the vertical legs stay put
    assert violates_3d(refined.waypoints, boxes, heights, 1.0) is None
    assert verify_route_3d(refined, air).ok


def test_a_zone_just_below_a_level_applies_within_the_clearance() -> None:
    city = box_city([(190, 190, 195, 195)], [10.0], projection=PROJ, clearance_m=1.0)
    zone = local_zone(PROJ, (90, 0, 110, 200), upper_m=40.0)
    air = level_airspace(city, FlightLevels((40.5, 41.5)), zones=[zone], at=AT)
    assert air.zones_applied == (("Z1",), ())
    route = LevelPlanner(air, min_cell_m=4.0).plan((20.0, 100.0), (180.0, 100.0))
    assert route.levels_m == (41.5,)
    assert violates_3d(route.waypoints, [(90, 0, 110, 200)], [40.0], 1.0) is None


def test_planner_cache_decomposes_each_altitude_once() -> None:
    from skyroute.route.level_planner import LevelPlannerCache

    city = box_city(WALL, [40.0])
    cache = LevelPlannerCache(city, min_cell_m=4.0)
    a = cache.planner((30.0, 60.0))
    b = cache.planner([30.0, 45.0, 60.0])
    assert cache.planner((30.0, 60.0)) is a
    assert b.decompositions[0] is a.decompositions[0]  # 30 m decomposed once
    assert len(b.decompositions[2]) == 1  # 60 m is open (nothing reaches it): one free cell
    r = b.plan((20.0, 100.0), (180.0, 100.0))
    assert r.cost <= a.plan((20.0, 100.0), (180.0, 100.0)).cost + 1e-9  # more levels: never worse


def test_the_independent_extrusion_check_catches_what_it_must() -> None:
    """tests/level_helpers.extrusion_violation, the check of the property test and the benchmark."""
    import math

    import shapely

    from level_helpers import extrusion_violation

    hall = [shapely.Polygon([(40, -10), (60, -10), (60, 10), (40, 10)])]  # a polygon, not a box tuple
    over = [(0, 0, 0), (0, 0, 50), (100, 0, 50), (100, 0, 0)]
    through = [(0, 0, 0), (0, 0, 30), (100, 0, 30), (100, 0, 0)]
    assert extrusion_violation(over, hall, [40.0], [0.0], 1.0) is None
    assert extrusion_violation(through, hall, [40.0], [0.0], 1.0) == (1, 0)
    assert extrusion_violation(over, hall, [49.5], [0.0], 1.0) == (1, 0)  # within the clearance above it
    assert extrusion_violation(over, hall, [math.inf], [0.0], 0.0) == (1, 0)  # unknown height: no top
    assert extrusion_violation(through, hall, [60.0], [35.0], 1.0) is None  # under a bridge's deck
    beside = [(0, 12, 0), (0, 12, 30), (100, 12, 30), (100, 12, 0)]  # 2 m from the wall at 30 m
    assert extrusion_violation(beside, hall, [40.0], [0.0], 1.0) is None
    assert extrusion_violation(beside, hall, [40.0], [0.0], 2.5) == (1, 0)
    climb_in = [(50, 0, 45), (50, 0, 30)]  # a vertical leg down into the roof
    assert extrusion_violation(climb_in, hall, [40.0], [0.0], 0.0) == (0, 0)
    with pytest.raises(AssertionError, match="sloped"):
        extrusion_violation([(0, 0, 0), (100, 0, 50)], hall, [40.0], [0.0], 1.0)
