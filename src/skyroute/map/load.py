"""City maps: building footprints at a flight altitude, as a risk field.

The first stage of the pipeline (``map -> field -> ...``). :func:`load_city`
reads a building file (GeoJSON, OpenStreetMap XML / PBF, Overpass JSON or
RGeoJSON; detected from the content), projects it to local metres around the
map's centre (:class:`~skyroute.map.projection.LocalProjection`), keeps the exact
footprints (holes included; invalid ones repaired), clips them to a circle,
works out each building's height from its tags, and turns the buildings that
reach the flight band into the polygon units of a
:class:`~skyroute.field.risk_field.RiskField` (paper Section IV: "buildings at
or above the operating altitude are obstacles").
"""

from __future__ import annotations

import dataclasses
import logging
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike

from skyroute._errors import InvalidInputError, MapDataError
from skyroute.field.risk_field import RiskField
from skyroute.field.unit import Unit, validate_repulsion
from skyroute.map import osm
from skyroute.map._load_stage import (
    _building_units,
    _clip,
    _extent,
    _heights,
    _kept,
    _metadata,
    _open_sky_error,
    _project,
    _refuse_geographic_options,
    _restriction_units,
    _simplify,
    _validate,
)
from skyroute.map.city_map import BuildingTable, CityMap
from skyroute.map.footprint import BuildingRecords, read_geojson_buildings
from skyroute.map.format import sniff
from skyroute.map.height import DEFAULT_UNKNOWN_HEIGHT, building_height, parse_unknown_height
from skyroute.map.repair import grow_by_clearance, repair_footprints

__all__ = [
    "DEFAULT_CLEARANCE_M",
    "SUMMARY_ALTITUDES_M",
    "UNKNOWN_HEIGHT_MODES",
    "buildings_summary_text",
    "load_city",
    "read_buildings",
    "read_sniffed",
    "summarize_buildings",
]

log = logging.getLogger(__name__)

UNKNOWN_HEIGHT_MODES = ("obstacle", "assume:M", "default", "ignore")
"""What :func:`load_city` does with a building of unknown height (see
:func:`~skyroute.map.height.parse_unknown_height`); ``"obstacle"`` is the default."""

DEFAULT_CLEARANCE_M = 1.0
"""Clearance [m] the CLI (``--clearance``), the demo and the high-level helpers
keep from every blocking footprint and restriction by default. The library's
:func:`load_city` defaults to 0 (the paper's field, unchanged)."""

_RGEOJSON_ID_KEYS = ("osm_id", "skyroute:id", "id")


# -- reading ----------------------------------------------------------------------
def read_buildings(path: str | os.PathLike[str]) -> BuildingRecords:
    """Read the building footprints of a geographic map file (any format but RGeoJSON).

    Parameters
    ----------
    path
        A GeoJSON, Overpass JSON, OSM XML (``.osm``, ``.osm.bz2``, ``.osm.gz``)
        or PBF file; the format is detected from the content.

    Returns
    -------
    BuildingRecords
        Footprints in WGS84 (lon, lat) [degrees] with their ids and tags.

    Raises
    ------
    InvalidInputError
        If the file is missing, unreadable, malformed (with the feature index),
        or RGeoJSON (metric; read it with :func:`skyroute.field.rgeojson.read_rgeojson`).
    """
    fmt, compression, data = sniff(path)
    return read_sniffed(Path(path), fmt, compression, data)


def read_sniffed(path: Path, fmt: str, compression: str | None, data: Any) -> BuildingRecords:
    if fmt == "geojson":
        return read_geojson_buildings(data, source=str(path))
    if fmt == "overpass-json":
        return osm.read_overpass_json(data, source=str(path))
    if fmt in ("osm-xml", "osm-pbf"):
        return osm.read_osm(path, compression=compression, fmt=fmt)
    raise InvalidInputError(
        f"{path}: {fmt} holds no geographic building footprints; "
        "RGeoJSON is read with skyroute.field.rgeojson.read_rgeojson"
    )


SUMMARY_ALTITUDES_M = (10.0, 20.0, 30.0, 50.0, 80.0, 120.0)
"""Flight altitudes [m] at which :func:`summarize_buildings` counts the buildings that block."""


def summarize_buildings(path: str | os.PathLike[str], *, level_height_m: float = 3.5) -> dict[str, Any]:
    """What a geographic building file holds, before any flight altitude is chosen.

    Parameters
    ----------
    path
        A GeoJSON, Overpass JSON, OSM XML or PBF building file (as
        :func:`read_buildings`).
    level_height_m
        Height of one level [m], as in :func:`load_city`.

    Returns
    -------
    dict
        ``source``, ``format``, ``name``, ``buildings``, ``skipped``,
        ``heights`` (counts by source: ``tagged``, ``levels``, ``unknown``),
        ``tallest_m`` / ``tallest_id`` (None without a known height),
        ``bounds_lonlat`` (lon_min, lat_min, lon_max, lat_max) [degrees, WGS84]
        and ``blocking`` (altitude [m] -> number of buildings of known height
        that block a flight at that altitude, bottom below it and top at or
        above it, for :data:`SUMMARY_ALTITUDES_M`). Buildings of unknown
        height are not counted there: :func:`load_city` treats them as
        obstacles at every altitude by default.

    Raises
    ------
    InvalidInputError
        As :func:`read_buildings` (RGeoJSON files included: they have no heights).

    Examples
    --------
    >>> from skyroute.map import default_map_path
    >>> s = summarize_buildings(default_map_path())
    >>> s["buildings"], s["heights"]["unknown"], s["blocking"][20.0]
    (572, 306, 88)
    """
    records = read_buildings(path)
    heights = [building_height(t, level_height_m=level_height_m) for t in records.tags]
    tops = np.array([np.nan if h.top_m is None else h.top_m for h in heights], dtype=float)
    bottoms = np.array([h.bottom_m for h in heights], dtype=float)
    counts = {src: sum(h.source == src for h in heights) for src in ("tagged", "levels", "unknown")}
    known = np.isfinite(tops)
    tallest_m, tallest_id = None, None
    if known.any():
        j = int(np.nanargmax(tops))
        tallest_m, tallest_id = float(tops[j]), records.ids[j]
    bounds = tuple(float(v) for v in shapely.total_bounds(records.geometries)) if len(records) else None
    return {
        "source": str(path),
        "format": records.format,
        "name": records.metadata.get("name"),
        "buildings": len(records),
        "skipped": records.skipped,
        "heights": counts,
        "tallest_m": tallest_m,
        "tallest_id": tallest_id,
        "bounds_lonlat": bounds,
        "blocking": {a: int(((tops[known] >= a) & (bottoms[known] < a)).sum()) for a in SUMMARY_ALTITUDES_M},
    }


def buildings_summary_text(summary: Mapping[str, Any]) -> str:
    """Lines describing a :func:`summarize_buildings` result (for ``skyroute info MAP``)."""
    s = summary
    h = s["heights"]
    lines = [
        f"{s['name'] or Path(s['source']).name} [{s['format']}] {s['source']}",
        f"{s['buildings']} buildings" + (f" ({s['skipped']} elements skipped)" if s["skipped"] else ""),
        f"heights: {h['tagged']} tagged, {h['levels']} from levels, {h['unknown']} without a usable height "
        "(obstacles at every altitude unless --unknown-height assume:M)",
    ]
    if s["tallest_m"] is not None:
        lines.append(f"tallest known: {s['tallest_m']:g} m ({s['tallest_id']})")
    if s["bounds_lonlat"] is not None:
        x0, y0, x1, y1 = s["bounds_lonlat"]
        lines.append(f"bounds: lat {y0:.6f} to {y1:.6f}, lon {x0:.6f} to {x1:.6f}")
    if not s["buildings"]:
        lines.append("no building footprints: plan and build refuse this file")
        return "\n".join(lines)
    block = ", ".join(f"{n} at {a:g} m" for a, n in s["blocking"].items())
    lines.append(f"buildings of known height that block a flight: {block}")
    lines.append("give --altitude M for the obstacles and the risk field at that flight altitude")
    return "\n".join(lines)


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
    unknown_height: str = DEFAULT_UNKNOWN_HEIGHT,
    repulsion: ArrayLike = 20.0,
    restrictions: str | os.PathLike[str] | Mapping[str, Any] | None = None,
    simplify_m: float | None = None,
    clearance_m: float = 0.0,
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
        What a building without a usable height becomes (see
        :func:`~skyroute.map.height.parse_unknown_height`): ``"obstacle"``
        (default: it blocks at every altitude, the safe choice),
        ``"assume:M"`` (it is ``M`` m tall), ``"default"``
        (``default_height_m`` tall) or ``"ignore"`` (dropped; unsafe). A
        height is unusable when it is missing, not a number, negative, zero,
        NaN/infinite or above :data:`~skyroute.map.height.MAX_HEIGHT_M` and
        no level count gives one.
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
    clearance_m
        Safety margin [m] (>= 0): every blocking footprint and restriction is
        grown by it (:func:`~skyroute.map.repair.grow_by_clearance`) *before*
        the field is built, so routes planned on the map keep at least this
        distance from the exact geometry; :attr:`CityMap.clearance_m`
        remembers it and :func:`~skyroute.route.verify.verify_route` checks
        it. 0 (default) keeps the paper's field; the CLI defaults to
        :data:`DEFAULT_CLEARANCE_M`.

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
        If there are no buildings in the area.
    OpenSkyError
        (a :class:`MapDataError`) If none reaches the flight band and there
        are no restrictions (the tallest height found is named; the error's
        ``area`` holds the projection and extent for a straight route).

    Notes
    -----
    Heights: :func:`skyroute.map.height.building_height` (``height``, else
    ``height_tag``, else levels x ``level_height_m`` plus the roof). RGeoJSON
    maps are used as they are: every unit is an obstacle, and ``center``,
    ``radius_m``, ``restrictions`` and ``simplify_m`` are rejected (they need a
    geographic reference).

    Examples
    --------
    >>> from skyroute.map import default_map_path
    >>> city = load_city(default_map_path(), altitude_m=20.0)
    >>> s = city.summary()
    >>> s["buildings"], s["unknown_heights"], s["blocking"]   # unknown heights block by default
    (572, 306, 394)
    >>> load_city(default_map_path(), altitude_m=20.0, unknown_height="assume:12").summary()["blocking"]
    88
    >>> load_city(default_map_path(), altitude_m=2000.0, unknown_height="assume:12")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    skyroute._errors.OpenSkyError: no building reaches altitude 2000 m in the area: ...
    """
    t0 = time.perf_counter()
    altitude, band, lonlat, radius, simplify, clearance = _validate(
        altitude_m,
        band_m,
        center,
        radius_m,
        level_height_m,
        default_height_m,
        unknown_height,
        simplify_m,
        clearance_m,
    )
    policy, assumed_m = parse_unknown_height(unknown_height, default_height_m=default_height_m)
    a = validate_repulsion(repulsion)
    source = Path(path)
    fmt, compression, data = sniff(source)
    if fmt == "rgeojson":
        _refuse_geographic_options(
            source, center=center, radius_m=radius_m, restrictions=restrictions, simplify_m=simplify_m
        )
        return _rgeojson_city(source, altitude, band, clearance)
    records = _read(source, fmt, compression, data)
    stats: dict[str, Any] = {
        "buildings_in_file": len(records),
        "skipped": records.skipped,
        "default_height_m": assumed_m,
        "unknown_height": policy if assumed_m is None else f"assume:{assumed_m:g}",
        "clearance_m": clearance,
    }
    lonlat, projection, geoms = _project(records, lonlat, source)
    geoms, stats["repaired"] = repair_footprints(geoms, str(source))
    geoms, clipped = _clip(geoms, radius)
    idx = _kept(geoms, records, source, radius=radius, lonlat=lonlat)
    heights = _heights(
        records, idx, source, level_height_m=level_height_m, policy=policy, assumed_m=assumed_m
    )
    stats["unknown_heights"], stats["ignored"] = heights.unknown, heights.ignored
    footprints = geoms[heights.index]
    if simplify is not None:
        footprints, stats["simplified"] = _simplify(footprints, simplify)
    table, units, tallest = _building_units(
        records,
        heights,
        footprints,
        clipped[heights.index],
        altitude_m=altitude,
        band_m=band,
        clearance_m=clearance,
        repulsion=a,
    )
    if tallest is not None:
        stats["tallest_m"], stats["tallest_id"] = tallest
    extra, exact_restrictions = _restriction_units(restrictions, projection, a, clearance_m=clearance)
    stats["restrictions"] = len(extra)
    extent = _extent(footprints, radius)
    if not units and not extra:
        raise _open_sky_error(source, projection, extent, radius, altitude, len(table), tallest)
    metadata = _metadata(
        records,
        source,
        fmt,
        projection,
        lonlat,
        altitude_m=altitude,
        band_m=band,
        radius_m=radius,
        clearance_m=clearance,
        unknown_height=stats["unknown_height"],
    )
    fence = [] if radius is None else [clip_fence(extent, radius, a)]
    field = RiskField([*units, *extra, *fence], extent=extent, metadata=metadata)
    name, attribution = metadata["name"], metadata["attribution"]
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
        clearance_m=clearance,
        restriction_footprints=exact_restrictions,
    )
    log.info(
        "loaded %s in %.2f s: %d buildings, %d blocking at %g m, %d units",
        source,
        time.perf_counter() - t0,
        len(table),
        len(units),
        altitude,
        len(field),
    )
    return city


# -- reading stage (beside read_sniffed) --------------------------------------
def _read(source: Path, fmt: str, compression: str | None, data: Any) -> BuildingRecords:
    """Read stage: the footprints of a sniffed geographic file, refusing a file with none.

    Raises
    ------
    InvalidInputError
        As :func:`read_sniffed`.
    MapDataError
        If the file holds no building footprints.
    """
    records = read_sniffed(source, fmt, compression, data)
    if len(records) == 0:
        raise MapDataError(f"no building data in the area: {source} holds no building footprints")
    return records


def clip_fence(extent: tuple[float, float, float, float], radius_m: float, repulsion: ArrayLike) -> Unit:
    """The no-fly unit outside a map's clip circle (local metres, centre at the origin).

    A map clipped to ``radius_m`` knows nothing beyond its circle (buildings there were
    dropped), but its extent is the circle's bounding square: the fence (the square, padded,
    minus the circle drawn inside the true one; property ``restriction: True``, name
    ``outside the map``, ``fence: True``) keeps routes inside, which the exact verification
    (``outside_map``) demands. The exact footprints and restrictions are unchanged.
    """
    x0, y0, x1, y1 = extent
    pad = 0.05 * radius_m
    circle = shapely.Point(0.0, 0.0).buffer(radius_m, quad_segs=64)
    ring = shapely.box(x0 - pad, y0 - pad, x1 + pad, y1 + pad).difference(circle)
    a = validate_repulsion(repulsion)
    return Unit(ring, a, properties={"restriction": True, "name": "outside the map", "fence": True})


def _rgeojson_city(source: Path, altitude: float, band: float | None, clearance: float = 0.0) -> CityMap:
    """Wrap an RGeoJSON risk field (already metric) into a CityMap without projection."""
    from skyroute.field.rgeojson import read_rgeojson

    field = read_rgeojson(source)
    units = field.units
    extent = field.extent
    if extent is None:
        x0, y0, x1, y1 = field.bounds
        if x1 - x0 < 1.0 or y1 - y0 < 1.0:
            x0, y0, x1, y1 = x0 - 1.0, y0 - 1.0, x1 + 1.0, y1 + 1.0
        extent = (x0, y0, x1, y1)
        field = field.replace(extent=extent)
    if clearance:
        field = field.replace(
            units=[
                dataclasses.replace(u, geometry=grow_by_clearance(u.geometry, clearance), kind="")
                for u in units
            ]
        )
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
        stats={"buildings_in_file": n, "clearance_m": clearance},
        clearance_m=clearance,
    )
