"""``skyroute plan --levels`` end to end (issue 24): 3D routes, exports with altitudes, bad stacks."""

from __future__ import annotations

import csv
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from skyroute.cli import main

LON0, LAT0 = 24.94, 60.17
DX, DY = 1 / (111320 * np.cos(np.radians(LAT0))), 1 / 110574  # [deg per m], near enough here


def _latlon(x: float, y: float) -> str:
    return f"{LAT0 + y * DY:.7f},{LON0 + x * DX:.7f}"


def _box(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]
    return [[LON0 + x * DX, LAT0 + y * DY] for x, y in corners]


def _map(tmp_path: Path, boxes: list[tuple[tuple[float, ...], float]], name: str = "m.geojson") -> str:
    feats = [
        {
            "type": "Feature",
            "properties": {"height": h, "osm_id": f"way/{i}"},
            "geometry": {"type": "Polygon", "coordinates": [_box(*b)]},
        }
        for i, (b, h) in enumerate(boxes)
    ]
    path = tmp_path / name
    path.write_text(json.dumps({"type": "FeatureCollection", "features": feats}), encoding="utf-8")
    return str(path)


def run(capsys, *argv: str) -> tuple[int, str, str]:  # type: ignore[no-untyped-def]
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture()
def wall(tmp_path: Path) -> str:
    # a 40 m wall across the map (x 90..110, y 0..200) and two corner markers that fix the extent
    return _map(tmp_path, [((90, 0, 110, 200), 40.0), ((0, 0, 2, 2), 5.0), ((198, 198, 200, 200), 5.0)])


def test_plan_levels_climbs_over_the_wall_and_writes_altitudes(tmp_path, capsys, wall) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "r.geojson"
    code, stdout, err = run(
        capsys,
        "plan",
        wall,
        "--levels",
        "30,60",
        "--from",
        _latlon(20, 100),
        "--to",
        _latlon(180, 100),
        "--ground-wgs84",
        "19.5",
        "-o",
        str(out),
    )
    assert code == 0, err
    assert (
        "level 30 m: 1 buildings block" in stdout
        and "at 60 m" in stdout
        and "verified 3D clearance" in stdout
    )
    doc = json.loads(out.read_text())
    z = [c[2] for c in doc["geometry"]["coordinates"]]
    assert z[0] == z[-1] == 19.5 and max(z) == 79.5
    props = doc["properties"]
    assert props["climb_m"] == props["descent_m"] == 60.0 and props["levels_m"] == [60.0]
    assert props["flight_levels_m"] == [30.0, 60.0] and props["objective"] <= props["search_cost"]
    for fmt in ("plan", "kml", "gpx"):
        path = tmp_path / f"r.{fmt}"
        code, _, err = run(
            capsys,
            "plan",
            wall,
            "--levels",
            "30,60",
            "--from",
            _latlon(20, 100),
            "--to",
            _latlon(180, 100),
            "--home-elevation",
            "7",
            "-o",
            str(path),
            "-q",
        )
        assert code == 0, err
    items = json.loads((tmp_path / "r.plan").read_text())["mission"]["items"]
    assert items[0]["command"] == 22 and items[-1]["command"] == 21
    assert {i["Altitude"] for i in items[1:-1]} == {60.0}
    eles = [
        float(e.text)
        for e in ET.parse(tmp_path / "r.gpx").getroot().iter("{http://www.topografix.com/GPX/1/1}ele")
    ]
    assert eles[0] == eles[-1] == 7.0 and max(eles) == 67.0
    assert "relativeToGround" in (tmp_path / "r.kml").read_text()


@pytest.mark.parametrize(
    ("levels", "needle"),
    [
        ("", "at least one"),
        ("60,30", "strictly increasing"),
        ("30,30", "must not repeat"),
        ("-10,30", "> 0"),
        ("30,nan", "finite"),
        ("30,600", "at most 500"),
        ("0.5,30", "clearance 1 m"),
        ("30,abc", "separated by commas"),
    ],
)
def test_bad_level_lists_exit_2_with_one_line(capsys, wall, levels, needle) -> None:  # type: ignore[no-untyped-def]
    code, _, err = run(
        capsys, "plan", wall, "--levels", levels, "--from", _latlon(20, 100), "--to", _latlon(180, 100)
    )
    assert code == 2, err
    assert needle in err and len(err.strip().splitlines()) == 1


def test_levels_and_altitude_together_are_refused(capsys, wall) -> None:  # type: ignore[no-untyped-def]
    code, _, err = run(
        capsys,
        "plan",
        wall,
        "--levels",
        "30,60",
        "--altitude",
        "30",
        "--from",
        _latlon(20, 100),
        "--to",
        _latlon(180, 100),
    )
    assert code == 2 and "not both" in err


def test_a_start_on_a_roof_is_refused_by_name(capsys, wall) -> None:  # type: ignore[no-untyped-def]
    code, _, err = run(
        capsys, "plan", wall, "--levels", "30,60", "--from", _latlon(100, 100), "--to", _latlon(180, 100)
    )
    assert code == 2 and "--from" in err and "way/0" in err


def test_zones_on_an_open_sky_map_plan_around_the_zone(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    low = _map(tmp_path, [((0, 0, 10, 10), 8.0), ((190, 190, 200, 200), 8.0)])
    zone = {"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"id": "TFR"},
            "geometry": {"type": "Polygon", "coordinates": [_box(90, 40, 110, 160)]}}]}  # fmt: skip
    zpath = tmp_path / "z.geojson"
    zpath.write_text(json.dumps(zone), encoding="utf-8")
    out = tmp_path / "r.geojson"
    code, _, err = run(
        capsys,
        "plan",
        low,
        "--altitude",
        "20",
        "--zones",
        str(zpath),
        "--from",
        _latlon(20, 100),
        "--to",
        _latlon(180, 100),
        "-o",
        str(out),
    )
    assert code == 0, err
    props = json.loads(out.read_text())["properties"]
    assert props["zones_applied"] == ["TFR"] and props["length_m"] > 161.0  # around, not through


def test_build_levels_then_plan_on_the_build(tmp_path, capsys, wall) -> None:  # type: ignore[no-untyped-def]
    saved = tmp_path / "levels.skyroute"
    code, stdout, err = run(capsys, "build", wall, "--levels", "30,60", "-o", str(saved))
    assert code == 0, err
    assert "saved" in stdout and "levels 30,60 m" in stdout
    a, b = _latlon(20, 100), _latlon(180, 100)
    direct, built = tmp_path / "direct.geojson", tmp_path / "built.geojson"
    code, _, err = run(capsys, "plan", wall, "--levels", "30,60", "--from", a, "--to", b, "-o", str(direct))
    assert code == 0, err
    code, _, err = run(capsys, "plan", str(saved), "--from", a, "--to", b, "-o", str(built), "-q")
    assert code == 0, err
    one, two = json.loads(direct.read_text()), json.loads(built.read_text())
    assert one["geometry"] == two["geometry"]
    assert one["properties"]["search_cost"] == two["properties"]["search_cost"]
    code, _, err = run(capsys, "plan", str(saved), "--levels", "30,90", "--from", a, "--to", b)
    assert code == 2 and "saved level build" in err and "--levels" in err
    code, _, err = run(capsys, "build", wall, "-o", str(tmp_path / "x.skyroute"))
    assert code == 2 and "--altitude M" in err


def test_batch_levels_plans_each_row_over_its_stack(tmp_path, capsys, wall) -> None:  # type: ignore[no-untyped-def]
    rows = ["id,from_lat,from_lon,to_lat,to_lon,levels"]
    for i, (a, b, lv) in enumerate(
        [
            ((20, 100), (180, 100), ""),
            ((20, 50), (180, 150), "30;60"),
            ((100, 100), (180, 100), ""),
            ((20, 20), (40, 20), "30"),
        ]
    ):
        (la, lo), (lb, lob) = (_latlon(*a).split(","), _latlon(*b).split(","))
        rows.append(f"r{i},{la},{lo},{lb},{lob},{lv}")
    req = tmp_path / "req.csv"
    req.write_text("\n".join(rows) + "\n", encoding="utf-8")
    out = tmp_path / "routes.geojson"
    code, stdout, err = run(capsys, "batch", str(req), "--map", wall, "--levels", "30,45,60", "-o", str(out))
    assert code == 0, err
    assert "ok 3" in stdout and "invalid 1" in stdout
    feats = json.loads(out.read_text())["features"]
    assert [f["properties"]["id"] for f in feats] == ["r0", "r1", "r3"]
    assert feats[1]["properties"]["flight_levels_m"] == [30.0, 60.0]
    assert feats[2]["properties"]["levels_m"] == [30.0] and max(feats[0]["properties"]["altitudes_m"]) >= 45.0
    status = (tmp_path / "routes.status.csv").read_text().splitlines()
    assert status[0].startswith("index,id,status") and ",invalid," in status[3]


def test_batch_on_a_level_build_with_bad_level_columns_and_ground_z(tmp_path, capsys, wall) -> None:  # type: ignore[no-untyped-def]
    saved = tmp_path / "levels.skyroute"
    code, _, err = run(capsys, "build", wall, "--levels", "30,60", "-o", str(saved), "-q")
    assert code == 0, err
    rows = ["id,from_lat,from_lon,to_lat,to_lon,levels"]
    for i, lv in enumerate(["", "30;60", "60;30", "30;600", "30;90"]):
        (la, lo), (lb, lob) = _latlon(20, 100).split(","), _latlon(180, 100).split(",")
        rows.append(f"r{i},{la},{lo},{lb},{lob},{lv}")
    req = tmp_path / "req.csv"
    req.write_text("\n".join(rows) + "\n", encoding="utf-8")
    out = tmp_path / "routes.geojson"
    code, stdout, err = run(
        capsys, "batch", str(req), "--map", str(saved), "--ground-wgs84", "19.5", "-o", str(out)
    )
    assert code == 0, err
    assert "ok 2" in stdout and "invalid 3" in stdout
    feats = json.loads(out.read_text())["features"]
    assert [f["properties"]["id"] for f in feats] == ["r0", "r1"]
    for f in feats:  # GeoJSON z: above the ellipsoid, the take-off ground's height plus the altitude
        z = [c[2] for c in f["geometry"]["coordinates"]]
        assert z == [19.5 + a for a in f["properties"]["altitudes_m"]] and max(z) == 79.5
    with (tmp_path / "routes.status.csv").open(encoding="utf-8") as fh:
        status = {r["id"]: r for r in csv.DictReader(fh)}
    assert "strictly increasing" in status["r2"]["error"] and "at most 500" in status["r3"]["error"]
    assert "level build" in status["r4"]["error"] and status["r0"]["levels_m"] == "60"
    assert all("\n" not in r["error"] for r in status.values())
    code, _, err = run(capsys, "batch", str(req), "--map", str(saved), "--levels", "30,90", "-o", str(out))
    assert code == 2 and "saved level build" in err and len(err.strip().splitlines()) == 1
    code, _, err = run(capsys, "batch", str(req), "--map", wall, "--levels", "60,30", "-o", str(out))
    assert code == 2 and "strictly increasing" in err and len(err.strip().splitlines()) == 1
    intents = tmp_path / "intents.json"
    intents.write_text("[]", encoding="utf-8")
    code, _, err = run(
        capsys,
        "batch",
        str(req),
        "--map",
        wall,
        "--levels",
        "30,60",
        "--intents",
        str(intents),
        "-o",
        str(out),
    )
    # with --intents the batch is a fleet: the first request flies, the same flight at the same
    # time after it is refused (it would meet the first one's volumes), named in its status row
    assert code == 0, err
    assert [f["properties"]["id"] for f in json.loads(out.read_text())["features"]] == ["r0"]
    with (tmp_path / "routes.status.csv").open(encoding="utf-8") as fh:
        status = {r["id"]: r for r in csv.DictReader(fh)}
    assert [status[k]["status"] for k in ("r0", "r1", "r4")] == ["ok", "no_route", "no_route"]
    assert "fleet:r0" in status["r1"]["error"] and "fleet:r0" in status["r4"]["error"]
    code, _, err = run(
        capsys, "batch", str(req), "--map", wall, "--levels", "30,60", "--workers", "2", "-o", str(out)
    )
    assert code == 2 and "--workers" in err and len(err.strip().splitlines()) == 1


def test_profile_figure_of_a_3d_route(tmp_path, capsys, wall) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("matplotlib")
    fig = tmp_path / "profile.svg"
    code, stdout, err = run(
        capsys,
        "plan",
        wall,
        "--levels",
        "30,60",
        "--from",
        _latlon(20, 100),
        "--to",
        _latlon(180, 100),
        "--profile",
        str(fig),
    )
    assert code == 0, err
    assert f"wrote {fig}" in stdout
    root = ET.parse(fig).getroot()
    assert root.tag.endswith("svg") and len(list(root.iter())) > 50
    code, _, err = run(
        capsys,
        "plan",
        wall,
        "--altitude",
        "30",
        "--from",
        _latlon(20, 100),
        "--to",
        _latlon(180, 100),
        "--profile",
        str(tmp_path / "p.png"),
    )
    assert code == 2 and "--profile" in err and "--levels" in err
    code, _, err = run(
        capsys,
        "plan",
        wall,
        "--levels",
        "30,60",
        "--from",
        _latlon(20, 100),
        "--to",
        _latlon(180, 100),
        "--profile",
        str(tmp_path / "p.gif"),
    )
    assert code == 2 and ".png, .svg or .pdf" in err and not (tmp_path / "p.gif").exists()


@pytest.mark.parametrize(
    "extra",
    [
        ["--via", _latlon(50, 100)],
        ["--snap", "5"],
        ["--suboptimality", "0.5"],
    ],
)
def test_options_levels_do_not_take_are_refused_before_planning(capsys, wall, extra) -> None:  # type: ignore[no-untyped-def]
    code, out, err = run(
        capsys,
        "plan",
        wall,
        "--levels",
        "30,60",
        "--from",
        _latlon(20, 100),
        "--to",
        _latlon(180, 100),
        *extra,
    )
    assert code == 2 and "(yet)" in err and len(err.strip().splitlines()) == 1
    assert "route:" not in out  # refused before any planning
