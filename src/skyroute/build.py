"""Saved builds: a map's geographic reference and risk field, its decomposition and ALT landmarks.

``skyroute build`` writes one so later ``skyroute plan`` calls (and the service and batch
workers) skip loading and decomposing. A saved build is a decomposition file
(:mod:`skyroute.decomposition.decomposition_file`, documented in ``docs/formats.md``) with two
attachments, ``map.json`` (projection centre, altitude, band, clip radius, extent, source,
summary) and ``field.rgeojson`` (the risk field, RGeoJSON, local metres), and optionally the
landmarks section: the planner's :class:`~skyroute.graph.landmarks.Landmarks` for the objective
cost at one risk weight.

This module sits above the graph stage (landmarks are distances on the leaf graph under a
cost); the decomposition's own file format stays in :mod:`skyroute.decomposition`.

Examples
--------
>>> import tempfile, pathlib, types
>>> from skyroute import decompose, synthetic_city
>>> from skyroute.build import load_build, save_build
>>> field = synthetic_city(n_buildings=5, size_m=200, seed=0)
>>> dec = decompose(field, min_cell_m=4.0)
>>> city = types.SimpleNamespace(field=field, extent=field.extent)  # a CityMap, without geo reference
>>> path = pathlib.Path(tempfile.mkdtemp()) / "city.skyroute"
>>> save_build(path, city, dec)
>>> b = load_build(path)        # leaf arrays mapped read-only from the file
>>> len(b.decomposition) == len(dec), b.projection is None, b.landmarks_for(6.0) is None
(True, True, True)
"""

from __future__ import annotations

import dataclasses
import functools
import json
import logging
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.validate import is_finite_number
from skyroute.decomposition.decomposition_file import (
    MAX_LANDMARKS,
    LandmarkSection,
    open_decomposition,
    save_decomposition,
)
from skyroute.decomposition.quadtree import Decomposition
from skyroute.field.rgeojson import read_rgeojson, write_rgeojson
from skyroute.field.risk_field import RiskField
from skyroute.graph.cost import check_risk_weight, objective_scale
from skyroute.graph.landmarks import Landmarks, cost_fingerprint
from skyroute.map.projection import LocalProjection

__all__ = ["MAP_FORMAT", "SavedBuild", "landmark_section", "load_build", "save_build"]

log = logging.getLogger(__name__)

MAP_FORMAT = "skyroute-map"
"""``format`` of a saved build's ``map.json`` attachment."""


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
                where,
                self.landmarks_risk_weight,
                float(risk_weight),
            )
            return None
        log.info(
            "%s: planning with its %d landmarks (risk weight %g)",
            where,
            self.landmarks.count,
            self.landmarks_risk_weight,
        )
        return self.landmarks

    @functools.cached_property
    def field(self) -> RiskField:
        """The map's risk field (local metres), parsed on first use."""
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


def landmark_section(
    dec: Decomposition, landmarks: Landmarks | None, risk_weight: float | None
) -> LandmarkSection | None:
    """The file's landmarks section for a planner's ``landmarks``, after checking they fit ``dec``.

    Parameters
    ----------
    dec
        The decomposition they are saved with.
    landmarks
        ALT landmark distances of ``dec`` under the objective cost at ``risk_weight``
        (:func:`~skyroute.graph.landmarks.landmarks`, or a planner's ``.landmarks``), or None.
    risk_weight
        The risk weight ``w`` of the objective ``J = integral of (1 + w r) ds`` they were computed
        for (required with ``landmarks``, None without).

    Raises
    ------
    InvalidInputError
        For landmarks that are not those of ``dec`` at that risk weight (their cost fingerprint
        is checked), more than the format holds, or a risk weight without landmarks.
    """
    if landmarks is None:
        if risk_weight is not None:
            raise InvalidInputError(
                f"landmarks_risk_weight={risk_weight!r} is the risk weight of landmarks=, which is None"
            )
        return None
    if not isinstance(landmarks, Landmarks):
        raise InvalidInputError(f"landmarks must be a Landmarks or None, got {type(landmarks).__name__}")
    if risk_weight is None:
        raise InvalidInputError(
            "landmarks_risk_weight is required with landmarks= (the risk weight they were computed for)"
        )
    w = check_risk_weight(risk_weight)
    n = len(dec)
    if landmarks.n_leaves != n or not 1 <= landmarks.count <= MAX_LANDMARKS:
        raise InvalidInputError(
            f"landmarks must cover the decomposition's {n} leaves with 1 to {MAX_LANDMARKS} landmarks, "
            f"got {landmarks.count} landmarks over {landmarks.n_leaves} leaves"
        )
    if landmarks.fingerprint != cost_fingerprint(dec, objective_scale(dec, risk_weight=w)):
        raise InvalidInputError(
            f"landmarks were not computed on this decomposition with the objective cost at risk weight "
            f"{w:g} (their cost fingerprint differs); compute them for it (Planner(dec, risk_weight="
            f"{w:g}, landmarks=K).landmarks)"
        )
    return LandmarkSection(
        levels=np.ascontiguousarray(landmarks.levels, dtype=np.dtype("<u2")),
        leaves=landmarks.leaves,
        step_m=landmarks.step_m,
        fingerprint=landmarks.fingerprint,
        risk_weight=w,
    )


def _field_text(field: RiskField) -> str:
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
    ``landmarks_risk_weight``) are stored with it (see :func:`landmark_section`); a saved
    build given as ``city`` keeps its own landmarks only if they are passed again.

    Raises
    ------
    InvalidInputError
        For landmarks that are not those of ``decomposition`` at that risk weight (their cost
        fingerprint is checked), or a risk weight without landmarks.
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
    section = landmark_section(decomposition, landmarks, landmarks_risk_weight)
    save_decomposition(
        path,
        decomposition,
        attachments={"field.rgeojson": text, "map.json": json.dumps(meta, indent=1)},
        landmarks=section,
    )


def _map_number(meta: dict[str, Any], key: str) -> float | None:
    v = meta.get(key)
    if v is None:
        return None
    if not is_finite_number(v):
        raise _MapError(f"map.json: field {key!r} must be a finite number, got {v!r}")
    return float(v)


def _map_extent(meta: dict[str, Any]) -> tuple[float, float, float, float]:
    v = meta.get("extent")
    if not (isinstance(v, list) and len(v) == 4 and all(is_finite_number(x) for x in v)):
        raise _MapError(f"map.json: field 'extent' must be a list of 4 finite numbers, got {v!r}")
    x0, y0, x1, y1 = (float(x) for x in v)
    return x0, y0, x1, y1


class _MapError(Exception):
    """A problem with a build's ``map.json``; turned into InvalidInputError naming the file."""


def _map_meta(text: str) -> dict[str, Any]:
    try:
        meta = json.loads(text)
    except ValueError as exc:
        raise _MapError(f"corrupted map.json ({exc})") from exc
    if not isinstance(meta, dict) or meta.get("format") != MAP_FORMAT:
        raise _MapError("corrupted map.json (not a skyroute map)")
    out: dict[str, Any] = {"extent": _map_extent(meta)}
    for key in ("altitude_m", "band_m", "radius_m"):
        out[key] = _map_number(meta, key)
    proj = meta.get("projection")
    try:
        out["projection"] = None if proj is None else LocalProjection.from_dict(proj)
    except InvalidInputError as exc:
        raise _MapError(f"map.json: bad projection ({exc})") from None
    if not isinstance(meta.get("source", ""), str):
        raise _MapError(f"map.json: field 'source' must be text, got {meta.get('source')!r}")
    out["source"] = meta.get("source", "")
    summary = meta.get("summary") or {}
    if not isinstance(summary, dict):
        raise _MapError(f"map.json: field 'summary' must be an object, got {summary!r}")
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
    opened = open_decomposition(path, mmap=mmap, verify=verify)
    dec, att, section = opened.decomposition, opened.attachments, opened.landmarks
    if "map.json" not in att or "field.rgeojson" not in att:
        raise InvalidInputError(
            f"{path}: a saved decomposition without its map; build it with `skyroute build`"
        )
    try:
        meta = _map_meta(att["map.json"])
    except _MapError as exc:
        raise InvalidInputError(f"{path}: {exc}") from None
    lm = weight = None
    if section is not None:
        try:
            lm = Landmarks(
                leaves=section.leaves,
                levels=section.levels,
                step_m=section.step_m,
                fingerprint=section.fingerprint,
            )
        except InvalidInputError as exc:
            raise InvalidInputError(f"{path}: landmarks: {exc}") from None
        weight = section.risk_weight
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
