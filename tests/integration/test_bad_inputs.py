"""Bad input of every kind ends in a one-line error and exit 2, never a traceback (issue 10).

The corpus of bad map files is ``tests/data/bad/maps/``: one test per file, through
both the library (:func:`skyroute.load_city` raises only ``InvalidInputError`` /
``MapDataError``) and the CLI (exit 2, ``skyroute: error: <file>: ...``). Bad
options get the same treatment; fuzzing lives in ``tests/property/test_reader_fuzz.py``.
"""

from __future__ import annotations

import gzip
import json
import os
from pathlib import Path

import pytest

from skyroute import InvalidInputError, MapDataError, ResourceLimitError, load_city
from skyroute.cli import main
from skyroute.map import format as map_format

MAPS = Path(__file__).resolve().parents[1] / "data" / "bad" / "maps"

# file -> a piece of the message that names the defect
CASES = {
    "binary_garbage.osm.pbf": "unrecognised file format",
    "bzip2_garbage.osm.bz2": "could not decompress the file",
    "empty.geojson": "the file is empty",
    "geojson_coordinates_are_text.geojson": "feature 0: bad Polygon coordinates",
    "geojson_features_not_a_list.geojson": "needs a 'features' list",
    "geojson_integer_literal_too_long.geojson": "not usable JSON",
    "geojson_lat_lon_swapped_out_of_range.geojson": "feature 0: bounds",
    "geojson_nested_too_deeply.geojson": "nested too deeply",
    "gzip_truncated.osm.gz": "could not decompress the file",
    "json_not_a_map.json": "neither GeoJSON",
    "osm_change_file.osm": "not OpenStreetMap XML",
    "osm_id_not_a_number.osm": "illegal id: 'abc'",
    "osm_no_buildings.osm": "holds no building footprints",
    "osm_node_lat_out_of_range.osm": "wrong format for coordinate",
    "osm_truncated.osm": "XML parsing error",
    "overpass_members_are_strings.json": "member 0 must be an object",
    "overpass_members_not_a_list.json": "members must be a list",
    "overpass_node_id_infinite.json": "element 0 (node inf)",
    "overpass_node_lat_is_text.json": "could not convert string to float",
    "overpass_way_without_id.json": "element 3",
    "plain_text.geojson": "unrecognised file format",
    "xml_not_osm.osm": "not OpenStreetMap XML",
}

PLAN = ["--altitude", "20", "--from", "60.17,24.94", "--to", "60.171,24.941", "-q"]


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _assert_one_error(err: str, *pieces: str) -> None:
    assert "Traceback" not in err
    head = err.splitlines()[0]
    assert head.startswith("skyroute: error: "), err
    for piece in pieces:
        assert piece in err, err


def test_corpus_is_complete():
    assert sorted(p.name for p in MAPS.iterdir()) == sorted(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_library_raises_only_input_errors(name):
    with pytest.raises((InvalidInputError, MapDataError)) as info:
        load_city(MAPS / name, altitude_m=20.0)
    assert CASES[name] in str(info.value)
    assert str(MAPS / name) in str(info.value)  # the file is named


@pytest.mark.parametrize("name", sorted(CASES))
def test_cli_plan_exits_2_with_one_line(capsys, name):
    code, out, err = _run(capsys, "plan", str(MAPS / name), *PLAN)
    assert code == 2 and out == ""
    _assert_one_error(err, CASES[name], name)


def test_gzip_bomb_is_refused_before_it_is_read(tmp_path, monkeypatch, capsys):
    """3 MB of gzip holding 3 GB is the issue's bomb; here 40 KB holding 40 MB against a 4 MB cap."""
    monkeypatch.setattr(map_format, "MAX_MAP_BYTES", 4 * 2**20)
    bomb = tmp_path / "bomb.osm.gz"
    with gzip.open(bomb, "wb", compresslevel=9) as fh:
        fh.write(b'<?xml version="1.0"?><osm version="0.6">')
        for _ in range(40):
            fh.write(b" " * 2**20)
    assert bomb.stat().st_size < 100_000
    with pytest.raises(ResourceLimitError, match="decompresses to more than 4 MiB"):
        load_city(bomb, altitude_m=20.0)
    json_bomb = tmp_path / "bomb.geojson.gz"
    with gzip.open(json_bomb, "wb") as fh:
        fh.write(b'{"type": "FeatureCollection", "features": [], "pad": "' + b"x" * 5 * 2**20 + b'"}')
    code, _, err = _run(capsys, "plan", str(json_bomb), *PLAN)
    assert code == 2
    _assert_one_error(err, "decompresses to more than 4 MiB")
    big = tmp_path / "big.geojson"
    big.write_text(json.dumps({"type": "FeatureCollection", "features": [], "pad": "x" * 5 * 2**20}))
    with pytest.raises(ResourceLimitError, match="holds more than 4 MiB"):
        load_city(big, altitude_m=20.0)


def test_tiny_min_cell_is_refused_with_the_options_to_change(capsys):
    from skyroute import default_map_path

    code, out, err = _run(
        capsys,
        "plan",
        str(default_map_path()),
        "--altitude",
        "20",
        "--radius",
        "300",
        "--from",
        "60.1705,24.9410",
        "--to",
        "60.1690,24.9480",
        "--min-cell",
        "0.001",
        "-q",
    )
    assert code == 2 and out == ""
    _assert_one_error(err, "--min-cell", "--radius", "--max-memory", "leaves")


def test_max_memory_lets_a_user_allow_more(capsys):
    from skyroute import default_map_path

    argv = ["plan", str(default_map_path()), "--altitude", "20", "--radius", "200",
            "--from", "60.1717,24.9431", "--to", "60.1710,24.9460", "--min-cell", "1", "-q"]  # fmt: skip
    # refused by the estimate made before decomposing (a lower bound from the obstacle
    # boundaries: 5.9e3 leaves, about 3.4 MB, for this map and --min-cell 1)
    code, _, err = _run(capsys, *argv, "--max-memory", "2M")
    assert code == 2
    _assert_one_error(err, "more than the 0.00195 GiB allowed", "--min-cell", "--max-memory")
    code, _, err = _run(capsys, *argv, "--max-memory", "2G", "--snap", "5")
    assert code == 0, err


@pytest.mark.parametrize(
    ("option", "value", "piece"),
    [
        ("--snap", "nan", "--snap must be >= 0"),
        ("--snap", "inf", "--snap must be >= 0"),
        ("--snap", "-1", "--snap must be >= 0"),
        ("--clearance", "-0.5", "--clearance must be >= 0"),
        ("--clearance", "nan", "--clearance must be >= 0"),
        ("--unknown-height", "tall", "--unknown-height must be 'obstacle' or 'assume:M'"),
        ("--unknown-height", "assume:-3", "--unknown-height must be 'obstacle' or 'assume:M'"),
        ("--unknown-height", "ignore", "--unknown-height must be 'obstacle' or 'assume:M'"),
        ("--max-memory", "lots", "--max-memory must be a size"),
        ("--max-memory", "0", "--max-memory must be at least 1 byte"),
        ("--band", "-2", "--band must be >= 0"),
        ("--altitude", "nan", "--altitude must be > 0"),
    ],
)
def test_bad_options_exit_2(capsys, option, value, piece):
    from skyroute import default_map_path

    argv = [
        "plan",
        str(default_map_path()),
        "--altitude",
        "20",
        "--from",
        "60.17,24.94",
        "--to",
        "60.171,24.941",
    ]
    if option == "--altitude":
        argv[3] = value
    else:
        argv += [option, value]
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    _, err = capsys.readouterr()
    assert piece in err and "Traceback" not in err


def test_demo_output_that_is_a_file(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("keep me", encoding="utf-8")
    code, _, err = _run(capsys, "demo", "-o", str(target), "-q")
    assert code == 2
    _assert_one_error(err, "is not a folder")
    assert target.read_text(encoding="utf-8") == "keep me"


def test_output_equal_to_the_input_map_is_refused(tmp_path, capsys):
    from skyroute import default_map_path

    src = tmp_path / "map.geojson"
    src.write_bytes(default_map_path().read_bytes())
    before = src.read_bytes()
    code, _, err = _run(
        capsys,
        "plan",
        str(src),
        "--altitude",
        "20",
        "--from",
        "60.1705,24.9410",
        "--to",
        "60.1690,24.9480",
        "-o",
        str(src),
        "-q",
    )
    assert code == 2
    _assert_one_error(err, "is the input")
    assert src.read_bytes() == before


def test_output_that_is_a_symlink_is_refused(tmp_path, capsys):
    from skyroute import default_map_path

    real = tmp_path / "real.geojson"
    real.write_text("{}", encoding="utf-8")
    link = tmp_path / "link.geojson"
    os.symlink(real, link)
    code, _, err = _run(
        capsys,
        "plan",
        str(default_map_path()),
        "--altitude",
        "20",
        "--from",
        "60.1705,24.9410",
        "--to",
        "60.1690,24.9480",
        "-o",
        str(link),
        "-q",
    )
    assert code == 2
    _assert_one_error(err, "symbolic link")
    assert link.is_symlink() and real.read_text(encoding="utf-8") == "{}"


def test_same_start_and_goal_is_refused(capsys):
    from skyroute import default_map_path

    code, _, err = _run(
        capsys,
        "plan",
        str(default_map_path()),
        "--altitude",
        "20",
        "--from",
        "60.1705,24.9410",
        "--to",
        "60.1705,24.9410",
        "-q",
    )
    assert code == 2
    _assert_one_error(err, "same point")


def test_format_without_output_is_refused(capsys):
    from skyroute import default_map_path

    code, _, err = _run(
        capsys,
        "plan",
        str(default_map_path()),
        "--altitude",
        "20",
        "--from",
        "60.1705,24.9410",
        "--to",
        "60.1690,24.9480",
        "--format",
        "kml",
        "-q",
    )
    assert code == 2
    _assert_one_error(err, "--format kml needs -o")


def test_output_with_an_unknown_extension_is_refused_before_planning(tmp_path, capsys):
    from skyroute import default_map_path

    out = tmp_path / "route.shp"
    code, stdout, err = _run(
        capsys,
        "plan",
        str(default_map_path()),
        "--altitude",
        "20",
        "--from",
        "60.1705,24.9410",
        "--to",
        "60.1690,24.9480",
        "-o",
        str(out),
    )
    assert code == 2
    _assert_one_error(err, "-o ", "'.shp'", "--format")
    assert "route:" not in stdout and "format=" not in err and not out.exists()
    code, _, err = _run(
        capsys,
        "plan",
        str(default_map_path()),
        "--altitude",
        "20",
        "--from",
        "60.1705,24.9410",
        "--to",
        "60.1690,24.9480",
        "-o",
        str(out),
        "--format",
        "gpx",
        "-q",
    )
    assert code == 0, err
    assert out.read_text(encoding="utf-8").startswith("<?xml") and "<gpx" in out.read_text(encoding="utf-8")


@pytest.mark.parametrize("option", ["--home-elevation", "--ground-amsl", "--ground-wgs84"])
@pytest.mark.parametrize("value", ["nan", "inf", "high"])
def test_bad_ground_elevations_exit_2(capsys, option, value):
    from skyroute import default_map_path

    argv = ["plan", str(default_map_path()), "--altitude", "20", "--from", "60.17,24.94"]
    with pytest.raises(SystemExit) as info:
        main([*argv, "--to", "60.171,24.941", option, value])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert f"{option} must be a" in err and "Traceback" not in err
