"""What a valid ``header.json`` of a decomposition file holds: the format's constants and checks.

Private to :mod:`skyroute.decomposition.decomposition_file`, which reads the header, hands it to
:func:`_check_header` and turns a :class:`_Bad` into an InvalidInputError naming the file.
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from skyroute._errors import InvalidInputError
from skyroute.decomposition.morton import MAX_DEPTH
from skyroute.decomposition.quadtree import _validate_split_risk as validate_split_risk
from skyroute.decomposition.quadtree import _validate_zones as validate_zone_bounds

__all__ = [
    "ARRAYS",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "LANDMARKS_MEMBER",
    "MAX_LANDMARKS",
    "READ_VERSIONS",
]

FORMAT_NAME = "skyroute-decomposition"
FORMAT_VERSION = 3
READ_VERSIONS = (2, 3)
"""Format versions this skyroute opens (version 2: the same file without the landmarks section)."""
ARRAYS: dict[str, np.dtype[Any]] = {
    "ix": np.dtype("<i4"),
    "iy": np.dtype("<i4"),
    "level": np.dtype("i1"),
    "zones": np.dtype("i1"),
    "risk_m": np.dtype("<f8"),
}
"""Leaf arrays of a saved decomposition and their on-disk dtypes (one value per leaf)."""
_HEX64 = re.compile(r"^[0-9a-f]{64}$")
LANDMARKS_MEMBER = "landmarks/levels.npy"
"""Member of the (leaves, K) uint16 landmark distances (format version 3)."""
_LEVELS_DTYPE = np.dtype("<u2")
MAX_LANDMARKS = 64
"""Most landmarks a file holds."""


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
        raise _Bad(
            f"header field 'landmarks' must be null or an object with keys {list(_LANDMARK_KEYS)}, "
            f"got {keys!r}"
        )
    k = lm["count"]
    if not (_is_int(k) and 1 <= k <= MAX_LANDMARKS):
        raise _Bad(f"header field 'landmarks.count' must be an integer from 1 to {MAX_LANDMARKS}, got {k!r}")
    if lm["cost"] != "objective":
        raise _Bad(f"header field 'landmarks.cost' must be 'objective', got {lm['cost']!r}")
    w = lm["risk_weight"]
    if not (_is_num(w) and w >= 0):
        raise _Bad(f"header field 'landmarks.risk_weight' must be a finite number >= 0, got {w!r}")
    leaves = lm["leaves"]
    if not (
        isinstance(leaves, list)
        and len(leaves) == k
        and all(_is_int(v) and 0 <= v < n for v in leaves)
        and len(set(leaves)) == k
    ):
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
        raise _Bad(
            f"header field 'landmarks.levels' must be {want!r} for {n} leaves and {k} landmarks, "
            f"got {lm['levels']!r}"
        )
    return {
        "count": k,
        "risk_weight": float(w),
        "leaves": np.array(leaves, dtype=np.int64),
        "step_m": np.array(steps, dtype=np.float64),
        "fingerprint": fp,
    }
