"""`skyroute bench` end to end on a small piece of the embedded map."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from skyroute import cli
from skyroute.bench.runner import ALL_PLANNERS, available_planners
from skyroute.map import default_map_path


@pytest.fixture(scope="module")
def bench_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("bench")
    args = ["bench", str(default_map_path()), "--radius", "250", "--queries", "3"]
    code = cli.main([*args, "--rrt-time", "0.2", "--apf-time", "2", "-o", str(out), "--quiet"])
    assert code == 0
    return out


def test_outputs_exist_and_parse(bench_dir: Path) -> None:
    for name in ("queries.json", "results.csv", "summary.json", "table.md"):
        assert (bench_dir / name).is_file(), name
    assert not (bench_dir / "results.csv.partial").exists()
    summary = json.loads((bench_dir / "summary.json").read_text())
    queries = json.loads((bench_dir / "queries.json").read_text())
    assert len(queries["maps"]) == 1
    q = queries["maps"][0]["queries"]
    assert len(q) == 3
    assert {"start_xy", "goal_xy", "start_lonlat", "goal_lonlat"} <= set(q[0])
    assert "adaptive" in summary["overall"]
    assert "| planner | success |" in (bench_dir / "table.md").read_text()
    for builds in summary["builds"].values():
        for info in builds.values():
            if "leaves" in info:  # decompositions: per-zone counts add up to the leaves
                assert sum(info["leaves_per_zone"]) == info["leaves"]


def test_three_rows_per_planner_and_adaptive_succeeds(bench_dir: Path) -> None:
    with open(bench_dir / "results.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    expected, _ = available_planners(ALL_PLANNERS)
    counts = {p: sum(r["planner"] == p for r in rows) for p in expected}
    assert counts == dict.fromkeys(expected, 3)
    adaptive = [r for r in rows if r["planner"] == "adaptive"]
    assert all(r["success"] == "True" for r in adaptive)
    for r in adaptive:
        assert float(r["length_m"]) >= 200.0  # queries are at least 200 m apart
        assert float(r["peak_risk"]) < 1.0


def test_queries_file_reproduces_the_queries(bench_dir: Path, tmp_path: Path) -> None:
    code = cli.main(
        [
            "bench",
            "--queries-file",
            str(bench_dir / "queries.json"),
            "--planners",
            "adaptive",
            "-o",
            str(tmp_path),
            "--quiet",
        ]
    )
    assert code == 0
    a = json.loads((bench_dir / "queries.json").read_text())["maps"][0]["queries"]
    b = json.loads((tmp_path / "queries.json").read_text())["maps"][0]["queries"]
    assert [x["start_xy"] for x in a] == [x["start_xy"] for x in b]


def test_bad_planner_is_invalid_input(tmp_path: Path) -> None:
    code = cli.main(["bench", str(default_map_path()), "--planners", "nope", "-o", str(tmp_path), "--quiet"])
    assert code == 2


def test_risk_weights_add_planners_and_a_pareto_plot(tmp_path: Path) -> None:
    out = tmp_path / "pareto"
    code = cli.main(
        [
            "bench",
            str(default_map_path()),
            "--radius",
            "250",
            "--queries",
            "3",
            "--planners",
            "adaptive,apf",
            "--apf-time",
            "2",
            "--risk-weights",
            "0,20",
            "-o",
            str(out),
            "--quiet",
        ]
    )
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["planners"]) == {"adaptive", "adaptive@w=0", "adaptive@w=20", "apf"}
    assert summary["meta"]["config"]["risk_weights"] == [0.0, 20.0]
    assert "pareto.png" in summary["plots"] and (out / "pareto.png").stat().st_size > 0
    from skyroute.bench.report import pareto_points

    series = pareto_points(summary)
    assert [w for _, _, w in series["adaptive"]] == [0.0, 6.0, 20.0]
    assert len(series["apf"]) == 1
    # a larger weight buys a route with no more cumulative risk
    cum = {w: c for _, c, w in series["adaptive"]}
    assert cum[20.0] <= cum[0.0] + 1e-9


def test_bad_risk_weights_are_rejected(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        cli.main(["bench", str(default_map_path()), "--risk-weights", "1,-2", "-o", str(tmp_path)])
    assert "--risk-weights" in capsys.readouterr().err
