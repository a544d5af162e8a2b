"""LocalProjection: round trips, distances against pyproj.Geod, serialisation, validation."""

from __future__ import annotations

import dataclasses
import json
import pickle

import numpy as np
import pyproj
import pytest
import shapely

from skyroute import InvalidInputError
from skyroute.map.projection import LocalProjection

CENTERS = [
    (24.9441, 60.1717),  # Helsinki
    (103.85653, 1.29821),  # Singapore, near the equator
    (-71.05727, 42.35624),  # Boston
    (-122.39745, 37.79248),  # San Francisco
    (179.9, -45.0),  # next to the antimeridian
    (10.0, 85.0),  # far north
]
GEOD = pyproj.Geod(ellps="WGS84")


def _points_around(lon: float, lat: float, rng: np.random.Generator, n: int, max_m: float):
    az = rng.uniform(-180, 180, n)
    dist = rng.uniform(0, max_m, n)
    lons, lats, _ = GEOD.fwd(np.full(n, lon), np.full(n, lat), az, dist)
    lons = (np.asarray(lons) + 180.0) % 360.0 - 180.0
    return np.column_stack([lons, lats])


@pytest.mark.parametrize("center", CENTERS)
def test_round_trip_within_1_mm(center, rng):
    proj = LocalProjection.from_center(*center)
    lonlat = _points_around(*center, rng, 500, 5000.0)
    xy = proj.to_local(lonlat)
    back = proj.to_lonlat(xy)
    # compare on the ground: geodesic distance between the original and the round trip
    _, _, err = GEOD.inv(lonlat[:, 0], lonlat[:, 1], back[:, 0], back[:, 1])
    assert np.max(err) < 1e-3


@pytest.mark.parametrize("center", CENTERS)
def test_distances_match_geodesics_within_0_1_percent_to_5_km(center, rng):
    proj = LocalProjection.from_center(*center)
    a = _points_around(*center, rng, 400, 5000.0)
    b = _points_around(*center, rng, 400, 5000.0)
    _, _, geodesic = GEOD.inv(a[:, 0], a[:, 1], b[:, 0], b[:, 1])
    planar = np.hypot(*(proj.to_local(a) - proj.to_local(b)).T)
    far = geodesic > 1.0
    rel = np.abs(planar[far] - geodesic[far]) / geodesic[far]
    assert rel.max() < 1e-3
    # and from the centre the projection is exact (azimuthal equidistant)
    _, _, radial = GEOD.inv(np.full(len(a), center[0]), np.full(len(a), center[1]), a[:, 0], a[:, 1])
    assert np.allclose(np.hypot(*proj.to_local(a).T), radial, rtol=1e-9, atol=1e-6)


def test_axes_point_east_and_north():
    proj = LocalProjection.from_center(24.9441, 60.1717)
    assert np.allclose(proj.to_local([24.9441, 60.1717]), [0.0, 0.0], atol=1e-9)
    x, y = proj.to_local([24.9441, 60.1807])
    assert abs(x) < 1e-6 and 1000 < y < 1005
    x, y = proj.to_local([24.9541, 60.1717])
    assert 550 < x < 560 and abs(y) < 5


def test_single_point_and_array_shapes():
    proj = LocalProjection.from_center(0.0, 0.0)
    assert proj.to_local([0.001, 0.001]).shape == (2,)
    assert proj.to_local(np.zeros((3, 2))).shape == (3, 2)
    assert proj.to_lonlat(np.zeros((0, 2))).shape == (0, 2)
    assert proj.to_lonlat((10.0, 20.0)).shape == (2,)


def test_geometries_project_and_come_back():
    proj = LocalProjection.from_center(24.94, 60.17)
    square = shapely.box(-50, -50, 50, 50)
    ll = proj.project_geometries(square, inverse=True)
    back = proj.project_geometries(ll)
    assert back.equals_exact(square, 1e-6)
    arr = proj.project_geometries(np.array([ll, ll], dtype=object))
    assert arr.shape == (2,) and abs(arr[0].area - 10_000.0) < 1e-3


def test_serialises_to_a_small_dict_and_proj_string():
    proj = LocalProjection.from_center(103.85653, 1.29821)
    d = proj.to_dict()
    assert json.loads(json.dumps(d)) == d
    assert d["kind"] == "aeqd" and d["lon_0"] == 103.85653 and d["lat_0"] == 1.29821
    again = LocalProjection.from_dict(json.loads(json.dumps(d)))
    assert again == proj and hash(again) == hash(proj)
    assert "+proj=aeqd" in proj.proj_string and "+lon_0=103.85653" in proj.proj_string
    assert pyproj.CRS.from_user_input(d["proj"]).is_projected
    assert proj.crs.axis_info[0].unit_name == "metre"


def test_pickles_by_centre_and_is_frozen():
    proj = LocalProjection.from_center(-71.05727, 42.35624)
    again = pickle.loads(pickle.dumps(proj))
    assert again == proj
    assert np.allclose(again.to_local([-71.05, 42.36]), proj.to_local([-71.05, 42.36]))
    with pytest.raises(dataclasses.FrozenInstanceError):
        proj.lon_0 = 0.0  # type: ignore[misc]
    assert proj.center == (-71.05727, 42.35624)


@pytest.mark.parametrize(
    "lon, lat",
    [(181.0, 0.0), (-180.5, 10.0), (0.0, 90.5), (0.0, float("nan")), ("1", 2.0), (True, 0.0)],
)
def test_bad_centres_are_rejected(lon, lat):
    with pytest.raises(InvalidInputError):
        LocalProjection.from_center(lon, lat)


@pytest.mark.parametrize(
    "data",
    [{"kind": "utm", "lon_0": 0, "lat_0": 0}, {"lon_0": 0}, [0, 0], {"lon_0": 0, "lat_0": 95}],
)
def test_bad_saved_projections_are_rejected(data):
    with pytest.raises(InvalidInputError):
        LocalProjection.from_dict(data)


@pytest.mark.parametrize(
    "values",
    [np.zeros((3, 3)), [[0.0, np.nan]], [[200.0, 0.0]], [[0.0, -91.0]], "abc"],
)
def test_bad_lonlat_arrays_are_rejected(values):
    proj = LocalProjection.from_center(0.0, 0.0)
    with pytest.raises(InvalidInputError):
        proj.to_local(values)


def test_bad_xy_arrays_are_rejected():
    proj = LocalProjection.from_center(0.0, 0.0)
    with pytest.raises(InvalidInputError, match="finite"):
        proj.to_lonlat([[0.0, np.inf]])
    with pytest.raises(InvalidInputError, match="shape"):
        proj.to_lonlat([1.0, 2.0, 3.0])
