"""CLI: ``skyroute plan --depart ... --intents FILE [--depart-within D] [--format intent]``.

Others' F3548 operational intents make the route detour or wait; no way out is exit 2 naming
the intent; malformed intents are exit 2 naming the intent and the field (nothing written is
lost); the own intent parses with uas-standards; GPX points carry increasing times. Conflicts
are checked here independently (shapely on the written coordinates and the intent's outline),
not with the planner's index.
"""

from __future__ import annotations

import datetime as dt
import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import shapely

import skyroute
from intent_helpers import box_outline, operational_intent, rfc3339, write_intents
from skyroute.cli import main

MAP = str(skyroute.default_map_path())
T0 = dt.datetime(2026, 12, 22, 10, tzinfo=dt.UTC)


def _t(s: float) -> dict:
    return rfc3339(T0, s)


def box(ident: str, center: tuple[float, float], half_deg: float, t0: float, t1: float, **over) -> dict:
    return operational_intent(ident, box_outline(center, half_deg), T0, t0, t1, **over)


DEPART = "2026-12-22T10:00:00Z"
BASE = ["--altitude", "20", "--radius", "300", "--min-cell", "4", "--ground-wgs84", "0", "--depart", DEPART]
ROUTE = ["--from", "60.1705,24.9405", "--to", "60.1705,24.9475", "--snap", "25"]


write = write_intents


def outline(intent: dict) -> shapely.Polygon:
    v = intent["details"]["volumes"][0]["volume"]["outline_polygon"]["vertices"]
    return shapely.Polygon([(p["lng"], p["lat"]) for p in v])


@pytest.fixture(scope="module")
def city():
    return skyroute.load_city(MAP, altitude_m=20.0, radius_m=300.0)


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    """The route the deconflicting planner takes with no intent in the way: (lon, lat) coordinates."""
    tmp = tmp_path_factory.mktemp("plain")
    out = tmp / "r.geojson"
    assert (
        main(["plan", MAP, *BASE, *ROUTE, "--intents", write(tmp / "none.json", []), "-q", "-o", str(out)])
        == 0
    )
    doc = json.loads(out.read_text(encoding="utf-8"))
    assert doc["properties"]["deconfliction"]["strategy"] == "none"
    return np.array(doc["geometry"]["coordinates"])[:, :2]


def along(coords: np.ndarray, fraction: float) -> tuple[float, float]:
    """The point ``fraction`` of the way along a (lon, lat) polyline (measured in degrees: close enough)."""
    cum = np.r_[0.0, np.cumsum(np.hypot(*np.diff(coords, axis=0).T))]
    at = fraction * cum[-1]
    return float(np.interp(at, cum, coords[:, 0])), float(np.interp(at, cum, coords[:, 1]))


def _time(text: str) -> float:
    return dt.datetime.fromisoformat(text.replace("Z", "+00:00")).timestamp()


def meets(city, doc: dict, intent: dict, *, lateral: float = 10.0, slack: float = 30.0) -> list[int]:
    """Independent 4D test: legs of the written route (capsules from its coordinates and times,
    take-off and landing columns included) that meet the intent's outline while it is active."""
    p = doc["properties"]
    xy = city.to_local(np.array(doc["geometry"]["coordinates"])[:, :2])
    times = [_time(t) for t in p["times"]]
    legs = [(shapely.Point(xy[0]), _time(p["depart"]), times[0])]
    legs += [(shapely.LineString(xy[k : k + 2]), times[k], times[k + 1]) for k in range(len(xy) - 1)]
    legs.append((shapely.Point(xy[-1]), times[-1], _time(p["arrive"])))
    area = shapely.Polygon(city.to_local(np.array(outline(intent).exterior.coords)))
    vol = intent["details"]["volumes"][0]
    w0, w1 = _time(vol["time_start"]["value"]), _time(vol["time_end"]["value"])
    return [
        k
        for k, (shape, t0, t1) in enumerate(legs)
        if t0 - slack <= w1 and w0 <= t1 + slack and shape.distance(area) <= lateral
    ]


def test_a_conflicting_intent_all_morning_makes_the_route_detour(tmp_path, city, plain, capsys):
    crane = box("crane-lift", along(plain, 0.4), 0.0001, -3600, 3 * 3600)
    out = tmp_path / "r.geojson"
    code = main(
        ["plan", MAP, *BASE, *ROUTE, "--intents", write(tmp_path / "i.json", [crane]), "-q", "-o", str(out)]
    )
    assert code == 0, capsys.readouterr().err
    doc = json.loads(out.read_text(encoding="utf-8"))
    props = doc["properties"]
    assert props["deconfliction"]["strategy"] in ("detour", "delay+detour")
    assert props["deconfliction"]["avoided"] == ["crane-lift"]
    coords = np.array(doc["geometry"]["coordinates"])[:, :2]
    assert len(props["times"]) == len(coords) and props["depart"].startswith("2026-12-22T10:00")
    # independent: the written route keeps its 10 m lateral buffer off the crane's outline
    local = shapely.Polygon(city.to_local(np.array(outline(crane).exterior.coords)))
    assert shapely.LineString(city.to_local(coords)).distance(local) > 10.0
    assert meets(city, doc, crane) == []


def test_a_short_intent_is_waited_out_or_avoided_within_depart_within(tmp_path, city, plain, capsys):
    brief = box("brief", along(plain, 0.4), 0.0001, -60, 90)
    out = tmp_path / "r.geojson"
    intents = write(tmp_path / "i.json", [brief])
    code = main(
        ["plan", MAP, *BASE, *ROUTE, "--intents", intents, "--depart-within", "10m", "-q", "-o", str(out)]
    )
    assert code == 0, capsys.readouterr().err
    doc = json.loads(out.read_text(encoding="utf-8"))
    d = doc["properties"]["deconfliction"]
    assert d["strategy"] in ("delay", "detour", "delay+detour")
    assert d["delay_s"] <= 600 and meets(city, doc, brief) == []


def test_no_way_out_is_exit_2_naming_the_intent_and_nothing_is_lost(tmp_path, plain, capsys):
    goal = box("goal-block", tuple(plain[-1]), 0.0004, -3600, 3 * 3600)
    out = tmp_path / "r.geojson"
    out.write_text("earlier", encoding="utf-8")
    code = main(["plan", MAP, *BASE, *ROUTE, "--intents", write(tmp_path / "i.json", [goal]), "-o", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and "goal-block" in err and "2026-12-22T" in err
    assert out.read_text(encoding="utf-8") == "earlier"


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"time_end": _t(-7200)}, "time_end"),
        (
            {
                "volume": {
                    "outline_polygon": {"vertices": [{"lng": 24.94, "lat": 60.17}] * 2},
                    "altitude_lower": {"value": 0.0, "reference": "W84", "units": "M"},
                    "altitude_upper": {"value": 200.0, "reference": "W84", "units": "M"},
                }
            },
            "vertices",
        ),
    ],
)
def test_malformed_intents_are_exit_2_naming_intent_and_field(tmp_path, capsys, change, field):
    bad = box("broken", (24.944, 60.1705), 0.0001, -3600, 3600, **change)
    out = tmp_path / "r.geojson"
    out.write_text("earlier", encoding="utf-8")
    intents = [box("fine", (24.944, 60.1705), 0.0003, 0, 60), bad]
    code = main(
        ["plan", MAP, *BASE, *ROUTE, "--intents", write(tmp_path / "i.json", intents), "-o", str(out)]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert "broken" in err and field in err and "Traceback" not in err
    assert out.read_text(encoding="utf-8") == "earlier"


def test_format_intent_parses_with_uas_standards_and_gpx_times_increase(tmp_path, capsys):
    from implicitdict import ImplicitDict
    from uas_standards.astm.f3548.v21.api import OperationalIntentDetails

    own = tmp_path / "own.json"
    assert (
        main(["plan", MAP, *BASE, *ROUTE, "--priority", "3", "-q", "--format", "intent", "-o", str(own)]) == 0
    )
    details = ImplicitDict.parse(json.loads(own.read_text(encoding="utf-8")), OperationalIntentDetails)
    assert details.priority == 3 and len(details.volumes) >= 3  # take-off, cruise legs, landing
    starts = [v.time_start.value.datetime for v in details.volumes]
    assert starts == sorted(starts) and starts[0] <= T0
    assert all(v.volume.altitude_lower.reference == "W84" for v in details.volumes)
    gpx = tmp_path / "r.gpx"
    assert main(["plan", MAP, *BASE, *ROUTE, "-q", "-o", str(gpx)]) == 0
    ns = {"g": "http://www.topografix.com/GPX/1/1"}
    pts = ET.parse(gpx).getroot().findall(".//g:rtept", ns)
    times = [dt.datetime.fromisoformat(p.find("g:time", ns).text.replace("Z", "+00:00")) for p in pts]
    assert len(times) == len(pts) >= 2
    assert all(b > a for a, b in zip(times, times[1:], strict=False)) and times[0] > T0


def test_format_intent_needs_the_ground_height(tmp_path, capsys):
    base = [a for a in BASE if a not in ("--ground-wgs84", "0")]
    code = main(["plan", MAP, *base, *ROUTE, "--format", "intent", "-o", str(tmp_path / "own.json")])
    assert code == 2 and "--ground-wgs84" in capsys.readouterr().err
