"""``skyroute batch REQUESTS --map MAP --intents FILE``: a fleet deconflicted in request order.

Two identical requests at the same time: the second waits (or detours) for the first, and an
independent 4D check (shapely capsules rebuilt from the written coordinates and times, not the
planner's volumes or index) finds no intersection between the two flights. The plain batch
(no --intents) writes exactly what it wrote before: no schedule properties.
"""

from __future__ import annotations

import datetime as dt
import json

import numpy as np
import shapely

import skyroute
from skyroute.cli import main

MAP = str(skyroute.default_map_path())
OPTS = ["--altitude", "20", "--radius", "300", "--min-cell", "4", "--snap", "25", "-q"]
ROW = "60.1705,24.9405,60.1705,24.9475"


def _time(text: str) -> float:
    return dt.datetime.fromisoformat(text.replace("Z", "+00:00")).timestamp()


def _volumes(city, feature, lateral=10.0, slack=30.0):
    """(shape, t0, t1) per leg, take-off and landing columns included, from the written route."""
    p = feature["properties"]
    xy = city.to_local(np.array(feature["geometry"]["coordinates"])[:, :2])
    times = [_time(t) for t in p["times"]]
    out = [(shapely.Point(xy[0]).buffer(lateral), _time(p["depart"]) - slack, times[0] + slack)]
    for k in range(len(xy) - 1):
        out.append(
            (shapely.LineString(xy[k : k + 2]).buffer(lateral), times[k] - slack, times[k + 1] + slack)
        )
    out.append((shapely.Point(xy[-1]).buffer(lateral), times[-1] - slack, _time(p["arrive"]) + slack))
    return out


def test_a_fleet_never_conflicts_with_itself(tmp_path, capsys):
    requests = tmp_path / "req.csv"
    requests.write_text(
        "id,from_lat,from_lon,to_lat,to_lon,depart,priority\n"
        f"a,{ROW},2026-12-22T10:00:00Z,0\nb,{ROW},2026-12-22T10:00:00Z,0\n",
        encoding="utf-8",
    )
    intents = tmp_path / "none.json"
    intents.write_text("[]", encoding="utf-8")
    out = tmp_path / "fleet.geojson"
    fleet = ["--ground-wgs84", "0", "--intents", str(intents), "--depart-within", "15m"]
    code = main(["batch", str(requests), "--map", MAP, *OPTS, *fleet, "-o", str(out)])
    assert code == 0, capsys.readouterr().err
    features = json.loads(out.read_text(encoding="utf-8"))["features"]
    assert [f["id"] for f in features] == ["a", "b"]
    a, b = (f["properties"] for f in features)
    assert a["deconfliction"]["strategy"] == "none" and a["depart"] == "2026-12-22T10:00:00.000Z"
    assert b["deconfliction"]["strategy"] in ("delay", "detour", "delay+detour")
    assert len(a["times"]) == len(features[0]["geometry"]["coordinates"])
    city = skyroute.load_city(MAP, altitude_m=20.0, radius_m=300.0)
    va, vb = _volumes(city, features[0]), _volumes(city, features[1])
    meets = [
        (i, j)
        for i, (sa, a0, a1) in enumerate(va)
        for j, (sb, b0, b1) in enumerate(vb)
        if a0 <= b1 and b0 <= a1 and sa.intersects(sb)
    ]
    assert meets == []


def test_a_plain_batch_carries_no_schedule(tmp_path, capsys):
    requests = tmp_path / "req.csv"
    requests.write_text(f"id,from_lat,from_lon,to_lat,to_lon\na,{ROW}\n", encoding="utf-8")
    out = tmp_path / "plain.geojson"
    assert main(["batch", str(requests), "--map", MAP, *OPTS, "--workers", "1", "-o", str(out)]) == 0
    props = json.loads(out.read_text(encoding="utf-8"))["features"][0]["properties"]
    assert "times" not in props and "deconfliction" not in props and props["verified"] is True
