"""Map file format detection from the content (the file name is not used).

- ``"geojson"``: a GeoJSON FeatureCollection (or Feature) of building
  footprints in WGS84, as in the shared city files;
- ``"rgeojson"``: the paper's RGeoJSON, already in local metres, recognised by
  the ``repulsion`` member of its geometries (read by :mod:`skyroute.field.rgeojson`);
- ``"overpass-json"``: an Overpass API JSON response (read by :mod:`skyroute.map.osm`);
- ``"osm-xml"``: OpenStreetMap XML, plain, bzip2 or gzip compressed;
- ``"osm-pbf"``: OpenStreetMap PBF.
"""

from __future__ import annotations

import bz2
import gzip
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from skyroute._errors import InvalidInputError, ResourceLimitError
from skyroute.map.footprint import GEOMETRY_TYPES

__all__ = [
    "EXPECTED",
    "FORMATS",
    "MAX_MAP_BYTES",
    "check_decompressed_size",
    "read_head",
    "sniff",
    "sniff_format",
]

FORMATS = ("geojson", "rgeojson", "overpass-json", "osm-xml", "osm-pbf")
"""Map file formats that :func:`sniff_format` recognises."""

EXPECTED = (
    "expected GeoJSON building footprints in WGS84 or RGeoJSON (.geojson / .json), "
    "Overpass API JSON (.json), OpenStreetMap XML (.osm, .osm.bz2, .osm.gz) or PBF (.osm.pbf)"
)

_HEAD_BYTES = 8192
_CHUNK = 1 << 20

MAX_MAP_BYTES = 512 * 2**20
"""Largest map content [bytes] skyroute reads: the decompressed size of a
``.gz`` / ``.bz2`` map (a 3 MB gzip bomb can hold 3 GB) and the size of any
JSON map (parsed in memory at roughly 10x its size). 512 MiB is about 20 times
the largest shared city file; a larger area should be cut into parts."""


def _too_big(path: Path, what: str, limit: int) -> ResourceLimitError:
    return ResourceLimitError(
        f"{path}: {what} more than {limit / 2**20:.0f} MiB, the most skyroute reads from a map "
        "file (a decompression bomb, or an area too large for one map); cut the area smaller, "
        "e.g. with osmium extract or skyroute fetch --radius",
        limit_bytes=limit,
    )


def check_decompressed_size(path: Path, compression: str | None, *, limit: int | None = None) -> None:
    """Refuse a compressed map whose content exceeds ``limit`` bytes (default :data:`MAX_MAP_BYTES`).

    The file is decompressed in 1 MiB chunks and counted, never held whole.
    """
    limit = MAX_MAP_BYTES if limit is None else limit
    if compression is None:
        return
    opener: Any = {"bz2": bz2.open, "gz": gzip.open}[compression]
    total = 0
    try:
        with opener(path, "rb") as fh:
            while chunk := fh.read(_CHUNK):
                total += len(chunk)
                if total > limit:
                    raise _too_big(path, "decompresses to", limit)
    except ResourceLimitError:
        raise
    except (OSError, EOFError, ValueError) as exc:
        raise InvalidInputError(f"{path}: could not decompress the file ({exc}); {EXPECTED}") from exc


def read_head(path: Path) -> tuple[bytes, str | None]:
    """The first bytes of ``path`` after decompression, and the compression found."""
    with open(path, "rb") as fh:
        raw = fh.read(_HEAD_BYTES)
    try:
        if raw.startswith(b"BZh"):
            with bz2.open(path, "rb") as fh:
                return fh.read(_HEAD_BYTES), "bz2"
        if raw.startswith(b"\x1f\x8b"):
            with gzip.open(path, "rb") as fh:
                return fh.read(_HEAD_BYTES), "gz"
    except (OSError, EOFError, ValueError) as exc:
        raise InvalidInputError(f"{path}: could not decompress the file ({exc}); {EXPECTED}") from exc
    return raw, None


def _is_pbf(head: bytes) -> bool:
    # A PBF file is a sequence of (4-byte big-endian length, BlobHeader, Blob); the first
    # BlobHeader's field 1 (tag 0x0a) is the string "OSMHeader".
    if len(head) < 16:
        return False
    size = int.from_bytes(head[:4], "big")
    return 0 < size < 64 * 1024 and head[4] == 0x0A and b"OSMHeader" in head[4 : 4 + 16]


def _load_json(path: Path, compression: str | None) -> Any:
    opener: Any = {"bz2": bz2.open, "gz": gzip.open}.get(compression or "", open)
    limit = MAX_MAP_BYTES
    if compression is None and path.stat().st_size > limit:
        raise _too_big(path, "holds", limit)
    try:
        with opener(path, "rb") as fh:
            raw = fh.read(limit + 1)
    except (OSError, EOFError, ValueError) as exc:
        raise InvalidInputError(f"{path}: could not read the file ({exc}); {EXPECTED}") from exc
    if len(raw) > limit:
        raise _too_big(path, "decompresses to", limit)
    try:
        return json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InvalidInputError(f"{path}: not valid JSON ({exc}); {EXPECTED}") from exc
    except RecursionError as exc:
        raise InvalidInputError(f"{path}: JSON nested too deeply to be a map; {EXPECTED}") from exc
    except ValueError as exc:  # e.g. an integer literal with more than 4300 digits
        raise InvalidInputError(f"{path}: not usable JSON ({exc}); {EXPECTED}") from exc


def _has_repulsion(data: Any) -> bool:
    """True when some geometry object of a GeoJSON document carries ``repulsion``."""
    stack = [data]
    while stack:
        obj = stack.pop()
        if isinstance(obj, Mapping):
            kind = obj.get("type")
            if kind in (*GEOMETRY_TYPES, "Rectangle", "Ellipse") and "repulsion" in obj:
                return True
            if kind == "FeatureCollection" and isinstance(obj.get("features"), list):
                stack.extend(obj["features"])
            elif kind == "Feature":
                stack.append(obj.get("geometry"))
            elif kind == "GeometryCollection" and isinstance(obj.get("geometries"), list):
                stack.extend(obj["geometries"])
    return False


def _json_format(data: Any) -> str | None:
    if not isinstance(data, Mapping):
        return None
    if isinstance(data.get("elements"), list):
        return "overpass-json"
    if data.get("type") in ("FeatureCollection", "Feature", *GEOMETRY_TYPES):
        return "rgeojson" if _has_repulsion(data) else "geojson"
    return None


def sniff(path: str | os.PathLike[str]) -> tuple[str, str | None, Any]:
    """(format, compression, parsed JSON or None) of a map file."""
    p = Path(path)
    if not p.exists():
        raise InvalidInputError(f"map file not found: {str(p)!r}")
    if not p.is_file():
        raise InvalidInputError(f"map path is not a file: {str(p)!r}")
    head, compression = read_head(p)
    if not head.strip():
        raise InvalidInputError(f"{p}: the file is empty; {EXPECTED}")
    if compression is None and _is_pbf(head):
        return "osm-pbf", None, None
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    if text.startswith(b"<"):
        if b"<osm" in text and b"<osmChange" not in text:
            check_decompressed_size(p, compression)
            return "osm-xml", compression, None
        raise InvalidInputError(f"{p}: an XML file, but not OpenStreetMap XML (no <osm> root); {EXPECTED}")
    if text.startswith((b"{", b"[")):
        data = _load_json(p, compression)
        fmt = _json_format(data)
        if fmt is None:
            keys = sorted(map(str, data))[:10] if isinstance(data, Mapping) else type(data).__name__
            raise InvalidInputError(
                f"{p}: JSON, but neither GeoJSON (a 'type' member) nor an Overpass response "
                f"(an 'elements' list); found {keys}; {EXPECTED}"
            )
        return fmt, compression, data
    raise InvalidInputError(f"{p}: unrecognised file format (first bytes {head[:16]!r}); {EXPECTED}")


def sniff_format(path: str | os.PathLike[str]) -> str:
    """The format of a map file, from its content (the name is not used).

    Parameters
    ----------
    path
        A map file (plain, or bzip2 / gzip compressed).

    Returns
    -------
    str
        One of :data:`FORMATS`.

    Raises
    ------
    InvalidInputError
        If the file is missing, empty, or in none of the known formats; the
        message names the file and the formats expected.
    """
    return sniff(path)[0]
