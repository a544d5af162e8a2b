"""Fuzzing every map reader: only InvalidInputError / MapDataError may escape (issue 10).

Two sources of bad input: documents Hypothesis builds from GeoJSON / Overpass /
RGeoJSON skeletons with arbitrary JSON values in every slot, and real files
(the embedded map's first buildings, a small OSM XML, an Overpass response, an
RGeoJSON field) with seeded byte mutations: flips, deletions, insertions of
hostile tokens and truncation. A reader may also succeed; it must never raise
anything else (no KeyError, RecursionError, ValueError from deep inside).
"""

from __future__ import annotations

import contextlib
import json
import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from skyroute import InvalidInputError, MapDataError, default_map_path, load_city
from skyroute.field.rgeojson import read_rgeojson
from skyroute.map.projection import LocalProjection
from skyroute.map.restriction import restriction_units

ALLOWED = (InvalidInputError, MapDataError)
GOOD = Path(__file__).resolve().parents[1] / "data" / "good"

_scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.sampled_from(["way/1", "yes", "building", "multipolygon", "node", "way", "relation", "30 m", "NaN"]),
)
_json = st.recursive(
    _scalars,
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
    max_leaves=25,
)
_coord = st.floats(-200, 200) | st.just(float("nan")) | _scalars
_ring = st.lists(st.lists(_coord, min_size=0, max_size=3), max_size=6)
_geometry = st.fixed_dictionaries(
    {
        "type": st.sampled_from(
            ["Polygon", "MultiPolygon", "Point", "LineString", "GeometryCollection", "Blob"]
        ),
        "coordinates": st.one_of(
            _ring, st.lists(_ring, max_size=3), st.lists(st.lists(_ring, max_size=2), max_size=2), _json
        ),
    },
    optional={"repulsion": _json, "geometries": _json},
)
_props = st.dictionaries(
    st.sampled_from(["height", "building", "building:levels", "min_height", "name", "osm_id", "height_tag"]),
    _json,
    max_size=4,
)
_feature = st.fixed_dictionaries(
    {
        "type": st.sampled_from(["Feature", "feature", "Point"]),
        "geometry": st.one_of(_geometry, _json),
        "properties": st.one_of(_props, _json),
    },
    optional={"id": _json},
)
_geojson = st.fixed_dictionaries(
    {
        "type": st.sampled_from(["FeatureCollection", "Feature", "Polygon"]),
        "features": st.one_of(st.lists(_feature, max_size=4), _json),
    },
    optional={"center_lonlat": _json, "name": _json, "crs": _json},
)
_element = st.fixed_dictionaries(
    {"type": st.sampled_from(["node", "way", "relation", "area", 3])},
    optional={
        "id": _json | st.integers(1, 5),
        "lat": _coord,
        "lon": _coord,
        "nodes": st.lists(_json, max_size=5),
        "members": _json
        | st.lists(
            st.dictionaries(st.sampled_from(["type", "ref", "role", "geometry"]), _json, max_size=3),
            max_size=3,
        ),
        "tags": st.one_of(_props, st.just({"building": "yes", "type": "multipolygon"}), _json),
        "geometry": _json,
    },
)
_overpass = st.fixed_dictionaries({"elements": st.one_of(st.lists(_element, max_size=6), _json)})


def _load(path: Path) -> None:
    with contextlib.suppress(*ALLOWED):
        load_city(path, altitude_m=20.0)


def _write(tmp_path_factory: Any, doc: Any, name: str) -> Path:
    path = tmp_path_factory.mktemp("fuzz") / name
    path.write_text(json.dumps(doc), encoding="utf-8")  # NaN / Infinity tokens included
    return path


_FUZZ = settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@_FUZZ
@given(doc=_geojson)
def test_geojson_documents(tmp_path_factory, doc):
    _load(_write(tmp_path_factory, doc, "map.geojson"))


@_FUZZ
@given(doc=_overpass)
def test_overpass_documents(tmp_path_factory, doc):
    _load(_write(tmp_path_factory, doc, "map.json"))


@_FUZZ
@given(doc=_geojson, geometry=_geometry)
def test_rgeojson_and_restriction_documents(tmp_path_factory, doc, geometry):
    geometry = {**geometry, "repulsion": 20.0}
    doc = {
        "type": "FeatureCollection",
        "features": [
            {"type": "Feature", "properties": {}, "geometry": geometry},
            *(doc["features"] if isinstance(doc["features"], list) else []),
        ],
    }
    path = _write(tmp_path_factory, doc, "field.rgeojson")
    with contextlib.suppress(InvalidInputError):
        read_rgeojson(path)
    with contextlib.suppress(InvalidInputError):
        restriction_units(doc, LocalProjection.from_center(24.94, 60.17), 20.0 * np.eye(2))


# -- mutated real files ------------------------------------------------------------

_HOSTILE = [
    b"NaN",
    b"-1e999",
    b'"',
    b"{",
    b"]",
    b"\x00",
    b"\xff\xfe",
    b"9" * 400,
    b"[" * 3000,
    b"<",
    b"&x;",
    b"'",
]


def _mutate(data: bytes, rng: random.Random) -> bytes:
    b = bytearray(data)
    for _ in range(rng.randint(1, 6)):
        op = rng.randrange(4)
        i = rng.randrange(max(1, len(b)))
        if op == 0 and b:
            b[i] = rng.randrange(256)
        elif op == 1 and b:
            del b[i : i + rng.randint(1, 40)]
        elif op == 2:
            b[i:i] = rng.choice(_HOSTILE)
        else:
            del b[rng.randrange(max(1, len(b))) :]
    return bytes(b)


def _small_embedded_map() -> bytes:
    doc = json.loads(default_map_path().read_text(encoding="utf-8"))
    doc["features"] = doc["features"][:15]
    return json.dumps(doc).encode()


_OSM = b"""<?xml version="1.0" encoding="UTF-8"?>
<osm version="0.6" generator="test">
 <node id="1" lat="60.1700" lon="24.9400"/><node id="2" lat="60.1710" lon="24.9400"/>
 <node id="3" lat="60.1710" lon="24.9420"/><node id="4" lat="60.1700" lon="24.9420"/>
 <way id="10"><nd ref="1"/><nd ref="2"/><nd ref="3"/><nd ref="4"/><nd ref="1"/>
  <tag k="building" v="yes"/><tag k="height" v="30"/></way>
 <relation id="20"><member type="way" ref="10" role="outer"/>
  <tag k="type" v="multipolygon"/><tag k="building" v="yes"/></relation>
</osm>
"""

_OVERPASS = json.dumps(
    {
        "elements": [
            {"type": "node", "id": 1, "lat": 60.17, "lon": 24.94},
            {"type": "node", "id": 2, "lat": 60.171, "lon": 24.94},
            {"type": "node", "id": 3, "lat": 60.171, "lon": 24.942},
            {"type": "way", "id": 10, "nodes": [1, 2, 3, 1], "tags": {"building": "yes", "height": "20"}},
            {
                "type": "relation",
                "id": 20,
                "members": [{"type": "way", "ref": 10, "role": "outer"}],
                "tags": {"building": "yes", "type": "multipolygon"},
            },
        ]
    }
).encode()

SOURCES = {
    "embedded.geojson": _small_embedded_map,
    "small.osm": lambda: _OSM,
    "overpass.json": lambda: _OVERPASS,
    "field.rgeojson": lambda: (GOOD / "all_kinds.rgeojson").read_bytes(),
    "buildings.geojson": lambda: (GOOD / "buildings.geojson").read_bytes(),
}


@pytest.mark.parametrize("name", sorted(SOURCES))
def test_mutated_real_files(tmp_path, name):
    original = SOURCES[name]()
    rng = random.Random(f"issue-10 {name}")
    outcomes = {"loaded": 0, "refused": 0}
    for k in range(25):
        path = tmp_path / f"{k}-{name}"
        path.write_bytes(_mutate(original, rng))
        try:
            load_city(path, altitude_m=20.0)
            outcomes["loaded"] += 1
        except ALLOWED:
            outcomes["refused"] += 1
    assert outcomes["refused"] > 0  # the mutations do break files
