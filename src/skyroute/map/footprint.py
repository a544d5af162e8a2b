"""Building footprints: records as read from a file, GeoJSON reading and writing.

A building file is read into :class:`BuildingRecords`: footprints as shapely
(Multi)Polygons in WGS84 (lon, lat) [degrees], with their ids and raw tags,
before any projection, repair or clipping (those happen in
:func:`skyroute.map.load.load_city`).

Format detection is in :mod:`skyroute.map.format`.
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.atomic import atomic_write_text

__all__ = [
    "GEOMETRY_TYPES",
    "BuildingRecords",
    "check_lonlat",
    "feature_list",
    "geojson_geometry",
    "geometry_to_geojson",
    "is_building",
    "lonlat_records",
    "polygonal_part",
    "read_geojson_buildings",
    "write_buildings_geojson",
]

log = logging.getLogger(__name__)

_POLYGONAL = ("Polygon", "MultiPolygon")
GEOMETRY_TYPES = (
    "Point",
    "MultiPoint",
    "LineString",
    "MultiLineString",
    "Polygon",
    "MultiPolygon",
    "GeometryCollection",
)


@dataclass(frozen=True, eq=False)
class BuildingRecords:
    """Building footprints as read from a file, in WGS84 (lon, lat) [degrees].

    Attributes
    ----------
    geometries
        (B,) object array of shapely Polygon / MultiPolygon footprints
        [degrees]; not yet repaired (some may be invalid).
    ids
        (B,) source ids (``"way/123"``, ``"relation/45"``, a feature id) or None.
    tags
        (B,) the raw tags / feature properties of each building (read-only).
    format
        One of :data:`FORMATS`.
    metadata
        Top-level members of the file (GeoJSON ``name``, ``center_lonlat``,
        ``attribution``, ...), read-only.
    skipped
        Number of elements skipped: not polygonal, unclosed, or with missing nodes.
    """

    geometries: NDArray[np.object_]
    ids: Sequence[str | None]
    tags: Sequence[Mapping[str, Any]]
    format: str
    metadata: Mapping[str, Any] = field(default_factory=dict)
    skipped: int = 0

    def __post_init__(self) -> None:
        geoms = np.asarray(self.geometries, dtype=object)
        if geoms.ndim != 1 or not (len(geoms) == len(self.ids) == len(self.tags)):
            raise InvalidInputError(
                f"geometries, ids and tags must have one entry per building, got "
                f"{geoms.shape}, {len(self.ids)} and {len(self.tags)}"
            )
        geoms = geoms.copy()
        geoms.setflags(write=False)
        object.__setattr__(self, "geometries", geoms)
        object.__setattr__(self, "ids", tuple(self.ids))
        object.__setattr__(self, "tags", tuple(MappingProxyType(dict(t)) for t in self.tags))
        object.__setattr__(self, "metadata", MappingProxyType(dict(self.metadata)))

    def __len__(self) -> int:
        return len(self.geometries)


def is_building(tags: Mapping[str, Any]) -> bool:
    """True for OSM tags that make a building or a building part (``building=no`` does not)."""
    for key in ("building", "building:part"):
        value = tags.get(key)
        if value is not None and value != "no":
            return True
    return False


def polygonal_part(geom: shapely.Geometry) -> shapely.Geometry | None:
    """The polygonal part of ``geom`` (Polygon or MultiPolygon), or None."""
    if geom.geom_type in ("Polygon", "MultiPolygon"):
        return geom
    parts = [p for p in shapely.get_parts(geom) if p.geom_type in ("Polygon", "MultiPolygon")]
    if not parts:
        return None
    polys = shapely.get_parts(parts)
    return polys[0] if len(polys) == 1 else shapely.MultiPolygon(list(polys))


# -- GeoJSON ----------------------------------------------------------------------
def _ring(coords: Any) -> NDArray[np.float64]:
    arr = np.asarray(coords, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] < 2:
        raise ValueError(f"a ring must be a list of [lon, lat] positions, got shape {arr.shape}")
    return arr[:, :2]


def _polygon(coords: Any) -> shapely.Polygon:
    if not isinstance(coords, Sequence) or isinstance(coords, str) or not coords:
        raise ValueError("a Polygon needs a list of rings")
    return shapely.Polygon(_ring(coords[0]), [_ring(r) for r in coords[1:]])


def geojson_geometry(geometry: Mapping[str, Any]) -> shapely.Geometry:
    """A shapely geometry from a GeoJSON geometry mapping (2D; Z dropped).

    Polygons and multipolygons are built directly from their coordinate arrays
    (faster than :func:`shapely.geometry.shape`); other types go through shapely.

    Raises
    ------
    ValueError
        If the mapping is not a valid GeoJSON geometry.
    """
    kind = geometry.get("type")
    coords = geometry.get("coordinates")
    if kind == "Polygon":
        return _polygon(coords)
    if kind == "MultiPolygon":
        if not isinstance(coords, Sequence) or isinstance(coords, str):
            raise ValueError("a MultiPolygon needs a list of polygons")
        return shapely.MultiPolygon([_polygon(c) for c in coords])
    if kind not in GEOMETRY_TYPES:
        raise ValueError(f"unknown geometry type {kind!r}")
    geom = shapely.from_geojson(json.dumps(geometry))
    return shapely.force_2d(geom)


def feature_list(data: Any, source: str) -> list[Any]:
    if not isinstance(data, Mapping):
        raise InvalidInputError(f"{source}: GeoJSON must be an object, got {type(data).__name__}")
    kind = data.get("type")
    if kind == "FeatureCollection":
        features = data.get("features")
        if not isinstance(features, list):
            raise InvalidInputError(f"{source}: a FeatureCollection needs a 'features' list")
        return features
    if kind == "Feature":
        return [data]
    if kind in GEOMETRY_TYPES:
        return [{"type": "Feature", "geometry": data, "properties": {}}]
    raise InvalidInputError(
        f"{source}: not GeoJSON (type {kind!r}); expected a GeoJSON FeatureCollection, Feature or geometry"
    )


def check_lonlat(geometries: NDArray[np.object_], source: str, indices: Sequence[int]) -> None:
    """Raise if any geometry has coordinates outside lon [-180, 180], lat [-90, 90]."""
    if len(geometries) == 0:
        return
    b = shapely.bounds(geometries)
    bad = ~np.isfinite(b).all(axis=1)
    bad |= (b[:, 0] < -180) | (b[:, 2] > 180) | (b[:, 1] < -90) | (b[:, 3] > 90)
    if bad.any():
        rows = np.flatnonzero(bad)
        problems = [
            f"feature {indices[i]}: bounds {tuple(round(float(v), 3) for v in b[i])} are not "
            "(lon, lat) degrees"
            for i in rows[:20]
        ]
        raise InvalidInputError(
            f"{source}: {len(rows)} feature(s) have coordinates outside WGS84 lon/lat; "
            "building files must be in (lon, lat) order (metric maps must be RGeoJSON, "
            "with a 'repulsion' member on each geometry)",
            problems=problems,
        )


def read_geojson_buildings(data: Mapping[str, Any], *, source: str = "<GeoJSON>") -> BuildingRecords:
    """Building footprints from a GeoJSON document in WGS84 (lon, lat).

    Parameters
    ----------
    data
        A parsed FeatureCollection (or a single Feature / geometry). Polygon and
        MultiPolygon features are buildings; features without geometry or with
        other geometry types are skipped (counted in ``skipped``). A property
        ``building`` equal to ``"no"`` also skips a feature.
    source
        Name of the input, for messages.

    Returns
    -------
    BuildingRecords
        With ``format="geojson"``; ids from the ``osm_id`` property, else the
        feature ``id``, else the ``id`` or ``source_id`` property; metadata from the top-level members
        other than ``type`` and ``features``.

    Raises
    ------
    InvalidInputError
        Listing every malformed feature by index, or if coordinates are not lon/lat.
    """
    features = feature_list(data, source)
    geoms: list[shapely.Geometry] = []
    ids: list[str | None] = []
    tags: list[Mapping[str, Any]] = []
    index: list[int] = []
    problems: list[str] = []
    skipped: dict[str, int] = {}
    for i, feat in enumerate(features):
        if not isinstance(feat, Mapping) or feat.get("type") not in ("Feature", None):
            problems.append(f"feature {i}: not a GeoJSON Feature ({str(feat)[:60]!r})")
            continue
        props = feat.get("properties") or {}
        if not isinstance(props, Mapping):
            problems.append(f"feature {i}: properties must be an object, got {props!r}")
            continue
        geometry = feat.get("geometry")
        kind = geometry.get("type") if isinstance(geometry, Mapping) else None
        if kind not in _POLYGONAL or props.get("building") == "no":
            reason = "building=no" if kind in _POLYGONAL else str(kind or "no geometry")
            skipped[reason] = skipped.get(reason, 0) + 1
            continue
        try:
            geom = geojson_geometry(geometry)  # type: ignore[arg-type]
        except (ValueError, TypeError, shapely.errors.GEOSException) as exc:
            problems.append(f"feature {i}: bad {kind} coordinates ({exc})")
            continue
        fid = next(
            (
                v
                for v in (props.get("osm_id"), feat.get("id"), props.get("id"), props.get("source_id"))
                if v is not None
            ),
            None,
        )
        geoms.append(geom)
        ids.append(None if fid is None else str(fid))
        tags.append(props)
        index.append(i)
    if problems:
        raise InvalidInputError(f"{source}: {len(problems)} malformed feature(s)", problems=problems)
    if skipped:
        log.info("%s: skipped %d non-building features (%s)", source, sum(skipped.values()), skipped)
    members = {k: v for k, v in data.items() if k not in ("type", "features")}
    return lonlat_records(geoms, index, ids, tags, "geojson", members, sum(skipped.values()), source)


def lonlat_records(
    geoms: Sequence[shapely.Geometry],
    index: Sequence[int],
    ids: Sequence[str | None],
    tags: Sequence[Mapping[str, Any]],
    fmt: str,
    members: Mapping[str, Any],
    skipped: int,
    source: str,
) -> BuildingRecords:
    """Records of footprints read in lon/lat, checked to be lon/lat (``index``: input positions)."""
    arr = np.empty(len(geoms), dtype=object)
    arr[:] = list(geoms)
    check_lonlat(arr, source, index)
    return BuildingRecords(arr, tuple(ids), tuple(tags), fmt, dict(members), skipped)


# -- GeoJSON writing --------------------------------------------------------------
def _ring_coords(ring: shapely.LinearRing, decimals: int) -> list[list[float]]:
    return np.round(shapely.get_coordinates(ring), decimals).tolist()  # type: ignore[no-any-return]


def _polygon_coords(poly: shapely.Polygon, decimals: int) -> list[list[list[float]]]:
    return [_ring_coords(poly.exterior, decimals)] + [_ring_coords(r, decimals) for r in poly.interiors]


def geometry_to_geojson(geom: shapely.Geometry, *, decimals: int = 7) -> dict[str, Any]:
    """A GeoJSON mapping of a (Multi)Polygon with rounded coordinates (RFC 7946 orientation)."""
    geom = shapely.orient_polygons(geom)
    if geom.geom_type == "Polygon":
        return {"type": "Polygon", "coordinates": _polygon_coords(geom, decimals)}
    if geom.geom_type == "MultiPolygon":
        return {
            "type": "MultiPolygon",
            "coordinates": [_polygon_coords(p, decimals) for p in geom.geoms],
        }
    return json.loads(shapely.to_geojson(geom))  # type: ignore[no-any-return]


def _clean(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, np.generic):
        return value.item()
    return value


def write_buildings_geojson(
    path: str | os.PathLike[str],
    geometries: Iterable[shapely.Geometry],
    properties: Iterable[Mapping[str, Any]],
    *,
    members: Mapping[str, Any] | None = None,
    decimals: int = 7,
) -> Path:
    """Write building footprints as a GeoJSON FeatureCollection, atomically.

    Parameters
    ----------
    path
        Output file.
    geometries
        Footprints in WGS84 (lon, lat) [degrees].
    properties
        One mapping per footprint (non-finite floats are written as null).
    members
        Top-level members written before ``features`` (``name``,
        ``center_lonlat``, ``attribution``, ...).
    decimals
        Coordinates are rounded to this many decimals (7 is about 1 cm).

    Returns
    -------
    pathlib.Path
        The path written.
    """
    features = [
        {
            "type": "Feature",
            "properties": {k: _clean(v) for k, v in props.items()},
            "geometry": geometry_to_geojson(geom, decimals=decimals),
        }
        for geom, props in zip(geometries, properties, strict=True)
    ]
    doc: dict[str, Any] = {"type": "FeatureCollection"}
    doc.update(members or {})
    doc["features"] = features
    text = json.dumps(doc, ensure_ascii=False, separators=(",", ":"), allow_nan=False)
    out = Path(path)
    atomic_write_text(out, text + "\n")
    return out
