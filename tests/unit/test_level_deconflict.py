"""Timed 3D routes over flight levels and their deconfliction (issue 25 with the levels of issue 24).

A level route's schedule times the vertical legs by the climb and descent rates; its own volumes
follow its altitudes; :func:`deconflict_levels` gets out of a conflict by a level change, a
detour or a later departure, and every accepted flight is checked by the independent 4D test of
``tests/fourd_helpers.py`` (raw JSON, shapely, no skyroute index or volume code).
"""

from __future__ import annotations

import datetime as dt
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from skyroute.airspace.conflict import Buffers, IntentIndex, own_volumes
from skyroute.airspace.deconflict import ConflictError
from skyroute.airspace.intent import read_intents
from skyroute.airspace.level_deconflict import ObstaclePlanners, deconflict_levels
from skyroute.export.route3d import route3d_gpx
from skyroute.map.level import FlightLevels
from skyroute.map.level_airspace import level_airspace
from skyroute.map.projection import LocalProjection
from skyroute.route.checked import check_level_route, checked_level_route
from skyroute.route.level_planner import LevelPlanner
from skyroute.route.schedule import Schedule

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from fourd_helpers import flight_hits, leg_times
from level_helpers import box_city

T0 = dt.datetime(2026, 12, 22, 10, tzinfo=dt.UTC)
PROJ = LocalProjection.from_center(24.94, 60.17)
EXTENT = (0.0, 0.0, 400.0, 300.0)
# a 45 m wall across the map with a gap at y 140-160 (a 30 m flight goes through, 60 m over)
BOXES = [(190, 0, 210, 140), (190, 160, 210, 300), (80, 40, 110, 70), (290, 220, 320, 260)]
HEIGHTS = [45.0, 45.0, 20.0, 50.0]
START, GOAL = np.array([40.0, 150.0]), np.array([360.0, 150.0])
BUF = Buffers(lateral_m=5.0, vertical_m=5.0, time_s=10.0)


@pytest.fixture(scope="module")
def planner():
    city = box_city(BOXES, HEIGHTS, extent=EXTENT, projection=PROJ)
    return LevelPlanner(level_airspace(city, FlightLevels((30.0, 60.0))), min_cell_m=2.0)


@pytest.fixture(scope="module")
def planners(planner):
    return ObstaclePlanners(planner)


def rfc(s: float) -> dict:
    return {
        "value": (T0 + dt.timedelta(seconds=float(s))).isoformat().replace("+00:00", "Z"),
        "format": "RFC3339",
    }


def box_intent(ident, xy, r, t0, t1, *, lo=0.0, hi=200.0, priority=0, state="Accepted"):
    x, y = xy
    ll = PROJ.to_lonlat(np.array([[x - r, y - r], [x + r, y - r], [x + r, y + r], [x - r, y + r]]))
    vol = {
        "volume": {
            "outline_polygon": {"vertices": [{"lng": float(a), "lat": float(b)} for a, b in ll]},
            "altitude_lower": {"value": float(lo), "reference": "W84", "units": "M"},
            "altitude_upper": {"value": float(hi), "reference": "W84", "units": "M"},
        },
        "time_start": rfc(t0),
        "time_end": rfc(t1),
    }
    return {
        "reference": {
            "id": ident,
            "manager": "other",
            "uss_availability": "Normal",
            "version": 1,
            "state": state,
            "time_start": rfc(t0),
            "time_end": rfc(t1),
            "uss_base_url": "https://other.example",
            "subscription_id": "s",
        },
        "details": {"volumes": [vol], "off_nominal_volumes": [], "priority": priority},
    }


def index_of(objs):
    return IntentIndex(read_intents(objs), PROJ, ground_wgs84_m=0.0)


def accepted(d, objs, planner, *, priority=0):
    """The flight meets no counted intent (independent test) and clears the buildings in 3D."""
    from skyroute.route.verify3d import verify_route_3d

    assert flight_hits(d, objs, PROJ.to_local, priority=priority, buffers=BUF) == []
    assert verify_route_3d(d.route.waypoints, planner.airspace).ok


def test_a_level_route_is_timed_leg_by_leg(planner):
    c = checked_level_route(planner, START, GOAL, schedule=Schedule(T0), names=("from", "to"))
    w = c.waypoints_m
    p = c.properties
    assert len(p["times"]) == len(w) and w[0, 2] == 0 and w[-1, 2] == 0
    expected = leg_times(w, speed=15.0, climb=3.0, descent=1.5)
    got = [(dt.datetime.fromisoformat(t.replace("Z", "+00:00")) - T0).total_seconds() for t in p["times"]]
    assert np.allclose(got, expected, atol=2e-3)
    assert p["depart"] == p["times"][0] and p["arrive"] == p["times"][-1]
    assert got[1] == pytest.approx(w[1, 2] / 3.0, abs=2e-3)  # the take-off climbs at 3 m/s
    own = own_volumes(c.timed, BUF)
    assert len(own) == len(w) - 1
    for k in range(len(w) - 1):  # each leg's altitude band follows the route
        assert (
            own.altitude_m[k, 0] == min(w[k, 2], w[k + 1, 2]) - 5
            and own.altitude_m[k, 1] == max(w[k, 2], w[k + 1, 2]) + 5
        )


def test_gpx_of_a_timed_level_route_carries_a_time_per_point(planner):
    c = checked_level_route(planner, START, GOAL, schedule=Schedule(T0))
    text = route3d_gpx(c.waypoints_lonlat, c.waypoints_m[:, 2], properties=c.properties)
    ns = {"g": "http://www.topografix.com/GPX/1/1"}
    times = [e.text for e in ET.fromstring(text).findall(".//g:rtept/g:time", ns)]
    assert times == c.properties["times"] and len(times) == len(c.waypoints_m)


def test_nothing_in_the_way_changes_nothing(planner, planners):
    far = [box_intent("far", (380, 20), 10, -600, 7200)]
    d = deconflict_levels(planners, START, GOAL, index_of(far), Schedule(T0))
    base = planner.plan(START, GOAL)
    assert d.strategy == "none" and d.delay_s == 0 and np.array_equal(d.route.waypoints, base.waypoints)


def test_a_volume_in_the_routes_band_is_left_by_a_level_change(planner, planners):
    base = planner.plan(START, GOAL)
    assert base.levels_m == (30.0,)  # through the gap in the wall
    objs = [box_intent("band", (150, 150), 100, -600, 7200, lo=22, hi=38)]  # shuts the gap at 30 m
    d = deconflict_levels(planners, START, GOAL, index_of(objs), Schedule(T0), buffers=BUF)
    assert d.strategy == "level" and d.route.levels_m == (60.0,) and d.avoided == ()
    accepted(d, objs, planner)
    above = [box_intent("above", (150, 150), 100, -600, 7200, lo=52, hi=68)]  # not in the route's band
    assert (
        deconflict_levels(planners, START, GOAL, index_of(above), Schedule(T0), buffers=BUF).strategy
        == "none"
    )


def test_a_tall_volume_while_active_is_detoured_around(planner, planners):
    objs = [box_intent("tall", (120, 150), 15, -600, 7200)]  # every altitude, all morning
    d = deconflict_levels(planners, START, GOAL, index_of(objs), Schedule(T0), buffers=BUF)
    assert d.strategy == "detour" and d.avoided == ("tall",)
    accepted(d, objs, planner)


def test_a_short_window_is_waited_out_when_that_is_cheaper(planner, planners):
    objs = [box_intent("brief", (200, 150), 250, -600, 30)]  # the whole map, closes 30 s after departure
    d = deconflict_levels(
        planners, START, GOAL, index_of(objs), Schedule(T0), depart_within_s=600, step_s=30, buffers=BUF
    )
    assert d.strategy == "delay" and 0 < d.delay_s <= 120
    accepted(d, objs, planner)


def test_an_intent_over_the_goal_is_no_way_out_and_named(planners):
    objs = [box_intent("over-goal", tuple(GOAL), 20, -600, 7200)]
    with pytest.raises(ConflictError, match="over-goal") as info:
        deconflict_levels(planners, START, GOAL, index_of(objs), Schedule(T0), buffers=BUF)
    assert {c.intent_id for c in info.value.conflicts} == {"over-goal"}


def test_lower_priority_and_ended_intents_change_nothing(planner, planners):
    objs = [box_intent("low", (120, 150), 15, -600, 7200, priority=0),
            box_intent("ended", (250, 150), 15, -7200, -3600, priority=5)]  # fmt: skip
    d = deconflict_levels(planners, START, GOAL, index_of(objs), Schedule(T0), priority=1)
    assert d.strategy == "none"


def test_the_written_route_is_checked_on_the_airspace_without_intents(planner, planners):
    objs = [box_intent("tall", (120, 150), 15, -600, 7200)]
    d = deconflict_levels(planners, START, GOAL, index_of(objs), Schedule(T0), buffers=BUF)
    c = check_level_route(d.route, planner.airspace, schedule=d.timed.schedule)
    assert c.ok and len(c.properties["times"]) == len(c.waypoints_m)
    assert index_of(objs).conflicts(own_volumes(c.timed, Buffers()), priority=0) == []


@pytest.mark.parametrize("seed", range(10))
def test_random_level_deconfliction_never_intersects(planner, planners, seed):
    rng = np.random.default_rng(seed)
    base = planner.plan(START, GOAL)
    objs = []
    for i in range(int(rng.integers(1, 5))):
        p = base.waypoints[int(rng.integers(1, len(base.waypoints) - 1)), :2] + rng.uniform(-40, 40, 2)
        a = float(rng.uniform(-30, 40))  # opens before or during the flight, may close during it
        lo = float(rng.uniform(0, 60))
        objs.append(
            box_intent(
                f"r{i}",
                p,
                float(rng.uniform(5, 25)),
                a,
                a + float(rng.uniform(10, 120)),
                lo=lo,
                hi=lo + float(rng.uniform(5, 40)),
                priority=int(rng.integers(0, 2)),
            )
        )
    prio = int(rng.integers(0, 2))
    try:
        d = deconflict_levels(
            planners,
            START,
            GOAL,
            index_of(objs),
            Schedule(T0),
            priority=prio,
            depart_within_s=300,
            step_s=30,
            buffers=BUF,
        )
    except ConflictError as exc:
        assert exc.conflicts
        return
    accepted(d, objs, planner, priority=prio)
