"""Strategic deconfliction: detours around volumes while active, later departures, refusals;
every accepted flight checked by an independent 4D intersection (no index, no planner code)."""

from __future__ import annotations

import datetime as dt
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely

import skyroute
from skyroute.airspace import LiveAirspace
from skyroute.airspace.conflict import Buffers, IntentIndex
from skyroute.airspace.deconflict import ConflictError, deconflict
from skyroute.airspace.intent import read_intents
from skyroute.route.schedule import Schedule

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from fourd_helpers import flight_hits

T0 = dt.datetime(2026, 12, 22, 10, tzinfo=dt.UTC)
ALT = 20.0


@pytest.fixture(scope="module")
def city():
    return skyroute.load_city(
        skyroute.default_map_path(), altitude_m=ALT, radius_m=300.0, unknown_height="default"
    )


@pytest.fixture(scope="module")
def live(city):
    return LiveAirspace(city, min_cell_m=4.0, at="2026-12-22T10:00Z")


@pytest.fixture(scope="module")
def ends(city, live):
    start, goal = city.to_local([(24.9410, 60.1700), (24.9475, 60.1730)])
    base = live.plan(start, goal, snap_m=25)
    return base.start, base.goal, base


def t(s: float) -> dict:
    return {"value": (T0 + dt.timedelta(seconds=s)).isoformat().replace("+00:00", "Z"), "format": "RFC3339"}


def box_intent(city, ident, xy, r, t0, t1, *, lo=0.0, hi=100.0, priority=0):
    x, y = xy
    ll = city.to_lonlat(np.array([[x - r, y - r], [x + r, y - r], [x + r, y + r], [x - r, y + r]]))
    vol = {
        "volume": {
            "outline_polygon": {"vertices": [{"lng": float(a), "lat": float(b)} for a, b in ll]},
            "altitude_lower": {"value": lo, "reference": "W84", "units": "M"},
            "altitude_upper": {"value": hi, "reference": "W84", "units": "M"},
        },
        "time_start": t(t0),
        "time_end": t(t1),
    }
    return {
        "reference": {
            "id": ident,
            "manager": "other",
            "uss_availability": "Normal",
            "version": 1,
            "state": "Accepted",
            "time_start": t(t0),
            "time_end": t(t1),
            "uss_base_url": "https://other.example",
            "subscription_id": "s",
        },
        "details": {"volumes": [vol], "off_nominal_volumes": [], "priority": priority},
    }


def midpoint(route):
    w = route.waypoints
    seg = np.hypot(*np.diff(w, axis=0).T)
    c = np.r_[0, np.cumsum(seg)]
    k = int(np.searchsorted(c, c[-1] / 2))
    f = (c[-1] / 2 - c[k - 1]) / seg[k - 1]
    return w[k - 1] + f * (w[k] - w[k - 1]), c[-1] / 2


def independent_conflicts(result, objs, city, *, priority, ground=0.0):
    """Brute force 4D intersection of the flight's volumes with every intent volume (no index)."""
    hits = []
    for obj in objs:
        if obj["details"]["priority"] < priority:
            continue
        for v in obj["details"]["volumes"]:
            ring = [(p["lng"], p["lat"]) for p in v["volume"]["outline_polygon"]["vertices"]]
            poly = shapely.Polygon(city.to_local(np.array(ring)))
            lo = v["volume"]["altitude_lower"]["value"] - ground
            hi = v["volume"]["altitude_upper"]["value"] - ground
            a = dt.datetime.fromisoformat(v["time_start"]["value"]).timestamp()
            b = dt.datetime.fromisoformat(v["time_end"]["value"]).timestamp()
            own = result.volumes
            for k in range(len(own)):
                if (
                    own.shapes[k].intersects(poly)
                    and own.altitude_m[k, 0] <= hi
                    and own.altitude_m[k, 1] >= lo
                    and own.time_s[k, 0] <= b
                    and own.time_s[k, 1] >= a
                ):
                    hits.append((obj["reference"]["id"], k))
    return hits


def test_nothing_in_the_way_changes_nothing(city, live, ends):
    start, goal, base = ends
    mid, _ = midpoint(base)
    late = [box_intent(city, "later", mid, 40, 4000, 5000)]  # window far after the flight
    index = IntentIndex(read_intents(late), city.projection, ground_wgs84_m=0.0)
    d = deconflict(live, start, goal, index, Schedule(T0), altitude_m=ALT)
    assert d.strategy == "none" and d.delay_s == 0
    assert np.array_equal(d.route.waypoints, base.waypoints)


def test_a_volume_on_the_route_while_active_is_detoured(city, live, ends):
    start, goal, base = ends
    mid, _ = midpoint(base)
    objs = [box_intent(city, "block", mid, 30, 0, 1800)]
    index = IntentIndex(read_intents(objs), city.projection, ground_wgs84_m=0.0)
    d = deconflict(live, start, goal, index, Schedule(T0), altitude_m=ALT, depart_within_s=600)
    assert d.strategy == "detour" and d.avoided == ("block",)
    assert d.route.length_m > base.length_m
    assert independent_conflicts(d, objs, city, priority=0) == []
    # and from the route and schedule alone (tests/fourd_helpers.py: no skyroute volume code)
    assert flight_hits(d, objs, city.to_local, priority=0, buffers=Buffers(), altitude_m=ALT) == []
    assert skyroute.verify_route(d.route.waypoints, city).ok
    assert not live.zones  # the temporary obstacles are gone again


def test_a_short_window_is_waited_out_when_that_is_cheaper(city, live, ends):
    start, goal, base = ends
    mid, along = midpoint(base)
    eta = 20 / 3 + along / 15  # climb to 20 m at 3 m/s, then cruise at 15 m/s
    # a wide volume across the whole map, active only for a minute around our ETA at its centre
    objs = [box_intent(city, "burst", mid, 400, eta - 30, eta + 30)]
    index = IntentIndex(read_intents(objs), city.projection, ground_wgs84_m=0.0)
    with pytest.raises(ConflictError) as info:
        deconflict(live, start, goal, index, Schedule(T0), altitude_m=ALT)
    assert "burst" in str(info.value) and info.value.conflicts
    d = deconflict(live, start, goal, index, Schedule(T0), altitude_m=ALT, depart_within_s=900, step_s=30)
    assert d.strategy == "delay" and 0 < d.delay_s <= 900
    assert independent_conflicts(d, objs, city, priority=0) == []


def test_priority_and_altitude_decide_what_counts(city, live, ends):
    start, goal, base = ends
    mid, _ = midpoint(base)
    objs = [
        box_intent(city, "low-priority", mid, 30, 0, 1800, priority=0),
        box_intent(city, "above-us", mid, 30, 0, 1800, lo=60, hi=120, priority=5),
    ]
    index = IntentIndex(read_intents(objs), city.projection, ground_wgs84_m=0.0)
    d = deconflict(live, start, goal, index, Schedule(T0), altitude_m=ALT, priority=1)
    assert d.strategy == "none"
    assert independent_conflicts(d, objs, city, priority=1) == []


def test_no_way_out_names_the_intents(city, live, ends):
    start, goal, _ = ends
    objs = [box_intent(city, "over-the-start", start, 20, 0, 7200)]  # take-off is inside it
    index = IntentIndex(read_intents(objs), city.projection, ground_wgs84_m=0.0)
    with pytest.raises(ConflictError, match="over-the-start") as info:
        deconflict(live, start, goal, index, Schedule(T0), altitude_m=ALT, depart_within_s=600, step_s=120)
    assert "within 600 s" in str(info.value)
    assert {c.intent_id for c in info.value.conflicts} == {"over-the-start"}


@pytest.mark.parametrize("seed", range(12))
def test_random_deconfliction_never_intersects(city, live, ends, seed):
    rng = np.random.default_rng(seed)
    start, goal, base = ends
    objs = []
    for i in range(int(rng.integers(1, 6))):
        p = base.waypoints[rng.integers(0, len(base.waypoints))] + rng.uniform(-60, 60, 2)
        a = float(rng.uniform(-60, 120))
        objs.append(
            box_intent(
                city,
                f"r{i}",
                p,
                float(rng.uniform(8, 30)),
                a,
                a + float(rng.uniform(20, 200)),
                lo=float(rng.uniform(0, 30)),
                hi=float(rng.uniform(35, 90)),
                priority=int(rng.integers(0, 2)),
            )
        )
    index = IntentIndex(read_intents(objs), city.projection, ground_wgs84_m=0.0)
    try:
        d_buffers = Buffers(lateral_m=5, vertical_m=5, time_s=10)
        d = deconflict(
            live, start, goal, index, Schedule(T0), altitude_m=ALT, depart_within_s=600, buffers=d_buffers
        )
    except ConflictError as exc:
        assert exc.conflicts
        return
    assert independent_conflicts(d, objs, city, priority=0) == []
    # and from the route and schedule alone (tests/fourd_helpers.py: no skyroute volume code)
    assert flight_hits(d, objs, city.to_local, priority=0, buffers=d_buffers, altitude_m=ALT) == []
    assert skyroute.verify_route(d.route.waypoints, city).ok
