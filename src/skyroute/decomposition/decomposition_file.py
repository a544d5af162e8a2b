"""The decomposition file format: a decomposition (and text attachments) in one zip, memory-mappable.

A saved build (``skyroute build``, :mod:`skyroute.build`: the map's metadata, its risk field and its
ALT landmarks around a decomposition) is one of these files, so later ``skyroute plan`` calls skip
loading and decomposing. The format (documented in ``docs/formats.md``) is a zip archive:

- ``header.json``: format name and version, the root square, extent, zone bounds,
  bound, kind, cell sizes, leaf count, the name, dtype and shape of every array, the
  attachment names and an integrity digest (SHA-256) of everything else;
- ``ix.npy``, ``iy.npy``, ``level.npy``, ``zones.npy``, ``risk_m.npy``: the leaf
  arrays as ``.npy`` members, *stored* (uncompressed) and 64-byte aligned, so
  :func:`load_decomposition` maps them read-only from the file (``mmap=True``):
  opening a build costs the digest check, not a copy, and processes that open
  the same file share its pages;
- ``landmarks/levels.npy`` (optional, version 3): the (leaves, K) uint16 ALT landmark
  distances, stored and mapped the same way; the landmark leaves, steps, cost fingerprint and
  the risk weight they serve are in the header's ``landmarks`` object. This module stores and
  checks them as a :class:`LandmarkSection` (plain arrays); :mod:`skyroute.build` turns them into
  :class:`~skyroute.graph.landmarks.Landmarks` and checks they fit the decomposition's cost;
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
>>> from skyroute.decomposition.decomposition_file import load_decomposition, save_decomposition
>>> dec = decompose(synthetic_city(n_buildings=5, size_m=200), min_cell_m=4.0)
>>> path = pathlib.Path(tempfile.mkdtemp()) / "city.skyroute"
>>> save_decomposition(path, dec)
>>> same, _ = load_decomposition(path, mmap=True)    # arrays mapped read-only from the file
>>> bool((same.zones == dec.zones).all())
True
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import struct
import zipfile
import zlib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.lib import format as npy_format
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.atomic import atomic_write
from skyroute.decomposition._file_header import (
    _HEX64,
    _LEVELS_DTYPE,
    ARRAYS,
    FORMAT_NAME,
    FORMAT_VERSION,
    LANDMARKS_MEMBER,
    MAX_LANDMARKS,
    READ_VERSIONS,
    _Bad,
    _check_header,
    _is_num,
)
from skyroute.decomposition._kernels import check_leaves
from skyroute.decomposition.quadtree import Decomposition

__all__ = [
    "ARRAYS",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "LANDMARKS_MEMBER",
    "MAX_LANDMARKS",
    "READ_VERSIONS",
    "DecompositionFile",
    "LandmarkSection",
    "load_decomposition",
    "open_decomposition",
    "save_decomposition",
]

_MAX_HEADER_BYTES = 1 << 20  # header.json [bytes]
_MAX_TEXT_BYTES = 1 << 30  # one attachment [bytes]
_MAX_NPY_HEADER = 1 << 16  # .npy preamble of an array member [bytes]
_ALIGN = 64  # array data alignment inside the file [bytes]
_PAD_ID = 0x5350  # zip extra-field id of the alignment padding block ("PS")
_ZIP_ERRORS = (zipfile.BadZipFile, OSError, EOFError, zlib.error, NotImplementedError, RuntimeError)
_HASH_BLOCK = 1 << 25  # the landmark member is hashed in blocks of this many bytes, in parallel


@dataclass(frozen=True, eq=False)
class LandmarkSection:
    """The landmarks section of a file (format version 3): ALT landmark distances as plain arrays.

    What the file stores, checked only as a format (shapes, dtypes, ranges); the meaning (a
    planner's :class:`~skyroute.graph.landmarks.Landmarks` under the objective cost at
    ``risk_weight``) is :mod:`skyroute.build`'s concern.

    Attributes
    ----------
    levels : (L, K) uint16
        Floored distances from each landmark to every leaf.
    leaves : (K,) int64
        Leaf index of each landmark.
    step_m : (K,) float64
        Distance per level of each landmark [m of objective cost].
    fingerprint : str
        Cost fingerprint of the decomposition and cost they were computed on (64 hex digits).
    risk_weight : float
        The risk weight ``w`` of the objective ``J = integral of (1 + w r) ds`` they serve.
    """

    levels: NDArray[np.uint16]
    leaves: NDArray[np.int64]
    step_m: NDArray[np.float64]
    fingerprint: str
    risk_weight: float

    def __post_init__(self) -> None:
        shape = np.shape(self.levels)
        k = shape[1] if len(shape) == 2 else -1
        if getattr(self.levels, "dtype", None) != np.uint16 or not 1 <= k <= MAX_LANDMARKS:
            raise InvalidInputError(
                f"levels must be a (leaves, K) uint16 array with 1 <= K <= {MAX_LANDMARKS}, got "
                f"{getattr(self.levels, 'dtype', type(self.levels).__name__)} {shape}"
            )
        if np.shape(self.leaves) != (k,) or np.shape(self.step_m) != (k,):
            raise InvalidInputError(
                f"leaves and step_m must hold one value per landmark ({k}), got shapes "
                f"{np.shape(self.leaves)} and {np.shape(self.step_m)}"
            )
        if not (isinstance(self.fingerprint, str) and _HEX64.match(self.fingerprint)):
            raise InvalidInputError(f"fingerprint must be 64 hex digits, got {self.fingerprint!r}")
        if not (_is_num(self.risk_weight) and self.risk_weight >= 0):
            raise InvalidInputError(f"risk_weight must be a finite number >= 0, got {self.risk_weight!r}")

    @property
    def count(self) -> int:
        """Number of landmarks ``K``."""
        return int(np.shape(self.levels)[1])

    @property
    def n_leaves(self) -> int:
        """Number of leaves ``L`` the distances cover."""
        return int(np.shape(self.levels)[0])


@dataclass(frozen=True, eq=False)
class DecompositionFile:
    """What :func:`open_decomposition` read: the decomposition, its attachments and its landmarks.

    Attributes
    ----------
    decomposition
        The decomposition (local metres; arrays mapped read-only from the file with ``mmap=True``).
    attachments
        Text members by name.
    landmarks
        The landmarks section, or None (none stored, or a version 2 file).
    """

    decomposition: Decomposition
    attachments: dict[str, str]
    landmarks: LandmarkSection | None = None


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


def _landmarks_header(
    dec: Decomposition, landmarks: LandmarkSection | None
) -> tuple[dict[str, Any] | None, NDArray[Any] | None]:
    """The header's ``landmarks`` object and the levels to store, after checking they cover ``dec``."""
    if landmarks is None:
        return None, None
    if not isinstance(landmarks, LandmarkSection):
        raise InvalidInputError(
            f"landmarks must be a LandmarkSection or None, got {type(landmarks).__name__} (save a "
            "planner's Landmarks with skyroute.build.save_build)"
        )
    n, k = len(dec), landmarks.count
    if landmarks.n_leaves != n:
        raise InvalidInputError(
            f"landmarks must cover the decomposition's {n} leaves, got {landmarks.n_leaves} leaves"
        )
    section = {
        "count": k,
        "cost": "objective",
        "risk_weight": landmarks.risk_weight,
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
    landmarks: LandmarkSection | None = None,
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
        ALT landmark distances of ``dec`` (one row per leaf), stored as a mapped member (2 bytes
        per leaf and landmark); :func:`open_decomposition` gives them back. This module checks
        only that they cover ``dec``: :func:`skyroute.build.save_build` takes a planner's
        :class:`~skyroute.graph.landmarks.Landmarks` and checks they were computed for ``dec``
        at their risk weight (their cost fingerprint).

    Raises
    ------
    InvalidInputError
        For an attachment that is not plain name -> text, or landmarks that do not cover ``dec``.
    """
    att = dict(attachments or {})
    for k, v in att.items():
        if not (isinstance(k, str) and k and "/" not in k and isinstance(v, str)):
            raise InvalidInputError(f"attachments must map plain names to text, got {k!r}")
    section, levels = _landmarks_header(dec, landmarks)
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

    A landmarks section, if any, is checked like every member (:func:`open_decomposition`
    returns it, :func:`skyroute.build.load_build` as a planner's landmarks).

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
    f = open_decomposition(path, mmap=mmap, verify=verify)
    return f.decomposition, f.attachments


def open_decomposition(
    path: str | os.PathLike[str], *, mmap: bool = True, verify: bool = True
) -> DecompositionFile:
    """:func:`load_decomposition`, with the file's landmarks section (or None).

    Parameters and errors are those of :func:`load_decomposition`; the landmark leaves and
    steps are read-only arrays, the levels are mapped like the leaf arrays.
    """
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
            arrays["ix"],
            arrays["iy"],
            arrays["level"],
            arrays["zones"],
            arrays["risk_m"],
            h["depth"],
            np.asarray(h["zone_bounds"], dtype=np.float64),
        )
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
    section = None
    if lm is not None and levels is not None:
        lm["leaves"].setflags(write=False)
        lm["step_m"].setflags(write=False)
        section = LandmarkSection(
            levels=levels,
            leaves=lm["leaves"],
            step_m=lm["step_m"],
            fingerprint=lm["fingerprint"],
            risk_weight=lm["risk_weight"],
        )
    return DecompositionFile(decomposition=dec, attachments=attachments, landmarks=section)
