"""Solids: bands with clearance, columns, 3D segment hits and clearance."""

from __future__ import annotations

import math

import numpy as np
import shapely

from level_helpers import box_city
from skyroute.map.solid import Solids, solids_of


def _one(bottom: float = 0.0, top: float = 40.0) -> Solids:
    return Solids(np.array([shapely.box(40, -10, 60, 10)]), [bottom], [top], ("building",), ("hall",))


def test_band_mask_grows_by_the_clearance() -> None:
    s = _one(top=40.0)
    assert s.band_mask(40.0)[0] and not s.band_mask(40.5)[0]
    assert s.band_mask(40.5, clearance_m=1.0)[0] and not s.band_mask(41.5, clearance_m=1.0)[0]
    floating = _one(bottom=20.0, top=30.0)
    assert not floating.band_mask(10.0)[0] and floating.band_mask(10.0, 25.0)[0]


def test_column_clear_checks_distance_and_band() -> None:
    s = _one(top=40.0)
    pts = [(50.0, 0.0), (61.5, 0.0), (63.0, 0.0)]
    assert s.column_clear(pts, 0.0, 30.0).tolist() == [False, True, True]
    assert s.column_clear(pts, 0.0, 30.0, clearance_m=2.0).tolist() == [False, False, True]
    assert s.column_clear(pts, 45.0, 60.0, clearance_m=2.0).tolist() == [True, True, True]
    assert s.column_clear(pts, 41.0, 60.0, clearance_m=2.0).tolist() == [False, False, True]


def test_segment_hits_cut_sloped_and_vertical_legs_to_the_band() -> None:
    s = _one(top=40.0)
    assert s.segment_hits([(0, 0, 50), (100, 0, 50)]) == []
    hit = s.segment_hits([(0, 0, 30), (100, 0, 30)])
    assert len(hit) == 1 and hit[0][1] == 0 and hit[0][2][2] == 30.0
    # a slope from 1 m to 101 m crosses the hall's x range at 41..61 m: above its top of 40 m
    assert s.segment_hits([(0, 0, 1), (100, 0, 101)]) == []
    assert s.segment_hits([(0, 0, 0), (100, 0, 100)])  # touches the roof's edge at 40 m
    assert s.segment_hits([(0, 0, 0), (100, 0, 50)])  # at 20..30 m over it: inside
    assert s.segment_hits([(50, 0, 45), (50, 0, 80)]) == []
    assert s.segment_hits([(50, 0, 45), (50, 0, 80)], clearance_m=6.0)


def test_clearance_is_the_3d_distance() -> None:
    s = _one(top=40.0)
    d, label = s.clearance([(0, 0, 43), (100, 0, 43)])
    assert label == "hall" and math.isclose(d, 3.0)
    d, _ = s.clearance([(0, 20, 43), (100, 20, 43)])
    assert math.isclose(d, math.hypot(10.0, 3.0))
    assert Solids(np.empty(0, dtype=object), [], [], (), ()).clearance([(0, 0, 1)]) == (math.inf, None)


def test_solids_of_a_map_hold_every_building_with_its_height() -> None:
    city = box_city([(10, 10, 20, 20), (50, 50, 60, 60)], [15.0, 80.0])
    s = solids_of(city)
    assert len(s) == 2 and s.kinds == ("building", "building")
    assert s.top_m.tolist() == [15.0, 80.0]
