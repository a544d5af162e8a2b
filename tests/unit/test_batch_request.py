"""Batch request readers: CSV and GeoJSON, per-row errors, file-level errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from skyroute import InvalidInputError
from skyroute.batch import BatchRequest, read_requests, read_requests_csv, read_requests_geojson

HEADER = "id,from_lat,from_lon,to_lat,to_lon,via,risk_weight,customer\n"


def _csv(tmp_path: Path, body: str, header: str = HEADER, name: str = "r.csv") -> Path:
    p = tmp_path / name
    p.write_text(header + body, encoding="utf-8")
    return p


def test_csv_rows_points_vias_weights_and_passthrough(tmp_path: Path) -> None:
    p = _csv(
        tmp_path, 'a,60.1,24.9,60.2,25.0,,,acme\nb,60.1,24.9,60.2,25.0,"60.15 24.95; 60.16,24.96",3.5,\n'
    )
    a, b = read_requests_csv(p)
    assert a.ok and a.id == "a" and a.points == ((24.9, 60.1), (25.0, 60.2))  # (lon, lat)
    assert a.risk_weight is None and a.properties == {"customer": "acme"}
    assert b.points == ((24.9, 60.1), (24.95, 60.15), (24.96, 60.16), (25.0, 60.2))
    assert b.risk_weight == 3.5 and b.properties == {"customer": ""}
    assert a.source.endswith("r.csv line 2")


def test_csv_bad_rows_become_errors_without_stopping(tmp_path: Path) -> None:
    body = (
        "ok1,60.1,24.9,60.2,25.0,,,\n"
        "lat,160.1,24.9,60.2,25.0,,,\n"
        "num,x,24.9,60.2,25.0,,,\n"
        "short,60.1,24.9\n"
        "via,60.1,24.9,60.2,25.0,60.1,,\n"
        "w,60.1,24.9,60.2,25.0,,-1,\n"
        ",60.1,24.9,60.2,25.0,,,\n"
        "\n"
        "ok1,60.1,24.9,60.2,25.0,,,\n"
        "ok2,60.1,24.9,60.2,25.0,,,\n"
    )
    reqs = read_requests(_csv(tmp_path, body))
    assert [r.ok for r in reqs] == [True, False, False, False, False, False, False, False, True]
    errors = [r.error or "" for r in reqs]
    assert "line 3" in errors[1] and "from_lat 160.1 is outside [-90, 90]" in errors[1]
    assert "swapped" in errors[1]
    assert "from_lat must be a number in degrees, got 'x'" in errors[2]
    assert "3 fields, the header has 8" in errors[3]
    assert "via point 0 must be LAT,LON" in errors[4]
    assert "risk_weight must be a number >= 0, got '-1'" in errors[5]
    assert "id is empty" in errors[6]
    assert "duplicate id 'ok1'" in errors[7] and "line 2" in errors[7] and "line 10" in errors[7]
    assert reqs[8].id == "ok2"


@pytest.mark.parametrize(
    ("header", "body", "match"),
    [
        ("id,from_lat,from_lon,to_lat\n", "a,1,2,3\n", "lacks the column.*to_lon"),
        ("", "", "empty request file"),
        ("id,id,from_lat,from_lon,to_lat,to_lon\n", "", "repeats the column.*id"),
    ],
)
def test_csv_file_level_problems_raise(tmp_path: Path, header: str, body: str, match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        read_requests_csv(_csv(tmp_path, body, header=header))


def test_csv_missing_and_undecodable_files(tmp_path: Path) -> None:
    with pytest.raises(InvalidInputError, match="no such request file"):
        read_requests(tmp_path / "none.csv")
    p = tmp_path / "bin.csv"
    p.write_bytes(HEADER.encode() + b"a,\xff\xfe,1,2,3,,,\n")
    with pytest.raises(InvalidInputError, match="not UTF-8"):
        read_requests_csv(p)


def _fc(features: list[object]) -> dict[str, object]:
    return {"type": "FeatureCollection", "features": features}


def test_geojson_features_and_per_feature_errors(tmp_path: Path) -> None:
    doc = _fc(
        [
            {
                "type": "Feature",
                "id": "x",
                "properties": {"risk_weight": 4, "who": [1, 2]},
                "geometry": {
                    "type": "LineString",
                    "coordinates": [[24.9, 60.1], [24.95, 60.15, 5], [25.0, 60.2]],
                },
            },
            {
                "type": "Feature",
                "properties": {"id": "from-props"},
                "geometry": {"type": "MultiPoint", "coordinates": [[24.9, 60.1], [25.0, 60.2]]},
            },
            {
                "type": "Feature",
                "properties": None,
                "geometry": {"type": "Point", "coordinates": [24.9, 60.1]},
            },
            {
                "type": "Feature",
                "properties": {},
                "geometry": {"type": "LineString", "coordinates": [[60.1, 124.9], [25, 60]]},
            },
            {
                "type": "Feature",
                "properties": {"risk_weight": "high"},
                "geometry": {"type": "LineString", "coordinates": [[24.9, 60.1], [25, 60]]},
            },
            "not a feature",
        ]
    )
    p = tmp_path / "req.geojson"
    p.write_text(json.dumps(doc))
    reqs = read_requests(p)
    assert [r.id for r in reqs] == ["x", "from-props", "2", "3", "4", "5"]
    x = reqs[0]
    assert x.points == ((24.9, 60.1), (24.95, 60.15), (25.0, 60.2)) and x.risk_weight == 4.0
    assert x.properties == {"risk_weight": 4, "who": [1, 2]}
    assert reqs[1].ok and reqs[1].points == ((24.9, 60.1), (25.0, 60.2))
    assert "features[2]" in (reqs[2].error or "") and "got 'Point'" in (reqs[2].error or "")
    assert "latitude 124.9 is outside [-90, 90]" in (reqs[3].error or "")
    assert "risk_weight must be a number >= 0" in (reqs[4].error or "")
    assert "not a Feature" in (reqs[5].error or "")


def test_geojson_file_level_problems_raise(tmp_path: Path) -> None:
    p = tmp_path / "req.json"
    p.write_text(json.dumps({"type": "Feature"}))
    with pytest.raises(InvalidInputError, match="must be a GeoJSON FeatureCollection"):
        read_requests(p)
    p.write_text("{ not json")
    with pytest.raises(InvalidInputError, match="JSON syntax error"):
        read_requests_geojson(p)


def test_format_sniffed_from_content(tmp_path: Path) -> None:
    p = tmp_path / "requests.txt"
    p.write_text(
        json.dumps(
            _fc(
                [
                    {
                        "type": "Feature",
                        "id": 1,
                        "properties": {},
                        "geometry": {"type": "MultiPoint", "coordinates": [[1, 2], [3, 4]]},
                    }
                ]
            )
        )
    )
    assert read_requests(p)[0].id == "1"
    p.write_text(HEADER + "a,1,2,3,4,,,\n")
    assert read_requests(p)[0].points == ((2.0, 1.0), (4.0, 3.0))


def test_request_validates_itself() -> None:
    with pytest.raises(InvalidInputError, match="at least 2 points"):
        BatchRequest("a", ((1.0, 2.0),))
    with pytest.raises(InvalidInputError, match="not a \\(lon, lat\\) position"):
        BatchRequest("a", ((1.0, 2.0), (200.0, 0.0)))
    with pytest.raises(InvalidInputError, match="risk_weight"):
        BatchRequest("a", ((1.0, 2.0), (3.0, 4.0)), risk_weight=float("nan"))
    assert not BatchRequest("a", error="bad row").ok
