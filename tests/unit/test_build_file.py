"""The saved-build file (``skyroute build``): round trip and refusal of what is not a build."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from skyroute import InvalidInputError, decompose
from skyroute.decomposition import SavedBuild, load_build, save_build
from skyroute.map import DEFAULT_MAP_ALTITUDE_M, default_map_path, load_city


@pytest.fixture(scope="module")
def city():
    return load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=250.0)


@pytest.fixture(scope="module")
def saved(city, tmp_path_factory):
    dec = decompose(city.field, min_cell_m=4.0)
    path = tmp_path_factory.mktemp("build") / "city.skyroute"
    save_build(path, city, dec)
    return path, dec


def test_round_trip_keeps_arrays_field_and_reference(city, saved):
    path, dec = saved
    b = load_build(path)
    assert isinstance(b, SavedBuild)
    for name in ("ix", "iy", "level", "zones"):
        np.testing.assert_array_equal(getattr(b.decomposition, name), getattr(dec, name))
    assert b.decomposition.bound == dec.bound
    assert len(b.field) == len(city.field)
    for u, v in zip(b.field.units, city.field.units, strict=True):
        assert u.geometry.equals_exact(v.geometry, 1e-9)
        np.testing.assert_array_equal(u.repulsion, v.repulsion)
    assert b.altitude_m == city.altitude_m
    assert b.radius_m == city.radius_m
    lonlat = np.array([[24.94, 60.17], [24.945, 60.1705]])
    np.testing.assert_allclose(b.to_local(lonlat), city.to_local(lonlat), atol=1e-9)
    assert "saved build of" in b.summary_text()


def test_a_decomposition_without_its_map_is_refused(saved, tmp_path):
    _, dec = saved
    bare = tmp_path / "bare.skyroute"
    dec.save(bare)
    with pytest.raises(InvalidInputError, match="without its map"):
        load_build(bare)


def test_a_corrupted_map_member_is_named(saved, tmp_path):
    path, _ = saved
    bad = tmp_path / "bad.skyroute"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename.endswith("map.json"):
                meta = json.loads(data)
                meta["format"] = "something else"
                data = json.dumps(meta).encode()
            dst.writestr(item, data)
    with pytest.raises(InvalidInputError, match=r"map\.json"):
        load_build(bad)


def test_a_file_that_is_not_a_zip_is_refused(tmp_path):
    p = tmp_path / "x.skyroute"
    p.write_bytes(b"PK\x03\x04 but not really a zip")
    with pytest.raises(InvalidInputError):
        load_build(p)
