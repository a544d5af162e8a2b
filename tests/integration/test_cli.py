"""The skyroute command line, end to end in a temporary folder."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import shapely

from skyroute.cli import main
from skyroute.demo import delivery_points
from skyroute.map import DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M, default_map_path, load_city

MAP = str(default_map_path())
ALT = str(DEFAULT_MAP_ALTITUDE_M)


@pytest.fixture(scope="module")
def city():
    return load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=DEFAULT_MAP_RADIUS_M)


@pytest.fixture(scope="module")
def endpoints(city):
    depot, customers = delivery_points(city, 2, seed=3)
    a, b = city.to_lonlat(np.array([depot, customers[0]]))
    return f"{a[1]:.7f},{a[0]:.7f}", f"{b[1]:.7f},{b[0]:.7f}", (a, b)


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def plan_args(endpoints, *extra: str) -> list[str]:
    a, b, _ = endpoints
    center = "60.171586,24.94429"
    return [
        "plan",
        MAP,
        "--altitude",
        ALT,
        "--center",
        center,
        "--radius",
        str(DEFAULT_MAP_RADIUS_M),
        "--from",
        a,
        "--to",
        b,
        "--quiet",
        *extra,
    ]


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert "skyroute" in capsys.readouterr().out


def test_demo_writes_routes_and_table(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, _ = run(capsys, "demo")
    assert code == 0
    assert "delivery-1" in out and "every route verified against the exact footprints" in out
    doc = json.loads((tmp_path / "skyroute-demo" / "routes.geojson").read_text())
    assert doc["type"] == "FeatureCollection" and len(doc["features"]) == 6
    plans = sorted((tmp_path / "skyroute-demo").glob("*.plan"))
    assert len(plans) == 6
    assert json.loads(plans[0].read_text())["fileType"] == "Plan"


def test_plan_to_every_format(tmp_path, capsys, endpoints):
    _, _, (a, b) = endpoints
    for fmt in ("geojson", "plan", "kml", "gpx"):
        out_file = tmp_path / f"route.{fmt}"
        code, _, err = run(capsys, *plan_args(endpoints, "-o", str(out_file)))
        assert code == 0, err
        text = out_file.read_text()
        if fmt == "geojson":
            doc = json.loads(text)
            coords = np.array(doc["geometry"]["coordinates"])
            assert doc["geometry"]["type"] == "LineString"
            np.testing.assert_allclose(coords[0, :2], a, atol=1e-7)  # lon, lat order
            np.testing.assert_allclose(coords[-1, :2], b, atol=1e-7)
            assert coords.shape[1] == 2  # no z without --ground-wgs84 (RFC 7946 z is ellipsoidal)
            assert doc["properties"]["altitude_m"] == DEFAULT_MAP_ALTITUDE_M
            assert doc["properties"]["length_m"] > 0 and "peak_risk" in doc["properties"]
        elif fmt == "plan":
            doc = json.loads(text)
            items = [i for i in doc["mission"]["items"] if i["command"] == 16]
            lat, lon = items[0]["params"][4], items[0]["params"][5]
            np.testing.assert_allclose([lon, lat], a, atol=1e-7)
            np.testing.assert_allclose([items[-1]["params"][5], items[-1]["params"][4]], b, atol=1e-7)
        else:
            ET.fromstring(text)


def test_build_then_plan_from_saved_file(tmp_path, capsys, endpoints):
    saved = tmp_path / "helsinki.skyroute"
    code, _, err = run(
        capsys,
        "build",
        MAP,
        "--altitude",
        ALT,
        "--center",
        "60.171586,24.94429",
        "--radius",
        str(DEFAULT_MAP_RADIUS_M),
        "-o",
        str(saved),
        "--quiet",
    )
    assert code == 0, err
    a, b, _ = endpoints
    out_file = tmp_path / "r.geojson"
    code, _, err = run(capsys, "plan", str(saved), "--from", a, "--to", b, "-o", str(out_file), "--quiet")
    assert code == 0, err
    direct = tmp_path / "direct.geojson"
    code, _, _ = run(capsys, *plan_args(endpoints, "-o", str(direct)))
    assert code == 0
    c1 = json.loads(out_file.read_text())["geometry"]["coordinates"]
    c2 = json.loads(direct.read_text())["geometry"]["coordinates"]
    np.testing.assert_allclose(c1, c2, atol=1e-9)
    code, out, _ = run(capsys, "info", str(saved))
    assert code == 0 and "leaves" in out


def test_info_on_field_file(tmp_path, capsys):
    from skyroute import synthetic_city
    from skyroute.field.rgeojson import write_rgeojson

    path = tmp_path / "city.rgeojson"
    write_rgeojson(synthetic_city(n_buildings=12, size_m=400), path)
    code, out, _ = run(capsys, "info", str(path))
    assert code == 0
    assert "Polygon" in out and "12" in out and "[[20, 0], [0, 20]]" in out


def test_existing_output_survives_a_failed_plan(tmp_path, capsys, endpoints):
    out_file = tmp_path / "keep.geojson"
    out_file.write_text("precious")
    args = plan_args(endpoints, "-o", str(out_file))
    args[args.index("--from") + 1] = "95,24.9"
    code, _, _ = run(capsys, *args)
    assert code == 2
    assert out_file.read_text() == "precious"


@pytest.mark.parametrize(
    ("change", "code", "message"),
    [
        ({"--from": "95.0,24.94"}, 2, "latitude 95.0 is outside"),
        ({"--from": "24.94429,60.171586"}, 2, "swap"),
        ({"--from": "60.30,24.94"}, 2, "outside the map"),
        ({"--altitude": "-5"}, 2, "--altitude must be > 0"),
        ({"--altitude": "0"}, 2, "--altitude must be > 0"),
        ({"--from": "sixty,24"}, 2, "LAT,LON"),
    ],
)
def test_bad_input_messages(capsys, endpoints, change, code, message):
    args = plan_args(endpoints)
    for key, value in change.items():
        args[args.index(key) + 1] = value
    try:
        got, _, err = run(capsys, *args)
    except SystemExit as exc:  # argparse rejects some values itself, with exit code 2
        got = exc.code
        err = capsys.readouterr().err
    assert got == code
    assert message in err
    assert "Traceback" not in err


def test_point_inside_a_building(capsys, city, endpoints):
    fp = city.buildings.footprints[city.buildings.blocking]
    inner = shapely.get_coordinates(shapely.point_on_surface(fp[0]))[0]
    lon, lat = city.to_lonlat(inner)
    args = plan_args(endpoints)
    args[args.index("--to") + 1] = f"{lat:.7f},{lon:.7f}"
    code, _, err = run(capsys, *args)
    assert code == 2
    assert "inside building way/" in err and "--snap" in err


def test_unknown_format_and_missing_file(tmp_path, capsys, endpoints):
    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"\x00\x01garbage")
    for path, message in ((junk, "junk.bin"), (tmp_path / "nope.geojson", "nope.geojson")):
        args = plan_args(endpoints)
        args[1] = str(path)
        code, _, err = run(capsys, *args)
        assert code == 2
        assert message in err and "Traceback" not in err


def test_no_building_data_in_area(tmp_path, capsys):
    empty = tmp_path / "empty.geojson"
    empty.write_text(json.dumps({"type": "FeatureCollection", "features": []}))
    code, _, err = run(
        capsys,
        "plan",
        str(empty),
        "--altitude",
        "30",
        "--from",
        "60.17,24.94",
        "--to",
        "60.171,24.941",
        "--quiet",
    )
    assert code == 2
    assert "no building" in err


def test_no_route_exit_code(tmp_path, capsys):
    # a courtyard with no exit: the goal sits inside a closed ring building
    lon0, lat0 = 24.94, 60.17
    d = 0.002
    outer = [
        [lon0 - d, lat0 - d / 2],
        [lon0 + d, lat0 - d / 2],
        [lon0 + d, lat0 + d / 2],
        [lon0 - d, lat0 + d / 2],
    ]
    e = d / 3
    inner = [
        [lon0 - e, lat0 - e / 2],
        [lon0 - e, lat0 + e / 2],
        [lon0 + e, lat0 + e / 2],
        [lon0 + e, lat0 - e / 2],
    ]
    geometry = {"type": "Polygon", "coordinates": [outer + outer[:1], inner + inner[:1]]}
    feat = {"type": "Feature", "properties": {"height": 60}, "geometry": geometry}
    path = tmp_path / "ring.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": [feat]}))
    code, _, err = run(
        capsys,
        "plan",
        str(path),
        "--altitude",
        "30",
        "--from",
        f"{lat0},{lon0}",
        "--to",
        f"{lat0 + d},{lon0 + 2 * d}",
        "--quiet",
        "--center",
        f"{lat0},{lon0}",
        "--radius",
        "400",
    )
    assert code == 3, err
    assert "no route" in err


def test_missing_viz_extra_is_named(capsys, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_matplotlib(name, *args, **kwargs):
        if name == "matplotlib" or name.startswith("matplotlib.") or name.startswith("skyroute.viz"):
            raise ImportError(f"No module named {name!r}", name=name)
        return real_import(name, *args, **kwargs)

    import sys

    for mod in [m for m in sys.modules if m.startswith("skyroute.viz") or m.startswith("skyroute.bench")]:
        monkeypatch.delitem(sys.modules, mod)
    monkeypatch.setattr(builtins, "__import__", no_matplotlib)
    code, _, err = run(capsys, "render", MAP, "-o", "x.png")
    assert code == 2
    assert "skyroute[viz]" in err


def test_plan_risk_weight_and_clearance(tmp_path, capsys, endpoints, city):
    """--risk-weight reaches the planner: a larger weight never gives a riskier route, and the
    table and the GeoJSON properties carry the clearance to the nearest building."""
    from skyroute import evaluate_route

    risks = []
    for w in ("0", "20"):
        out_file = tmp_path / f"route_w{w}.geojson"
        code, _, err = run(capsys, *plan_args(endpoints, "--risk-weight", w, "-o", str(out_file)))
        assert code == 0, err
        props = json.loads(out_file.read_text())["properties"]
        assert props["risk_weight"] == float(w) and props["cost"] == "objective"
        assert props["min_clearance_m"] > 0 and "length_above_0.2_m" in props
        lonlat = np.array(json.loads(out_file.read_text())["geometry"]["coordinates"])[:, :2]
        risks.append(evaluate_route(city.to_local(lonlat), city.field).cumulative_risk)
    assert risks[1] <= risks[0] + 1e-6
    code, out, err = run(capsys, *[a for a in plan_args(endpoints) if a != "--quiet"])
    assert code == 0, err
    assert "clearance" in out
    with pytest.raises(SystemExit):
        main(plan_args(endpoints, "--risk-weight", "-1"))
    assert "--risk-weight must be >= 0" in capsys.readouterr().err


def test_plan_with_the_paper_cost_and_without_refinement(tmp_path, capsys, endpoints):
    for extra in (("--cost", "paper"), ("--no-refine",)):
        out_file = tmp_path / "route.geojson"
        code, _, err = run(capsys, *plan_args(endpoints, *extra, "-o", str(out_file)))
        assert code == 0, err
        assert json.loads(out_file.read_text())["properties"]["refined"] is False


def test_plan_with_weighted_search(tmp_path, capsys, endpoints):
    """--suboptimality runs weighted A*: a verified route whose J is not far above the optimal one."""
    exact, fast = tmp_path / "exact.geojson", tmp_path / "fast.geojson"
    code, _, err = run(capsys, *plan_args(endpoints, "-o", str(exact)))
    assert code == 0, err
    code, _, err = run(capsys, *plan_args(endpoints, "-o", str(fast), "--suboptimality", "0.5"))
    assert code == 0, err
    a = json.loads(exact.read_text())["properties"]
    b = json.loads(fast.read_text())["properties"]  # exit 0: the route passed the exact check
    assert a["length_m"] <= 1.5 * b["length_m"] and b["length_m"] <= 1.5 * a["length_m"]
    assert b["cumulative_risk"] >= 0.0
    with pytest.raises(SystemExit) as exc:  # argparse refuses it, naming the option
        run(capsys, *plan_args(endpoints, "--suboptimality", "nan"))
    assert exc.value.code == 2 and "--suboptimality must be >= 0" in capsys.readouterr().err
