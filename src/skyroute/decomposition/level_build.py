"""Saved level builds: the airspace and decomposition of every flight level, in one file (issue 24).

``skyroute build --levels`` decomposes every level once; ``plan``, ``batch`` and ``serve`` then
open the file instead of the map. A level build is a zip archive (``.skyroute``, told apart from
a one-level build by its ``format``):

- ``header.json``: format and version, the levels [m above ground], the clearance [m], the shared
  root square and decomposition options, the map's projection, extent and clip radius, the zones
  applied per level and when, and an integrity digest (SHA-256 over every member);
- ``level-K/{ix,iy,level,zones,risk_m}.npy`` and ``level-K/field.rgeojson`` for every level
  that is not open (nothing applies at an open level: one free cell, rebuilt on loading);
- ``map.rgeojson``: the map's own field (every building, restrictions, fence), the risk on the
  ground at take-off and landing;
- ``solids.json``: the exact 3D obstacles (WKB hex footprints, bottoms, tops, kinds, labels).

Coordinates are the map's local metres; a file that was changed after it was written is refused.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import hashlib
import io
import json
import math
import os
import tempfile
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from skyroute._errors import InvalidInputError
from skyroute.common.atomic import atomic_write
from skyroute.decomposition.open_sky import one_cell_decomposition
from skyroute.decomposition.quadtree import Decomposition
from skyroute.field.rgeojson import read_rgeojson, write_rgeojson
from skyroute.field.risk_field import RiskField
from skyroute.map.city_map import BuildingTable, CityMap
from skyroute.map.level import FlightLevels
from skyroute.map.level_airspace import LevelAirspace
from skyroute.map.projection import LocalProjection
from skyroute.map.solid import Solids

__all__ = ["LEVEL_BUILD_FORMAT", "LevelBuild", "is_level_build", "load_level_build", "save_level_build"]

LEVEL_BUILD_FORMAT = "skyroute-level-build"
"""``format`` of a level build's header."""

_VERSION = 1
_ARRAYS = {"ix": np.int32, "iy": np.int32, "level": np.int8, "zones": np.int8, "risk_m": np.float64}
_MAX_MEMBER = 2**31  # bytes: refuse larger members (a decompression bomb)


@dataclasses.dataclass(frozen=True, eq=False)
class LevelBuild:
    """An opened level build: give both to :class:`~skyroute.route.level_planner.LevelPlanner`.

    Attributes
    ----------
    airspace
        The :class:`~skyroute.map.level_airspace.LevelAirspace` (its ``city`` holds the map's field,
        projection, extent and clip radius; buildings as solids).
    decompositions
        One per level (an open level's single free cell included).
    min_cell_m
        The decompositions' ``min_cell_m``.
    source
        The file read.
    """

    airspace: LevelAirspace
    decompositions: tuple[Decomposition, ...]
    min_cell_m: float
    source: str = ""

    def summary_text(self) -> str:
        levels = self.airspace.levels.text()
        leaves = sum(len(d) for d in self.decompositions)
        return (
            f"level build {self.source}: levels {levels} m, {leaves} leaves, clearance "
            f"{self.airspace.clearance_m:g} m\n{self.airspace.summary_text()}"
        )


def _npy(arr: Any) -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(arr), allow_pickle=False)
    return buf.getvalue()


def _field_text(field: RiskField) -> str:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "field.rgeojson"
        write_rgeojson(field, path)
        return path.read_text(encoding="utf-8")


def _finite_or_none(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def save_level_build(
    path: str | os.PathLike[str], airspace: LevelAirspace, decompositions: Sequence[Decomposition]
) -> None:
    """Write a level build (module notes) atomically.

    Raises
    ------
    InvalidInputError
        For decompositions that are not one per level of ``airspace``.
    """
    decs = tuple(decompositions)
    if not isinstance(airspace, LevelAirspace) or len(decs) != len(airspace.levels):
        raise InvalidInputError("save_level_build needs a LevelAirspace and one decomposition per level")
    d0 = decs[0]
    members: dict[str, bytes] = {}
    for k, (d, f) in enumerate(zip(decs, airspace.fields, strict=True)):
        if f is None:
            continue
        for name, dtype in _ARRAYS.items():
            members[f"level-{k}/{name}.npy"] = _npy(np.asarray(d.stored_array(name), dtype=dtype))
        members[f"level-{k}/field.rgeojson"] = _field_text(f).encode("utf-8")
    city = airspace.city
    members["map.rgeojson"] = _field_text(city.field).encode("utf-8")
    s = airspace.solids
    members["solids.json"] = json.dumps(
        {
            "wkb": [shapely.to_wkb(g, hex=True) for g in s.geoms],
            "bottom_m": [_finite_or_none(v) for v in s.bottom_m],
            "top_m": [_finite_or_none(v) for v in s.top_m],
            "kinds": list(s.kinds),
            "labels": list(s.labels),
        }
    ).encode("utf-8")
    header: dict[str, Any] = {
        "format": LEVEL_BUILD_FORMAT, "version": _VERSION,
        "levels_m": list(airspace.levels.altitudes_m), "clearance_m": airspace.clearance_m,
        "open": [f is None for f in airspace.fields],
        "zones_applied": [list(z) for z in airspace.zones_applied],
        "at": None if airspace.at is None else airspace.at.isoformat(),
        "geometry": {
            "origin": list(d0.origin), "root_size": d0.root_size, "depth": d0.depth,
            "extent": list(d0.extent),
            "zone_bounds": list(d0.zone_bounds), "bound": d0.bound, "min_cell_m": d0.min_cell_m,
            "split_risk": d0.split_risk,
        },
        "map": {
            "projection": None if city.projection is None else city.projection.to_dict(),
            "center": None if city.center is None else list(city.center), "extent": list(city.extent),
            "radius_m": city.radius_m, "source": str(city.source), "name": city.name,
            "attribution": city.attribution,
        },
    }  # fmt: skip
    digest = hashlib.sha256()
    for name in sorted(members):
        digest.update(name.encode("utf-8") + b"\0" + hashlib.sha256(members[name]).digest())
    header["integrity"] = {"algorithm": "sha256", "digest": digest.hexdigest()}
    with atomic_write(path, "wb") as fh, zipfile.ZipFile(fh, "w") as zf:
        zf.writestr(
            zipfile.ZipInfo("header.json", date_time=(1980, 1, 1, 0, 0, 0)), json.dumps(header, indent=1)
        )
        for name in sorted(members):
            zi = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            zi.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(zi, members[name])


def is_level_build(path: str | os.PathLike[str]) -> bool:
    """True when ``path`` is a zip whose header says it is a level build."""
    try:
        with zipfile.ZipFile(path) as zf:
            if "header.json" not in zf.namelist():
                return False
            head = json.loads(zf.read("header.json")[:1_000_000])
    except (OSError, zipfile.BadZipFile, ValueError):
        return False
    return isinstance(head, dict) and head.get("format") == LEVEL_BUILD_FORMAT


def _read(zf: zipfile.ZipFile, name: str, where: str) -> bytes:
    try:
        info = zf.getinfo(name)
    except KeyError:
        raise InvalidInputError(f"{where}: the level build has no member {name!r}") from None
    if info.file_size > _MAX_MEMBER:
        raise InvalidInputError(f"{where}: member {name!r} is {info.file_size} bytes, more than allowed")
    return zf.read(name)


def load_level_build(path: str | os.PathLike[str]) -> LevelBuild:
    """Open a level build written by :func:`save_level_build`.

    Raises
    ------
    InvalidInputError
        If the file is missing, not a level build, of another version, changed after it was
        written (its digest differs) or malformed (the message names the file and the problem).
    """
    where = os.fspath(path)
    try:
        zf = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as exc:
        raise InvalidInputError(f"{where}: not a readable level build ({exc})") from None
    with zf:
        try:
            head = json.loads(_read(zf, "header.json", where))
        except ValueError as exc:
            raise InvalidInputError(f"{where}: header.json is not JSON ({exc})") from None
        if not isinstance(head, dict) or head.get("format") != LEVEL_BUILD_FORMAT:
            raise InvalidInputError(f"{where}: not a level build")
        if head.get("version") != _VERSION:
            raise InvalidInputError(
                f"{where}: level build version {head.get('version')!r}, expected {_VERSION}"
            )
        names = sorted(n for n in zf.namelist() if n != "header.json")
        members = {n: _read(zf, n, where) for n in names}
    digest = hashlib.sha256()
    for name in names:
        digest.update(name.encode("utf-8") + b"\0" + hashlib.sha256(members[name]).digest())
    if digest.hexdigest() != (head.get("integrity") or {}).get("digest"):
        raise InvalidInputError(f"{where}: the level build was changed after it was written (digest differs)")
    try:
        return _assemble(head, members, where)
    except (KeyError, TypeError, ValueError) as exc:
        raise InvalidInputError(f"{where}: malformed level build ({type(exc).__name__}: {exc})") from None


def _assemble(head: dict[str, Any], members: dict[str, bytes], where: str) -> LevelBuild:
    levels = FlightLevels(tuple(head["levels_m"]))
    g = head["geometry"]
    extent = tuple(float(v) for v in g["extent"])
    m = head["map"]
    projection = None if m["projection"] is None else LocalProjection.from_dict(m["projection"])
    base = read_rgeojson(json.loads(members["map.rgeojson"]))
    sj = json.loads(members["solids.json"])
    geoms = np.array([shapely.from_wkb(h) for h in sj["wkb"]] + [None], dtype=object)[:-1]
    lo = np.array([-np.inf if v is None else v for v in sj["bottom_m"]], dtype=float)
    hi = np.array([np.inf if v is None else v for v in sj["top_m"]], dtype=float)
    solids = Solids(geoms, lo, hi, tuple(sj["kinds"]), tuple(sj["labels"]))
    b = np.flatnonzero(np.array([k == "building" for k in solids.kinds], dtype=bool))
    nb = len(b)
    labels = [solids.labels[i] for i in b]
    table = BuildingTable(
        geoms[b],
        hi[b],
        np.maximum(lo[b], 0.0),
        np.ones(nb, bool),
        labels,
        [None] * nb,
        ["tagged"] * nb,
        np.zeros(nb, bool),
    )
    city = CityMap(
        field=base,
        buildings=table,
        center=None if m["center"] is None else tuple(m["center"]),  # type: ignore[arg-type]
        projection=projection,
        extent=extent,
        altitude_m=levels.lowest_m,  # type: ignore[arg-type]
        band_m=levels.highest_m - levels.lowest_m,
        radius_m=m["radius_m"],
        source=Path(m["source"]),
        format="geojson",
        name=m.get("name"),
        attribution=m.get("attribution"),
        clearance_m=float(head["clearance_m"]),
    )
    fields: list[RiskField | None] = []
    decs: list[Decomposition | None] = []
    for k, is_open in enumerate(head["open"]):
        if is_open:
            fields.append(None)
            decs.append(None)
            continue
        arrs = {n: np.load(io.BytesIO(members[f"level-{k}/{n}.npy"]), allow_pickle=False) for n in _ARRAYS}
        fields.append(read_rgeojson(json.loads(members[f"level-{k}/field.rgeojson"])))
        decs.append(
            Decomposition(
                origin=(float(g["origin"][0]), float(g["origin"][1])),
                root_size=float(g["root_size"]),
                depth=int(g["depth"]),
                ix=arrs["ix"],
                iy=arrs["iy"],
                level=arrs["level"],
                zones=arrs["zones"],
                extent=extent,
                zone_bounds=tuple(float(v) for v in g["zone_bounds"]),
                bound=str(g["bound"]),  # type: ignore[arg-type]
                min_cell_m=float(g["min_cell_m"]),
                risk_m=arrs["risk_m"],
                split_risk=g["split_risk"],
            )
        )
    like = next((d for d in decs if d is not None), None)
    full = tuple(
        d
        if d is not None
        else one_cell_decomposition(
            like,
            extent,
            min_cell_m=float(g["min_cell_m"]),  # type: ignore[arg-type]
            zone_bounds=g["zone_bounds"],
            bound=str(g["bound"]),
        )
        for d in decs
    )
    c = float(head["clearance_m"])
    is_b = np.array([k == "building" for k in solids.kinds], dtype=bool)
    masks = tuple((solids.band_mask(z, clearance_m=c) & is_b)[b] for z in levels)
    at = None if head["at"] is None else dt.datetime.fromisoformat(head["at"])
    air = LevelAirspace(
        city=city,
        levels=levels,
        fields=tuple(fields),
        blocking=masks,
        zones_applied=tuple(tuple(z) for z in head["zones_applied"]),
        solids=solids,
        clearance_m=c,
        at=at,
    )
    return LevelBuild(air, full, float(g["min_cell_m"]), where)
