"""F3548 operational intents: reading, validation, agreement with the uas-standards models,
the 4D index against brute force, own volumes containing the timed flight."""

from __future__ import annotations

import copy
import datetime as dt
import json

import numpy as np
import pytest
import shapely
from implicitdict import ImplicitDict
from uas_standards.astm.f3548.v21.api import OperationalIntent, OperationalIntentDetails

from skyroute import InvalidInputError
from skyroute.airspace.conflict import Buffers, IntentIndex, own_volumes
from skyroute.airspace.intent import COUNTED_VOLUMES, read_intents
from skyroute.export.intent import intent_details, intent_json
from skyroute.map.projection import LocalProjection
from skyroute.route.schedule import Schedule, TimedRoute, parse_duration

PROJ = LocalProjection.from_center(24.944, 60.1717)
T0 = dt.datetime(2026, 12, 22, 10, tzinfo=dt.UTC)


def t(seconds: float) -> dict:
    return {
        "value": (T0 + dt.timedelta(seconds=seconds)).isoformat().replace("+00:00", "Z"),
        "format": "RFC3339",
    }


def square(x: float, y: float, r: float) -> dict:
    ll = PROJ.to_lonlat(np.array([[x - r, y - r], [x + r, y - r], [x + r, y + r], [x - r, y + r]]))
    return {"outline_polygon": {"vertices": [{"lng": float(a), "lat": float(b)} for a, b in ll]}}


def circle(x: float, y: float, r: float) -> dict:
    lon, lat = PROJ.to_lonlat([x, y])
    return {
        "outline_circle": {
            "center": {"lng": float(lon), "lat": float(lat)},
            "radius": {"value": r, "units": "M"},
        }
    }


def volume(outline: dict, lo: float, hi: float, t0: float, t1: float) -> dict:
    return {
        "volume": {
            **outline,
            "altitude_lower": {"value": lo, "reference": "W84", "units": "M"},
            "altitude_upper": {"value": hi, "reference": "W84", "units": "M"},
        },
        "time_start": t(t0),
        "time_end": t(t1),
    }


def intent(ident: str, volumes: list, *, state="Accepted", priority=0, off_nominal=()) -> dict:
    return {
        "reference": {
            "id": ident,
            "manager": "uss-a",
            "uss_availability": "Normal",
            "version": 1,
            "state": state,
            "ovn": None,
            "time_start": t(0),
            "time_end": t(3600),
            "uss_base_url": "https://uss-a.example",
            "subscription_id": "00000000-0000-4000-8000-000000000000",
        },
        "details": {"volumes": list(volumes), "off_nominal_volumes": list(off_nominal), "priority": priority},
    }


def random_intents(rng: np.random.Generator, n: int) -> list[dict]:
    out = []
    for i in range(n):
        vols = []
        for _ in range(int(rng.integers(1, 4))):
            x, y = rng.uniform(-400, 400, 2)
            r = float(rng.uniform(5, 60))
            lo = float(rng.uniform(0, 80))
            a = float(rng.uniform(0, 3000))
            outline = circle(x, y, r) if rng.random() < 0.3 else square(x, y, r)
            vols.append(
                volume(outline, lo, lo + float(rng.uniform(5, 60)), a, a + float(rng.uniform(30, 900)))
            )
        state = str(rng.choice(list(COUNTED_VOLUMES)))
        off = [vols.pop()] if state in ("Nonconforming", "Contingent") and len(vols) > 1 else []
        if state == "Contingent":
            off, vols = vols + off, []
        out.append(intent(f"oi-{i}", vols, state=state, priority=int(rng.integers(0, 3)), off_nominal=off))
    return out


# -- reading -----------------------------------------------------------------------------
def test_states_count_the_volumes_the_standard_says():
    nominal, off = volume(square(0, 0, 20), 0, 50, 0, 600), volume(square(100, 0, 20), 0, 50, 0, 600)
    s = read_intents(
        [
            intent("a", [nominal], state="Accepted", off_nominal=[off]),  # Accepted: nominal only
            intent("b", [nominal], state="Activated"),
            intent("c", [nominal], state="Nonconforming", off_nominal=[off]),  # both
            intent("d", [], state="Contingent", off_nominal=[off]),  # off-nominal only
        ]
    )
    ids = [s.intents[i].id for i in s.volume_intent]
    assert ids == ["a", "b", "c", "c", "d"]
    assert s.off_nominal.tolist() == [False, False, False, True, True]


def test_times_altitudes_and_circles_are_read():
    s = read_intents(json.dumps([intent("a", [volume(circle(10, 20, 30), 12.5, 80, 60, 660)])]))
    assert s.time_s.tolist() == [[(T0.timestamp() + 60), (T0.timestamp() + 660)]]
    assert s.altitude_w84.tolist() == [[12.5, 80.0]]
    lon, lat = PROJ.to_lonlat([10, 20])
    assert s.circles[0].tolist() == pytest.approx([lon, lat, 30.0])
    assert s.outlines[0].contains(shapely.Point(lon, lat))


@pytest.mark.parametrize(
    ("mutate", "names"),
    [
        (lambda o: o["details"]["volumes"][0].update(time_end=t(-10)), "details.volumes[0]: time_end"),
        (
            lambda o: o["details"]["volumes"][0]["volume"]["outline_polygon"].update(
                vertices=[{"lng": 24.9, "lat": 60.1}] * 2
            ),
            "at least 3 vertices",
        ),
        (
            lambda o: o["details"]["volumes"][0]["volume"]["altitude_lower"].update(value=500),
            "altitude_lower 500",
        ),
        (lambda o: o["details"].update(volumes=[]), "needs at least one volume"),
        (lambda o: o["reference"].update(state="Ended"), "reference.state"),
        (lambda o: o["details"]["volumes"][0].update(time_start={"value": "10:00"}), "time_start.value"),
        (lambda o: o["details"]["volumes"][0]["volume"].pop("altitude_upper"), "altitude_upper"),
        (lambda o: o["details"].update(priority="high"), "details.priority"),
    ],
)
def test_malformed_intents_name_the_intent_and_the_field(mutate, names):
    good = [
        intent("ok", [volume(square(0, 0, 20), 0, 50, 0, 600)]),
        intent("bad-one", [volume(square(0, 0, 20), 0, 50, 0, 600)]),
    ]
    mutate(good[1])
    with pytest.raises(InvalidInputError) as info:
        read_intents(good, name="others.json")
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith("others.json: intent 1 (bad-one)")
    assert names in msg


def test_not_json_and_not_an_array(tmp_path):
    p = tmp_path / "x.json"
    p.write_text("[{", encoding="utf-8")
    with pytest.raises(InvalidInputError, match=r"x.json: not JSON \(line 1"):
        read_intents(p)
    with pytest.raises(InvalidInputError, match="must be a JSON array"):
        read_intents('{"intents": []}')
    with pytest.raises(InvalidInputError, match="cannot read"):
        read_intents(tmp_path / "missing.json")


def test_every_problem_is_kept_in_order():
    vols = [volume(square(0, 0, 20), 0, 50, 0, 600)]
    bad = [intent(f"i{k}", copy.deepcopy(vols)) for k in range(4)]
    bad[3]["reference"]["state"] = "Gone"
    bad[1]["details"]["volumes"][0]["volume"]["outline_polygon"]["vertices"][0]["lat"] = float("nan")
    with pytest.raises(InvalidInputError) as info:
        read_intents(bad)
    assert [p.split(":")[0] for p in info.value.problems] == ["intent 1 (i1)", "intent 3 (i3)"]


def _via_models(objs: list[dict]) -> list[tuple]:
    """A reference reading through the standard's models: (intent id, off-nominal, lo, hi, t0, t1)."""
    rows = []
    for obj in objs:
        m = ImplicitDict.parse(obj, OperationalIntent)
        members = COUNTED_VOLUMES[m.reference.state.value]
        for member in members:
            for v in getattr(m.details, member) or []:
                rows.append(
                    (
                        m.reference.id,
                        member == "off_nominal_volumes",
                        v.volume.altitude_lower.value,
                        v.volume.altitude_upper.value,
                        v.time_start.value.datetime.timestamp(),
                        v.time_end.value.datetime.timestamp(),
                    )
                )
    return rows


def test_fast_reading_agrees_with_the_uas_standards_models():
    rng = np.random.default_rng(7)
    objs = random_intents(rng, 60)
    s = read_intents(objs)
    mine = [
        (s.intents[i].id, bool(off), *alt, *tim)
        for i, off, alt, tim in zip(
            s.volume_intent, s.off_nominal, s.altitude_w84.tolist(), s.time_s.tolist(), strict=True
        )
    ]
    assert mine == _via_models(objs)
    assert s.model(3).reference.id == objs[3]["reference"]["id"]


# -- the 4D index --------------------------------------------------------------------------
def test_index_candidates_match_brute_force():
    rng = np.random.default_rng(3)
    s = read_intents(random_intents(rng, 200))
    index = IntentIndex(s, PROJ, ground_wgs84_m=5.0)
    for _ in range(100):
        x, y = rng.uniform(-400, 400, 2)
        box = (x - 50, y - 50, x + 50, y + 50)
        alt = sorted(rng.uniform(-10, 120, 2))
        a = T0.timestamp() + rng.uniform(0, 3000)
        tim = (a, a + rng.uniform(0, 600))
        prio = int(rng.integers(0, 3))
        got = index.candidates(box, alt, tim, min_priority=prio)
        want = []
        for v in range(s.n_volumes):
            b = shapely.bounds(index.shapes[v])
            if s.circles[v, 0] == s.circles[v, 0]:
                c = PROJ.to_local(s.circles[v, :2])
                r = s.circles[v, 2] * (1 + 1e-4)
                b = (c[0] - r, c[1] - r, c[0] + r, c[1] + r)
            lo, hi = s.altitude_w84[v] - 5.0
            t0, t1 = s.time_s[v]
            if (
                b[0] <= box[2]
                and b[2] >= box[0]
                and b[1] <= box[3]
                and b[3] >= box[1]
                and lo <= alt[1]
                and hi >= alt[0]
                and t0 <= tim[1]
                and t1 >= tim[0]
                and s.intents[s.volume_intent[v]].priority >= prio
            ):
                want.append(v)
        assert got.tolist() == want


def test_unknown_ground_spans_every_altitude(caplog):
    s = read_intents([intent("high", [volume(square(0, 0, 20), 1000, 1100, 0, 600)])])
    index = IntentIndex(s, PROJ)
    assert "every altitude" in caplog.text
    route = TimedRoute.of(np.array([[-100.0, 0.0], [100.0, 0.0]]), Schedule(T0), altitude_m=30)
    assert [c.intent_id for c in index.conflicts(own_volumes(route))] == ["high"]
    known = IntentIndex(s, PROJ, ground_wgs84_m=0.0)
    assert known.conflicts(own_volumes(route)) == []


# -- own volumes ---------------------------------------------------------------------------
def test_own_volumes_wholly_contain_the_timed_flight():
    rng = np.random.default_rng(11)
    b = Buffers(lateral_m=8, vertical_m=5, time_s=20)
    for _ in range(20):
        w = np.cumsum(rng.uniform(-150, 150, (int(rng.integers(2, 7)), 2)), axis=0)
        tr = TimedRoute.of(
            w, Schedule(T0, speed_m_s=float(rng.uniform(3, 20))), altitude_m=float(rng.uniform(10, 100))
        )
        own = own_volumes(tr, b)
        # sample the flight in space and time: every sample lies in some own volume (in 4D)
        for k in range(len(tr.waypoints) - 1):
            for f in np.linspace(0, 1, 9):
                p = tr.waypoints[k] + f * (tr.waypoints[k + 1] - tr.waypoints[k])
                when = T0.timestamp() + tr.offsets_s[k] + f * (tr.offsets_s[k + 1] - tr.offsets_s[k])
                inside = [
                    j
                    for j in range(len(own))
                    if own.shapes[j].buffer(1e-6).contains(shapely.Point(p[:2]))
                    and own.altitude_m[j, 0] <= p[2] <= own.altitude_m[j, 1]
                    and own.time_s[j, 0] <= when <= own.time_s[j, 1]
                ]
                assert inside, (k, f)


def test_timed_route_takes_off_and_lands():
    tr = TimedRoute.of(np.array([[0.0, 0.0], [300.0, 0.0]]), Schedule("2026-12-22T10:00:00Z"), altitude_m=30)
    assert tr.waypoints[:, 2].tolist() == [0, 30, 30, 0]
    assert tr.offsets_s.tolist() == pytest.approx([0, 10, 30, 50])  # 3 m/s up, 15 m/s, 1.5 m/s down
    assert parse_duration("1h30m") == 5400 and parse_duration("45") == 45
    with pytest.raises(InvalidInputError, match="30m, 90s"):
        parse_duration("soon")
    with pytest.raises(InvalidInputError, match="time zone"):
        Schedule("2026-12-22T10:00:00")


def test_own_intent_is_f3548_json_that_contains_the_volumes():
    tr = TimedRoute.of(np.array([[0.0, 0.0], [200.0, 50.0], [300.0, 300.0]]), Schedule(T0), altitude_m=40)
    own = own_volumes(tr)
    details = intent_details(own, PROJ, ground_wgs84_m=17.3, priority=2)
    back = ImplicitDict.parse(json.loads(intent_json(details)), OperationalIntentDetails)
    assert back.priority == 2 and len(back.volumes) == len(own) and back.off_nominal_volumes == []
    for k, v in enumerate(back.volumes):
        ring = np.array([(p.lng, p.lat) for p in v.volume.outline_polygon.vertices])
        assert not np.all(ring[0] == ring[-1])  # F3548: no repeated closing vertex
        poly = shapely.Polygon(PROJ.to_local(ring))
        assert poly.buffer(1e-6).contains(own.shapes[k])
        assert v.volume.altitude_lower.value <= own.altitude_m[k, 0] + 17.3
        assert v.volume.altitude_upper.value >= own.altitude_m[k, 1] + 17.3
        assert v.time_start.value.datetime.timestamp() <= own.time_s[k, 0]
        assert v.time_end.value.datetime.timestamp() >= own.time_s[k, 1]
    with pytest.raises(InvalidInputError, match="WGS84 ellipsoid"):
        intent_details(own, PROJ, ground_wgs84_m=None)  # type: ignore[arg-type]
