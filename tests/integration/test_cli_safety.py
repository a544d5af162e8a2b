"""The CLI's safety behaviour (issue 10): verification before writing, saved builds that
refuse map options, unknown heights, clearance, snapping reports, coordinates."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import shapely

from skyroute import build as build_file
from skyroute.cli import main
from skyroute.cli.common import join_negative_coordinates
from skyroute.demo import delivery_points
from skyroute.map import default_map_path, load_city

MAP = str(default_map_path())
GOOD = Path(__file__).resolve().parents[1] / "data" / "good"


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def city():
    return load_city(default_map_path(), altitude_m=20.0, radius_m=300.0, clearance_m=1.0)


@pytest.fixture(scope="module")
def endpoints(city):
    depot, customers = delivery_points(city, 1, seed=5, min_separation_m=150.0)
    a, b = city.to_lonlat(np.array([depot, customers[0]]))
    return f"{a[1]:.7f},{a[0]:.7f}", f"{b[1]:.7f},{b[0]:.7f}"


def plan(endpoints, *extra: str) -> list[str]:
    a, b = endpoints
    return ["plan", MAP, "--altitude", "20", "--radius", "300", "--from", a, "--to", b, *extra]


@pytest.fixture(scope="module")
def saved_build(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("build") / "helsinki.skyroute"
    assert main(["build", MAP, "--altitude", "20", "--radius", "300", "-o", str(out), "-q"]) == 0
    return out


def test_plan_reports_heights_and_verification(tmp_path, capsys, endpoints):
    out = tmp_path / "r.geojson"
    code, stdout, _ = run(capsys, *plan(endpoints, "-o", str(out)))
    assert code == 0
    assert "have no usable height tag; treated as obstacles at every altitude" in stdout
    assert "verified clearance" in stdout and "(required 1 m)" in stdout
    props = json.loads(out.read_text())["properties"]
    assert props["clearance_m"] == 1.0 and props["min_clearance_m"] >= 1.0
    assert props["unknown_height"] == "obstacle" and props["unknown_heights"] > 0
    assert props["snaps"] == []
    coords = json.loads(out.read_text())["geometry"]["coordinates"]
    assert all(len(repr(c)) <= 14 for p in coords for c in p[:2])  # no 24.939999999999998


def test_assumed_heights_are_reported(capsys, endpoints):
    code, stdout, _ = run(capsys, *plan(endpoints, "--unknown-height", "assume:9"))
    assert code == 0 and "assumed 9 m tall (--unknown-height assume:9)" in stdout


def test_clearance_is_kept_and_reported(tmp_path, capsys, endpoints, city):
    out = tmp_path / "r.geojson"
    code, _, err = run(capsys, *plan(endpoints, "--clearance", "4", "-o", str(out), "-q"))
    assert code == 0, err
    feature = json.loads(out.read_text())
    lonlat = np.array(feature["geometry"]["coordinates"])[:, :2]
    line = shapely.LineString(city.to_local(lonlat))
    fp = city.buildings.footprints[city.buildings.blocking]
    assert float(shapely.distance(line, fp).min()) >= 4.0 - 1e-6
    assert feature["properties"]["clearance_m"] == 4.0


def test_saved_build_refuses_map_options(capsys, saved_build, endpoints):
    a, b = endpoints
    for extra in (
        ["--altitude", "30"],
        ["--min-cell", "1"],
        ["--bound", "paper"],
        ["--clearance", "2"],
        ["--unknown-height", "assume:5"],
    ):
        code, _, err = run(capsys, "plan", str(saved_build), "--from", a, "--to", b, *extra)
        assert code == 2, extra
        assert "is a saved build" in err and extra[0] in err and "cannot be applied" in err
    code, _, err = run(capsys, "plan", str(saved_build), "--from", a, "--to", b, "-q")
    assert code == 0, err


def test_saved_build_says_its_obstacles_are_grown(tmp_path, capsys, saved_build, endpoints):
    """A build keeps the footprints grown by the map's clearance (1 m by default): the clearance
    is verified to those, and the report says so instead of a bare "required 0 m"."""
    a, b = endpoints
    out = tmp_path / "r.geojson"
    code, stdout, err = run(capsys, "plan", str(saved_build), "--from", a, "--to", b, "-o", str(out))
    assert code == 0, err
    assert "to the nearest obstacle grown by the build's 1 m clearance (required 0 m)" in stdout
    assert json.loads(out.read_text())["properties"]["obstacles_grown_m"] == 1.0


def _across_a_building(city) -> tuple[str, str]:
    """Two free points whose straight line crosses a blocking building."""
    from skyroute import verify_route

    fp = city.buildings.footprints[city.buildings.blocking]
    for k in np.argsort(-shapely.area(fp)):
        c = fp[k].centroid
        x0, _, x1, _ = fp[k].bounds
        a, b = np.array([x0 - 12.0, c.y]), np.array([x1 + 12.0, c.y])
        if all(verify_route(p[None], city, check_area=False).ok for p in (a, b)) and np.hypot(*a) < 280:
            (la, pa), (lb, pb) = city.to_lonlat(np.array([a, b]))
            return f"{pa:.7f},{la:.7f}", f"{pb:.7f},{lb:.7f}"
    raise AssertionError("no building to fly across")


def test_tampered_build_is_caught_by_verification(tmp_path, capsys, saved_build, city, monkeypatch):
    """Zones edited to 'safe' make the planner fly through buildings: exit 4, no file."""
    real = build_file.load_build(saved_build)
    dec = real.decomposition
    safe = dataclasses.replace(dec, zones=np.full(len(dec), dec.safest_zone, dtype=dec.zones.dtype))
    monkeypatch.setattr(build_file, "load_build", lambda path: dataclasses.replace(real, decomposition=safe))
    a, b = _across_a_building(city)
    out = tmp_path / "route.plan"
    code, _, err = run(capsys, "plan", str(saved_build), "--from", a, "--to", b, "-o", str(out), "-q")
    assert code == 4, err
    assert "failed the safety check" in err and "(LAT,LON)" in err and "enters" in err
    assert not out.exists()


def test_snaps_are_reported_on_the_cli_and_in_the_file(tmp_path, capsys, city, endpoints):
    fp = city.buildings.footprints[city.buildings.blocking]
    solid = [g for g in fp if g.geom_type == "Polygon" and not g.interiors and 200 < g.area < 3000]
    a, _ = endpoints
    out = tmp_path / "r.geojson"
    planned = 0
    for g in solid[:10]:  # some buildings snap into a yard enclosed by others: no route there
        inner = shapely.get_coordinates(shapely.point_on_surface(g))[0]
        lon, lat = city.to_lonlat(inner)
        argv = [
            "plan",
            MAP,
            "--altitude",
            "20",
            "--radius",
            "300",
            "--from",
            a,
            "--to",
            f"{lat:.7f},{lon:.7f}",
        ]
        code, _, err = run(capsys, *argv, "-q")
        assert code == 2 and "inside building" in err and "--snap" in err
        code, _, err = run(capsys, *argv, "--snap", "200", "-o", str(out), "-q")
        if code == 3:
            continue
        assert code == 0, err
        assert f"snapped --to {lat:.7f},{lon:.7f} by" in err and "out of an obstacle cell" in err
        (snap,) = json.loads(out.read_text())["properties"]["snaps"]
        assert snap["point"] == "--to" and snap["distance_m"] > 0
        assert snap["from_lonlat"] == pytest.approx([lon, lat], abs=1e-7)
        planned += 1
    assert planned >= 3


def test_standard_output_and_firmware(capsys, endpoints):
    code, stdout, err = run(
        capsys, *plan(endpoints, "-o", "-", "--format", "plan", "--firmware", "ardupilot")
    )
    assert code == 0, err
    mission = json.loads(stdout)
    assert mission["mission"]["firmwareType"] == 3  # MAV_AUTOPILOT_ARDUPILOTMEGA
    assert "route:" in err  # the summary goes to stderr, the document to stdout


def test_negative_coordinates_and_the_antimeridian(tmp_path, capsys):
    """A Fiji map across lon 180: typed with plain minus signs, centred on the right side."""
    feats = []
    for i, lon in enumerate([179.995, -179.995]):
        ring = [[lon, -16.8], [lon + 0.001, -16.8], [lon + 0.001, -16.799], [lon, -16.799], [lon, -16.8]]
        feats.append(
            {
                "type": "Feature",
                "properties": {"height": 30, "osm_id": f"way/{i}"},
                "geometry": {"type": "Polygon", "coordinates": [ring]},
            }
        )
    path = tmp_path / "fiji.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": feats}), encoding="utf-8")
    c = load_city(path, altitude_m=20.0)
    assert abs(abs(c.center[0]) - 180.0) < 0.01  # not lon 0
    out = tmp_path / "r.geojson"
    code, _, err = run(
        capsys,
        "plan",
        str(path),
        "--altitude",
        "20",
        "--from",
        "-16.7995,179.9975",
        "--to",
        "-16.7995,-179.9975",
        "-o",
        str(out),
        "-q",
    )
    assert code == 0, err
    coords = json.loads(out.read_text())["geometry"]["coordinates"]
    assert coords[0][:2] == [179.9975, -16.7995] and coords[-1][:2] == [-179.9975, -16.7995]


def test_join_negative_coordinates():
    argv = ["plan", "m", "--from", "-1.5,-2", "--via", "-.5,3", "--snap", "-1"]
    assert join_negative_coordinates(argv) == ["plan", "m", "--from=-1.5,-2", "--via=-.5,3", "--snap", "-1"]
    assert join_negative_coordinates(["--to", "--from"]) == ["--to", "--from"]
    assert join_negative_coordinates(["--", "--from", "-1,2"]) == ["--", "--from", "-1,2"]


def test_rgeojson_maps_plan_with_local_points(tmp_path, capsys):
    field = str(GOOD / "all_kinds.rgeojson")
    code, stdout, err = run(
        capsys, "plan", field, "--altitude", "10", "--from-xy", "-20,-20", "--to-xy", "120,70"
    )
    assert code == 0, err
    assert "verified clearance" in stdout
    code, _, err = run(capsys, "plan", field, "--altitude", "10", "--from", "1,2", "--to-xy", "120,70")
    assert code == 2 and "--from-xy" in err and "--origin" in err
    code, _, err = run(
        capsys,
        "plan",
        field,
        "--altitude",
        "10",
        "--from-xy",
        "-20,-20",
        "--to-xy",
        "120,70",
        "-o",
        str(tmp_path / "r.geojson"),
    )
    assert code == 2 and "--origin" in err
    out = tmp_path / "r.gpx"
    code, _, err = run(
        capsys,
        "plan",
        field,
        "--altitude",
        "10",
        "--from-xy",
        "-20,-20",
        "--to-xy",
        "120,70",
        "--origin",
        "1.29,103.85",
        "-o",
        str(out),
        "-q",
    )
    assert code == 0, err
    assert out.exists()
    code, _, err = run(
        capsys, "plan", MAP, "--altitude", "20", "--origin", "1,2", "--from-xy", "0,0", "--to-xy", "10,0"
    )
    assert code == 2 and "--origin is for RGeoJSON maps" in err


# -- issue 10, the rest: open sky, enclosed points, ground elevations, info, --routes, bench --help

LON0, LAT0 = 24.94, 60.17
DX, DY = 1 / (111320 * np.cos(np.radians(LAT0))), 1 / 110574  # [deg per m], near enough here


def _latlon(x: float, y: float) -> str:
    return f"{LAT0 + y * DY:.7f},{LON0 + x * DX:.7f}"


def _box(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]
    return [[LON0 + x * DX, LAT0 + y * DY] for x, y in corners]


def _map(tmp_path: Path, rings: list[tuple[list[list[list[float]]], dict]], name: str = "m.geojson") -> str:
    feats = [
        {"type": "Feature", "properties": props, "geometry": {"type": "Polygon", "coordinates": r}}
        for r, props in rings
    ]
    path = tmp_path / name
    path.write_text(json.dumps({"type": "FeatureCollection", "features": feats}), encoding="utf-8")
    return str(path)


def test_open_sky_gives_the_straight_route(tmp_path, capsys):
    low = _map(
        tmp_path,
        [
            ([_box(x, x, x + 20, x + 20)], {"height": h, "osm_id": f"way/{i}"})
            for i, (x, h) in enumerate([(0, 8), (50, 15), (100, 12)])
        ],
    )
    out = tmp_path / "r.geojson"
    a, v, b = _latlon(5, 60), _latlon(60, 100), _latlon(110, 10)  # the map's extent is x, y 0..120 m
    code, stdout, err = run(
        capsys, "plan", low, "--altitude", "20", "--from", a, "--via", v, "--to", b, "-o", str(out)
    )
    assert code == 0, err
    assert "open sky: no building" in stdout and "15 m (way/1)" in stdout
    feature = json.loads(out.read_text())
    typed = [[float(t.split(",")[1]), float(t.split(",")[0])] for t in (a, v, b)]
    assert feature["geometry"]["coordinates"] == typed  # exactly the three points, in order
    assert feature["properties"]["open_sky"] is True and feature["properties"]["altitude_m"] == 20.0
    # at 12 m two of them block: a real plan, no open sky
    code, stdout, err = run(capsys, "plan", low, "--altitude", "12", "--from", a, "--to", b, "--snap", "5")
    assert code == 0, err
    assert "open sky" not in stdout and "verified clearance" in stdout
    # a point outside the map area is still refused, and so is a building of unknown height
    code, _, err = run(capsys, "plan", low, "--altitude", "20", "--from", a, "--to", _latlon(400, 0))
    assert code == 2 and "outside the map area" in err
    rings = [([_box(0, 0, 20, 20)], {"height": 5}), ([_box(50, 0, 70, 20)], {"building": "yes"})]
    unknown = _map(tmp_path, rings, name="unknown.geojson")
    code, stdout, err = run(
        capsys,
        "plan",
        unknown,
        "--altitude",
        "20",
        "--from",
        _latlon(25, 10),
        "--to",
        _latlon(45, 10),
        "--snap",
        "5",
    )
    assert code == 0, err
    assert "open sky" not in stdout  # the untagged one is an obstacle
    code, _, err = run(capsys, "build", low, "--altitude", "20", "-o", str(tmp_path / "b.skyroute"))
    assert code == 2 and "no building reaches altitude 20 m" in err and "--altitude" in err


def test_enclosed_goal_is_named_with_its_buildings(tmp_path, capsys):
    yard = _box(0, 0, 100, 100), _box(30, 30, 70, 70)[::-1]
    path = _map(
        tmp_path,
        [
            ([*yard], {"height": 30, "osm_id": "way/1", "name": "Yard block"}),
            ([_box(-150, -150, -140, -140)], {"height": 30, "osm_id": "way/2"}),
            ([_box(200, 200, 210, 210)], {"height": 30, "osm_id": "way/3"}),
        ],
    )
    inside, outside = _latlon(50, 50), _latlon(-100, -100)
    code, _, err = run(capsys, "plan", path, "--altitude", "20", "--from", outside, "--to", inside)
    assert code == 3, err
    assert f"--to {inside} is enclosed by buildings (building way/1 (Yard block))" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    code, _, err = run(capsys, "plan", path, "--altitude", "20", "--from", inside, "--to", outside)
    assert code == 3 and f"--from {inside} is enclosed by buildings" in err


def test_ground_elevations_give_standard_heights(tmp_path, capsys, endpoints):
    gpx, geo = tmp_path / "r.gpx", tmp_path / "r.geojson"
    code, _, err = run(capsys, *plan(endpoints, "-o", str(gpx), "-q"))
    assert code == 0, err
    assert "<ele>" not in gpx.read_text() and "altitude_above_takeoff_m>20<" in gpx.read_text()
    code, _, err = run(capsys, *plan(endpoints, "-o", str(gpx), "--home-elevation", "12.5", "-q"))
    assert code == 0, err
    assert "<ele>32.5</ele>" in gpx.read_text()
    code, _, err = run(capsys, *plan(endpoints, "-o", str(geo), "--home-elevation", "12.5", "-q"))
    coords = json.loads(geo.read_text())["geometry"]["coordinates"]
    assert code == 0 and all(len(c) == 2 for c in coords)  # sea level is not the ellipsoid
    code, _, err = run(capsys, *plan(endpoints, "-o", str(geo), "--ground-wgs84", "30", "-q"))
    feature = json.loads(geo.read_text())
    assert code == 0 and {c[2] for c in feature["geometry"]["coordinates"]} == {50.0}
    assert feature["properties"]["ground_wgs84_m"] == 30.0
    both = ("--home-elevation", "12", "--ground-amsl", "15")
    code, _, err = run(capsys, *plan(endpoints, "-o", str(gpx), *both))
    assert code == 2 and "disagree" in err


def test_info_without_altitude_summarises_the_buildings(capsys):
    code, stdout, err = run(capsys, "info", MAP)
    assert code == 0, err
    blocking = load_city(default_map_path(), altitude_m=20.0, unknown_height="ignore").summary()["blocking"]
    assert "572 buildings" in stdout and "306 without a usable height" in stdout
    assert f"{blocking} at 20 m" in stdout and "give --altitude" in stdout
    code, _, err = run(capsys, "info", MAP, "--radius", "100")
    assert code == 2 and "--altitude" in err


def test_routes_that_are_not_geojson_are_named(tmp_path, capsys, endpoints):
    gpx = tmp_path / "r.gpx"
    assert run(capsys, *plan(endpoints, "-o", str(gpx), "-q"))[0] == 0
    mission = tmp_path / "r.plan"
    assert run(capsys, *plan(endpoints, "-o", str(mission), "-q"))[0] == 0
    view = ["view", MAP, "--altitude", "20", "--radius", "300", "-o", str(tmp_path / "v.html"), "-q"]
    for path, what in (
        (gpx, "is a GPX file, not GeoJSON"),
        (mission, "is a QGroundControl .plan mission"),
        (Path(MAP), "572 polygon feature(s) and no LineString"),
    ):
        code, _, err = run(capsys, *view, "--routes", str(path))
        assert code == 2 and what in err and "Traceback" not in err, err
        assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "v.html").exists()


def test_bench_help_says_where_the_shared_maps_are(capsys):
    from skyroute.bench.scenarios import shared_cities_dir

    with pytest.raises(SystemExit):
        main(["bench", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "$SKYROUTE_SHARED_DATA" in text and "../shared/data/cities" in text
    assert str(shared_cities_dir()) in text.replace(" ", "") or str(shared_cities_dir()) in text


def test_a_gate_narrower_than_the_cells_or_the_clearance(tmp_path, capsys):
    """A yard with a 2 m gate: too narrow for 3 m cells (say so, and what to change), shut by a
    1.5 m clearance (enclosed), flown with 0.5 m cells."""
    walls = [(0, 0, 10, 100), (90, 0, 100, 100), (10, 90, 90, 100), (10, 0, 49, 10), (51, 0, 90, 10),
             (-150, -150, -140, -140), (200, 200, 210, 210)]  # fmt: skip
    path = _map(tmp_path, [([_box(*w)], {"height": 30, "osm_id": f"way/{i}"}) for i, w in enumerate(walls)])
    base = ["plan", path, "--altitude", "20", "--from", _latlon(-100, -100), "--to", _latlon(50, 50)]
    code, _, err = run(capsys, *base, "--clearance", "0", "--min-cell", "3")
    assert code == 3 and "only through gaps narrower than the decomposition's cells" in err
    assert "--min-cell" in err and "enclosed" not in err
    code, _, err = run(capsys, *base, "--clearance", "1.5")
    assert code == 3 and "is enclosed by buildings (" in err and "building way/3" in err
    code, stdout, err = run(capsys, *base, "--clearance", "0", "--min-cell", "0.5")
    assert code == 0, err
    assert "verified clearance" in stdout


def test_progress_bars_show_on_a_terminal_only(monkeypatch):
    """No bar lines in a log file or a pipe; a bar on a terminal (unless --quiet)."""
    import io
    import sys

    from skyroute.cli.common import Progress

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    for stream, shown in ((io.StringIO(), False), (Terminal(), True)):
        monkeypatch.setattr(sys, "stderr", stream)
        bar = Progress(quiet=False).iterate(range(3), "steps")
        assert bool(bar.disable) is (not shown)
        list(bar)
        bar.close()
        assert Progress(quiet=True).iterate([1], "steps") == [1]
