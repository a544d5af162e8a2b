"""Properties of the flight-level planner (issue 24) on random small cities.

- the multi-level optimum J is never worse than the best single-level route of the same stack
  (each single-level route with its take-off, climb and landing is a path of the full graph);
- no 3D route enters a building's extruded footprint (plus clearance), checked by an independent
  shapely test (tests/level_helpers.py), not the planner's own predicate.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from level_helpers import box_city, violates_3d
from skyroute._errors import InvalidInputError, NoRouteError
from skyroute.map.level import FlightLevels
from skyroute.map.level_airspace import level_airspace
from skyroute.route.level_planner import LevelPlanner
from skyroute.route.verify3d import verify_route_3d

cfg = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
optimum_cfg = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
# 25 cities x 6 free start/goal pairs: 150 queries, each against every single level of its stack

ALL_LEVELS = (20.0, 35.0, 50.0, 70.0)


@st.composite
def cities(draw):  # type: ignore[no-untyped-def]
    n = draw(st.integers(1, 7))
    boxes, heights = [], []
    for _ in range(n):
        x, y = draw(st.floats(20, 160)), draw(st.floats(20, 160))
        wx, wy = draw(st.floats(5, 40)), draw(st.floats(5, 40))
        boxes.append((x, y, min(x + wx, 195.0), min(y + wy, 195.0)))
        heights.append(draw(st.sampled_from([10.0, 25.0, 40.0, 60.0, 90.0])) + draw(st.floats(0, 5)))
    levels = draw(st.lists(st.sampled_from(ALL_LEVELS), min_size=1, max_size=4, unique=True))
    clearance = draw(st.sampled_from([0.0, 1.0, 2.5]))
    return boxes, heights, tuple(sorted(levels)), clearance


def _free_point(rng, boxes, margin):  # type: ignore[no-untyped-def]
    """A point of the map at least ``margin`` [m] outside every box (so the query plans, mostly)."""
    for _ in range(200):
        p = rng.uniform(2.0, 198.0, 2)
        if all(
            not (x0 - margin <= p[0] <= x1 + margin and y0 - margin <= p[1] <= y1 + margin)
            for x0, y0, x1, y1 in boxes
        ):
            return p
    return rng.uniform(2.0, 198.0, 2)  # a crowded city: the planner refuses the point, skipped below


@optimum_cfg
@given(cities(), st.integers(0, 2**31 - 1))
def test_levels_never_worse_than_one_level_and_never_collide(scene, seed):
    boxes, heights, levels, clearance = scene
    city = box_city(boxes, heights, clearance_m=clearance)
    air = level_airspace(city, FlightLevels(levels))
    planner = LevelPlanner(air, min_cell_m=2.0)
    rng = np.random.default_rng(seed)
    for _ in range(6):
        s, g = _free_point(rng, boxes, clearance + 2.0), _free_point(rng, boxes, clearance + 2.0)
        try:
            route = planner.plan(s, g)
        except (InvalidInputError, NoRouteError):
            continue  # an endpoint in or beside a building, or shut in
        assert violates_3d(route.waypoints, boxes, heights, clearance) is None
        assert verify_route_3d(route, air).ok
        assert route.waypoints[0, 2] == 0.0 and route.waypoints[-1, 2] == 0.0
        assert np.allclose(route.waypoints[0, :2], s) and np.allclose(route.waypoints[-1, :2], g)
        assert route.objective <= route.cost * (1 + 1e-9) + 1e-9
        singles = []
        for z in levels:
            try:
                one = planner.plan_single_level(s, g, z)
            except NoRouteError:
                continue
            assert violates_3d(one.waypoints, boxes, heights, clearance) is None
            singles.append(one.cost)
        if singles:
            assert route.cost <= min(singles) * (1 + 1e-3) + 1e-9


@st.composite
def zone_scenes(draw):  # type: ignore[no-untyped-def]
    boxes, heights, levels, _ = draw(cities())
    zones = []
    for i in range(draw(st.integers(1, 3))):
        x, y = draw(st.floats(10, 150)), draw(st.floats(10, 150))
        w, h = draw(st.floats(10, 60)), draw(st.floats(10, 60))
        lo = draw(st.sampled_from([0.0, 25.0, 40.0]))
        hi = lo + draw(st.sampled_from([10.0, 30.0, 100.0]))
        zones.append(((x, y, min(x + w, 195.0), min(y + h, 195.0)), lo, hi, f"Z{i}"))
    return boxes, heights, levels, zones


@cfg
@given(zone_scenes(), st.integers(0, 2**31 - 1))
def test_no_route_enters_a_zone_band(scene, seed):  # type: ignore[no-untyped-def]
    from level_helpers import local_zone
    from skyroute.map.projection import LocalProjection

    boxes, heights, levels, zones = scene
    proj = LocalProjection.from_center(24.94, 60.17)
    city = box_city(boxes, heights, clearance_m=1.0, projection=proj)
    zs = [local_zone(proj, b, lower_m=lo, upper_m=hi, ident=name) for b, lo, hi, name in zones]
    air = level_airspace(city, FlightLevels(levels), zones=zs, at="2026-12-20T10:00Z")
    planner = LevelPlanner(air, min_cell_m=2.0)
    rng = np.random.default_rng(seed)
    for _ in range(5):
        s, g = rng.uniform(2.0, 198.0, 2), rng.uniform(2.0, 198.0, 2)
        try:
            route = planner.plan(s, g)
        except (InvalidInputError, NoRouteError):
            continue
        assert violates_3d(route.waypoints, boxes, heights, 1.0) is None
        zone_boxes = [b for b, _, _, _ in zones]
        # zones as extruded boxes between their limits (the projection round trip moves them by
        # far less than the 1e-6 m slack of the independent check)
        assert (
            violates_3d(
                route.waypoints,
                zone_boxes,
                [hi for _, _, hi, _ in zones],
                1.0,
                bottoms=[lo for _, lo, _, _ in zones],
            )
            is None
        )
