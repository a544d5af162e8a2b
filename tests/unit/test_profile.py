"""The altitude profile figure."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from level_helpers import box_city
from skyroute.map.level import FlightLevels
from skyroute.map.level_airspace import level_airspace
from skyroute.route.level_planner import LevelPlanner
from skyroute.viz.profile import profile_figure, route_profile


def test_profile_shows_the_buildings_under_the_route() -> None:
    boxes = [(90, 0, 110, 200), (150, 90, 160, 110)]
    city = box_city(boxes, [40.0, 12.0])
    air = level_airspace(city, FlightLevels((30.0, 60.0)))
    route = LevelPlanner(air, min_cell_m=2.0).plan((20.0, 100.0), (180.0, 100.0))
    s, z = route_profile(route)
    assert s[0] == 0.0 and s[-1] == pytest.approx(route.length_m) and z.max() == 60.0
    assert np.all(np.diff(s) >= 0)
    fig = profile_figure(route, air)
    bars = fig.axes[0].patches
    assert len(bars) == 2  # the wall and the low building the track crosses
    heights = sorted(round(b.get_height(), 6) for b in bars)
    assert heights == [12.0, 40.0]
