"""Batch output: incremental partial files, atomic completion, resume rules."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from skyroute import InvalidInputError
from skyroute.batch import BatchRequest, BatchResult, BatchWriter, status_path_for

FP = {"map": "town.skyroute", "map_sha256": "ab12", "snap_m": None, "smooth": True}


def _req(i: int) -> BatchRequest:
    return BatchRequest(f"r{i}", ((24.9, 60.1), (24.91, 60.11)), properties={"customer": f"c{i}"})


def _ok(i: int) -> BatchResult:
    ll = np.array([[24.9, 60.1], [24.905, 60.104], [24.91, 60.11]])
    return BatchResult(
        index=i,
        id=f"r{i}",
        status="ok",
        waypoints_m=np.zeros((3, 2)),
        lonlat=ll,
        length_m=100.0 + i,
        peak_risk=0.1,
        cumulative_risk=2.0,
        min_clearance_m=4.0,
        time_s=0.01,
    )


def _fail(i: int, status: str = "no_route") -> BatchResult:
    return BatchResult(index=i, id=f"r{i}", status=status, error=f"boom {i}")  # type: ignore[arg-type]


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def test_outputs_appear_only_when_complete(tmp_path: Path) -> None:
    out = tmp_path / "routes.geojson"
    assert status_path_for(out) == tmp_path / "routes.status.csv"
    assert status_path_for(tmp_path / "routes") == tmp_path / "routes.status.csv"
    out.write_text("old")  # an older output survives until the new one is complete
    w = BatchWriter(out, fingerprint=FP, altitude_m=25.0, resume=False)
    w.write(_req(0), _ok(0))
    w.write(_req(1), _fail(1))
    w.write(_req(2), _ok(2))
    w.flush()
    assert out.read_text() == "old" and not status_path_for(out).exists()
    partial = (tmp_path / "routes.geojson.partial").read_text()
    assert json.loads(partial + "]}")["features"][1]["id"] == "r2"  # valid GeoJSON once closed
    w.close()
    doc = json.loads(out.read_text())
    assert doc["skyroute_batch"]["map_sha256"] == "ab12"
    assert [f["id"] for f in doc["features"]] == ["r0", "r2"]
    f0 = doc["features"][0]
    assert f0["geometry"]["coordinates"][1] == [24.905, 60.104]  # RFC 7946 [lon, lat]
    assert f0["properties"]["altitude_m"] == 25.0  # above ground
    assert f0["properties"]["customer"] == "c0" and f0["properties"]["length_m"] == 100.0
    rows = _rows(status_path_for(out))
    assert [(r["id"], r["status"], r["error"]) for r in rows] == [
        ("r0", "ok", ""),
        ("r1", "no_route", "boom 1"),
        ("r2", "ok", ""),
    ]
    assert rows[0]["waypoints"] == "3" and rows[1]["length_m"] == ""
    assert not list(tmp_path.glob("*.partial"))


def test_resume_keeps_done_retries_errors_and_lost_routes(tmp_path: Path) -> None:
    out = tmp_path / "routes.geojson"
    w = BatchWriter(out, fingerprint=FP, altitude_m=25.0)
    for res in (_ok(0), _fail(1, "error"), _fail(2), _ok(3), _ok(4)):
        w.write(_req(res.index), res)
    w.abort()
    # drop r4's route line: its status row alone must not count as done
    rp = tmp_path / "routes.geojson.partial"
    lines = rp.read_text().splitlines(keepends=True)
    rp.write_text("".join(lines[:-1]))
    w2 = BatchWriter(out, fingerprint=FP, altitude_m=25.0)
    assert w2.done == {"r0": "ok", "r2": "no_route", "r3": "ok"}
    assert w2.kept_routes == 2
    w2.write(_req(1), _ok(1))
    w2.write(_req(4), _ok(4))
    w2.close()
    assert [f["id"] for f in json.loads(out.read_text())["features"]] == ["r0", "r3", "r1", "r4"]
    assert [r["id"] for r in _rows(status_path_for(out))] == ["r0", "r2", "r3", "r1", "r4"]
    # resuming a complete output keeps everything
    w3 = BatchWriter(out, fingerprint=FP, altitude_m=25.0)
    assert set(w3.done) == {"r0", "r1", "r2", "r3", "r4"}
    w3.close()
    assert len(json.loads(out.read_text())["features"]) == 4


def test_resume_refuses_other_runs_and_foreign_files(tmp_path: Path) -> None:
    out = tmp_path / "routes.geojson"
    with BatchWriter(out, fingerprint=FP, altitude_m=25.0) as w:
        w.write(_req(0), _ok(0))
    with pytest.raises(InvalidInputError, match=r"different map, options or skyroute version.*map_sha256"):
        BatchWriter(out, fingerprint={**FP, "map_sha256": "cd34"}, altitude_m=25.0)
    fresh = BatchWriter(out, fingerprint={**FP, "map_sha256": "cd34"}, altitude_m=25.0, resume=False)
    assert fresh.done == {}
    fresh.abort()
    foreign = tmp_path / "foreign.geojson"
    foreign.write_text(json.dumps({"type": "FeatureCollection", "features": []}))
    status_path_for(foreign).write_text("index,id\n")
    with pytest.raises(InvalidInputError, match="not written by `skyroute batch`"):
        BatchWriter(foreign, fingerprint=FP, altitude_m=25.0)


def test_resume_refuses_another_skyroute_version(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import skyroute
    from skyroute.batch import writer as writer_module

    out = tmp_path / "routes.geojson"
    with BatchWriter(out, fingerprint=FP, altitude_m=25.0) as w:
        w.write(_req(0), _ok(0))
    head = json.loads(out.read_text())["skyroute_batch"]
    assert head["skyroute_version"] == skyroute.__version__
    monkeypatch.setattr(writer_module, "__version__", "999.0")
    with pytest.raises(InvalidInputError, match=r"skyroute version \(differs in: skyroute_version\)"):
        BatchWriter(out, fingerprint=FP, altitude_m=25.0)
    monkeypatch.undo()
    again = BatchWriter(out, fingerprint=FP, altitude_m=25.0)  # the same version resumes
    assert again.done == {"r0": "ok"}
    again.abort()


def test_exception_inside_with_keeps_partials(tmp_path: Path) -> None:
    out = tmp_path / "routes.geojson"
    with pytest.raises(RuntimeError), BatchWriter(out, fingerprint=FP, altitude_m=25.0) as w:
        w.write(_req(0), _ok(0))
        raise RuntimeError("interrupted")
    assert not out.exists() and (tmp_path / "routes.geojson.partial").exists()
    again = BatchWriter(out, fingerprint=FP, altitude_m=25.0)
    assert again.done == {"r0": "ok"}
    again.abort()


def test_bad_destinations(tmp_path: Path) -> None:
    with pytest.raises(InvalidInputError, match="does not exist"):
        BatchWriter(tmp_path / "no" / "r.geojson", fingerprint=FP, altitude_m=25.0)
    (tmp_path / "d.geojson").mkdir()
    with pytest.raises(InvalidInputError, match="it is a folder"):
        BatchWriter(tmp_path / "d.geojson", fingerprint=FP, altitude_m=25.0)


def test_result_validates_itself() -> None:
    with pytest.raises(InvalidInputError, match="status must be"):
        BatchResult(index=0, id="a", status="fine")  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="exactly when"):
        BatchResult(index=0, id="a", status="ok")
    r = _ok(0)
    assert r.waypoints_m is not None and not r.waypoints_m.flags.writeable
