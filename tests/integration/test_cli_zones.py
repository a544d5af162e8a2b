"""CLI: ``skyroute zones FILE`` and ``skyroute plan MAP --zones FILE --at ... --authorisation ID``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import shapely

import skyroute
from skyroute.cli import main

DATA = Path(__file__).resolve().parents[1] / "data" / "zones"
MAP = str(skyroute.default_map_path())
ROUTE = ["--altitude", "20", "--radius", "500", "--from", "60.1740,24.9405", "--to", "60.1740,24.9455"]


def test_zones_command_lists_what_applies(capsys):
    code = main(["zones", str(DATA / "ed269_helsinki.json"), "--at", "2026-12-21T10:00Z", "--altitude", "20"])
    out = capsys.readouterr().out
    assert code == 0
    assert "5 zones (ed269)" in out
    assert "HEL001 'Government quarter': PROHIBITED" in out and "APPLIES: no-fly" in out
    assert "HEL005" in out and "3 apply" in out and "2 close the airspace: HEL001, HEL002" in out
    code = main(
        [
            "zones",
            str(DATA / "ed269_helsinki.json"),
            "--at",
            "2026-12-21T10:00Z",
            "--altitude",
            "20",
            "--authorisation",
            "HEL002",
        ]
    )
    assert "1 close the airspace: HEL001" in capsys.readouterr().out


def test_plan_with_zones_diverts_and_records_them(tmp_path, capsys):
    plain, zoned = tmp_path / "plain.geojson", tmp_path / "zoned.geojson"
    assert main(["plan", MAP, *ROUTE, "-q", "-o", str(plain)]) == 0
    assert (
        main(
            [
                "plan",
                MAP,
                *ROUTE,
                "--zones",
                str(DATA / "nofly.geojson"),
                "--at",
                "2026-12-21T10:00Z",
                "-o",
                str(zoned),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "zones at 2026-12-21T10:00:00+00:00: 2 apply (crane, rooftops)" in out
    a = json.loads(plain.read_text(encoding="utf-8"))
    b = json.loads(zoned.read_text(encoding="utf-8"))
    assert b["properties"]["zones_applied"] == ["crane", "rooftops"]
    # the straight route crosses the crane's circle; the zoned one keeps out of it
    city = skyroute.load_city(MAP, altitude_m=20.0, radius_m=500.0)
    cx, cy = city.to_local(np.array([24.9430, 60.1740]))
    line_b = shapely.LineString(city.to_local(np.array(b["geometry"]["coordinates"])[:, :2]))
    line_a = shapely.LineString(city.to_local(np.array(a["geometry"]["coordinates"])[:, :2]))
    assert line_a.distance(shapely.Point(cx, cy)) < 40.0
    assert line_b.distance(shapely.Point(cx, cy)) >= 40.0


def test_plan_refuses_an_endpoint_inside_a_zone(capsys):
    zones = ["--zones", str(DATA / "nofly.geojson"), "--at", "2026-12-21T10:00Z"]
    code = main(
        [
            "plan",
            MAP,
            "--altitude",
            "20",
            "--radius",
            "500",
            "--from",
            "60.1740,24.9430",
            "--to",
            "60.1740,24.9455",
            *zones,
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "inside zone 'crane' (PROHIBITED)" in err


def test_bad_zone_files_are_reported_together(capsys):
    code = main(
        ["plan", MAP, *ROUTE, "--zones", str(DATA / "ed269_bad.json"), "--zones", str(DATA / "nofly.geojson")]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert "8 problem(s) in the --zones files" in err
    assert "ed269_bad.json: zone 'BAD01'" in err and "zone #7" in err
    code = main(["plan", MAP, *ROUTE, "--zones", str(DATA / "nofly.geojson"), "--at", "yesterday"])
    assert code == 2 and "ISO 8601" in capsys.readouterr().err
