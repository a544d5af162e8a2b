"""A saved build: map (risk field + geographic reference) and its decomposition.

``skyroute build`` writes one so later ``skyroute plan`` calls skip loading
and decomposing. The file is the decomposition's documented ``.npz``-style zip
(see :meth:`skyroute.decomposition.Decomposition.save`) with two text
attachments: ``field.rgeojson`` (the risk field, RGeoJSON, local metres) and
``map.json`` (projection centre, altitude, band, clip radius, extent, source,
summary). No pickle.
"""

from __future__ import annotations

import dataclasses
import json
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.decomposition.quadtree import Decomposition, load_with_attachments
from skyroute.field.risk_field import RiskField
from skyroute.map.projection import LocalProjection

__all__ = ["SavedBuild", "load_build", "save_build"]

_MAP_FORMAT = "skyroute-map"


@dataclass(frozen=True, eq=False)
class SavedBuild:
    """A loaded build: ``field``, ``decomposition`` and the map's geographic reference."""

    field: RiskField
    decomposition: Decomposition
    projection: LocalProjection | None
    extent: tuple[float, float, float, float]
    altitude_m: float | None = None
    band_m: float | None = None
    radius_m: float | None = None
    source: str = ""
    summary: dict[str, Any] = dataclasses.field(default_factory=dict)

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
        for k, v in self.summary.items():
            lines.append(f"  {k}: {v}")
        return "\n".join(lines)


def _field_text(field: RiskField) -> str:
    from skyroute.field.rgeojson import write_rgeojson

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "field.rgeojson"
        write_rgeojson(field, path)
        return path.read_text(encoding="utf-8")


def save_build(path: str | Path, city: Any, decomposition: Decomposition) -> None:
    """Save a city map (or a saved build) and its decomposition to ``path`` (atomic)."""
    proj = getattr(city, "projection", None)
    summary = city.summary() if callable(getattr(city, "summary", None)) else getattr(city, "summary", {})
    meta = {
        "format": _MAP_FORMAT,
        "version": 1,
        "projection": proj.to_dict() if proj is not None else None,
        "extent": list(city.extent),
        "altitude_m": getattr(city, "altitude_m", None),
        "band_m": getattr(city, "band_m", None),
        "radius_m": getattr(city, "radius_m", None),
        "source": str(getattr(city, "source", "")),
        "summary": json.loads(json.dumps(summary, default=str)),
    }
    decomposition.save(
        path, attachments={"field.rgeojson": _field_text(city.field), "map.json": json.dumps(meta, indent=1)}
    )


def load_build(path: str | Path) -> SavedBuild:
    """Load a file written by :func:`save_build`, validating it.

    Raises
    ------
    InvalidInputError
        If the file is not a skyroute build or is corrupted.
    """
    from skyroute.field.rgeojson import read_rgeojson

    dec, att = load_with_attachments(path)
    if "map.json" not in att or "field.rgeojson" not in att:
        raise InvalidInputError(
            f"{path}: a saved decomposition without its map; build it with `skyroute build`"
        )
    try:
        meta = json.loads(att["map.json"])
        if meta.get("format") != _MAP_FORMAT:
            raise ValueError("not a skyroute map")
        proj = LocalProjection.from_dict(meta["projection"]) if meta.get("projection") else None
        extent = tuple(float(v) for v in meta["extent"])
    except (ValueError, KeyError, TypeError) as exc:
        raise InvalidInputError(f"{path}: corrupted map.json ({exc})") from exc
    try:
        doc = json.loads(att["field.rgeojson"])
    except ValueError as exc:
        raise InvalidInputError(f"{path}: corrupted field.rgeojson ({exc})") from exc
    field = read_rgeojson(doc).replace(extent=extent)  # type: ignore[arg-type]
    return SavedBuild(
        field=field,
        decomposition=dec,
        projection=proj,
        extent=extent,  # type: ignore[arg-type]
        altitude_m=meta.get("altitude_m"),
        band_m=meta.get("band_m"),
        radius_m=meta.get("radius_m"),
        source=str(meta.get("source", "")),
        summary=dict(meta.get("summary") or {}),
    )
