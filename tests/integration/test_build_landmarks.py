"""Landmarks stored in saved builds: ``skyroute build --landmarks K``, and every planner on a build.

``skyroute plan``, the batch engines and the service plan on a saved build with its landmarks
when they are for the request's risk weight (the objective cost), without them otherwise; the
routes stay optimal and the three give the same route (the CLI/service check of
test_cli_serve.py, on a build with landmarks).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pytest

import skyroute
from skyroute.batch import BatchRequest, PlanningContext, open_build, plan_batch
from skyroute.batch.worker import build_from_parts, build_parts
from skyroute.build import load_build
from skyroute.cli import main
from skyroute.map import default_map_path

MAP = ["--altitude", "20", "--radius", "400", "--min-cell", "6"]
A, B = (24.938886, 60.171586), (24.949694, 60.171586)  # (lon, lat): open air on the default map


@pytest.fixture(scope="module")
def builds(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("lm")
    out = {"lm": d / "lm.skyroute", "plain": d / "plain.skyroute"}
    assert main(["build", str(default_map_path()), *MAP, "--landmarks", "4", "-o", str(out["lm"]), "-q"]) == 0
    assert main(["build", str(default_map_path()), *MAP, "-o", str(out["plain"]), "-q"]) == 0
    return out


def _plan_argv(build: Path, out: Path, *extra: str) -> list[str]:
    return [
        "plan",
        str(build),
        "--from",
        f"{A[1]},{A[0]}",
        "--to",
        f"{B[1]},{B[0]}",
        "-o",
        str(out),
        "-q",
        *extra,
    ]


def test_build_stores_the_landmarks_and_says_so(builds: dict[str, Path], capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    b, plain = load_build(builds["lm"]), load_build(builds["plain"])
    assert plain.landmarks is None
    assert b.landmarks is not None and b.landmarks.count == 4 and b.landmarks_risk_weight == 6.0
    np.testing.assert_array_equal(b.decomposition.zones, plain.decomposition.zones)  # the same build
    # the fingerprint is the planner's own: a planner at the default weight takes them as they are
    assert skyroute.Planner(b.decomposition, landmarks=b.landmarks).landmarks is b.landmarks
    # computed a few at a time (for the progress bar), they are the planner's own, bit for bit
    own = skyroute.Planner(b.decomposition, landmarks=4).landmarks
    np.testing.assert_array_equal(b.landmarks.levels, own.levels)
    np.testing.assert_array_equal(b.landmarks.step_m, own.step_m)
    np.testing.assert_array_equal(b.landmarks.leaves, own.leaves)
    out = tmp_path / "w.skyroute"
    argv = ["build", str(default_map_path()), *MAP, "--landmarks", "2", "--risk-weight", "25", "-o", str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr()
    assert "landmarks: 2 (risk weight 25)" in printed.out and "MiB (4 B per leaf)" in printed.out
    assert "computing 2 landmarks" in printed.err
    assert load_build(out).landmarks_risk_weight == 25.0
    assert main(["info", str(out)]) == 0
    assert "landmarks: 2 (risk weight 25" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--landmarks", "-1"], "--landmarks must be an integer from 0 (none) to 64, got '-1'"),
        (["--landmarks", "65"], "got '65'"),
        (["--landmarks", "abc"], "got 'abc'"),
        (["--landmarks", "2.5"], "got '2.5'"),
    ],
)
def test_bad_landmark_counts_are_refused(args: list[str], match: str, capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "x.skyroute"
    with pytest.raises(SystemExit) as info:
        main(["build", str(default_map_path()), *MAP, *args, "-o", str(out)])
    assert info.value.code == 2
    assert match in capsys.readouterr().err
    assert not out.exists()


def test_zero_landmarks_and_a_weight_without_landmarks(capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "zero.skyroute"
    assert main(["build", str(default_map_path()), *MAP, "--landmarks", "0", "-o", str(out), "-q"]) == 0
    assert load_build(out).landmarks is None
    out2 = tmp_path / "w.skyroute"
    assert main(["build", str(default_map_path()), *MAP, "--risk-weight", "3", "-o", str(out2)]) == 2
    assert "give --landmarks K" in capsys.readouterr().err and not out2.exists()


def test_plan_on_a_build_uses_its_landmarks_and_finds_the_same_cost(
    builds: dict[str, Path], monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture, tmp_path: Path
) -> None:
    seen: list[tuple[int, float]] = []
    original = skyroute.Planner.plan_via

    def spy(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        route = original(self, *args, **kwargs)
        seen.append((0 if self.landmarks is None else self.landmarks.count, route.cost))
        return route

    monkeypatch.setattr(skyroute.Planner, "plan_via", spy)
    with caplog.at_level(logging.INFO, logger="skyroute.build"):
        for weight in ("6", "25"):
            for name in ("lm", "plain"):
                assert (
                    main(
                        _plan_argv(
                            builds[name], tmp_path / f"{name}{weight}.geojson", "--risk-weight", weight
                        )
                    )
                    == 0
                )
        assert main(_plan_argv(builds["lm"], tmp_path / "paper.geojson", "--cost", "paper")) == 0
    (lm6, c_lm6), (plain6, c6), (lm25, c_lm25), (plain25, c25), (paper, _) = seen
    assert (lm6, plain6, lm25, plain25, paper) == (4, 0, 0, 0, 0)  # only where they serve the planner
    assert c_lm6 == pytest.approx(c6, rel=1e-9)  # landmarks keep A* optimal: the same optimal cost
    assert c_lm25 == c25  # without them: the very same search
    assert "planning with its 4 landmarks (risk weight 6)" in caplog.text
    assert "they are for risk weight 6, the planner uses 25" in caplog.text
    assert "they serve the 'objective' cost, not 'paper'" in caplog.text
    a = json.loads((tmp_path / "lm6.geojson").read_text())["properties"]
    b = json.loads((tmp_path / "plain6.geojson").read_text())["properties"]
    assert a["length_m"] == pytest.approx(b["length_m"], rel=0.05)  # the same route, up to equal-cost ties


def test_cli_batch_and_service_plan_the_same_route_on_a_landmark_build(
    builds: dict[str, Path], tmp_path: Path
) -> None:
    from skyroute.serve import ServedMap

    path = builds["lm"]
    build = load_build(path)
    served = ServedMap("lm", build, build.decomposition)
    reqs = [BatchRequest("default", (A, B)), BatchRequest("careful", (A, B), risk_weight=25.0)]
    in_file = plan_batch(reqs, path, workers=1)
    ctx = PlanningContext(build_from_parts(build_parts(path)))  # what a Ray actor plans with
    assert ctx.planner(None).landmarks is not None and ctx.planner(25.0).landmarks is None
    assert PlanningContext(open_build(path)).planner(None).landmarks is not None
    assert served.planner(6.0).landmarks is build.landmarks and served.planner(25.0).landmarks is None
    for req, res in zip(reqs, in_file, strict=True):
        weight = 6.0 if req.risk_weight is None else req.risk_weight
        out = tmp_path / f"{req.id}.geojson"
        assert main(_plan_argv(path, out, "--risk-weight", f"{weight:g}")) == 0
        cli = np.array(json.loads(out.read_text())["geometry"]["coordinates"])[:, :2]
        from_parts = ctx.plan((0, req.id, req.points, req.risk_weight, None))
        service = served.plan([A, B], risk_weight=weight)
        assert res.ok and from_parts.ok, (res.error, from_parts.error)
        np.testing.assert_array_equal(res.lonlat, cli)
        np.testing.assert_array_equal(from_parts.lonlat, cli)
        np.testing.assert_array_equal(service.waypoints_lonlat, cli)


def test_a_view_takes_landmarks_only_from_the_build_it_plans_on(builds: dict[str, Path]) -> None:
    from skyroute.serve.zones import AirspaceView

    lm, plain = load_build(builds["lm"]), load_build(builds["plain"])
    with pytest.raises(skyroute.InvalidInputError, match="whose decomposition the view holds"):
        AirspaceView(0, plain.decomposition, plain.field, build=lm)
    assert AirspaceView(0, lm.decomposition, lm.field, build=lm).planner(6.0).landmarks is lm.landmarks
    assert AirspaceView(0, lm.decomposition, lm.field).planner(6.0).landmarks is None
