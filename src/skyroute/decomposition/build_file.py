"""The saved-build file format: a decomposition (and its map) in one zip, memory-mappable.

``skyroute build`` writes one so later ``skyroute plan`` calls skip loading and
decomposing. The format (documented in ``docs/formats.md``) is a zip archive:

- ``header.json``: format name and version, the root square, extent, zone bounds,
  bound, kind, cell sizes, leaf count, the name, dtype and shape of every array, the
  attachment names and an integrity digest (SHA-256) of everything else;
- ``ix.npy``, ``iy.npy``, ``level.npy``, ``zones.npy``, ``risk_m.npy``: the leaf
  arrays as ``.npy`` members, *stored* (uncompressed) and 64-byte aligned, so
  :func:`load_decomposition` maps them read-only from the file (``mmap=True``):
  opening a build costs the digest check, not a copy, and processes that open
  the same file share its pages;
- ``landmarks/levels.npy`` (optional, version 3): the (leaves, K) uint16 ALT landmark
  distances (:class:`~skyroute.graph.landmarks.Landmarks`), stored and mapped the same
  way; the landmark leaves, steps, cost fingerprint and the risk weight they serve are in
  the header's ``landmarks`` object (:attr:`SavedBuild.landmarks`);
- ``attachments/<name>``: UTF-8 text members; a saved build has
  ``field.rgeojson`` (the risk field, RGeoJSON, local metres) and ``map.json``
  (projection centre, altitude, band, clip radius, extent, source, summary).

Loading checks everything before it allocates or trusts anything: member sizes
and compression against the header's shapes (a zip bomb is refused without being
inflated), header value types, the integrity digest (a file edited after it was
written is refused), then the leaves themselves (ranges, alignment, Morton order,
no overlap). No pickle: loading never runs code.

Examples
--------
>>> import tempfile, pathlib
>>> from skyroute import synthetic_city, decompose
>>> from skyroute.decomposition.build_file import load_decomposition, save_decomposition
>>> dec = decompose(synthetic_city(n_buildings=5, size_m=200), min_cell_m=4.0)
>>> path = pathlib.Path(tempfile.mkdtemp()) / "city.skyroute"
>>> save_decomposition(path, dec)
>>> same, _ = load_decomposition(path, mmap=True)    # arrays mapped read-only from the file
>>> bool((same.zones == dec.zones).all())
True
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import io
import json
import logging
import math
import os
import re
import struct
import tempfile
import zipfile
import zlib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np
from numpy.lib import format as npy_format
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.atomic import atomic_write
from skyroute.decomposition._kernels import check_leaves
from skyroute.decomposition.morton import MAX_DEPTH
from skyroute.decomposition.quadtree import Decomposition
from skyroute.decomposition.quadtree import _validate_split_risk as validate_split_risk
from skyroute.decomposition.quadtree import _validate_zones as validate_zone_bounds
from skyroute.field.risk_field import RiskField
from skyroute.map.projection import LocalProjection

if TYPE_CHECKING:  # the graph stage imports this package: Landmarks is imported where it is used
    from skyroute.graph.landmarks import Landmarks

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "SavedBuild",
    "load_build",
    "load_decomposition",
    "save_build",
    "save_decomposition",
]

log = logging.getLogger(__name__)

FORMAT_NAME = "skyroute-decomposition"
FORMAT_VERSION = 3
READ_VERSIONS = (2, 3)
"""Format versions this skyroute opens (version 2: the same file without the landmarks section)."""
MAP_FORMAT = "skyroute-map"
ARRAYS: dict[str, np.dtype[Any]] = {
    "ix": np.dtype("<i4"),
    "iy": np.dtype("<i4"),
    "level": np.dtype("i1"),
    "zones": np.dtype("i1"),
    "risk_m": np.dtype("<f8"),
}
"""Leaf arrays of a saved decomposition and their on-disk dtypes (one value per leaf)."""

_MAX_HEADER_BYTES = 1 << 20  # header.json [bytes]
_MAX_TEXT_BYTES = 1 << 30  # one attachment [bytes]
_MAX_NPY_HEADER = 1 << 16  # .npy preamble of an array member [bytes]
_ALIGN = 64  # array data alignment inside the file [bytes]
_PAD_ID = 0x5350  # zip extra-field id of the alignment padding block ("PS")
_ZIP_ERRORS = (zipfile.BadZipFile, OSError, EOFError, zlib.error, NotImplementedError, RuntimeError)
_HEX64 = re.compile(r"^[0-9a-f]{64}$")
LANDMARKS_MEMBER = "landmarks/levels.npy"
"""Member of the (leaves, K) uint16 landmark distances (format version 3)."""
_LEVELS_DTYPE = np.dtype("<u2")
_MAX_LANDMARKS = 64
_HASH_BLOCK = 1 << 25  # the landmark member is hashed in blocks of this many bytes, in parallel


# -- digest ------------------------------------------------------------------------


def _sha256(data: memoryview | bytes) -> bytes:
    return hashlib.sha256(data).digest()


def _raw(arr: NDArray[Any]) -> Any:
    """The array's bytes as a flat memoryview (no copy for contiguous arrays, mapped ones too)."""
    return memoryview(np.ascontiguousarray(arr).view(np.uint8).reshape(-1))  # type: ignore[arg-type]


def _digest(
    header: dict[str, Any],
    arrays: dict[str, NDArray[Any]],
    texts: dict[str, bytes],
    levels: NDArray[Any] | None = None,
) -> tuple[str, dict[str, str]]:
    """``(digest, member digests)``: SHA-256 of every member, and of the header with them.

    Member digests: ``sha256(raw array bytes)`` for each leaf array, ``sha256(UTF-8 bytes)`` for
    each attachment; the landmark member ``levels`` (the largest by far: 2 bytes per leaf and
    landmark) is hashed in blocks of 32 MiB, its digest being ``sha256`` of the concatenated
    block digests, so every core hashes part of it (hashlib releases the GIL). The digest is
    ``sha256(canonical header || for each member in ARRAYS order, then the landmark member,
    then attachment name order: name, 0x00, member digest)``, the canonical header being
    ``header.json`` without ``integrity``, JSON with sorted keys and no whitespace.
    """
    parts: list[tuple[str, Any]] = [(f"{name}.npy", _raw(arrays[name])) for name in ARRAYS]
    if levels is not None:
        parts.append((LANDMARKS_MEMBER, _raw(levels)))
    parts += [(f"attachments/{k}", memoryview(texts[k])) for k in sorted(texts)]
    tasks: list[Any] = []
    spans: list[tuple[str, int, int]] = []  # member name, its first task, its number of blocks (0: whole)
    for name, data in parts:
        if name == LANDMARKS_MEMBER:
            blocks = [data[i : i + _HASH_BLOCK] for i in range(0, len(data), _HASH_BLOCK)] or [data]
            spans.append((name, len(tasks), len(blocks)))
            tasks += blocks
        else:
            spans.append((name, len(tasks), 0))
            tasks.append(data)
    with ThreadPoolExecutor(max_workers=min(len(tasks), os.cpu_count() or 1) or 1) as ex:
        hashed = list(ex.map(_sha256, tasks))
    digests = [hashed[i] if k == 0 else _sha256(b"".join(hashed[i : i + k])) for _, i, k in spans]
    h = hashlib.sha256()
    body = {k: v for k, v in header.items() if k != "integrity"}
    h.update(json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False).encode())
    for (name, _), d in zip(parts, digests, strict=True):
        h.update(name.encode() + b"\0" + d)
    return h.hexdigest(), {name: d.hex() for (name, _), d in zip(parts, digests, strict=True)}


# -- writing -----------------------------------------------------------------------


def _npy_preamble(arr: NDArray[Any]) -> bytes:
    buf = io.BytesIO()
    npy_format.write_array_header_1_0(buf, npy_format.header_data_from_array_1_0(arr))
    return buf.getvalue()


def _write_array(zf: zipfile.ZipFile, fh: IO[bytes], fname: str, arr: NDArray[Any]) -> None:
    """A stored (uncompressed) ``.npy`` member ``fname`` whose data starts on a 64-byte boundary.

    ``arr`` is C-contiguous (1-D leaf arrays, the 2-D landmark levels), written in 16 MiB pieces.
    """
    arr = np.ascontiguousarray(arr)
    pre = _npy_preamble(arr)
    zinfo = zipfile.ZipInfo(fname, date_time=(1980, 1, 1, 0, 0, 0))
    zinfo.compress_type = zipfile.ZIP_STORED
    zinfo.file_size = len(pre) + arr.nbytes
    # local header: 30 bytes + name + extra (our padding block, then zipfile's 20-byte zip64 block)
    start = fh.tell() + 30 + len(fname.encode()) + 4 + 20
    pad = (-start) % _ALIGN
    zinfo.extra = struct.pack("<HH", _PAD_ID, pad) + b"\0" * pad
    with zf.open(zinfo, "w", force_zip64=True) as w:
        w.write(pre)
        flat = arr.reshape(-1).view(np.uint8)
        step = 1 << 24
        for i in range(0, flat.shape[0], step):
            w.write(memoryview(flat[i : i + step]))  # type: ignore[arg-type]


def _landmarks_section(
    dec: Decomposition, landmarks: Landmarks | None, risk_weight: float | None
) -> tuple[dict[str, Any] | None, NDArray[Any] | None]:
    """The header's ``landmarks`` object and the levels to store, after checking they fit ``dec``."""
    if landmarks is None:
        if risk_weight is not None:
            raise InvalidInputError(
                f"landmarks_risk_weight={risk_weight!r} is the risk weight of landmarks=, which is None"
            )
        return None, None
    from skyroute.graph.cost import check_risk_weight, objective_scale
    from skyroute.graph.landmarks import Landmarks, cost_fingerprint

    if not isinstance(landmarks, Landmarks):
        raise InvalidInputError(f"landmarks must be a Landmarks or None, got {type(landmarks).__name__}")
    if risk_weight is None:
        raise InvalidInputError(
            "landmarks_risk_weight is required with landmarks= (the risk weight they were computed for)"
        )
    w = check_risk_weight(risk_weight)
    n = len(dec)
    if landmarks.n_leaves != n or not 1 <= landmarks.count <= _MAX_LANDMARKS:
        raise InvalidInputError(
            f"landmarks must cover the decomposition's {n} leaves with 1 to {_MAX_LANDMARKS} landmarks, "
            f"got {landmarks.count} landmarks over {landmarks.n_leaves} leaves"
        )
    if landmarks.fingerprint != cost_fingerprint(dec, objective_scale(dec, risk_weight=w)):
        raise InvalidInputError(
            f"landmarks were not computed on this decomposition with the objective cost at risk weight "
            f"{w:g} (their cost fingerprint differs); compute them for it (Planner(dec, risk_weight="
            f"{w:g}, landmarks=K).landmarks)"
        )
    k = landmarks.count
    section = {
        "count": k,
        "cost": "objective",
        "risk_weight": w,
        "leaves": [int(v) for v in landmarks.leaves],
        "step_m": [float(v) for v in landmarks.step_m],
        "fingerprint": landmarks.fingerprint,
        "levels": {"dtype": _LEVELS_DTYPE.str, "shape": [n, k]},
    }
    return section, np.ascontiguousarray(landmarks.levels, dtype=_LEVELS_DTYPE)


def _header(
    dec: Decomposition, attachments: dict[str, str], landmarks: dict[str, Any] | None = None
) -> dict[str, Any]:
    n = len(dec)
    return {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "origin": [float(v) for v in dec.origin],
        "root_size": float(dec.root_size),
        "depth": int(dec.depth),
        "extent": [float(v) for v in dec.extent],
        "zone_bounds": [float(v) for v in dec.zone_bounds],
        "bound": dec.bound,
        "kind": dec.kind,
        "build_s": float(dec.build_s),
        "min_cell_m": float(dec.min_cell_m),
        "max_cell_m": None if math.isinf(dec.max_cell_m) else float(dec.max_cell_m),
        "split_risk": None if dec.split_risk is None else float(dec.split_risk),
        "n_leaves": n,
        "arrays": {k: {"dtype": dt.str, "shape": [n]} for k, dt in ARRAYS.items()},
        "metadata": json.loads(json.dumps(dec.metadata, default=str, allow_nan=False)),
        "attachments": sorted(attachments),
        "landmarks": landmarks,
    }


def save_decomposition(
    path: str | os.PathLike[str],
    dec: Decomposition,
    *,
    attachments: dict[str, str] | None = None,
    landmarks: Landmarks | None = None,
    landmarks_risk_weight: float | None = None,
) -> None:
    """Write ``dec`` (with UTF-8 text ``attachments`` and ALT ``landmarks``) to ``path`` atomically.

    Arrays are stored uncompressed and aligned so :func:`load_decomposition` can map
    them; the file is written to a temporary file beside ``path`` and renamed.

    Parameters
    ----------
    path
        The file to write.
    dec
        The decomposition (local metres).
    attachments
        Text members by name (a saved build has ``field.rgeojson`` and ``map.json``).
    landmarks
        ALT landmark distances of ``dec`` under the objective cost at ``landmarks_risk_weight``
        (:func:`~skyroute.graph.landmarks.landmarks`, or a planner's ``.landmarks``), stored as a
        mapped member (2 bytes per leaf and landmark); :func:`load_build` gives them back.
    landmarks_risk_weight
        The risk weight ``w`` of the objective ``J = integral of (1 + w r) ds`` they were computed
        for (required with ``landmarks``).

    Raises
    ------
    InvalidInputError
        For an attachment that is not plain name -> text, or landmarks that are not those of
        ``dec`` at that risk weight (their cost fingerprint is checked).
    """
    att = dict(attachments or {})
    for k, v in att.items():
        if not (isinstance(k, str) and k and "/" not in k and isinstance(v, str)):
            raise InvalidInputError(f"attachments must map plain names to text, got {k!r}")
    section, levels = _landmarks_section(dec, landmarks, landmarks_risk_weight)
    arrays = {k: np.ascontiguousarray(dec.stored_array(k), dtype=dt) for k, dt in ARRAYS.items()}
    texts = {k: v.encode("utf-8") for k, v in att.items()}
    header = _header(dec, att, section)
    digest, members = _digest(header, arrays, texts, levels)
    header["integrity"] = {"algorithm": "sha256", "members": members, "digest": digest}
    with atomic_write(path, "wb") as fh, zipfile.ZipFile(fh, "w") as zf:
        zf.writestr(
            zipfile.ZipInfo("header.json", date_time=(1980, 1, 1, 0, 0, 0)),
            json.dumps(header, indent=1, allow_nan=False),
        )
        for name, arr in arrays.items():
            _write_array(zf, fh, f"{name}.npy", arr)
        if levels is not None:
            _write_array(zf, fh, LANDMARKS_MEMBER, levels)
        for name in sorted(texts):
            zi = zipfile.ZipInfo(f"attachments/{name}", date_time=(1980, 1, 1, 0, 0, 0))
            zi.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(zi, texts[name])


# -- reading -----------------------------------------------------------------------


class _Bad(Exception):
    """A problem with the file; turned into InvalidInputError naming the file."""


def _is_num(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _num(h: dict[str, Any], key: str, *, positive: bool = False, optional: bool = False) -> float | None:
    v = h.get(key)
    if v is None and optional:
        return None
    if not _is_num(v) or (positive and v <= 0):  # type: ignore[operator]
        want = "a positive number" if positive else "a finite number"
        raise _Bad(f"header field {key!r} must be {want}, got {v!r}")
    return float(v)  # type: ignore[arg-type]


def _nums(h: dict[str, Any], key: str, n: int) -> tuple[float, ...]:
    v = h.get(key)
    if not (isinstance(v, list) and len(v) == n and all(_is_num(x) for x in v)):
        raise _Bad(f"header field {key!r} must be a list of {n} finite numbers, got {v!r}")
    return tuple(float(x) for x in v)


def _check_header(h: Any) -> dict[str, Any]:
    """Types and ranges of every header value; returns the parsed fields."""
    if not isinstance(h, dict) or h.get("format") != FORMAT_NAME:
        raise _Bad(f"not a skyroute decomposition file (format is not {FORMAT_NAME!r})")
    version = h.get("version")
    if version == 1:
        raise _Bad(
            "saved by an older skyroute (format version 1, without integrity digest or "
            "memory-mappable arrays); rebuild it with this version (`skyroute build`)"
        )
    if isinstance(version, bool) or not isinstance(version, int) or version not in READ_VERSIONS:
        raise _Bad(
            f"unsupported format version {version!r} (this skyroute reads versions "
            f"{', '.join(map(str, READ_VERSIONS))}); if a newer skyroute wrote it, upgrade skyroute, "
            "else rebuild it with this version (`skyroute build`)"
        )
    out: dict[str, Any] = {}
    depth = h.get("depth")
    if not (isinstance(depth, int) and not isinstance(depth, bool) and 0 <= depth <= MAX_DEPTH):
        raise _Bad(f"header field 'depth' must be an integer in [0, {MAX_DEPTH}], got {depth!r}")
    n = h.get("n_leaves")
    if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
        raise _Bad(f"header field 'n_leaves' must be a positive integer, got {n!r}")
    out["depth"], out["n"] = depth, n
    out["origin"] = _nums(h, "origin", 2)
    ext = _nums(h, "extent", 4)
    if not (ext[0] < ext[2] and ext[1] < ext[3]):
        raise _Bad(f"header field 'extent' must have xmin < xmax and ymin < ymax, got {list(ext)!r}")
    out["extent"] = ext
    out["root_size"] = _num(h, "root_size", positive=True)
    out["build_s"] = _num(h, "build_s")
    out["min_cell_m"] = _num(h, "min_cell_m", positive=True)
    mx = _num(h, "max_cell_m", positive=True, optional=True)
    out["max_cell_m"] = math.inf if mx is None else mx
    zb = h.get("zone_bounds")
    if not (isinstance(zb, list) and all(_is_num(v) for v in zb)):
        raise _Bad(f"header field 'zone_bounds' must be a list of numbers, got {zb!r}")
    try:
        out["zone_bounds"] = validate_zone_bounds(zb)
    except InvalidInputError as exc:
        raise _Bad(f"header field 'zone_bounds': {exc}") from exc
    sr = h.get("split_risk")
    if sr is not None and not _is_num(sr):
        raise _Bad(f"header field 'split_risk' must be a number or null, got {sr!r}")
    try:
        out["split_risk"] = validate_split_risk(sr, out["zone_bounds"])
    except InvalidInputError as exc:
        raise _Bad(f"header field 'split_risk': {exc}") from exc
    for key, allowed in (("bound", ("exact", "paper")), ("kind", ("quadtree", "grid"))):
        if h.get(key) not in allowed:
            raise _Bad(f"header field {key!r} must be one of {allowed}, got {h.get(key)!r}")
        out[key] = h[key]
    if not isinstance(h.get("metadata"), dict):
        raise _Bad(f"header field 'metadata' must be an object, got {h.get('metadata')!r}")
    out["metadata"] = h["metadata"]
    att = h.get("attachments")
    if not (isinstance(att, list) and all(isinstance(a, str) and a and "/" not in a for a in att)):
        raise _Bad(f"header field 'attachments' must be a list of names, got {att!r}")
    out["attachments"] = att
    want = {k: {"dtype": dt.str, "shape": [n]} for k, dt in ARRAYS.items()}
    if h.get("arrays") != want:
        raise _Bad(f"header field 'arrays' must be {want!r} for {n} leaves, got {h.get('arrays')!r}")
    if version == 2:  # written before the landmarks section existed
        if "landmarks" in h:
            raise _Bad("header field 'landmarks' is not part of format version 2")
        out["landmarks"] = None
    elif "landmarks" not in h:
        raise _Bad(f"header field 'landmarks' is missing (null or an object in format version {version})")
    else:
        out["landmarks"] = None if h["landmarks"] is None else _check_landmarks(h["landmarks"], n)
    integ = h.get("integrity")
    names = [f"{k}.npy" for k in ARRAYS] + [LANDMARKS_MEMBER] * (out["landmarks"] is not None)
    names += [f"attachments/{a}" for a in att]
    if not (
        isinstance(integ, dict)
        and integ.get("algorithm") == "sha256"
        and isinstance(integ.get("digest"), str)
        and _HEX64.match(integ["digest"])
        and isinstance(integ.get("members"), dict)
        and sorted(integ["members"]) == sorted(names)
        and all(isinstance(v, str) and _HEX64.match(v) for v in integ["members"].values())
    ):
        raise _Bad(
            "header field 'integrity' must be {'algorithm': 'sha256', 'members': {<member>: <hex>}, "
            f"'digest': <hex>}} for members {names}, got {integ!r}"
        )
    out["members"] = integ["members"]
    out["digest"] = integ["digest"]
    return out


_LANDMARK_KEYS = ("count", "cost", "risk_weight", "leaves", "step_m", "fingerprint", "levels")


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _check_landmarks(lm: Any, n: int) -> dict[str, Any]:
    """The header's ``landmarks`` object: types, ranges and the levels member's dtype and shape."""
    if not isinstance(lm, dict) or sorted(lm) != sorted(_LANDMARK_KEYS):
        keys = sorted(lm) if isinstance(lm, dict) else lm
        raise _Bad(f"header field 'landmarks' must be null or an object with keys {list(_LANDMARK_KEYS)}, "
                   f"got {keys!r}")  # fmt: skip
    k = lm["count"]
    if not (_is_int(k) and 1 <= k <= _MAX_LANDMARKS):
        raise _Bad(f"header field 'landmarks.count' must be an integer from 1 to {_MAX_LANDMARKS}, got {k!r}")
    if lm["cost"] != "objective":
        raise _Bad(f"header field 'landmarks.cost' must be 'objective', got {lm['cost']!r}")
    w = lm["risk_weight"]
    if not (_is_num(w) and w >= 0):
        raise _Bad(f"header field 'landmarks.risk_weight' must be a finite number >= 0, got {w!r}")
    leaves = lm["leaves"]
    if not (
        isinstance(leaves, list) and len(leaves) == k and all(_is_int(v) and 0 <= v < n for v in leaves)
        and len(set(leaves)) == k
    ):  # fmt: skip
        raise _Bad(
            f"header field 'landmarks.leaves' must be {k} distinct leaf indices in [0, {n}), got {leaves!r}"
        )
    steps = lm["step_m"]
    if not (isinstance(steps, list) and len(steps) == k and all(_is_num(v) and v > 0 for v in steps)):
        raise _Bad(f"header field 'landmarks.step_m' must be {k} finite numbers > 0, got {steps!r}")
    fp = lm["fingerprint"]
    if not (isinstance(fp, str) and _HEX64.match(fp)):
        raise _Bad(f"header field 'landmarks.fingerprint' must be 64 hex digits, got {fp!r}")
    want = {"dtype": _LEVELS_DTYPE.str, "shape": [n, k]}
    if lm["levels"] != want:
        raise _Bad(f"header field 'landmarks.levels' must be {want!r} for {n} leaves and {k} landmarks, "
                   f"got {lm['levels']!r}")  # fmt: skip
    return {
        "count": k,
        "risk_weight": float(w),
        "leaves": np.array(leaves, dtype=np.int64),
        "step_m": np.array(steps, dtype=np.float64),
        "fingerprint": fp,
    }


def _read_limited(zf: zipfile.ZipFile, name: str, limit: int) -> bytes:
    try:
        info = zf.getinfo(name)
    except KeyError:
        raise _Bad(f"member {name!r} is missing") from None
    if info.file_size > limit:
        raise _Bad(f"member {name!r} declares {info.file_size} bytes, more than the {limit} allowed")
    with zf.open(info) as fh:
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise _Bad(f"member {name!r} inflates to more than {limit} bytes")
    return data


def _map_array(
    fh: IO[bytes],
    size: int,
    zf: zipfile.ZipFile,
    fname: str,
    dtype: np.dtype[Any],
    shape: tuple[int, ...],
    mmap: bool,
    path: Path,
) -> NDArray[Any]:
    """Map (or read) one stored C-order array member after checking its sizes and its .npy preamble.

    The member's declared size is checked against ``shape`` and ``dtype`` (from the header, already
    validated) before anything is read, so no allocation follows a size an attacker chose.
    """
    try:
        info = zf.getinfo(fname)
    except KeyError:
        raise _Bad(f"array member {fname!r} is missing") from None
    count = math.prod(shape)
    nbytes = count * dtype.itemsize
    dims = " x ".join(map(str, shape))
    if not nbytes < info.file_size <= nbytes + _MAX_NPY_HEADER:
        raise _Bad(
            f"array member {fname!r} holds {info.file_size} bytes, expected {dims} x {dtype.itemsize} "
            "bytes of data after a short .npy preamble"
        )
    if info.compress_type != zipfile.ZIP_STORED or info.compress_size != info.file_size:
        raise _Bad(f"array member {fname!r} is compressed; this format stores arrays uncompressed")
    fh.seek(info.header_offset)
    local = fh.read(30)
    if len(local) != 30 or local[:4] != b"PK\x03\x04":
        raise _Bad(f"array member {fname!r}: bad local file header")
    name_len, extra_len = struct.unpack("<HH", local[26:30])
    start = info.header_offset + 30 + name_len + extra_len
    if start + info.file_size > size:
        raise _Bad(f"array member {fname!r} runs past the end of the file")
    fh.seek(start)
    try:
        major, minor = npy_format.read_magic(fh)
        if (major, minor) != (1, 0):
            raise ValueError(f".npy version {major}.{minor}")
        got, fortran, dt = npy_format.read_array_header_1_0(fh, max_header_size=_MAX_NPY_HEADER)
    except Exception as exc:  # numpy parses the preamble with ast: ValueError, SyntaxError, TokenError
        raise _Bad(f"array member {fname!r}: bad .npy preamble ({exc})") from exc
    if got != shape or fortran or dt != dtype:
        order = ", Fortran order" if fortran else ""
        raise _Bad(
            f"array member {fname!r} has shape {got} and dtype {dt}{order}, "
            f"expected {shape} {dtype} (C order)"
        )
    data_start = fh.tell()
    if data_start - start + nbytes != info.file_size:
        raise _Bad(f"array member {fname!r}: .npy preamble and member size disagree")
    if mmap:
        return np.memmap(path, dtype=dtype, mode="r", offset=data_start, shape=shape)
    arr = np.fromfile(fh, dtype=dtype, count=count)
    if arr.shape != (count,):
        raise _Bad(f"array member {fname!r} is truncated")
    arr = arr.reshape(shape)
    arr.setflags(write=False)
    return arr


_LEAF_ERRORS = {
    1: "leaf levels out of range",
    2: "zones out of range",
    3: "leaves outside the root square",
    4: "leaves not aligned to the quadtree",
    5: "leaves not in Morton order or overlapping",
    6: "array 'risk_m' holds NaN or negative values",
    7: "array 'risk_m' disagrees with the zones",
}


def load_decomposition(
    path: str | os.PathLike[str], *, mmap: bool = True, verify: bool = True
) -> tuple[Decomposition, dict[str, str]]:
    """Open a file written by :func:`save_decomposition`; returns it and its text attachments.

    A landmarks section, if any, is checked like every member (:func:`load_build` returns it).

    Parameters
    ----------
    path
        The file.
    mmap
        Map the leaf arrays read-only from the file (default; no copy, pages shared
        between processes that open the same file). ``False`` reads them into memory.
    verify
        Check the integrity digest (default). Only skip it for a file this process
        wrote itself.

    Raises
    ------
    InvalidInputError
        If the file is missing, not a skyroute decomposition, of another format
        version, modified after it was written, or malformed (the message names the
        file and the problem). Sizes are checked before anything is allocated.
    """
    dec, attachments, _ = _load(path, mmap=mmap, verify=verify)
    return dec, attachments


def _load(
    path: str | os.PathLike[str], *, mmap: bool, verify: bool
) -> tuple[Decomposition, dict[str, str], tuple[dict[str, Any], NDArray[Any]] | None]:
    """:func:`load_decomposition`, plus the landmarks section: (header values, levels) or None."""
    p = Path(path)
    try:
        fh = open(p, "rb")  # noqa: SIM115 - closed below, after the arrays are mapped
    except FileNotFoundError:
        raise InvalidInputError(f"{p}: no such file") from None
    except OSError as exc:
        raise InvalidInputError(f"{p}: cannot open ({exc})") from exc
    try:
        with fh:
            size = os.fstat(fh.fileno()).st_size
            try:
                zf = zipfile.ZipFile(fh)
            except (ValueError, *_ZIP_ERRORS) as exc:
                raise InvalidInputError(f"{p}: not a skyroute decomposition file ({exc})") from exc
            with zf:
                try:
                    raw = _read_limited(zf, "header.json", _MAX_HEADER_BYTES)
                except _Bad as exc:
                    if "missing" in str(exc):
                        raise _Bad("not a skyroute decomposition file (no header.json)") from None
                    raise
                try:
                    header = json.loads(raw.decode("utf-8"))
                except (ValueError, UnicodeDecodeError) as exc:
                    raise _Bad(f"corrupted header ({exc})") from exc
                h = _check_header(header)
                n = h["n"]
                arrays = {
                    k: _map_array(fh, size, zf, f"{k}.npy", dt, (n,), mmap, p) for k, dt in ARRAYS.items()
                }
                lm = h["landmarks"]
                levels = None
                if lm is not None:
                    levels = _map_array(
                        fh, size, zf, LANDMARKS_MEMBER, _LEVELS_DTYPE, (n, lm["count"]), mmap, p
                    )
                texts = {a: _read_limited(zf, f"attachments/{a}", _MAX_TEXT_BYTES) for a in h["attachments"]}
        if verify:
            digest, members = _digest(header, arrays, texts, levels)
            changed = [k for k in members if members[k] != h["members"][k]]
            if changed or digest != h["digest"]:
                raise _Bad(
                    f"integrity check failed: {', '.join(changed) or 'header.json'} changed after skyroute "
                    "wrote the file (edited or damaged); refusing to plan on it - rebuild it with "
                    "`skyroute build`"
                )
        code = check_leaves(
            arrays["ix"], arrays["iy"], arrays["level"], arrays["zones"], arrays["risk_m"], h["depth"],
            np.asarray(h["zone_bounds"], dtype=np.float64),
        )  # fmt: skip
        if code:
            raise _Bad(f"corrupted decomposition ({_LEAF_ERRORS[code]})")
        if lm is not None and (arrays["zones"][lm["leaves"]] == 0).any():
            raise _Bad("header field 'landmarks.leaves' names an obstacle leaf (zone 0)")
        try:
            attachments = {k: v.decode("utf-8") for k, v in texts.items()}
        except UnicodeDecodeError as exc:
            raise _Bad(f"an attachment is not UTF-8 text ({exc})") from exc
    except _Bad as exc:
        raise InvalidInputError(f"{p}: {exc}") from None
    except _ZIP_ERRORS as exc:
        raise InvalidInputError(f"{p}: corrupted file ({exc})") from exc
    dec = Decomposition(
        origin=h["origin"],
        root_size=h["root_size"],
        depth=h["depth"],
        ix=arrays["ix"],
        iy=arrays["iy"],
        level=arrays["level"],
        zones=arrays["zones"],
        risk_m=arrays["risk_m"],
        extent=h["extent"],
        zone_bounds=h["zone_bounds"],
        bound=h["bound"],
        kind=h["kind"],
        build_s=h["build_s"],
        min_cell_m=h["min_cell_m"],
        max_cell_m=h["max_cell_m"],
        metadata=dict(h["metadata"]),
        split_risk=h["split_risk"],
    )
    return dec, attachments, None if lm is None or levels is None else (lm, levels)


# -- saved builds (decomposition + map) -----------------------------------------------


@dataclass(frozen=True, eq=False)
class SavedBuild:
    """A loaded build: ``decomposition``, the map's geographic reference and (lazily) its ``field``.

    The risk field is parsed from the build's RGeoJSON the first time ``field`` is
    read, so opening a build to plan on it does not pay for it. ``landmarks`` are the
    build's ALT landmark distances (``skyroute build --landmarks K``; mapped from the file)
    for the objective cost at ``landmarks_risk_weight``, or None; planners get them
    through :meth:`landmarks_for`.
    """

    decomposition: Decomposition
    projection: LocalProjection | None
    extent: tuple[float, float, float, float]
    altitude_m: float | None = None
    band_m: float | None = None
    radius_m: float | None = None
    source: str = ""
    summary: dict[str, Any] = dataclasses.field(default_factory=dict)
    field_rgeojson: str = dataclasses.field(default="", repr=False)
    path: str = ""
    landmarks: Landmarks | None = dataclasses.field(default=None, repr=False)
    landmarks_risk_weight: float | None = None

    def __post_init__(self) -> None:
        if (self.landmarks is None) != (self.landmarks_risk_weight is None):
            raise InvalidInputError("landmarks and landmarks_risk_weight go together (both or neither)")
        if self.landmarks is not None and self.landmarks.n_leaves != len(self.decomposition):
            raise InvalidInputError(
                f"landmarks cover {self.landmarks.n_leaves} leaves, the decomposition has "
                f"{len(self.decomposition)}"
            )

    def landmarks_for(self, risk_weight: float, *, cost: str = "objective") -> Landmarks | None:
        """The build's landmarks if a planner of ``cost`` at ``risk_weight`` can use them, else None.

        Landmarks are distances under the objective cost at the risk weight they were computed
        for: any other weight or cost model plans without them (logged at INFO, with the
        reason). The planner still checks their fingerprint against its own cost.
        """
        if self.landmarks is None:
            return None
        where = self.path or self.source or "the build"
        if cost != "objective":
            log.info(
                "%s: planning without its landmarks: they serve the 'objective' cost, not %r", where, cost
            )
            return None
        if float(risk_weight) != self.landmarks_risk_weight:
            log.info(
                "%s: planning without its landmarks: they are for risk weight %g, the planner uses %g",
                where, self.landmarks_risk_weight, float(risk_weight),
            )  # fmt: skip
            return None
        log.info("%s: planning with its %d landmarks (risk weight %g)", where, self.landmarks.count,
                 self.landmarks_risk_weight)  # fmt: skip
        return self.landmarks

    @functools.cached_property
    def field(self) -> RiskField:
        """The map's risk field (local metres), parsed on first use."""
        from skyroute.field.rgeojson import read_rgeojson

        try:
            doc = json.loads(self.field_rgeojson)
        except ValueError as exc:
            raise InvalidInputError(f"{self.path}: corrupted field.rgeojson ({exc})") from exc
        return read_rgeojson(doc).replace(extent=self.extent)

    def to_local(self, lonlat: ArrayLike) -> NDArray[np.float64]:
        """(lon, lat) WGS84 -> local (x, y) [m]."""
        if self.projection is None:
            raise InvalidInputError("this map has no geographic reference (it was built from RGeoJSON)")
        return self.projection.to_local(lonlat)

    def to_lonlat(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Local (x, y) [m] -> (lon, lat) WGS84."""
        if self.projection is None:
            raise InvalidInputError("this map has no geographic reference (it was built from RGeoJSON)")
        return self.projection.to_lonlat(xy)

    def summary_text(self) -> str:
        st = self.decomposition.stats()
        lines = [
            f"saved build of {self.source or '<unknown map>'}",
            f"  altitude {self.altitude_m} m, clip radius {self.radius_m} m, {len(self.field)} field units",
            f"  decomposition: {st['leaves']} leaves, bound {st['bound']}, "
            f"cells {st['min_leaf_m']:.2f}-{st['max_leaf_m']:.1f} m",
            "  leaves per zone: " + ", ".join(f"z{z}={n}" for z, n in st["leaves_per_zone"].items()),
        ]
        if self.landmarks is not None:
            lines.append(
                f"  landmarks: {self.landmarks.count} (risk weight {self.landmarks_risk_weight:g}, "
                f"{self.landmarks.levels.nbytes / 2**20:.1f} MiB)"
            )
        for k, v in self.summary.items():
            lines.append(f"  {k}: {v}")
        return "\n".join(lines)


def _field_text(field: RiskField) -> str:
    from skyroute.field.rgeojson import write_rgeojson

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "field.rgeojson"
        write_rgeojson(field, path)
        return path.read_text(encoding="utf-8")


def save_build(
    path: str | os.PathLike[str],
    city: Any,
    decomposition: Decomposition,
    *,
    landmarks: Landmarks | None = None,
    landmarks_risk_weight: float | None = None,
) -> None:
    """Save a city map (or a saved build) and its decomposition to ``path`` (atomic).

    ``landmarks`` (ALT landmark distances of ``decomposition`` under the objective cost at
    ``landmarks_risk_weight``) are stored with it (see :func:`save_decomposition`); a saved
    build given as ``city`` keeps its own landmarks only if they are passed again.
    """
    proj = getattr(city, "projection", None)
    summary = city.summary() if callable(getattr(city, "summary", None)) else getattr(city, "summary", {})
    meta = {
        "format": MAP_FORMAT,
        "version": 1,
        "projection": proj.to_dict() if proj is not None else None,
        "extent": [float(v) for v in city.extent],
        "altitude_m": getattr(city, "altitude_m", None),
        "band_m": getattr(city, "band_m", None),
        "radius_m": getattr(city, "radius_m", None),
        "source": str(getattr(city, "source", "")),
        "summary": json.loads(json.dumps(summary, default=str)),
    }
    text = city.field_rgeojson if isinstance(city, SavedBuild) else _field_text(city.field)
    save_decomposition(
        path, decomposition, attachments={"field.rgeojson": text, "map.json": json.dumps(meta, indent=1)},
        landmarks=landmarks, landmarks_risk_weight=landmarks_risk_weight,
    )  # fmt: skip


def _map_meta(text: str) -> dict[str, Any]:
    try:
        meta = json.loads(text)
    except ValueError as exc:
        raise _Bad(f"corrupted map.json ({exc})") from exc
    if not isinstance(meta, dict) or meta.get("format") != MAP_FORMAT:
        raise _Bad("corrupted map.json (not a skyroute map)")
    out: dict[str, Any] = {}
    try:
        out["extent"] = _nums(meta, "extent", 4)
        for key in ("altitude_m", "band_m", "radius_m"):
            out[key] = _num(meta, key, optional=True)
    except _Bad as exc:
        raise _Bad(f"map.json: {str(exc).replace('header field', 'field')}") from None
    proj = meta.get("projection")
    try:
        out["projection"] = None if proj is None else LocalProjection.from_dict(proj)
    except InvalidInputError as exc:
        raise _Bad(f"map.json: bad projection ({exc})") from None
    if not isinstance(meta.get("source", ""), str):
        raise _Bad(f"map.json: field 'source' must be text, got {meta.get('source')!r}")
    out["source"] = meta.get("source", "")
    summary = meta.get("summary") or {}
    if not isinstance(summary, dict):
        raise _Bad(f"map.json: field 'summary' must be an object, got {summary!r}")
    out["summary"] = summary
    return out


def load_build(path: str | os.PathLike[str], *, mmap: bool = True, verify: bool = True) -> SavedBuild:
    """Open a file written by :func:`save_build` (``skyroute build``), validating it.

    With ``mmap=True`` (default) the leaf arrays are mapped read-only from the file:
    opening costs the integrity check, and worker processes that open the same build
    share its pages instead of each holding a copy, landmark distances included. The risk
    field is parsed lazily (on first use of ``.field``).

    Raises
    ------
    InvalidInputError
        If the file is not a skyroute build, was modified after it was written, or
        is malformed (see :func:`load_decomposition`).
    """
    dec, att, section = _load(path, mmap=mmap, verify=verify)
    if "map.json" not in att or "field.rgeojson" not in att:
        raise InvalidInputError(
            f"{path}: a saved decomposition without its map; build it with `skyroute build`"
        )
    try:
        meta = _map_meta(att["map.json"])
    except _Bad as exc:
        raise InvalidInputError(f"{path}: {exc}") from None
    lm = weight = None
    if section is not None:
        from skyroute.graph.landmarks import Landmarks

        values, levels = section
        leaves, steps = values["leaves"], values["step_m"]
        leaves.setflags(write=False)
        steps.setflags(write=False)
        try:
            lm = Landmarks(leaves=leaves, levels=levels, step_m=steps, fingerprint=values["fingerprint"])
        except InvalidInputError as exc:
            raise InvalidInputError(f"{path}: landmarks: {exc}") from None
        weight = values["risk_weight"]
    return SavedBuild(
        decomposition=dec,
        projection=meta["projection"],
        extent=meta["extent"],
        altitude_m=meta["altitude_m"],
        band_m=meta["band_m"],
        radius_m=meta["radius_m"],
        source=meta["source"],
        summary=meta["summary"],
        field_rgeojson=att["field.rgeojson"],
        path=str(path),
        landmarks=lm,
        landmarks_risk_weight=weight,
    )
