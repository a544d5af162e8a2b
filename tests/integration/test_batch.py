"""Batch planning end to end: engines agree with Planner.plan_via, per-request errors, the CLI, resume."""

from __future__ import annotations

import csv
import gc
import json
import math
import os
import warnings
from pathlib import Path

import numpy as np
import pytest
import shapely

import skyroute
from skyroute.batch import (
    BatchOptions,
    BatchRequest,
    BatchWriter,
    iter_batch,
    plan_batch,
    read_requests,
    status_path_for,
)
from skyroute.build import load_build, save_build
from skyroute.cli import main
from skyroute.graph.cost import DEFAULT_RISK_WEIGHT
from skyroute.map.projection import LocalProjection

CENTER = (24.94, 60.17)  # (lon, lat)
ALTITUDE_M = 30.0
PROJ = LocalProjection.from_center(*CENTER)

# local metres: two tall blocks, a tall courtyard building (closed yard), a low shed
TALL = [shapely.box(-60, -10, -20, 30), shapely.box(30, -70, 70, -30)]
COURTYARD = shapely.Polygon(
    [(30, 30), (130, 30), (130, 130), (30, 130)], [[(60, 60), (100, 60), (100, 100), (60, 100)]]
)
LOW = shapely.box(-110, -110, -80, -80)


def _ll(x: float, y: float) -> tuple[float, float]:
    lon, lat = PROJ.to_lonlat(np.array([x, y]))
    return float(lon), float(lat)


def _write_map(path: Path, extra: list[shapely.Polygon] = ()) -> None:  # type: ignore[assignment]
    feats = []
    for k, (geom, h) in enumerate(
        [*((g, 50.0) for g in TALL), (COURTYARD, 60.0), (LOW, 10.0), *((g, 80.0) for g in extra)]
    ):
        rings = [geom.exterior, *geom.interiors]
        coords = [[list(_ll(x, y)) for x, y in ring.coords] for ring in rings]
        feats.append(
            {
                "type": "Feature",
                "id": f"way/{k}",
                "properties": {"height": h, "name": f"b{k}"},
                "geometry": {"type": "Polygon", "coordinates": coords},
            }
        )
    doc = {"type": "FeatureCollection", "features": feats}
    path.write_text(json.dumps(doc))


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("batch")
    map_path = d / "town.geojson"
    _write_map(map_path)
    city = skyroute.load_city(map_path, altitude_m=ALTITUDE_M, center=CENTER, radius_m=200.0)
    dec = skyroute.decompose(city.field, min_cell_m=2.0)
    build = d / "town.skyroute"
    save_build(build, city, dec)
    # the same build with 4 landmarks (for the default risk weight), as `skyroute build --landmarks 4`
    lm_build = d / "town-lm.skyroute"
    lm = skyroute.Planner(dec, landmarks=4).landmarks
    save_build(lm_build, city, dec, landmarks=lm, landmarks_risk_weight=DEFAULT_RISK_WEIGHT)
    # a tampered build: the field holds a wall the decomposition does not know about
    wall_map = d / "walled.geojson"
    _write_map(wall_map, extra=[shapely.box(-2, -190, 2, 190)])
    walled = skyroute.load_city(wall_map, altitude_m=ALTITUDE_M, center=CENTER, radius_m=200.0)
    tampered = d / "tampered.skyroute"
    save_build(tampered, walled, dec)
    return {"dir": d, "map": map_path, "build": build, "lm_build": lm_build, "tampered": tampered}


def _requests() -> list[BatchRequest]:
    ok = [
        BatchRequest("west-east", (_ll(-150, 0), _ll(150, -100)), properties={"n": 1}),
        BatchRequest("via", (_ll(-120, -120), _ll(0, 150), _ll(150, 0))),
        BatchRequest("careful", (_ll(-150, 0), _ll(150, -100)), risk_weight=20.0),
        BatchRequest("short", (_ll(-5, -100), _ll(5, -100))),
    ]
    bad = [
        BatchRequest("in-building", (_ll(-40, 10), _ll(150, 0))),
        BatchRequest("off-map", (_ll(-150, 0), _ll(400, 0))),
        BatchRequest("yard", (_ll(80, 80), _ll(-150, 0))),  # closed courtyard: no route out
        BatchRequest("unreadable", error="requests.csv line 9: from_lat must be a number, got 'x'"),
    ]
    reqs = [*ok, *bad]
    # interleave so failures sit between successes; and repeat to span several chunks
    order = [0, 4, 1, 5, 2, 6, 3, 7]
    out = [reqs[i] for i in order]
    return [
        BatchRequest(f"{r.id}-{k}", r.points, r.risk_weight, r.properties, error=r.error)
        for k in range(3)
        for r in out
    ]


EXPECTED = {
    "west-east": "ok",
    "via": "ok",
    "careful": "ok",
    "short": "ok",
    "in-building": "invalid",
    "off-map": "invalid",
    "yard": "no_route",
    "unreadable": "invalid",
}


def _reference(
    build: Path, requests: list[BatchRequest], suboptimality: float = 0.0
) -> list[np.ndarray | None]:
    """What Planner.plan_via gives for each request (None where it raises)."""
    b = load_build(build)
    out: list[np.ndarray | None] = []
    for r in requests:
        if r.error is not None:
            out.append(None)
            continue
        # as `skyroute plan --risk-weight W` plans on the build: the objective, refined against its
        # field, with the build's landmarks where they are for W
        w = DEFAULT_RISK_WEIGHT if r.risk_weight is None else r.risk_weight
        planner = skyroute.Planner(
            b.decomposition, risk_weight=w, field=b.field, landmarks=b.landmarks_for(w)
        )
        try:
            route = planner.plan_via([b.to_local(np.array(p)) for p in r.points], suboptimality=suboptimality)
        except skyroute.SkyrouteError:
            out.append(None)
            continue
        # written (and verified) as (lon, lat) rounded to 1e-8 degrees
        out.append(b.to_local(np.round(b.to_lonlat(route.waypoints), 8)))
    return out


def _check_against_reference(results: list, requests: list[BatchRequest], ref: list) -> None:  # type: ignore[type-arg]
    assert [r.index for r in results] == list(range(len(requests)))
    assert [r.id for r in results] == [q.id for q in requests]
    for res, req, want in zip(results, requests, ref, strict=True):
        kind = req.id.rsplit("-", 1)[0]
        assert res.status == EXPECTED[kind], (req.id, res.error)
        if res.ok:
            assert want is not None
            np.testing.assert_array_equal(res.waypoints_m, want)
            assert res.lonlat is not None and res.lonlat.shape == want.shape
            assert res.length_m > 0 and 0 <= res.peak_risk < 1
        else:
            assert res.error and res.waypoints_m is None


def test_in_process_matches_planner_and_reports_errors(scene: dict[str, Path]) -> None:
    reqs = _requests()
    results = plan_batch(reqs, scene["build"], workers=1, chunk_size=5)
    _check_against_reference(results, reqs, _reference(scene["build"], reqs))
    by_kind = {r.id.rsplit("-", 1)[0]: r for r in results}
    assert "inside building way/0 (b0)" in by_kind["in-building"].error
    assert "outside the map" in by_kind["off-map"].error
    assert by_kind["unreadable"].error.startswith("requests.csv line 9")
    # a higher risk weight never brings the route closer to the blocks
    assert by_kind["careful"].min_clearance_m >= by_kind["west-east"].min_clearance_m


def test_local_workers_match_planner_in_order(scene: dict[str, Path]) -> None:
    reqs = _requests()
    results = plan_batch(reqs, load_build(scene["build"]), workers=2, chunk_size=3)
    _check_against_reference(results, reqs, _reference(scene["build"], reqs))


def test_weighted_search_option_plans_as_the_planner_does(scene: dict[str, Path]) -> None:
    """BatchOptions(suboptimality=e) gives Planner.plan_via(..., suboptimality=e)'s routes."""
    reqs = _requests()[:8]
    opts = BatchOptions(suboptimality=0.5)
    results = plan_batch(reqs, scene["build"], workers=1, options=opts)
    _check_against_reference(results, reqs, _reference(scene["build"], reqs, suboptimality=0.5))
    for bad in (-0.1, math.inf, True):
        with pytest.raises(skyroute.InvalidInputError, match="suboptimality"):
            BatchOptions(suboptimality=bad)  # type: ignore[arg-type]


def test_verification_refuses_routes_through_geometry_the_build_hides(scene: dict[str, Path]) -> None:
    reqs = [
        BatchRequest("across", (_ll(-150, 0), _ll(150, -100))),
        BatchRequest("west", (_ll(-150, 0), _ll(-120, -120))),
    ]
    results = plan_batch(reqs, scene["tampered"], workers=1)
    assert [r.status for r in results] == ["unsafe", "ok"]
    assert "failed the safety check" in results[0].error
    assert "enters building way/4 (b4)" in results[0].error  # the wall
    assert results[0].waypoints_m is None
    b = load_build(scene["tampered"])
    assert results[1].waypoints_m is not None
    assert not skyroute.route_collides(results[1].waypoints_m, b.field)


def test_indices_plan_a_subset_in_the_given_order(scene: dict[str, Path]) -> None:
    reqs = _requests()[:6]
    results = list(iter_batch(reqs, scene["build"], workers=1, indices=[4, 0, 2]))
    assert [r.index for r in results] == [4, 0, 2]


def test_bad_arguments_raise(scene: dict[str, Path]) -> None:
    reqs = _requests()[:1]
    with pytest.raises(skyroute.InvalidInputError, match="engine must be"):
        plan_batch(reqs, scene["build"], engine="dask")  # type: ignore[arg-type]
    with pytest.raises(skyroute.InvalidInputError, match="workers must be"):
        plan_batch(reqs, scene["build"], workers=0)
    with pytest.raises(skyroute.InvalidInputError, match="no such saved build"):
        plan_batch(reqs, scene["dir"] / "missing.skyroute")
    with pytest.raises(skyroute.InvalidInputError, match="needs engine='ray'"):
        plan_batch(reqs, scene["build"], address="auto")
    with pytest.raises(skyroute.InvalidInputError, match="snap_m"):
        BatchOptions(snap_m=-1.0)


# -- Ray -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def ray_instance():  # type: ignore[no-untyped-def]
    ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'skyroute[ray]')")
    for attempt in range(2):  # an overloaded machine can miss Ray's fixed 30 s node start-up wait
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ResourceWarning)
                ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
            break
        except Exception as exc:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ResourceWarning)
                ray.shutdown()
                gc.collect()
            if attempt == 1:
                if os.environ.get("CI") == "true" or "timed out during startup" not in str(exc):
                    raise
                # only on a shared development machine: CI (2 idle cores) must start Ray
                pytest.skip(f"Ray's node did not start within its fixed 30 s (load {os.getloadavg()[0]:.0f})")
    yield ray
    # Ray's shutdown drops the Popen objects of its node processes, which may still be
    # exiting: their ResourceWarning is Ray's business, not a failure of this suite
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ResourceWarning)
        ray.shutdown()
        gc.collect()


def test_ray_engine_matches_planner_in_order(scene: dict[str, Path], ray_instance) -> None:  # type: ignore[no-untyped-def]
    reqs = _requests()
    seen: list[object] = []
    results = plan_batch(reqs, scene["build"], engine="ray", workers=2, chunk_size=2)
    _check_against_reference(results, reqs, _reference(scene["build"], reqs))
    # the arrays came from the object store: a second run reuses the running instance
    results2 = list(iter_batch(reqs[:4], scene["build"], engine="ray", workers=2, on_engine=seen.append))
    assert [r.status for r in results2] == [r.status for r in results[:4]]
    assert ray_instance.is_initialized()
    assert len(seen[0].worker_memory) >= 1  # type: ignore[attr-defined]


def test_engines_plan_with_the_landmarks_of_a_build(scene: dict[str, Path], ray_instance) -> None:  # type: ignore[no-untyped-def]
    """A build with landmarks: local worker processes and Ray actors plan as the planner with them."""
    assert load_build(scene["lm_build"]).landmarks is not None
    reqs = _requests()
    ref = _reference(scene["lm_build"], reqs)
    _check_against_reference(plan_batch(reqs, scene["lm_build"], workers=2, chunk_size=3), reqs, ref)
    _check_against_reference(
        plan_batch(reqs, scene["lm_build"], engine="ray", workers=2, chunk_size=4), reqs, ref
    )


# -- CLI, output files and resume -------------------------------------------------


def _write_csv(path: Path, reqs: list[BatchRequest]) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["id", "from_lat", "from_lon", "to_lat", "to_lon", "via", "risk_weight", "customer"])
        for k, r in enumerate(reqs):
            if r.error is not None:
                w.writerow([r.id, "x", "0", "0", "0", "", "", f"c{k}"])
                continue
            (lon0, lat0), *vias, (lon1, lat1) = r.points
            via = ";".join(f"{lat!r},{lon!r}" for lon, lat in vias)
            w.writerow(
                [
                    r.id,
                    repr(lat0),
                    repr(lon0),
                    repr(lat1),
                    repr(lon1),
                    via,
                    "" if r.risk_weight is None else r.risk_weight,
                    f"c{k}",
                ]
            )


def _status_rows(out: Path) -> list[dict[str, str]]:
    with status_path_for(out).open(newline="") as fh:
        return list(csv.DictReader(fh))


def test_cli_batch_writes_routes_and_status(scene: dict[str, Path], tmp_path: Path) -> None:
    reqs = _requests()
    req_csv = tmp_path / "requests.csv"
    _write_csv(req_csv, reqs)
    out = tmp_path / "routes.geojson"
    assert (
        main(
            ["batch", str(req_csv), "--map", str(scene["build"]), "-o", str(out), "--workers", "1", "--quiet"]
        )
        == 0
    )
    doc = json.loads(out.read_text())
    assert doc["type"] == "FeatureCollection"
    rows = _status_rows(out)
    assert [r["id"] for r in rows] == [r.id for r in reqs]
    assert [r["status"] for r in rows] == [EXPECTED[r.id.rsplit("-", 1)[0]] for r in reqs]
    ok_ids = [r["id"] for r in rows if r["status"] == "ok"]
    assert [f["properties"]["request_id"] for f in doc["features"]] == ok_ids
    b = load_build(scene["build"])
    ref = dict(zip([r.id for r in reqs], _reference(scene["build"], reqs), strict=True))
    for f in doc["features"]:
        coords = np.array(f["geometry"]["coordinates"])
        assert coords.shape[1] == 2 and f["properties"]["altitude_m"] == ALTITUDE_M  # RFC 7946 [lon, lat]
        xy = b.to_local(coords)
        np.testing.assert_allclose(xy, ref[f["id"]], atol=1e-6)
        assert not skyroute.route_collides(xy, b.field)
        assert f["properties"]["customer"].startswith("c")  # passed through
        assert f["properties"]["verified"] is True
    assert not list(tmp_path.glob("*.partial"))


def test_batch_routes_equal_skyroute_plan_routes(scene: dict[str, Path], tmp_path: Path) -> None:
    # a request's risk_weight means what `skyroute plan --risk-weight` means: the same route
    a, b = _ll(-150, 0), _ll(150, -100)
    reqs = [BatchRequest("careful", (a, b), risk_weight=20.0), BatchRequest("default", (a, b))]
    results = plan_batch(reqs, scene["build"], workers=1)
    assert [r.status for r in results] == ["ok", "ok"]
    for res, weight in zip(results, (["--risk-weight", "20"], []), strict=True):
        out = tmp_path / f"{res.id}.geojson"
        argv = ["plan", str(scene["build"]), "--from", f"{a[1]},{a[0]}", "--to", f"{b[1]},{b[0]}",
                *weight, "-o", str(out), "--quiet"]  # fmt: skip
        assert main(argv) == 0
        cli = np.array(json.loads(out.read_text())["geometry"]["coordinates"])[:, :2]
        assert res.lonlat is not None and cli.shape == res.lonlat.shape
        np.testing.assert_array_equal(cli, res.lonlat)  # both write 1e-8 degrees
    # and the weight matters: the careful route is another route
    assert not np.array_equal(results[0].waypoints_m, results[1].waypoints_m)


def test_cli_batch_from_a_map_file_and_geojson_requests(scene: dict[str, Path], tmp_path: Path) -> None:
    reqs = [r for r in _requests()[:8] if r.error is None]
    feats = [
        {
            "type": "Feature",
            "id": r.id,
            "properties": {"k": i} if r.risk_weight is None else {"k": i, "risk_weight": r.risk_weight},
            "geometry": {
                "type": "LineString" if i % 2 else "MultiPoint",
                "coordinates": [list(p) for p in r.points],
            },
        }
        for i, r in enumerate(reqs)
    ]
    req_path = tmp_path / "requests.geojson"
    req_path.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    out = tmp_path / "routes.geojson"
    code = main(
        [
            "batch",
            str(req_path),
            "--map",
            str(scene["map"]),
            "--altitude",
            str(ALTITUDE_M),
            "--center",
            f"{CENTER[1]},{CENTER[0]}",
            "--radius",
            "200",
            "--min-cell",
            "2",
            "-o",
            str(out),
            "--workers",
            "1",
            "--quiet",
        ]
    )
    assert code == 0
    rows = _status_rows(out)
    assert [r["status"] for r in rows] == [EXPECTED[r.id.rsplit("-", 1)[0]] for r in reqs]
    # the same requests over a build of the same map with the same options give the same routes
    build = tmp_path / "same.skyroute"
    map_options = ["--altitude", str(ALTITUDE_M), "--center", f"{CENTER[1]},{CENTER[0]}", "--radius", "200",
                   "--min-cell", "2"]  # fmt: skip
    assert main(["build", str(scene["map"]), *map_options, "-o", str(build), "--quiet"]) == 0
    ref = plan_batch(reqs, build, workers=1)
    assert sum(r.ok for r in ref) == sum(row["status"] == "ok" for row in rows) > 0
    feats_out = {f["id"]: f for f in json.loads(out.read_text())["features"]}
    for r in ref:
        if r.ok:
            np.testing.assert_allclose(np.array(feats_out[r.id]["geometry"]["coordinates"])[:, :2], r.lonlat)


def _features(out: Path) -> list[dict]:  # type: ignore[type-arg]
    """The routes of an output, without the (timing-dependent) planning time."""
    feats = json.loads(out.read_text())["features"]
    for f in feats:
        del f["properties"]["planning_time_s"]
    return feats  # type: ignore[no-any-return]


def _statuses(out: Path) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k != "planning_time_s"} for r in _status_rows(out)]


def test_resume_skips_done_requests_and_recovers_a_truncated_run(
    scene: dict[str, Path], tmp_path: Path
) -> None:
    reqs = _requests()
    req_csv = tmp_path / "requests.csv"
    _write_csv(req_csv, reqs)
    full = tmp_path / "full.geojson"
    args = ["--map", str(scene["build"]), "--workers", "1", "--quiet"]
    assert main(["batch", str(req_csv), *args, "-o", str(full)]) == 0
    # an interrupted run: half the results written, then a crash mid-line
    out = tmp_path / "routes.geojson"
    parsed = read_requests(req_csv)
    fp = json.loads(full.read_text())["skyroute_batch"]
    fp = {k: v for k, v in fp.items() if k not in ("format", "version")}
    writer = BatchWriter(out, fingerprint=fp, altitude_m=ALTITUDE_M)
    for res in iter_batch(parsed, scene["build"], workers=1, indices=list(range(10))):
        writer.write(parsed[res.index], res)
    writer.flush()
    writer.abort()
    with (out.parent / (out.name + ".partial")).open("a") as fh:
        fh.write(',{"type": "Feature", "geometry": {"type": "LineSt')  # torn write
    with (status_path_for(out).parent / (status_path_for(out).name + ".partial")).open("a") as fh:
        fh.write("10,via-1,o")
    assert not out.exists()  # nothing final until the batch completes
    assert main(["batch", str(req_csv), *args, "-o", str(out)]) == 0
    assert _features(out) == _features(full)
    assert _statuses(out) == _statuses(full)
    # a complete output: re-running plans nothing and keeps everything
    before = out.read_text()
    assert main(["batch", str(req_csv), *args, "-o", str(out)]) == 0
    assert out.read_text() == before  # kept as it was, nothing planned again
    # another map (or other options) refuses to mix runs; --restart starts afresh
    assert (
        main(
            [
                "batch",
                str(req_csv),
                "--map",
                str(scene["tampered"]),
                "--workers",
                "1",
                "--quiet",
                "-o",
                str(out),
            ]
        )
        == 2
    )
    assert out.read_text() == before
    assert main(["batch", str(req_csv), *args, "--no-smooth", "-o", str(out)]) == 2
    assert main(["batch", str(req_csv), *args, "--no-smooth", "--restart", "-o", str(out)]) == 0
    assert out.read_text() != before


def test_cli_batch_rejects_address_without_ray(scene: dict[str, Path], tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    req_csv = tmp_path / "r.csv"
    _write_csv(req_csv, _requests()[:2])
    code = main(
        [
            "batch",
            str(req_csv),
            "--map",
            str(scene["build"]),
            "-o",
            str(tmp_path / "o.geojson"),
            "--address",
            "auto",
        ]
    )
    assert code == 2
    assert "--engine ray" in capsys.readouterr().err
