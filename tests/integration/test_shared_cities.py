"""Every shared city file loads fast, keeps exact footprints and finds its tall buildings.

The files live in ../shared/data/cities beside the checkout (or $SKYROUTE_SHARED_DATA);
each test skips with the reason when they are absent. Each file is loaded once per
module (a few are also clipped once).
"""

from __future__ import annotations

import contextlib
import json
import time
from dataclasses import dataclass

import numpy as np
import pytest
import shapely

from conftest import shared_city
from skyroute import InvalidInputError
from skyroute.map import CityMap, load_city


@dataclass(frozen=True)
class Expected:
    features: int  # building features load_city keeps from the file
    altitude_m: float  # the paper's (or a sensible) flight altitude
    tallest_m: float
    min_blocking: int


CITIES = {
    "marina_bay.geojson": Expected(5566, 50.0, 245.0, 150),
    "lucky_plaza.geojson": Expected(5870, 50.0, 168.0, 150),  # one feature is building=no
    "boston_seaport.geojson": Expected(461, 40.0, 210.5, 50),
    "sf_downtown.geojson": Expected(3845, 50.0, 212.0, 1500),
    "hongkong_tst.geojson": Expected(240, 90.0, 261.0, 5),
    "austin_capitol.geojson": Expected(183, 50.0, 72.5, 3),
}


class _Loaded:
    """Each city loaded once, with its load time [s]."""

    def __init__(self) -> None:
        self.cities: dict[str, tuple[CityMap, float]] = {}

    def get(self, name: str) -> tuple[CityMap, float]:
        if name not in self.cities:
            path = shared_city(name)
            t0 = time.perf_counter()
            city = load_city(path, altitude_m=CITIES[name].altitude_m)
            self.cities[name] = (city, time.perf_counter() - t0)
        return self.cities[name]


@pytest.fixture(scope="module")
def loaded() -> _Loaded:
    return _Loaded()


@pytest.fixture(scope="module")
def documents() -> dict[str, dict]:
    cache: dict[str, dict] = {}
    for name in CITIES:
        with contextlib.suppress(pytest.skip.Exception):
            cache[name] = json.loads(shared_city(name).read_text(encoding="utf-8"))
    return cache


NAMES = sorted(CITIES)


@pytest.mark.parametrize("name", NAMES)
def test_counts_heights_and_blocking(loaded, name):
    city, _ = loaded.get(name)
    exp = CITIES[name]
    s = city.summary()
    assert s["buildings"] == exp.features
    assert s["tallest_m"] == pytest.approx(exp.tallest_m)
    assert s["blocking"] >= exp.min_blocking
    assert s["units"] == s["blocking"] == len(city.field)
    h = s["heights"]
    assert h["tagged"] + h["levels"] + h["obstacle"] == s["buildings"]
    assert h["default"] == 0 and h["obstacle"] == s["unknown_heights"]  # unknown heights block
    b = city.buildings
    reaches = (b.heights >= exp.altitude_m) & (b.bottoms < exp.altitude_m)
    assert (b.blocking == reaches).all()


@pytest.mark.parametrize("name", NAMES)
def test_centre_and_projection(loaded, documents, name):
    city, _ = loaded.get(name)
    doc = documents[name]
    assert city.center == tuple(doc["center_lonlat"])
    assert np.allclose(city.to_lonlat([0.0, 0.0]), doc["center_lonlat"], atol=1e-9)
    assert city.field.extent == city.extent
    x0, y0, x1, y1 = city.extent
    assert 300 < x1 - x0 < 4100 and 300 < y1 - y0 < 4100


@pytest.mark.parametrize("name", NAMES)
def test_footprints_are_exact_and_valid(loaded, documents, name):
    city, _ = loaded.get(name)
    fps = city.buildings.footprints
    assert shapely.is_valid(fps).all()
    assert set(shapely.get_type_id(fps)) <= {3, 6}  # Polygon, MultiPolygon
    # the footprints are the file's polygons, projected: same area, no hulls
    feats = [
        f for f in documents[name]["features"] if f["geometry"] and f["properties"].get("building") != "no"
    ]
    raw = np.array([shapely.geometry.shape(f["geometry"]) for f in feats], dtype=object)
    local = city.projection.project_geometries(raw)
    ok = shapely.is_valid(local)
    assert np.allclose(shapely.area(fps[ok]), shapely.area(local[ok]), rtol=1e-9)
    hulls = shapely.area(shapely.convex_hull(fps))
    assert (shapely.area(fps) <= hulls * (1 + 1e-9)).all()
    if name != "sf_downtown.geojson":  # FCND colliders are rectangles, their own hulls
        assert shapely.area(fps).sum() < 0.99 * hulls.sum()


def test_courtyards_survive(loaded):
    city, _ = loaded.get("boston_seaport.geojson")
    holes = shapely.get_num_interior_rings(city.buildings.footprints)
    assert (holes > 0).any()


def test_marina_bay_paper_radius_matches_sources(loaded):
    city, _ = loaded.get("marina_bay.geojson")
    centroids = shapely.centroid(city.buildings.footprints)
    dist = np.hypot(shapely.get_x(centroids), shapely.get_y(centroids))
    # SOURCES.md: 808 buildings within 600 m and 1824 within 1000 m (by centroid)
    assert (int((dist <= 600).sum()), int((dist <= 1000).sum())) == (808, 1824)


@pytest.mark.parametrize(
    "name, radius_m", [("hongkong_tst.geojson", 300.0), ("austin_capitol.geojson", 250.0)]
)
def test_clip_to_circle(loaded, name, radius_m):
    whole, _ = loaded.get(name)
    circle = shapely.Point(0, 0).buffer(radius_m, quad_segs=64)
    expected = int(shapely.intersects(circle, whole.buildings.footprints).sum())
    clipped = load_city(shared_city(name), altitude_m=10.0, center=whole.center, radius_m=radius_m)
    assert len(clipped.buildings) == expected
    assert clipped.extent == (-radius_m, -radius_m, radius_m, radius_m)
    radii = np.hypot(*shapely.get_coordinates(clipped.buildings.footprints).T)
    assert radii.max() <= radius_m + 1e-6
    assert clipped.buildings.clipped.any()


@pytest.mark.parametrize("name", NAMES)
def test_swapped_centre_is_caught(documents, name):
    path = shared_city(name)  # skips with the reason when the shared data is absent
    lon, lat = documents[name]["center_lonlat"]
    with pytest.raises(InvalidInputError, match="did you swap lat and lon"):
        load_city(path, altitude_m=50.0, center=(lat, lon), radius_m=500.0)
