"""Integration: plan on every shared city at 50 m; no route may touch a blocking footprint.

The collision check is exact (shapely, local CRS) against the original
footprints of the city's building table, not against the risk field.
"""

from __future__ import annotations

import zlib

import numpy as np
import pytest
import shapely

import skyroute
from conftest import shared_city
from skyroute.map import load_city

CITIES = [
    "austin_capitol.geojson",
    "boston_seaport.geojson",
    "hongkong_tst.geojson",
    "lucky_plaza.geojson",
    "marina_bay.geojson",
    "sf_downtown.geojson",
]
N_QUERIES = 100


def free_pairs(city, n: int, seed: int, min_sep_m: float = 200.0):
    rng = np.random.default_rng(seed)
    xmin, ymin, xmax, ymax = city.extent
    r = city.radius_m
    pairs = []
    while len(pairs) < n:
        pts = rng.uniform([xmin, ymin], [xmax, ymax], (4000, 2))
        if r is not None:
            pts = pts[np.hypot(*pts.T) <= 0.98 * r]
        pts = pts[np.asarray(city.field.risk(pts)) <= 0.2]
        for a, b in zip(pts[0::2], pts[1::2], strict=False):
            if np.hypot(*(a - b)) >= min_sep_m and len(pairs) < n:
                pairs.append((a, b))
    return pairs


@pytest.mark.parametrize("name", CITIES)
@pytest.mark.parametrize("bound", ["exact"])
def test_routes_on_shared_city_never_touch_blocking_buildings(name, bound):
    path = shared_city(name)
    radius = 1000.0 if name in ("lucky_plaza.geojson", "marina_bay.geojson") else None
    city = load_city(path, altitude_m=50.0, radius_m=radius)
    dec = skyroute.decompose(city.field, min_cell_m=2.0, bound=bound)
    planner = skyroute.Planner(dec)
    blocking = city.buildings.footprints[city.buildings.blocking]
    assert len(blocking) > 0
    tree = shapely.STRtree(blocking)
    pairs = free_pairs(city, N_QUERIES, seed=zlib.crc32(name.encode()))
    routes = planner.plan_many(pairs)
    assert len(routes) == N_QUERIES
    for (a, b), route in zip(pairs, routes, strict=True):
        assert isinstance(route, skyroute.Route)
        w = route.waypoints
        np.testing.assert_array_equal(w[0], a)
        np.testing.assert_array_equal(w[-1], b)
        hits = tree.query(shapely.LineString(w), predicate="intersects")
        assert len(hits) == 0, (
            f"route {a} -> {b} touches building(s) {city.buildings.ids[city.buildings.blocking][hits]}"
        )
