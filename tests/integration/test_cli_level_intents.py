"""CLI: ``skyroute plan --levels ... --intents FILE`` and ``skyroute batch --levels ... --intents FILE``.

3D routes timed (a time per written waypoint, GPX ``<time>``), deconflicted by a level change, a
detour or a later departure; no way out and malformed intents are exit 2 with one line naming the
intent, nothing written lost; the own intent's volumes follow the 3D route; a 3D fleet never
conflicts with itself. Every accepted flight is checked by the independent 4D test of
``tests/fourd_helpers.py`` on the written file (coordinates, altitudes, speeds, departure).
"""

from __future__ import annotations

import datetime as dt
import json
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from skyroute.cli import main
from skyroute.map.projection import LocalProjection

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from fourd_helpers import independent_hits
from intent_helpers import operational_intent, rfc3339, write_intents

LON0, LAT0 = 24.94, 60.17
PROJ = LocalProjection.from_center(LON0, LAT0)
T0 = dt.datetime(2026, 12, 22, 10, tzinfo=dt.UTC)
DEPART = "2026-12-22T10:00:00Z"


def _latlon(x: float, y: float) -> str:
    lon, lat = PROJ.to_lonlat(np.array([x, y], dtype=float))
    return f"{lat:.8f},{lon:.8f}"


def _ring(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    pts = np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)], dtype=float)
    return [[float(a), float(b)] for a, b in PROJ.to_lonlat(pts)]


@pytest.fixture()
def gap_wall(tmp_path: Path) -> str:
    """A 40 m wall across the map (x 90..110) with a 40 m gap at y 80..120, two corner markers."""
    boxes = [
        ((90, 0, 110, 80), 40.0),
        ((90, 120, 110, 200), 40.0),
        ((0, 0, 2, 2), 5.0),
        ((198, 198, 200, 200), 5.0),
    ]
    feats = [
        {
            "type": "Feature",
            "properties": {"height": h, "osm_id": f"way/{i}"},
            "geometry": {"type": "Polygon", "coordinates": [_ring(*b)]},
        }
        for i, (b, h) in enumerate(boxes)
    ]
    path = tmp_path / "gap.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": feats}), encoding="utf-8")
    return str(path)


def _t(s: float) -> dict:
    return rfc3339(T0, s)


def intent(
    ident: str, box: tuple[float, float, float, float], t0: float, t1: float, *, lo=0.0, hi=300.0, **over
):
    outline = [(a, b) for a, b in _ring(*box)[:-1]]
    return operational_intent(ident, outline, T0, t0, t1, lower_m=lo, upper_m=hi, **over)


write = write_intents


def args(gap_wall: str, intents: str, *extra: str) -> list[str]:
    return [
        "plan",
        gap_wall,
        "--levels",
        "30,60",
        "--ground-wgs84",
        "0",
        "--depart",
        DEPART,
        "--from",
        _latlon(20, 100),
        "--to",
        _latlon(180, 100),
        "--intents",
        intents,
        *extra,
    ]


def hits(feature: dict, objs: list) -> list:
    """Independent 4D test of a written 3D route (GeoJSON Feature) against the intents (default buffers)."""
    p = feature["properties"]
    xy = PROJ.to_local(np.array(feature["geometry"]["coordinates"])[:, :2])
    w = np.column_stack([xy, p["altitudes_m"]])
    depart = dt.datetime.fromisoformat(p["depart"].replace("Z", "+00:00")).timestamp()
    return independent_hits(
        w,
        depart,
        objs,
        PROJ.to_local,
        priority=p["deconfliction"]["priority"],
        lateral_m=10.0,
        vertical_m=10.0,
        time_s=30.0,
        speed=p["speed_m_s"],
        climb=p["climb_m_s"],
        descent=p["descent_m_s"],
    )


def test_nothing_in_the_way_flies_the_gap_and_every_waypoint_has_a_time(tmp_path, gap_wall, capsys):
    out = tmp_path / "r.geojson"
    assert main([*args(gap_wall, write(tmp_path / "none.json", [])), "-q", "-o", str(out)]) == 0
    doc = json.loads(out.read_text(encoding="utf-8"))
    p = doc["properties"]
    assert p["deconfliction"]["strategy"] == "none" and p["levels_m"] == [30.0]
    assert len(p["times"]) == len(p["altitudes_m"]) == len(doc["geometry"]["coordinates"])
    assert p["times"][0] == p["depart"] == "2026-12-22T10:00:00.000Z" and p["times"][-1] == p["arrive"]
    gpx = tmp_path / "r.gpx"
    assert main([*args(gap_wall, write(tmp_path / "none.json", [])), "-q", "-o", str(gpx)]) == 0
    ns = {"g": "http://www.topografix.com/GPX/1/1"}
    times = [e.text for e in ET.parse(gpx).getroot().findall(".//g:rtept/g:time", ns)]
    assert times == p["times"]


def test_an_intent_in_the_gap_at_30_m_is_left_by_climbing_over_the_wall(tmp_path, gap_wall, capsys):
    objs = [intent("gap-30", (80, 70, 120, 130), -600, 7200, lo=20.0, hi=40.0)]
    out = tmp_path / "r.geojson"
    assert main([*args(gap_wall, write(tmp_path / "i.json", objs)), "-q", "-o", str(out)]) == 0
    doc = json.loads(out.read_text(encoding="utf-8"))
    assert doc["properties"]["deconfliction"]["strategy"] == "level"
    assert 60.0 in doc["properties"]["levels_m"] and hits(doc, objs) == []


def test_an_intent_in_the_gap_at_every_altitude_is_detoured_around(tmp_path, gap_wall, capsys):
    objs = [intent("gap-all", (80, 85, 120, 115), -600, 7200)]
    out = tmp_path / "r.geojson"
    assert main([*args(gap_wall, write(tmp_path / "i.json", objs)), "-q", "-o", str(out)]) == 0
    doc = json.loads(out.read_text(encoding="utf-8"))
    d = doc["properties"]["deconfliction"]
    assert d["strategy"] == "detour" and d["avoided"] == ["gap-all"] and hits(doc, objs) == []


def test_a_short_intent_over_the_start_is_waited_out(tmp_path, gap_wall, capsys):
    objs = [intent("pad", (0, 80, 40, 120), -600, 45)]  # over the take-off until 45 s after departure
    out = tmp_path / "r.geojson"
    assert (
        main(
            [*args(gap_wall, write(tmp_path / "i.json", objs), "--depart-within", "5m"), "-q", "-o", str(out)]
        )
        == 0
    )
    doc = json.loads(out.read_text(encoding="utf-8"))
    d = doc["properties"]["deconfliction"]
    assert d["strategy"] == "delay" and 60 <= d["delay_s"] <= 180 and hits(doc, objs) == []
    assert doc["properties"]["depart"] > DEPART


def test_no_way_out_is_exit_2_naming_the_intent_and_nothing_is_lost(tmp_path, gap_wall, capsys):
    objs = [intent("pad", (0, 80, 40, 120), -600, 7200)]
    out = tmp_path / "r.geojson"
    out.write_text("earlier", encoding="utf-8")
    code = main([*args(gap_wall, write(tmp_path / "i.json", objs)), "-o", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "pad" in err and "2026-12-22T" in err
    assert out.read_text(encoding="utf-8") == "earlier"


@pytest.mark.parametrize(
    ("mutate", "field"),
    [
        (lambda o: o["details"]["volumes"][0].update(time_end=_t(-7200)), "time_end"),
        (lambda o: o["details"]["volumes"][0]["volume"]["outline_polygon"].update(vertices=[{"lng": 24.94, "lat": 60.17}] * 2), "vertices"),  # noqa: E501
        (lambda o: o["details"]["volumes"][0]["volume"]["altitude_lower"].update(value=500.0), "altitude_lower"),  # noqa: E501
        (lambda o: o["details"].update(volumes=[]), "volumes"),
        (lambda o: o["reference"].update(state="Dancing"), "state"),
    ],
)  # fmt: skip
def test_malformed_intents_are_exit_2_naming_intent_and_field(tmp_path, gap_wall, capsys, mutate, field):
    bad = intent("broken", (80, 85, 120, 115), -600, 7200)
    mutate(bad)
    out = tmp_path / "r.geojson"
    out.write_text("earlier", encoding="utf-8")
    code = main(
        [
            *args(gap_wall, write(tmp_path / "i.json", [intent("fine", (0, 0, 5, 5), 0, 60), bad])),
            "-o",
            str(out),
        ]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert ("broken" in err or "intent 1" in err) and field in err and "Traceback" not in err
    assert out.read_text(encoding="utf-8") == "earlier"


def test_not_json_is_exit_2_and_nothing_is_lost(tmp_path, gap_wall, capsys):
    bad = tmp_path / "i.json"
    bad.write_text("[{not json", encoding="utf-8")
    out = tmp_path / "r.geojson"
    out.write_text("earlier", encoding="utf-8")
    code = main([*args(gap_wall, str(bad)), "-o", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "JSON" in err
    assert out.read_text(encoding="utf-8") == "earlier"


def test_own_intent_of_a_level_route_follows_its_altitudes(tmp_path, gap_wall, capsys):
    from implicitdict import ImplicitDict
    from uas_standards.astm.f3548.v21.api import OperationalIntentDetails

    objs = [intent("gap-30", (80, 70, 120, 130), -600, 7200, lo=20.0, hi=40.0)]
    own = tmp_path / "own.json"
    code = main(
        [*args(gap_wall, write(tmp_path / "i.json", objs)), "-q", "--format", "intent", "-o", str(own)]
    )
    assert code == 0, capsys.readouterr().err
    details = ImplicitDict.parse(json.loads(own.read_text(encoding="utf-8")), OperationalIntentDetails)
    tops = [v.volume.altitude_upper.value for v in details.volumes]
    lows = [v.volume.altitude_lower.value for v in details.volumes]
    assert max(tops) == pytest.approx(70.0) and min(lows) == pytest.approx(-10.0)  # 60 m level +- 10 m buffer
    starts = [v.time_start.value.datetime for v in details.volumes]
    assert starts == sorted(starts)


def test_a_3d_fleet_is_deconflicted_in_request_order(tmp_path, gap_wall, capsys):
    rows = ["id,from_lat,from_lon,to_lat,to_lon,depart"]
    for i in range(3):  # the same flight three times at once: each later one must avoid the earlier
        (la, lo), (lb, lob) = _latlon(20, 100).split(","), _latlon(180, 100).split(",")
        rows.append(f"f{i},{la},{lo},{lb},{lob},{DEPART}")
    req = tmp_path / "req.csv"
    req.write_text("\n".join(rows) + "\n", encoding="utf-8")
    out = tmp_path / "routes.geojson"
    code = main(
        [
            "batch",
            str(req),
            "--map",
            gap_wall,
            "--levels",
            "30,60",
            "--ground-wgs84",
            "0",
            "--intents",
            write(tmp_path / "none.json", []),
            "--depart-within",
            "10m",
            "-q",
            "-o",
            str(out),
        ]
    )
    assert code == 0, capsys.readouterr().err
    feats = json.loads(out.read_text(encoding="utf-8"))["features"]
    assert [f["properties"]["id"] for f in feats] == ["f0", "f1", "f2"]
    assert feats[0]["properties"]["deconfliction"]["strategy"] == "none"
    assert {f["properties"]["deconfliction"]["strategy"] for f in feats[1:]} <= {
        "level",
        "detour",
        "delay",
        "delay+detour",
    }
    for k, f in enumerate(feats):  # each flight against the earlier ones, as their own intents
        earlier = [_as_intent(g, f"f{j}") for j, g in enumerate(feats[:k])]
        assert hits({**f, "properties": {**f["properties"], "deconfliction": {"priority": 0}}}, earlier) == []


def _as_intent(feature: dict, ident: str) -> dict:
    """A flight written by the batch as an intent: one volume per leg (the default buffers), built here."""
    p = feature["properties"]
    xy = PROJ.to_local(np.array(feature["geometry"]["coordinates"])[:, :2])
    z = p["altitudes_m"]
    times = [
        dt.datetime.fromisoformat(t.replace("Z", "+00:00")).timestamp() - T0.timestamp() for t in p["times"]
    ]
    vols = []
    for k in range(len(xy) - 1):
        x0, x1 = sorted((xy[k, 0], xy[k + 1, 0]))
        y0, y1 = sorted((xy[k, 1], xy[k + 1, 1]))
        box = intent(
            ident,
            (x0 - 10, y0 - 10, x1 + 10, y1 + 10),
            times[k] - 30,
            times[k + 1] + 30,
            lo=min(z[k], z[k + 1]) - 10,
            hi=max(z[k], z[k + 1]) + 10,
        )
        vols += box["details"]["volumes"]
    out = intent(ident, (0, 0, 1, 1), 0, 1)
    out["details"]["volumes"] = vols
    return out
