"""Saved level builds: the round trip plans the same routes; a changed file is refused."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

from level_helpers import box_city, local_zone
from skyroute._errors import InvalidInputError
from skyroute.decomposition.level_build import is_level_build, load_level_build, save_level_build
from skyroute.map.level import FlightLevels
from skyroute.map.level_airspace import level_airspace
from skyroute.map.projection import LocalProjection
from skyroute.route.level_planner import LevelPlanner

PROJ = LocalProjection.from_center(24.94, 60.17)


def test_round_trip_plans_the_same_routes(tmp_path) -> None:  # type: ignore[no-untyped-def]
    city = box_city([(90, 0, 110, 200), (30, 30, 50, 50)], [40.0, 150.0], clearance_m=1.0, projection=PROJ)
    zone = local_zone(PROJ, (140, 20, 170, 180), upper_m=50.0)
    air = level_airspace(city, FlightLevels((30.0, 60.0, 200.0)), zones=[zone], at="2026-12-20T10:00Z")
    assert air.fields[2] is None  # nothing reaches 200 m: an open level, saved as such
    planner = LevelPlanner(air, min_cell_m=2.0)
    out = tmp_path / "levels.skyroute"
    save_level_build(out, air, planner.decompositions)
    assert is_level_build(out)
    build = load_level_build(out)
    again = LevelPlanner(build.airspace, min_cell_m=build.min_cell_m, decompositions=build.decompositions)
    assert build.airspace.levels == air.levels and build.airspace.zones_applied == air.zones_applied
    for a, b in zip(planner.decompositions, build.decompositions, strict=True):
        assert np.array_equal(a.zones, b.zones) and np.array_equal(a.risk_m, b.risk_m)
    rng = np.random.default_rng(5)
    compared = 0
    for _ in range(12):
        s, g = rng.uniform(5, 195, 2), rng.uniform(5, 195, 2)
        try:
            r1 = planner.plan(s, g)
        except Exception as exc:
            with pytest.raises(type(exc)):
                again.plan(s, g)
            continue
        r2 = again.plan(s, g)
        assert r2.cost == r1.cost and np.array_equal(r2.waypoints, r1.waypoints)
        compared += 1
    assert compared >= 3


def test_a_changed_level_build_is_refused(tmp_path) -> None:  # type: ignore[no-untyped-def]
    city = box_city([(90, 0, 110, 200)], [40.0])
    air = level_airspace(city, FlightLevels((30.0, 60.0)))
    planner = LevelPlanner(air, min_cell_m=4.0)
    out = tmp_path / "levels.skyroute"
    save_level_build(out, air, planner.decompositions)
    bad = tmp_path / "bad.skyroute"
    with zipfile.ZipFile(out) as src, zipfile.ZipFile(bad, "w") as dst:
        for info in src.infolist():
            data = src.read(info.filename)
            if info.filename == "level-0/zones.npy":
                data = data[:-1] + bytes([data[-1] ^ 1])
            dst.writestr(info, data)
    with pytest.raises(InvalidInputError, match="changed after it was written"):
        load_level_build(bad)
    assert not is_level_build(tmp_path / "missing.skyroute")
