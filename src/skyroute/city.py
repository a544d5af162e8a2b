"""City maps: building footprints at a flight altitude, as a risk field.

The first stage of the pipeline (``map -> field -> ...``). :func:`load_city`
reads a building file (GeoJSON, OpenStreetMap XML / PBF, Overpass JSON or
RGeoJSON; detected from the content), projects it to local metres around the
map's centre (:class:`~skyroute.projection.LocalProjection`), keeps the exact
footprints (holes included; invalid ones repaired), clips them to a circle,
works out each building's height from its tags, and turns the buildings that
reach the flight band into the polygon units of a
:class:`~skyroute.field.risk_field.RiskField` (paper Section IV: "buildings at
or above the operating altitude are obstacles").
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError, MapDataError
from skyroute.field.risk_field import RiskField
from skyroute.field.unit import Unit, validate_repulsion
from skyroute.io import buildings as _buildings
from skyroute.io.height import building_height
from skyroute.io.osm import _polygonal
from skyroute.projection import LocalProjection

__all__ = [
    "DEFAULT_MAP_ALTITUDE_M",
    "DEFAULT_MAP_RADIUS_M",
    "TABLE_HEIGHT_SOURCES",
    "UNKNOWN_HEIGHT_MODES",
    "BuildingTable",
    "CityMap",
    "default_map_path",
    "load_city",
]

log = logging.getLogger(__name__)

UNKNOWN_HEIGHT_MODES = ("default", "obstacle", "ignore")
"""What :func:`load_city` does with a building of unknown height."""

TABLE_HEIGHT_SOURCES = ("tagged", "levels", "default", "obstacle", "rgeojson")
"""Values of :attr:`BuildingTable.height_source`."""

DEFAULT_MAP_NAME = "helsinki_center.geojson"
DEFAULT_MAP_ALTITUDE_M = 20.0
"""Flight altitude [m] recommended for the embedded Helsinki map. Most central
Helsinki blocks have 6-7 levels (21-24.5 m with 3.5 m levels), so at 20 m they
block while low and untagged (12 m default) buildings do not: within
:data:`DEFAULT_MAP_RADIUS_M`, 44 of 292 buildings block (22 at 25 m, 13 at
30 m, 3 at 40 m)."""
DEFAULT_MAP_RADIUS_M = 500.0
"""Clip radius [m] recommended for the embedded Helsinki map: the largest round
number whose circle fits in the extract (about 1.0 km x 1.7 km; the whole
extract holds 572 buildings, 88 blocking at 20 m)."""

_RGEOJSON_ID_KEYS = ("osm_id", "skyroute:id", "id")
_CIRCLE_QUAD_SEGS = 64  # the clip circle is a 256-gon inscribed in the true circle


def default_map_path() -> Path:
    """Path of the embedded map: central Helsinki buildings from OpenStreetMap.

    The file is a GeoJSON FeatureCollection in WGS84 (see
    ``skyroute/data/NOTICE.md`` for provenance; © OpenStreetMap contributors,
    ODbL 1.0). Load it with, for example,
    ``load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M,
    radius_m=DEFAULT_MAP_RADIUS_M)``.

    Examples
    --------
    >>> default_map_path().name
    'helsinki_center.geojson'
    """
    return Path(__file__).resolve().parent / "data" / DEFAULT_MAP_NAME


def _readonly(values: Any, dtype: Any) -> NDArray[Any]:
    arr = np.array(values, dtype=dtype)
    if dtype is object and arr.ndim != 1:  # np.array may unpack sequences
        arr = np.empty(len(values), dtype=object)
        arr[:] = list(values)
    arr.setflags(write=False)
    return arr


@dataclasses.dataclass(frozen=True, eq=False)
class BuildingTable:
    """The buildings of a city map, as a struct of read-only arrays.

    Attributes
    ----------
    footprints
        (B,) shapely Polygon / MultiPolygon footprints in the map's local
        metric coordinates [m] (exact, holes kept; clipped to the map's circle).
    heights
        (B,) top above ground [m]; ``inf`` for unknown heights treated as
        obstacles; ``nan`` for RGeoJSON maps (no heights).
    bottoms
        (B,) bottom above ground [m] (0 for buildings on the ground).
    blocking
        (B,) True where the building reaches the flight band (and so is a unit
        of the map's field).
    ids
        (B,) source ids (``"way/123"``, ``"relation/45"``, feature ids) or None.
    names
        (B,) ``name`` tags or None.
    height_source
        (B,) one of :data:`TABLE_HEIGHT_SOURCES` per building.
    clipped
        (B,) True where the footprint was cut by the clip circle.
    """

    footprints: NDArray[np.object_]
    heights: NDArray[np.float64]
    bottoms: NDArray[np.float64]
    blocking: NDArray[np.bool_]
    ids: NDArray[np.object_]
    names: NDArray[np.object_]
    height_source: NDArray[np.str_]
    clipped: NDArray[np.bool_]

    def __post_init__(self) -> None:
        n = len(self.footprints)
        arrays = {
            "footprints": (self.footprints, object),
            "heights": (self.heights, np.float64),
            "bottoms": (self.bottoms, np.float64),
            "blocking": (self.blocking, np.bool_),
            "ids": (self.ids, object),
            "names": (self.names, object),
            "height_source": (self.height_source, np.str_),
            "clipped": (self.clipped, np.bool_),
        }
        for name, (values, dtype) in arrays.items():
            arr = _readonly(values, dtype)
            if arr.shape != (n,):
                raise InvalidInputError(f"BuildingTable.{name} must have shape ({n},), got {arr.shape}")
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return len(self.footprints)

    def __repr__(self) -> str:
        return f"BuildingTable({len(self)} buildings, {int(self.blocking.sum())} blocking)"


@dataclasses.dataclass(frozen=True, eq=False)
class CityMap:
    """A city at a flight altitude: its buildings and the risk field of the blocking ones.

    Build it with :func:`load_city`. Immutable.

    Attributes
    ----------
    field
        :class:`~skyroute.field.risk_field.RiskField` in local metres: one
        Polygon / MultiPolygon unit per blocking building (properties
        ``osm_id``, ``name``, ``height``, ``bottom``, ``height_source``), then
        one unit per restriction (property ``restriction: True``). Its
        ``extent`` is :attr:`extent`.
    buildings
        :class:`BuildingTable` of every building in the area, blocking or not.
    center
        (lon, lat) [degrees] of the local frame's origin; None for RGeoJSON.
    projection
        The :class:`~skyroute.projection.LocalProjection`; None for RGeoJSON maps,
        which are already metric and have no geographic reference.
    extent
        (xmin, ymin, xmax, ymax) [m]: the clip circle's bounding box, or the
        bounds of the buildings when not clipped.
    altitude_m, band_m
        The flight band is [altitude_m, altitude_m + band_m] [m]; ``band_m``
        None means 0.
    radius_m
        Clip radius [m] around :attr:`center`, or None (whole file).
    source
        The file read.
    format
        Its format (see :data:`skyroute.io.buildings.FORMATS`).
    name, attribution
        From the file's top-level members, when present.
    """

    field: RiskField
    buildings: BuildingTable
    center: tuple[float, float] | None
    projection: LocalProjection | None
    extent: tuple[float, float, float, float]
    altitude_m: float
    band_m: float | None
    radius_m: float | None
    source: Path
    format: str
    name: str | None = None
    attribution: str | None = None
    stats: Mapping[str, Any] = dataclasses.field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "stats", MappingProxyType(dict(self.stats)))

    # -- coordinates ----------------------------------------------------------
    def _require_projection(self) -> LocalProjection:
        if self.projection is None:
            raise InvalidInputError(
                f"{self.source} is an RGeoJSON map in local metres with no geographic "
                "reference; lon/lat cannot be converted"
            )
        return self.projection

    def to_local(self, lonlat: ArrayLike) -> NDArray[np.float64]:
        """WGS84 (lon, lat) [degrees], (N, 2) or (2,), to the map's local (x, y) [m].

        Raises
        ------
        InvalidInputError
            For RGeoJSON maps (no geographic reference) or malformed input.
        """
        return self._require_projection().to_local(lonlat)

    def to_lonlat(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Local (x, y) [m], (N, 2) or (2,), to WGS84 (lon, lat) [degrees].

        Raises
        ------
        InvalidInputError
            For RGeoJSON maps (no geographic reference) or malformed input.
        """
        return self._require_projection().to_lonlat(xy)

    # -- reporting ------------------------------------------------------------
    @property
    def band_top_m(self) -> float:
        """Top of the flight band [m]."""
        return self.altitude_m + (self.band_m or 0.0)

    def summary(self) -> dict[str, Any]:
        """Counts and facts about the map, as a JSON-serialisable dict.

        Keys: ``name``, ``source``, ``format``, ``center_lonlat``, ``radius_m``,
        ``altitude_m``, ``band_m``, ``extent_m``, ``buildings_in_file``,
        ``buildings`` (in the area), ``blocking``, ``heights`` (how many were
        ``tagged``, derived from ``levels``, ``default``-ed, treated as
        ``obstacle`` or ``ignored``), ``default_height_m``, ``tallest_m``,
        ``tallest_id``, ``repaired``, ``clipped``, ``skipped``, ``simplified``,
        ``restrictions`` and ``units``.
        """
        b = self.buildings
        sources = {k: int((b.height_source == k).sum()) for k in TABLE_HEIGHT_SOURCES[:4]}
        sources["ignored"] = int(self.stats.get("ignored", 0))
        if self.format == "rgeojson":
            sources["rgeojson"] = int((b.height_source == "rgeojson").sum())
        return {
            "name": self.name,
            "source": str(self.source),
            "format": self.format,
            "center_lonlat": None if self.center is None else list(self.center),
            "radius_m": self.radius_m,
            "altitude_m": self.altitude_m,
            "band_m": self.band_m,
            "extent_m": list(self.extent),
            "buildings_in_file": int(self.stats.get("buildings_in_file", len(b))),
            "buildings": len(b),
            "blocking": int(b.blocking.sum()),
            "heights": sources,
            "default_height_m": self.stats.get("default_height_m"),
            "tallest_m": self.stats.get("tallest_m"),
            "tallest_id": self.stats.get("tallest_id"),
            "repaired": int(self.stats.get("repaired", 0)),
            "clipped": int(b.clipped.sum()),
            "skipped": int(self.stats.get("skipped", 0)),
            "simplified": int(self.stats.get("simplified", 0)),
            "restrictions": int(self.stats.get("restrictions", 0)),
            "units": len(self.field),
        }

    def summary_text(self) -> str:
        """A few human-readable lines describing the map (see :meth:`summary`)."""
        s = self.summary()
        where = (
            f"within {s['radius_m']:g} m of" if s["radius_m"] is not None else "around"
        ) + (f" (lon {s['center_lonlat'][0]:.6f}, lat {s['center_lonlat'][1]:.6f})"
             if s["center_lonlat"] else " the local origin")  # fmt: skip
        lines = [
            f"{s['name'] or Path(s['source']).name} [{s['format']}] {s['source']}",
            f"{s['buildings']} buildings {where} (of {s['buildings_in_file']} in the file)",
        ]
        h = s["heights"]
        if s["format"] == "rgeojson":
            lines.append("heights: none (RGeoJSON units are obstacles as given)")
        else:
            unknown = []
            if h["default"]:
                unknown.append(f"{h['default']} defaulted to {s['default_height_m']:g} m")
            if h["obstacle"]:
                unknown.append(f"{h['obstacle']} unknown treated as obstacles")
            if h["ignored"]:
                unknown.append(f"{h['ignored']} unknown ignored")
            lines.append(
                f"heights: {h['tagged']} tagged, {h['levels']} from levels"
                + "".join(f", {u}" for u in unknown)
            )
        band = f"{s['altitude_m']:g} m" if not s["band_m"] else (
            f"{s['altitude_m']:g}-{s['altitude_m'] + s['band_m']:g} m")  # fmt: skip
        tallest = f"; tallest {s['tallest_m']:g} m ({s['tallest_id']})" if s["tallest_m"] is not None else ""
        lines.append(f"flight band {band}: {s['blocking']} buildings block{tallest}")
        x0, y0, x1, y1 = s["extent_m"]
        lines.append(
            f"field: {s['units']} units ({s['restrictions']} restrictions); "
            f"extent {x1 - x0:.0f} m x {y1 - y0:.0f} m"
        )
        extras = [f"{s[k]} {k}" for k in ("repaired", "clipped", "simplified", "skipped") if s[k]]
        if extras:
            lines.append("footprints: " + ", ".join(extras))
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (
            f"CityMap({self.name or self.source.name!r}, {len(self.buildings)} buildings, "
            f"{int(self.buildings.blocking.sum())} blocking at {self.altitude_m:g} m, "
            f"{len(self.field)} units)"
        )


# -- validation -------------------------------------------------------------------
def _is_real(value: Any) -> bool:
    return (
        not isinstance(value, bool)
        and isinstance(value, int | float | np.integer | np.floating)
        and math.isfinite(value)
    )


def _check_center(center: Any, problems: list[str]) -> tuple[float, float] | None:
    if center is None:
        return None
    try:
        lon, lat = center
    except (TypeError, ValueError):
        problems.append(f"center must be a (lon, lat) pair, got {center!r}")
        return None
    if not (_is_real(lon) and _is_real(lat)):
        problems.append(f"center must be a (lon, lat) pair of numbers, got {center!r}")
        return None
    bad = []
    if not -180.0 <= lon <= 180.0:
        bad.append(f"lon {lon!r} is not in [-180, 180]")
    if not -90.0 <= lat <= 90.0:
        bad.append(f"lat {lat!r} is not in [-90, 90]")
    if bad:
        hint = ""
        if -90.0 <= lon <= 90.0 and -180.0 <= lat <= 180.0:
            hint = f"; did you swap lat and lon? center is (lon, lat), e.g. ({lat!r}, {lon!r})"
        problems.append(f"center {center!r}: " + " and ".join(bad) + hint)
        return None
    return (float(lon), float(lat))


def _validate(
    altitude_m: Any,
    band_m: Any,
    center: Any,
    radius_m: Any,
    level_height_m: Any,
    default_height_m: Any,
    unknown_height: Any,
    simplify_m: Any,
) -> tuple[float, float | None, tuple[float, float] | None, float | None, float | None]:
    problems: list[str] = []

    def positive(name: str, value: Any, *, optional: bool = False, zero: bool = False) -> None:
        if value is None and optional:
            return
        ok = _is_real(value) and (value >= 0 if zero else value > 0)
        if not ok:
            problems.append(f"{name} must be a finite number {'>= 0' if zero else '> 0'}, got {value!r}")

    positive("altitude_m", altitude_m)
    positive("band_m", band_m, optional=True, zero=True)
    positive("radius_m", radius_m, optional=True)
    positive("level_height_m", level_height_m)
    positive("default_height_m", default_height_m)
    positive("simplify_m", simplify_m, optional=True)
    if unknown_height not in UNKNOWN_HEIGHT_MODES:
        problems.append(f"unknown_height must be one of {UNKNOWN_HEIGHT_MODES}, got {unknown_height!r}")
    lonlat = _check_center(center, problems)
    if problems:
        raise InvalidInputError("invalid load_city arguments", problems=problems)
    return (
        float(altitude_m),
        None if band_m is None else float(band_m),
        lonlat,
        None if radius_m is None else float(radius_m),
        None if simplify_m is None else float(simplify_m),
    )


# -- geometry steps ---------------------------------------------------------------
def _repair(geoms: NDArray[np.object_], source: str) -> tuple[NDArray[np.object_], int]:
    """Make every footprint valid (polygonal parts of make_valid); None where nothing is left."""
    out = geoms.copy()
    invalid = ~shapely.is_valid(out)
    n = int(invalid.sum())
    if n:
        fixed = shapely.make_valid(out[invalid])
        out[invalid] = [_polygonal(g) for g in fixed]
        log.info("%s: repaired %d invalid footprints with make_valid", source, n)
    empty = np.array([g is None or g.is_empty or g.area <= 0.0 for g in out], dtype=bool)
    out[empty] = None
    if empty.any():
        log.info("%s: dropped %d footprints without area", source, int(empty.sum()))
    return out, n


def _clip(geoms: NDArray[np.object_], radius_m: float) -> tuple[NDArray[np.object_], NDArray[np.bool_]]:
    """Footprints clipped to the circle of ``radius_m`` [m] around the origin (None outside)."""
    circle = shapely.Point(0.0, 0.0).buffer(radius_m, quad_segs=_CIRCLE_QUAD_SEGS)
    shapely.prepare(circle)
    hit = shapely.intersects(circle, geoms)
    inside = shapely.covers(circle, geoms)
    partial = hit & ~inside
    out = geoms.copy()
    out[~hit] = None
    if partial.any():
        cut = shapely.intersection(geoms[partial], circle)
        out[partial] = [_polygonal(g) if not g.is_empty else None for g in cut]
    return out, partial


def simplify_outward(geoms: Any, tolerance_m: float) -> Any:
    """Simplified footprints that always contain the originals.

    Douglas-Peucker (topology preserving) with ``tolerance_m`` [m]. Where the
    result cuts into the original, it is grown outward (mitred joins) by the
    largest distance of an original vertex outside it; if that still misses a
    sliver, by ``tolerance_m`` (the original lies within ``tolerance_m`` of
    the simplified outline); and if even that fails, the original is unioned
    in. A result with no fewer vertices than the original is replaced by the
    original, so the output never has more vertices than the input.

    Parameters
    ----------
    geoms
        A (Multi)Polygon or an array of them, in metres.
    tolerance_m
        Simplification tolerance [m] (> 0).

    Returns
    -------
    shapely.Geometry or numpy.ndarray
        Same shape as ``geoms``; each result covers its original and lies within
        about ``2 * tolerance_m`` of it (it grows a footprint by at most that).

    Examples
    --------
    >>> import shapely
    >>> ring = shapely.Point(0, 0).buffer(20.0, quad_segs=32)     # 129 vertices
    >>> simple = simplify_outward(ring, 1.0)
    >>> simple.covers(ring), bool(shapely.get_num_coordinates(simple) < 40)
    (True, True)
    """
    arr = np.asarray(geoms, dtype=object)
    flat = arr.reshape(-1)
    out = shapely.simplify(flat, tolerance_m, preserve_topology=True)
    bad = np.flatnonzero(~shapely.covers(out, flat))
    if len(bad):
        orig, simp = flat[bad], out[bad]
        coords, which = shapely.get_coordinates(orig, return_index=True)
        dist = shapely.distance(shapely.points(coords), simp[which])
        need = np.zeros(len(bad))
        np.maximum.at(need, which, dist)
        grown = shapely.buffer(simp, need * (1 + 1e-9) + 1e-9, join_style="mitre", mitre_limit=2.0)
        miss = ~shapely.covers(grown, orig)
        if miss.any():
            grown[miss] = shapely.buffer(simp[miss], tolerance_m, join_style="mitre", mitre_limit=2.0)
            miss = ~shapely.covers(grown, orig)
            if miss.any():
                grown[miss] = shapely.union(grown[miss], orig[miss])
        out[bad] = grown
    worse = shapely.get_num_coordinates(out) >= shapely.get_num_coordinates(flat)
    out[worse] = flat[worse]
    return out.reshape(arr.shape) if arr.ndim else out[0]


# -- restrictions -----------------------------------------------------------------
def _restriction_units(
    restrictions: str | os.PathLike[str] | Mapping[str, Any],
    projection: LocalProjection,
    repulsion: NDArray[np.float64],
) -> list[Unit]:
    """No-fly units from a GeoJSON (path or mapping) in WGS84 lon/lat."""
    import json

    if isinstance(restrictions, Mapping):
        data: Any = restrictions
        name = "restrictions"
    else:
        path = Path(restrictions)
        name = f"restrictions file {str(path)!r}"
        if not path.is_file():
            raise InvalidInputError(f"{name} not found")
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InvalidInputError(f"{name}: not valid GeoJSON ({exc})") from exc
    features = _buildings._feature_list(data, name)
    problems: list[str] = []
    parts: list[tuple[shapely.Geometry, NDArray[np.float64], dict[str, Any]]] = []
    for i, feat in enumerate(features):
        if not isinstance(feat, Mapping):
            problems.append(f"feature {i}: not a GeoJSON Feature")
            continue
        props = feat.get("properties") or {}
        geometry = feat.get("geometry")
        if not isinstance(props, Mapping) or not isinstance(geometry, Mapping):
            problems.append(f"feature {i}: needs a geometry and object properties")
            continue
        kind = geometry.get("type")
        if kind == "GeometryCollection" or kind not in _buildings._GEOMETRY_TYPES:
            problems.append(f"feature {i}: unsupported geometry type {kind!r}")
            continue
        try:
            geom = _buildings.geojson_geometry(geometry)
        except (ValueError, TypeError, shapely.errors.GEOSException) as exc:
            problems.append(f"feature {i}: bad {kind} coordinates ({exc})")
            continue
        if geom.is_empty:
            problems.append(f"feature {i}: empty geometry")
            continue
        b = geom.bounds
        if not (-180 <= b[0] <= b[2] <= 180 and -90 <= b[1] <= b[3] <= 90):
            problems.append(f"feature {i}: coordinates {b!r} are not (lon, lat) degrees")
            continue
        a = repulsion
        if props.get("repulsion") is not None:
            try:
                a = validate_repulsion(props["repulsion"], what=f"feature {i} repulsion")
            except InvalidInputError as exc:
                problems.append(str(exc))
                continue
        local = projection.project_geometries(geom)
        if not local.is_valid:
            local = _polygonal(shapely.make_valid(local)) if kind.endswith("Polygon") else local
            if local is None or local.is_empty:
                problems.append(f"feature {i}: the polygon has no area")
                continue
        kept = {k: v for k, v in props.items() if k != "repulsion"}
        kept["restriction"] = True
        parts.append((local, a, kept))
    if problems:
        raise InvalidInputError(f"{name}: {len(problems)} bad feature(s)", problems=problems)
    return [Unit(g, a, properties=p) for g, a, p in parts]


# -- loading ----------------------------------------------------------------------
def load_city(
    path: str | os.PathLike[str],
    *,
    altitude_m: float,
    band_m: float | None = None,
    center: tuple[float, float] | None = None,
    radius_m: float | None = None,
    level_height_m: float = 3.5,
    default_height_m: float = 12.0,
    unknown_height: str = "default",
    repulsion: ArrayLike = 20.0,
    restrictions: str | os.PathLike[str] | Mapping[str, Any] | None = None,
    simplify_m: float | None = None,
) -> CityMap:
    """Load a city's buildings as the obstacles of a flight altitude.

    Parameters
    ----------
    path
        A building file: GeoJSON footprints in WGS84 (lon, lat), OpenStreetMap
        XML (``.osm``, ``.osm.bz2``, ``.osm.gz``) or PBF, an Overpass API JSON
        response, or RGeoJSON (already in local metres). The format is
        detected from the content.
    altitude_m
        Flight altitude above ground [m] (> 0).
    band_m
        Thickness of the flight band [m] (>= 0; None means 0). A building
        blocks when its bottom is below ``altitude_m + band_m`` and its top is
        at or above ``altitude_m``.
    center
        (lon, lat) [degrees, WGS84] of the local frame's origin and of the clip
        circle. Default: the file's declared ``center_lonlat`` (shared city
        files, the embedded map), else the centre of the data's bounds.
    radius_m
        Keep only what lies within ``radius_m`` [m] of ``center`` (footprints
        cut by the circle are clipped). None keeps the whole file.
    level_height_m
        Height of one level [m] for ``building:levels`` and friends.
    default_height_m
        Height [m] given to buildings of unknown height when
        ``unknown_height="default"``.
    unknown_height
        ``"default"`` (use ``default_height_m``), ``"obstacle"`` (always
        blocks) or ``"ignore"`` (drop the building).
    repulsion
        Repulsion matrix ``A`` [m^2] of every building unit (a scalar ``a``
        means ``a I``; 2x2 symmetric positive definite).
    restrictions
        Optional no-fly areas: a GeoJSON file or mapping in WGS84 (lon, lat),
        each feature an extra unit with property ``restriction: True`` and its
        own ``repulsion`` property (number or 2x2) or the default.
    simplify_m
        Optional simplification tolerance [m]; simplified footprints always
        contain the originals (see :func:`simplify_outward`).

    Returns
    -------
    CityMap
        The map; its ``field`` holds the blocking footprints (then the
        restrictions) and carries the map's extent.

    Raises
    ------
    InvalidInputError
        For a bad argument (all problems listed at once; a center whose swap
        would fall on the map says so), a missing, unknown or malformed file
        (named, with the feature index), or a bad restriction file.
    MapDataError
        If there are no buildings in the area, or none reaches the flight band
        and there are no restrictions (the tallest height found is named).

    Notes
    -----
    Heights: :func:`skyroute.io.height.building_height` (``height``, else
    ``height_tag``, else levels x ``level_height_m`` plus the roof). RGeoJSON
    maps are used as they are: every unit is an obstacle, and ``center``,
    ``radius_m``, ``restrictions`` and ``simplify_m`` are rejected (they need a
    geographic reference).

    Examples
    --------
    >>> city = load_city(default_map_path(), altitude_m=20.0)
    >>> city.summary()["buildings"], city.summary()["blocking"]
    (572, 88)
    >>> load_city(default_map_path(), altitude_m=2000.0)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    skyroute._errors.MapDataError: no building reaches altitude 2000 m in the area: ...
    """
    t0 = time.perf_counter()
    altitude, band, lonlat, radius, simplify = _validate(
        altitude_m, band_m, center, radius_m, level_height_m, default_height_m,
        unknown_height, simplify_m,
    )  # fmt: skip
    a = validate_repulsion(repulsion)
    source = Path(path)
    fmt, compression, data = _buildings._sniff(source)
    if fmt == "rgeojson":
        given = {
            "center": center, "radius_m": radius_m, "restrictions": restrictions,
            "simplify_m": simplify_m,
        }  # fmt: skip
        bad = [k for k, v in given.items() if v is not None]
        if bad:
            raise InvalidInputError(
                f"{source} is RGeoJSON (local metres, no geographic reference); "
                f"{', '.join(bad)} cannot be applied to it"
            )
        return _rgeojson_city(source, altitude, band)
    records = _buildings._read_sniffed(source, fmt, compression, data)
    stats: dict[str, Any] = {
        "buildings_in_file": len(records),
        "skipped": records.skipped,
        "default_height_m": float(default_height_m),
    }
    if len(records) == 0:
        raise MapDataError(f"no building data in the area: {source} holds no building footprints")
    bounds = shapely.total_bounds(records.geometries)
    lonlat = _choose_center(lonlat, bounds, records.metadata, source)
    projection = LocalProjection.from_center(*lonlat)
    geoms = projection.project_geometries(records.geometries)
    geoms, stats["repaired"] = _repair(geoms, str(source))
    clipped = np.zeros(len(geoms), dtype=bool)
    if radius is not None:
        present = np.array([g is not None for g in geoms], dtype=bool)
        cut, part = _clip(geoms[present], radius)
        geoms[present] = cut
        clipped[present] = part
    keep = np.array([g is not None for g in geoms], dtype=bool)
    if not keep.any():
        where = (f"within {radius:g} m of center ({lonlat[0]!r}, {lonlat[1]!r})"
                 if radius is not None else "with a usable footprint")  # fmt: skip
        raise MapDataError(
            f"no building data in the area: none of the {len(records)} buildings in {source} "
            f"lie {where}; the data covers lon {bounds[0]:.5f} to {bounds[2]:.5f}, "
            f"lat {bounds[1]:.5f} to {bounds[3]:.5f}"
        )
    idx = np.flatnonzero(keep)
    heights = [building_height(records.tags[int(i)], level_height_m=level_height_m) for i in idx]
    tops = np.array([np.nan if h.top_m is None else h.top_m for h in heights])
    bottoms = np.array([h.bottom_m for h in heights])
    src = np.array([h.source for h in heights], dtype="<U8")
    unknown = src == "unknown"
    if unknown_height == "default":
        tops[unknown] = default_height_m
        src[unknown] = "default"
    elif unknown_height == "obstacle":
        tops[unknown] = math.inf
        src[unknown] = "obstacle"
    stats["ignored"] = int(unknown.sum()) if unknown_height == "ignore" else 0
    bad_bottom = bottoms >= tops
    bottoms[bad_bottom] = 0.0
    sel = ~unknown if unknown_height == "ignore" else np.ones(len(idx), dtype=bool)
    idx, tops, bottoms, src = idx[sel], tops[sel], bottoms[sel], src[sel]
    if len(idx) == 0:
        raise MapDataError(
            f"no building data in the area: all {stats['ignored']} buildings in the area of "
            f"{source} have unknown heights, and unknown_height='ignore' dropped them"
        )
    footprints = geoms[idx]
    if simplify is not None:
        simplified = simplify_outward(footprints, simplify)
        stats["simplified"] = int(
            (shapely.get_num_coordinates(simplified) < shapely.get_num_coordinates(footprints)).sum()
        )
        footprints = simplified
    blocking = (bottoms < altitude + (band or 0.0)) & (tops >= altitude)
    ids = np.empty(len(idx), dtype=object)
    ids[:] = [records.ids[i] for i in idx]
    names = np.empty(len(idx), dtype=object)
    names[:] = [records.tags[i].get("name") for i in idx]
    finite = np.isfinite(tops)
    if finite.any():
        j = int(np.argmax(np.where(finite, tops, -np.inf)))
        stats["tallest_m"], stats["tallest_id"] = float(tops[j]), ids[j]
    table = BuildingTable(footprints, tops, bottoms, blocking, ids, names, src, clipped[idx])
    units = [
        Unit(
            footprints[k],
            a,
            properties={
                "osm_id": ids[k],
                "name": names[k],
                "height": float(tops[k]) if finite[k] else None,
                "bottom": float(bottoms[k]),
                "height_source": str(src[k]),
            },
        )
        for k in np.flatnonzero(blocking)
    ]
    extra = [] if restrictions is None else _restriction_units(restrictions, projection, a)
    stats["restrictions"] = len(extra)
    if not units and not extra:
        tallest = (
            f"the tallest of the {len(idx)} buildings is {stats['tallest_m']:g} m "
            f"({stats['tallest_id']})" if "tallest_m" in stats else "no building has a height"
        )  # fmt: skip
        raise MapDataError(
            f"no building reaches altitude {altitude:g} m in the area: {tallest}; the planner "
            "needs at least one obstacle: lower altitude_m, or add restrictions"
        )
    if radius is not None:
        extent = (-radius, -radius, radius, radius)
    else:
        x0, y0, x1, y1 = (float(v) for v in shapely.total_bounds(footprints))
        if x1 - x0 < 1.0 or y1 - y0 < 1.0:
            x0, y0, x1, y1 = x0 - 1.0, y0 - 1.0, x1 + 1.0, y1 + 1.0
        extent = (x0, y0, x1, y1)
    name = records.metadata.get("name")
    attribution = records.metadata.get("attribution")
    if attribution is None and fmt != "geojson":
        attribution = "© OpenStreetMap contributors, ODbL 1.0"
    metadata = {
        "name": name,
        "source": str(source),
        "format": fmt,
        "center_lonlat": list(lonlat),
        "projection": projection.to_dict(),
        "altitude_m": altitude,
        "band_m": band,
        "radius_m": radius,
        "attribution": attribution,
    }
    field = RiskField([*units, *extra], extent=extent, metadata=metadata)
    city = CityMap(
        field=field,
        buildings=table,
        center=lonlat,
        projection=projection,
        extent=extent,
        altitude_m=altitude,
        band_m=band,
        radius_m=radius,
        source=source,
        format=fmt,
        name=None if name is None else str(name),
        attribution=None if attribution is None else str(attribution),
        stats=stats,
    )
    log.info(
        "loaded %s in %.2f s: %d buildings, %d blocking at %g m, %d units",
        source, time.perf_counter() - t0, len(table), len(units), altitude, len(field),
    )  # fmt: skip
    return city


def _choose_center(
    lonlat: tuple[float, float] | None,
    bounds: NDArray[np.float64],
    metadata: Mapping[str, Any],
    source: Path,
) -> tuple[float, float]:
    """The map centre: the given one (checked against the data), else declared, else bounds."""
    x0, y0, x1, y1 = (float(v) for v in bounds)

    def inside(lon: float, lat: float) -> bool:
        return x0 <= lon <= x1 and y0 <= lat <= y1

    if lonlat is not None:
        lon, lat = lonlat
        if not inside(lon, lat) and -180 <= lat <= 180 and -90 <= lon <= 90 and inside(lat, lon):
            raise InvalidInputError(
                f"center ({lon!r}, {lat!r}) is outside the map; did you swap lat and lon? "
                f"center is (lon, lat), and the data covers lon {x0:.5f} to {x1:.5f}, "
                f"lat {y0:.5f} to {y1:.5f}, so try ({lat!r}, {lon!r})"
            )
        return lonlat
    declared = metadata.get("center_lonlat")
    if isinstance(declared, Sequence) and len(declared) == 2 and all(map(_is_real, declared)):
        lon, lat = float(declared[0]), float(declared[1])
        if -180 <= lon <= 180 and -90 <= lat <= 90:
            return (lon, lat)
        log.warning("%s: ignoring invalid center_lonlat %r", source, declared)
    return (0.5 * (x0 + x1), 0.5 * (y0 + y1))


def _rgeojson_city(source: Path, altitude: float, band: float | None) -> CityMap:
    """Wrap an RGeoJSON risk field (already metric) into a CityMap without projection."""
    from skyroute.io.rgeojson import read_rgeojson

    field = read_rgeojson(source)
    units = field.units
    extent = field.extent
    if extent is None:
        x0, y0, x1, y1 = field.bounds
        if x1 - x0 < 1.0 or y1 - y0 < 1.0:
            x0, y0, x1, y1 = x0 - 1.0, y0 - 1.0, x1 + 1.0, y1 + 1.0
        extent = (x0, y0, x1, y1)
        field = field.replace(extent=extent)
    n = len(units)
    ids = np.empty(n, dtype=object)
    ids[:] = [
        next((str(v) for k in _RGEOJSON_ID_KEYS if (v := u.properties.get(k)) is not None), None)
        for u in units
    ]
    names = np.empty(n, dtype=object)
    names[:] = [u.properties.get("name") for u in units]
    footprints = np.empty(n, dtype=object)
    footprints[:] = [u.geometry for u in units]
    table = BuildingTable(
        footprints,
        np.full(n, np.nan),
        np.zeros(n),
        np.ones(n, dtype=bool),
        ids,
        names,
        np.full(n, "rgeojson", dtype="<U8"),
        np.zeros(n, dtype=bool),
    )
    meta = field.metadata
    name = meta.get("name")
    return CityMap(
        field=field,
        buildings=table,
        center=None,
        projection=None,
        extent=tuple(float(v) for v in extent),  # type: ignore[arg-type]
        altitude_m=altitude,
        band_m=band,
        radius_m=None,
        source=source,
        format="rgeojson",
        name=None if name is None else str(name),
        attribution=None if meta.get("attribution") is None else str(meta["attribution"]),
        stats={"buildings_in_file": n},
    )
