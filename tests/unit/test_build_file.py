"""Tests of skyroute.build and skyroute.decomposition.decomposition_file: saved builds (issues 10, 12).

Round trips (mapped and in memory), lazy memory-mapped opening, the integrity digest,
header types, sizes checked before anything is allocated (zip bombs), and a leaf check
that still catches a malformed file whose digest an attacker recomputed.
"""

from __future__ import annotations

import io
import json
import math
import struct
import subprocess
import sys
import zipfile
import zlib
from types import SimpleNamespace

import numpy as np
import pytest
import shapely

from skyroute import Decomposition, InvalidInputError, RiskField, Unit, decompose, grid, synthetic_city
from skyroute.build import SavedBuild, load_build, save_build
from skyroute.decomposition import decomposition_file as build_file
from skyroute.decomposition.decomposition_file import (
    ARRAYS,
    LANDMARKS_MEMBER,
    load_decomposition,
    save_decomposition,
)
from skyroute.map import DEFAULT_MAP_ALTITUDE_M, default_map_path, load_city


@pytest.fixture(scope="module")
def room() -> RiskField:
    walls = shapely.LineString([(0, 0), (40, 0), (40, 30), (0, 30), (0, 0)])
    return RiskField(
        [Unit(walls, 4.0), Unit(shapely.box(18, 12, 22, 18), 4.0)], extent=(0.0, 0.0, 40.0, 30.0)
    )


@pytest.fixture(scope="module")
def small_dec(room) -> Decomposition:
    return decompose(room, min_cell_m=5.0)


@pytest.fixture()
def saved(small_dec, tmp_path):
    path = tmp_path / "good.skyroute"
    save_decomposition(path, small_dec)
    return path


def _assert_same(a: Decomposition, b: Decomposition) -> None:
    for name in ("ix", "iy", "level", "zones", "risk_m", "centers", "sizes", "upper_risk", "span"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.array_equal(x, y), name
        assert x.dtype == y.dtype, name
    for name in (
        "origin",
        "root_size",
        "depth",
        "extent",
        "zone_bounds",
        "bound",
        "kind",
        "min_cell_m",
        "max_cell_m",
        "build_s",
        "metadata",
    ):
        assert getattr(a, name) == getattr(b, name), name


# -- round trips ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "make",
    [
        lambda f: decompose(f, min_cell_m=2.0),
        lambda f: decompose(f, min_cell_m=1.0, max_cell_m=8.0, bound="paper", zones=(0.7, 0.3)),
        lambda f: grid(f, cell_m=1.5),
    ],
)
@pytest.mark.parametrize("mmap", [True, False])
def test_save_load_is_the_identity(room, tmp_path, make, mmap):
    dec = make(room)
    path = tmp_path / "dec.skyroute"
    save_decomposition(path, dec)
    back = load_decomposition(path, mmap=mmap)[0]
    _assert_same(dec, back)
    save_decomposition(str(tmp_path / "again.skyroute"), back)  # str path; saving a mapped copy
    _assert_same(dec, load_decomposition(str(tmp_path / "again.skyroute"))[0])
    assert (tmp_path / "again.skyroute").read_bytes() == path.read_bytes()  # deterministic


def test_save_load_keeps_metadata_and_attachments(room, tmp_path):
    dec = decompose(room, min_cell_m=2.0)
    dec = Decomposition(
        origin=dec.origin,
        root_size=dec.root_size,
        depth=dec.depth,
        ix=dec.ix,
        iy=dec.iy,
        level=dec.level,
        zones=dec.zones,
        extent=dec.extent,
        zone_bounds=dec.zone_bounds,
        bound=dec.bound,
        kind=dec.kind,
        metadata={"city": "room", "n": 3},
        min_cell_m=2.0,
    )
    save_decomposition(tmp_path / "d.skyroute", dec, attachments={"map.rgeojson": '{"type": "x", "é": 1}'})
    back, att = load_decomposition(tmp_path / "d.skyroute")
    _assert_same(dec, back)
    assert att == {"map.rgeojson": '{"type": "x", "é": 1}'}


def test_mapped_arrays_are_read_only_views_of_the_file(saved):
    dec = load_decomposition(saved, mmap=True)[0]
    for name in ARRAYS:
        arr = getattr(dec, name)
        base = arr
        while not isinstance(base, np.memmap) and base.base is not None:
            base = base.base
        assert isinstance(base, np.memmap), name
        assert arr.flags.aligned, name
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 0


def test_another_process_opens_the_same_build(saved):
    code = (
        "import sys; from skyroute.decomposition.decomposition_file import load_decomposition as L; "
        "d, _ = L(sys.argv[1], mmap=True); print(len(d), int(d.zones.sum()))"
    )
    out = subprocess.run([sys.executable, "-c", code, str(saved)], capture_output=True, text=True, check=True)
    dec = load_decomposition(saved)[0]
    assert out.stdout.split() == [str(len(dec)), str(int(dec.zones.sum()))]


def _city(field: RiskField, **kw):
    return SimpleNamespace(
        field=field,
        extent=field.extent,
        projection=None,
        altitude_m=50.0,
        band_m=None,
        radius_m=300.0,
        source="synthetic",
        summary={"buildings": len(field)},
        **kw,
    )


def test_saved_build_round_trip_parses_the_field_lazily(tmp_path):
    field = synthetic_city(size_m=300.0, n_buildings=8, seed=2).replace(extent=(0.0, 0.0, 300.0, 300.0))
    dec = decompose(field, min_cell_m=4.0)
    path = tmp_path / "city.skyroute"
    save_build(path, _city(field), dec)
    b = load_build(path)
    assert "field" not in b.__dict__  # not parsed yet
    _assert_same(dec, b.decomposition)
    assert (b.altitude_m, b.radius_m, b.source, b.summary) == (50.0, 300.0, "synthetic", {"buildings": 8})
    assert len(b.field) == len(field) and b.field.extent == field.extent
    np.testing.assert_allclose(b.field.risk(dec.centers), field.risk(dec.centers), rtol=1e-12)
    save_build(tmp_path / "again.skyroute", b, b.decomposition)  # a saved build saves as itself
    assert load_build(tmp_path / "again.skyroute").field_rgeojson == b.field_rgeojson


# -- refusing bad files -------------------------------------------------------------------


def _expect_bad(path, match: str = "") -> InvalidInputError:
    with pytest.raises(InvalidInputError) as info:
        load_decomposition(path)[0]
    msg = str(info.value)
    assert str(path) in msg, msg
    if match:
        assert match in msg, msg
    return info.value


def _members(path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as zf:
        return {n: zf.read(n) for n in zf.namelist()}


def _write_zip(path, members: dict[str, bytes], compression: int = zipfile.ZIP_STORED) -> None:
    with zipfile.ZipFile(path, "w", compression=compression) as zf:
        for name, data in members.items():
            zf.writestr(name, data)


def _npy(arr) -> bytes:
    b = io.BytesIO()
    np.save(b, np.asarray(arr), allow_pickle=False)
    return b.getvalue()


def _resign(
    path,
    *,
    header: dict | None = None,
    arrays: dict | None = None,
    raw: dict | None = None,
    levels: np.ndarray | None = None,
) -> None:
    """Rewrite a saved file with changed header values / arrays and a *recomputed* digest.

    What an attacker who knows the format can do: the digest then matches, and only
    the header checks and the leaf check stand between the file and the planner.
    """
    members = _members(path)
    h = header if header is not None else json.loads(members["header.json"])
    arrs = {k: np.load(io.BytesIO(members[f"{k}.npy"])) for k in ARRAYS}
    arrs.update(arrays or {})
    texts = {n[len("attachments/") :]: d for n, d in members.items() if n.startswith("attachments/")}
    if levels is not None:
        members[LANDMARKS_MEMBER] = _npy(levels)
    elif LANDMARKS_MEMBER in members:
        levels = np.load(io.BytesIO(members[LANDMARKS_MEMBER]))
    digest, member_digests = build_file._digest(h, arrs, texts, levels)
    h["integrity"] = {"algorithm": "sha256", "members": member_digests, "digest": digest}
    members["header.json"] = json.dumps(h).encode()
    for k, a in (arrays or {}).items():
        members[f"{k}.npy"] = _npy(a)
    members.update(raw or {})
    _write_zip(path, members)


def test_load_missing_file(tmp_path):
    _expect_bad(tmp_path / "nope.skyroute", "no such file")


def test_load_a_directory(tmp_path):
    _expect_bad(tmp_path)


@pytest.mark.parametrize("keep", [0, 1, 21, 100, -1, -30, -200])
def test_load_truncated_file(saved, keep):
    data = saved.read_bytes()
    saved.write_bytes(data[:keep])
    _expect_bad(saved)


def test_load_with_any_single_byte_flipped(small_dec, saved, tmp_path):
    data = saved.read_bytes()
    bad = tmp_path / "flipped.skyroute"
    accepted = 0
    for i in range(len(data)):
        flipped = bytearray(data)
        flipped[i] ^= 0x01
        bad.write_bytes(bytes(flipped))
        try:
            back = load_decomposition(bad)[0]
        except InvalidInputError as exc:
            assert str(bad) in str(exc)
        else:  # a harmless byte (alignment padding, a CRC we do not use): content intact
            _assert_same(small_dec, back)
            accepted += 1
    assert accepted < len(data) // 4  # zip bookkeeping (times, CRCs, padding); the rest is refused


def test_a_tampered_build_is_refused(small_dec, saved):
    """Issue 10: zones edited to "safe" (sizes unchanged) must not load."""
    members = _members(saved)
    zones = np.array(small_dec.zones)
    zones[:] = small_dec.safest_zone
    members["zones.npy"] = _npy(zones)
    _write_zip(saved, members)
    _expect_bad(saved, "integrity check failed")
    # a header value changed in place is caught the same way
    members = _members(saved)
    h = json.loads(members["header.json"])
    h["zone_bounds"] = [0.9, 0.5, 0.3, 0.1]
    members["header.json"] = json.dumps(h).encode()
    members["zones.npy"] = _npy(small_dec.zones)
    _write_zip(saved, members)
    _expect_bad(saved, "integrity check failed")


def test_load_a_foreign_zip_or_json(saved, tmp_path):
    path = tmp_path / "foreign.skyroute"
    _write_zip(path, {"hello.txt": b"hello"})
    _expect_bad(path, "header.json")
    np.savez(tmp_path / "numpy.npz", ix=np.arange(3))
    _expect_bad(tmp_path / "numpy.npz")
    js = tmp_path / "header.json"
    js.write_bytes(_members(saved)["header.json"])
    _expect_bad(js, "not a skyroute decomposition")


def test_a_version_1_file_asks_for_a_rebuild(saved):
    members = _members(saved)
    h = json.loads(members["header.json"])
    h["version"] = 1
    members["header.json"] = json.dumps(h).encode()
    _write_zip(saved, members, zipfile.ZIP_DEFLATED)
    _expect_bad(saved, "rebuild it with this version")


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("format", "something-else", "format"),
        ("format", None, "format"),
        ("version", 4, "version 4"),
        ("version", 2.0, "version 2.0"),
        ("landmarks", {"count": 2}, "'landmarks' must be null or an object"),
        ("version", "2", "version"),
        ("depth", -1, "depth"),
        ("depth", 99, "depth"),
        ("depth", "deep", "depth"),
        ("depth", 2.0, "depth"),
        ("n_leaves", 1, "arrays"),
        ("n_leaves", 10**15, "arrays"),
        ("n_leaves", "12", "n_leaves"),
        ("zone_bounds", [0.2, 0.8], "zone_bounds"),
        ("zone_bounds", ["0.8", "0.2"], "zone_bounds"),
        ("bound", "loose", "bound"),
        ("kind", 3, "kind"),
        ("origin", [0.0], "origin"),
        ("origin", ["0", "0"], "origin"),
        ("extent", None, "extent"),
        ("extent", [0, 0, -1, 1], "extent"),
        ("root_size", -1.0, "root_size"),
        ("root_size", "40", "root_size"),
        ("root_size", None, "root_size"),
        ("min_cell_m", True, "min_cell_m"),
        ("max_cell_m", "inf", "max_cell_m"),
        ("build_s", "fast", "build_s"),
        ("metadata", [], "metadata"),
        ("attachments", 5, "attachments"),
        ("attachments", ["../evil"], "attachments"),
        ("attachments", ["missing.txt"], "missing"),
        ("arrays", {}, "arrays"),
        ("integrity", None, "integrity"),
        ("integrity", {"algorithm": "md5", "digest": "0" * 32}, "integrity"),
        ("integrity", {"algorithm": "sha256", "digest": "0" * 64}, "integrity"),
    ],
)
def test_load_a_bad_header(saved, key, value, match):
    h = json.loads(_members(saved)["header.json"])
    h[key] = value
    if key == "integrity":  # written as is, not re-signed
        members = _members(saved)
        members["header.json"] = json.dumps(h).encode()
        _write_zip(saved, members)
    else:
        _resign(saved, header=h)
    _expect_bad(saved, match)


def test_load_a_header_that_is_not_json_or_not_an_object(saved):
    members = _members(saved)
    members["header.json"] = b"\xff\xfe not json"
    _write_zip(saved, members)
    _expect_bad(saved, "header")
    members["header.json"] = b"[1, 2, 3]"
    _write_zip(saved, members)
    _expect_bad(saved, "not a skyroute decomposition")


def test_load_a_missing_array(saved):
    members = _members(saved)
    del members["zones.npy"]
    _write_zip(saved, members)
    _expect_bad(saved, "'zones.npy' is missing")


@pytest.mark.parametrize(
    ("name", "make", "match"),
    [
        ("ix", lambda d: _npy(d.ix[:-1]), "'ix.npy' has shape (63,)"),
        ("ix", lambda d: _npy(d.ix[:-40]), "'ix.npy' holds"),
        (
            "zones",
            lambda d: _npy(d.zones.astype(np.float64)),
            "'zones.npy' has shape (64,) and dtype float64",
        ),
        ("zones", lambda d: _npy(d.zones.astype(np.uint8)), "'zones.npy' has shape (64,) and dtype uint8"),
        ("iy", lambda d: _npy(d.iy.astype(np.int64).view(np.int32)[: len(d)]), "integrity check failed"),
        ("level", lambda d: _npy(d.level.reshape(-1, 1)), "'level.npy' has shape"),
        ("ix", lambda d: _npy(d.ix.astype(">i4")), "'ix.npy' has shape"),
        ("iy", lambda d: b"not an npy file" + bytes(4 * len(d)), "'iy.npy'"),
    ],
)
def test_load_arrays_of_a_bad_size_dtype_or_shape(small_dec, saved, name, make, match):
    members = _members(saved)
    members[f"{name}.npy"] = make(small_dec)
    _write_zip(saved, members)
    _expect_bad(saved, match)


def test_load_an_object_array_never_unpickles(small_dec, saved):
    b = io.BytesIO()
    np.save(b, np.array([object()] * len(small_dec), dtype=object), allow_pickle=True)
    members = _members(saved)
    members["ix.npy"] = b.getvalue()
    _write_zip(saved, members)
    _expect_bad(saved, "'ix.npy'")


def test_load_a_compressed_array_member(saved):
    _write_zip(saved, _members(saved), zipfile.ZIP_DEFLATED)
    _expect_bad(saved, "compressed")


def _zip64_bomb(path, name: str, size: int, members: dict[str, bytes]) -> None:
    """A zip whose member ``name`` inflates to ``size`` zero bytes from a few MB of deflate data.

    The deflate stream is one full-flushed block of 1 MiB of zeros repeated (blocks
    after a full flush do not refer back, so the repetition is a valid stream).
    """
    co = zlib.compressobj(9, zlib.DEFLATED, -15)
    block = co.compress(bytes(1 << 20)) + co.flush(zlib.Z_FULL_FLUSH)
    tail = zlib.compressobj(9, zlib.DEFLATED, -15).flush(zlib.Z_FINISH)
    n_blocks = size >> 20
    data_len = len(block) * n_blocks + len(tail)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:  # the other members, then ours by hand
        for k, v in members.items():
            zf.writestr(k, v)
        entries = [(zi, zi.header_offset) for zi in zf.infolist()]
    raw = bytearray(buf.getvalue())
    # keep only the local records of the other members (drop their central directory)
    cd_start = struct.unpack("<I", raw[-6:-2])[0]
    raw = raw[:cd_start]
    off = len(raw)
    fname = name.encode()
    extra = struct.pack("<HHQQ", 1, 16, size, data_len)
    raw += (
        struct.pack(
            "<4sHHHHHIII HH".replace(" ", ""),
            b"PK\x03\x04",
            45,
            0,
            8,
            0,
            0x21,
            0,
            0xFFFFFFFF,
            0xFFFFFFFF,
            len(fname),
            len(extra),
        )
        + fname
        + extra
    )
    raw += block * n_blocks + tail
    cd = bytearray()
    for zi, hoff in entries:
        cd += (
            struct.pack(
                "<4sHHHHHHIIIHHHHHII",
                b"PK\x01\x02",
                20,
                20,
                0,
                zi.compress_type,
                0,
                0x21,
                zi.CRC,
                zi.compress_size,
                zi.file_size,
                len(zi.filename),
                0,
                0,
                0,
                0,
                0,
                hoff,
            )
            + zi.filename.encode()
        )
    cd_extra = struct.pack("<HHQQQ", 1, 24, size, data_len, off)
    cd += (
        struct.pack(
            "<4sHHHHHHIIIHHHHHII",
            b"PK\x01\x02",
            45,
            45,
            0,
            8,
            0,
            0x21,
            0,
            0xFFFFFFFF,
            0xFFFFFFFF,
            len(fname),
            len(cd_extra),
            0,
            0,
            0,
            0,
            0xFFFFFFFF,
        )
        + fname
        + cd_extra
    )
    cd_off = len(raw)
    raw += cd
    n = len(entries) + 1
    raw += struct.pack("<4sQHHIIQQQQ", b"PK\x06\x06", 44, 45, 45, 0, 0, n, n, len(cd), cd_off)
    raw += struct.pack("<4sIQI", b"PK\x06\x07", 0, cd_off + len(cd), 1)
    raw += struct.pack("<4sHHHHIIH", b"PK\x05\x06", 0, 0, 0xFFFF, 0xFFFF, 0xFFFFFFFF, 0xFFFFFFFF, 0)
    path.write_bytes(bytes(raw))


@pytest.mark.parametrize("member", ["ix.npy", "attachments/field.rgeojson"])
def test_a_zip_bomb_is_refused_before_inflating(saved, member):
    members = _members(saved)
    h = json.loads(members["header.json"])
    if member.startswith("attachments/"):  # declared in the header, with some digest
        h["attachments"] = ["field.rgeojson"]
        h["integrity"]["members"][member] = "0" * 64
        members["header.json"] = json.dumps(h).encode()
    members.pop(member, None)
    _zip64_bomb(saved, member, 8 << 30, members)
    assert saved.stat().st_size < 12 << 20  # ~8 MB on disk, 8 GiB inflated
    with zipfile.ZipFile(saved) as zf:  # the file is a valid zip that declares 8 GiB
        assert zf.getinfo(member).file_size == 8 << 30
    err = _expect_bad(saved, str(8 << 30))
    assert "bytes" in str(err)


def test_a_real_small_bomb_in_an_attachment_stops_at_the_cap(saved, monkeypatch):
    """A member that lies about its size cannot inflate past what it declares."""
    monkeypatch.setattr(build_file, "_MAX_TEXT_BYTES", 1 << 20)
    members = _members(saved)
    h = json.loads(members["header.json"])
    h["attachments"] = ["big.txt"]
    h["integrity"]["members"]["attachments/big.txt"] = "0" * 64
    members["header.json"] = json.dumps(h).encode()
    members["attachments/big.txt"] = bytes(4 << 20)
    _write_zip(saved, members, zipfile.ZIP_STORED)
    _expect_bad(saved, "more than the 1048576 allowed")


# -- re-signed files: the leaf check ----------------------------------------------------------


def test_load_leaves_out_of_morton_order(small_dec, saved):
    order = np.arange(len(small_dec))
    order[[3, 4]] = order[[4, 3]]
    _resign(saved, arrays={k: np.asarray(getattr(small_dec, k))[order] for k in ARRAYS})
    _expect_bad(saved, "Morton order")


@pytest.mark.parametrize(
    ("name", "value", "match"),
    [
        ("zones", 99, "zones out of range"),
        ("zones", -1, "zones out of range"),
        ("level", 99, "levels out of range"),
        ("level", -3, "levels out of range"),
        ("ix", -1, "outside the root square"),
        ("ix", 2**31 - 1, "outside the root square"),
        ("iy", 2**30, "outside the root square"),
        ("risk_m", -1.0, "risk_m"),
        ("risk_m", math.nan, "risk_m"),
    ],
)
def test_load_out_of_range_leaves(small_dec, saved, name, value, match):
    arr = np.array(getattr(small_dec, name))
    arr[-1] = value
    _resign(saved, arrays={name: arr})
    _expect_bad(saved, match)


def test_load_overlapping_or_misaligned_leaves(small_dec, saved):
    level = np.array(small_dec.level)
    i = int(np.argmax(small_dec.span > 1))
    level[i] -= 1
    _resign(saved, arrays={"level": level})
    _expect_bad(saved, "corrupted decomposition")


def test_load_zones_that_disagree_with_their_bounds(small_dec, saved):
    zones = np.array(small_dec.zones)
    risk = np.array(small_dec.risk_m)
    i = int(np.flatnonzero(zones == small_dec.safest_zone)[0])
    zones[i] = 0  # an obstacle leaf with a non-zero bound
    _resign(saved, arrays={"zones": zones, "risk_m": risk})
    _expect_bad(saved, "disagrees with the zones")


# -- saved builds: map.json -----------------------------------------------------------------


@pytest.fixture()
def saved_build(tmp_path):
    field = synthetic_city(size_m=200.0, n_buildings=4, seed=1).replace(extent=(0.0, 0.0, 200.0, 200.0))
    path = tmp_path / "b.skyroute"
    save_build(path, _city(field), decompose(field, min_cell_m=8.0))
    return path


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("altitude_m", "50", "altitude_m"),
        ("altitude_m", [50], "altitude_m"),
        ("radius_m", math.inf, "radius_m"),
        ("extent", "everywhere", "extent"),
        ("projection", {"kind": "utm"}, "projection"),
        ("source", 5, "source"),
        ("summary", [1], "summary"),
        ("format", "other", "not a skyroute map"),
    ],
)
def test_a_build_with_bad_map_values_is_refused(saved_build, key, value, match):
    members = _members(saved_build)
    meta = json.loads(members["attachments/map.json"])
    meta[key] = value
    header = json.loads(members["header.json"])
    members["attachments/map.json"] = json.dumps(meta).encode()
    _write_zip(saved_build, members)
    _resign(saved_build, header=header)
    with pytest.raises(InvalidInputError, match=match) as info:
        load_build(saved_build)
    assert str(saved_build) in str(info.value)


def test_a_decomposition_without_a_map_is_not_a_build(small_dec, tmp_path):
    save_decomposition(tmp_path / "d.skyroute", small_dec)
    with pytest.raises(InvalidInputError, match="without its map"):
        load_build(tmp_path / "d.skyroute")


# -- the default map (saved by the lead's tests before issue 12) -------------------------------


@pytest.fixture(scope="module")
def helsinki():
    return load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=250.0)


@pytest.fixture(scope="module")
def helsinki_build(helsinki, tmp_path_factory):
    dec = decompose(helsinki.field, min_cell_m=4.0)
    path = tmp_path_factory.mktemp("build") / "city.skyroute"
    save_build(path, helsinki, dec)
    return path, dec


def test_round_trip_keeps_arrays_field_and_reference(helsinki, helsinki_build):
    city = helsinki
    path, dec = helsinki_build
    b = load_build(path)
    assert isinstance(b, SavedBuild)
    for name in ("ix", "iy", "level", "zones"):
        np.testing.assert_array_equal(getattr(b.decomposition, name), getattr(dec, name))
    assert b.decomposition.bound == dec.bound
    assert len(b.field) == len(city.field)
    for u, v in zip(b.field.units, city.field.units, strict=True):
        assert u.geometry.equals_exact(v.geometry, 1e-9)
        np.testing.assert_array_equal(u.repulsion, v.repulsion)
    assert b.altitude_m == city.altitude_m
    assert b.radius_m == city.radius_m
    lonlat = np.array([[24.94, 60.17], [24.945, 60.1705]])
    np.testing.assert_allclose(b.to_local(lonlat), city.to_local(lonlat), atol=1e-9)
    assert "saved build of" in b.summary_text()


def test_a_decomposition_without_its_map_is_refused(helsinki_build, tmp_path):
    _, dec = helsinki_build
    bare = tmp_path / "bare.skyroute"
    save_decomposition(bare, dec)
    with pytest.raises(InvalidInputError, match="without its map"):
        load_build(bare)


def test_a_corrupted_map_member_is_named(helsinki_build, tmp_path):
    path, _ = helsinki_build
    bad = tmp_path / "bad.skyroute"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename.endswith("map.json"):
                meta = json.loads(data)
                meta["format"] = "something else"
                data = json.dumps(meta).encode()
            dst.writestr(item, data)
    with pytest.raises(InvalidInputError, match=r"map\.json"):
        load_build(bad)


def test_a_file_that_is_not_a_zip_is_refused(tmp_path):
    p = tmp_path / "x.skyroute"
    p.write_bytes(b"PK\x03\x04 but not really a zip")
    with pytest.raises(InvalidInputError):
        load_build(p)


# -- the landmarks section (format version 3) ---------------------------------------------------


@pytest.fixture(scope="module")
def lm_scene():
    """A small city, its decomposition and 4 landmarks at risk weight 6 (a planner's own)."""
    from skyroute import Planner

    field = synthetic_city(size_m=300.0, n_buildings=10, seed=2).replace(extent=(0.0, 0.0, 300.0, 300.0))
    dec = decompose(field, min_cell_m=8.0)
    return field, dec, Planner(dec, risk_weight=6.0, landmarks=4).landmarks


@pytest.fixture()
def lm_build(lm_scene, tmp_path):
    field, dec, lm = lm_scene
    path = tmp_path / "lm.skyroute"
    save_build(path, _city(field), dec, landmarks=lm, landmarks_risk_weight=6.0)
    return path


def _expect_bad_build(path, match: str) -> InvalidInputError:
    with pytest.raises(InvalidInputError) as info:
        load_build(path)
    msg = str(info.value)
    assert str(path) in msg and match in msg, msg
    return info.value


@pytest.mark.parametrize("mmap", [True, False])
def test_landmarks_round_trip(lm_scene, lm_build, mmap):
    _, dec, lm = lm_scene
    b = load_build(lm_build, mmap=mmap)
    got = b.landmarks
    assert got is not None and b.landmarks_risk_weight == 6.0
    np.testing.assert_array_equal(got.levels, lm.levels)
    assert got.levels.dtype == np.uint16 and got.levels.shape == (len(dec), 4)
    np.testing.assert_array_equal(got.leaves, lm.leaves)
    np.testing.assert_array_equal(got.step_m, lm.step_m)  # exact: JSON keeps every float64 bit
    assert got.fingerprint == lm.fingerprint
    for a in (got.levels, got.leaves, got.step_m):
        assert not a.flags.writeable
    assert isinstance(got.levels, np.memmap) == mmap  # mapped from the file, not copied
    assert "landmarks: 4 (risk weight 6" in b.summary_text()


def test_landmark_levels_are_mapped_aligned_from_the_file(lm_build):
    b = load_build(lm_build)
    levels = b.landmarks.levels
    assert levels.offset % 64 == 0
    raw = lm_build.read_bytes()
    assert raw[levels.offset : levels.offset + levels.nbytes] == np.asarray(levels).tobytes()


def test_a_planner_on_the_loaded_landmarks_finds_the_same_costs(lm_scene, lm_build):
    from helpers_bounds import free_points
    from skyroute import Planner

    _, dec, _ = lm_scene
    b = load_build(lm_build)
    with_lm = Planner(b.decomposition, landmarks=b.landmarks_for(6.0))
    assert with_lm.landmarks is b.landmarks
    plain = Planner(b.decomposition)
    pts = free_points(dec, np.random.default_rng(3), 16)
    for s, g in zip(pts[::2], pts[1::2], strict=True):
        assert with_lm.plan(s, g, smooth=False).cost == pytest.approx(
            plain.plan(s, g, smooth=False).cost, rel=1e-12
        )


def test_landmarks_for_a_planner_that_cannot_use_them(lm_build, caplog):
    b = load_build(lm_build)
    with caplog.at_level("INFO", logger="skyroute.build"):
        assert b.landmarks_for(6.0) is b.landmarks
        assert b.landmarks_for(25.0) is None
        assert b.landmarks_for(6.0, cost="paper") is None
    text = caplog.text
    assert "for risk weight 6, the planner uses 25" in text and "not 'paper'" in text


def test_a_build_without_landmarks_loads_without_them(saved_build):
    b = load_build(saved_build)
    assert b.landmarks is None and b.landmarks_risk_weight is None
    assert b.landmarks_for(6.0) is None
    assert json.loads(_members(saved_build)["header.json"])["landmarks"] is None
    assert LANDMARKS_MEMBER not in _members(saved_build)


def test_a_version_2_file_still_opens(saved_build):
    """Files written before the landmarks section (version 2: no 'landmarks' key) open as before."""
    h = json.loads(_members(saved_build)["header.json"])
    h["version"] = 2
    del h["landmarks"]
    _resign(saved_build, header=h)
    b = load_build(saved_build)
    assert b.landmarks is None and len(b.decomposition) > 0
    h["landmarks"] = None  # a version 2 header never had the key
    _resign(saved_build, header=h)
    _expect_bad_build(saved_build, "'landmarks' is not part of format version 2")
    h["version"] = 3
    del h["landmarks"]
    _resign(saved_build, header=h)
    _expect_bad_build(saved_build, "'landmarks' is missing")


def test_tampered_landmark_levels_are_refused(lm_build):
    members = _members(lm_build)
    levels = np.load(io.BytesIO(members[LANDMARKS_MEMBER]))
    levels = levels.copy()
    levels[levels < 65535] //= 2  # "closer" everywhere: an inadmissible bound, same size
    members[LANDMARKS_MEMBER] = _npy(levels)
    _write_zip(lm_build, members)
    _expect_bad_build(lm_build, f"integrity check failed: {LANDMARKS_MEMBER} changed")


@pytest.mark.parametrize(
    ("key", "value"),
    [("step_m", lambda v: [2.0 * x for x in v]), ("risk_weight", lambda v: 25.0),
     ("leaves", lambda v: v[::-1]), ("fingerprint", lambda v: "0" * 64)],
)  # fmt: skip
def test_tampered_landmark_header_values_are_refused(lm_build, key, value):
    members = _members(lm_build)
    h = json.loads(members["header.json"])
    h["landmarks"][key] = value(h["landmarks"][key])
    members["header.json"] = json.dumps(h).encode()
    _write_zip(lm_build, members)
    _expect_bad_build(lm_build, "integrity check failed: header.json")


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("count", 0, "'landmarks.count' must be an integer from 1 to 64"),
        ("count", 65, "'landmarks.count'"),
        ("count", True, "'landmarks.count'"),
        ("cost", "paper", "'landmarks.cost' must be 'objective'"),
        ("risk_weight", -1.0, "'landmarks.risk_weight'"),
        ("risk_weight", "6", "'landmarks.risk_weight'"),
        ("leaves", [0, 1, 2], "'landmarks.leaves' must be 4 distinct leaf indices"),
        ("leaves", [0, 1, 2, 10**9], "'landmarks.leaves'"),
        ("leaves", [3, 3, 4, 5], "'landmarks.leaves'"),
        ("step_m", [1.0, 1.0, 1.0, -1.0], "'landmarks.step_m' must be 4 finite numbers > 0"),
        ("step_m", [1.0, 1.0, 1.0], "'landmarks.step_m'"),
        ("fingerprint", "abc", "'landmarks.fingerprint' must be 64 hex digits"),
        ("levels", {"dtype": "<i2", "shape": [1, 4]}, "'landmarks.levels' must be"),
        ("extra", 1, "must be null or an object with keys"),
    ],
)
def test_bad_landmark_header_values_are_refused(lm_build, key, value, match):
    h = json.loads(_members(lm_build)["header.json"])
    h["landmarks"][key] = value
    _resign(lm_build, header=h)  # re-signed: the header checks must catch it
    _expect_bad_build(lm_build, match)


def test_a_landmark_on_an_obstacle_leaf_is_refused(lm_scene, lm_build):
    _, dec, _ = lm_scene
    h = json.loads(_members(lm_build)["header.json"])
    h["landmarks"]["leaves"][0] = int(np.flatnonzero(np.asarray(dec.zones) == 0)[0])
    _resign(lm_build, header=h)
    _expect_bad_build(lm_build, "names an obstacle leaf")


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda a: a[:, :3], "holds"),  # a landmark fewer: the size disagrees with the header
        (lambda a: a[:-1], "has shape"),
        (lambda a: a.astype(np.int16), "has shape"),  # same size, another dtype
        (lambda a: a.astype(">u2"), "has shape"),
        (lambda a: np.asfortranarray(a), "Fortran order"),
        (lambda a: a.reshape(-1), "has shape"),
        (lambda a: a.reshape(4, -1), "has shape"),
        (lambda a: b"not an npy file" + a.tobytes(), "bad .npy preamble"),
    ],
)
def test_landmark_levels_of_a_bad_shape_or_dtype_are_refused(lm_build, make, match):
    members = _members(lm_build)
    levels = np.load(io.BytesIO(members[LANDMARKS_MEMBER]))
    bad = make(levels)
    members[LANDMARKS_MEMBER] = bad if isinstance(bad, bytes) else _npy(bad)
    _write_zip(lm_build, members)
    err = _expect_bad_build(lm_build, match)
    assert f"'{LANDMARKS_MEMBER}'" in str(err)


def test_a_missing_or_compressed_landmark_member_is_refused(lm_build):
    members = _members(lm_build)
    with zipfile.ZipFile(lm_build, "w") as zf:  # only the landmark member deflated
        for name, data in members.items():
            zf.writestr(name, data, zipfile.ZIP_DEFLATED if name == LANDMARKS_MEMBER else zipfile.ZIP_STORED)
    _expect_bad_build(lm_build, f"'{LANDMARKS_MEMBER}' is compressed")
    del members[LANDMARKS_MEMBER]
    _write_zip(lm_build, members)
    _expect_bad_build(lm_build, f"'{LANDMARKS_MEMBER}' is missing")


def test_saving_landmarks_that_do_not_fit_is_refused(lm_scene, tmp_path):
    field, dec, lm = lm_scene
    path = tmp_path / "x.skyroute"
    with pytest.raises(InvalidInputError, match="fingerprint differs"):
        save_build(path, _city(field), dec, landmarks=lm, landmarks_risk_weight=25.0)
    other = decompose(field, min_cell_m=16.0)
    with pytest.raises(InvalidInputError, match="cover the decomposition's"):
        save_build(path, _city(field), other, landmarks=lm, landmarks_risk_weight=6.0)
    with pytest.raises(InvalidInputError, match="landmarks_risk_weight is required"):
        save_build(path, _city(field), dec, landmarks=lm)
    with pytest.raises(InvalidInputError, match="landmarks=, which is None"):
        save_build(path, _city(field), dec, landmarks_risk_weight=6.0)
    with pytest.raises(InvalidInputError, match="must be a Landmarks"):
        save_build(path, _city(field), dec, landmarks=lm.levels, landmarks_risk_weight=6.0)  # type: ignore[arg-type]
    assert not path.exists()  # nothing written


def test_a_saved_build_saves_again_with_its_landmarks(lm_scene, lm_build, tmp_path):
    b = load_build(lm_build)
    again = tmp_path / "again.skyroute"
    save_build(
        again, b, b.decomposition, landmarks=b.landmarks, landmarks_risk_weight=b.landmarks_risk_weight
    )
    c = load_build(again)
    np.testing.assert_array_equal(c.landmarks.levels, b.landmarks.levels)
    assert c.landmarks_risk_weight == 6.0


def test_the_landmark_member_is_hashed_in_blocks(lm_scene, tmp_path, monkeypatch):
    """Block digests (several blocks, a short last one): round trip, and a change in any block is caught."""
    field, dec, lm = lm_scene
    monkeypatch.setattr(build_file, "_HASH_BLOCK", 1000)  # 16 KB of levels: 17 blocks, the last short
    path = tmp_path / "blocks.skyroute"
    save_build(path, _city(field), dec, landmarks=lm, landmarks_risk_weight=6.0)
    np.testing.assert_array_equal(load_build(path).landmarks.levels, lm.levels)
    members = _members(path)
    for byte in (10, 5000, lm.levels.nbytes - 1):  # first, a middle and the last block
        levels = np.array(lm.levels)
        levels.view(np.uint8).reshape(-1)[byte] ^= 1
        members[LANDMARKS_MEMBER] = _npy(levels)
        _write_zip(path, members)
        _expect_bad_build(path, f"integrity check failed: {LANDMARKS_MEMBER} changed")
    monkeypatch.setattr(build_file, "_HASH_BLOCK", 1 << 25)  # another block size: another digest
    members[LANDMARKS_MEMBER] = _npy(lm.levels)
    _write_zip(path, members)
    _expect_bad_build(path, f"integrity check failed: {LANDMARKS_MEMBER} changed")
