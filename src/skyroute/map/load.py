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
import math
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError, MapDataError, OpenSkyError
from skyroute.common.validate import is_finite_number
from skyroute.field.risk_field import RiskField
from skyroute.field.unit import Unit, validate_repulsion
from skyroute.map import osm
from skyroute.map.city_map import BuildingTable, CityMap
from skyroute.map.footprint import BuildingRecords, read_geojson_buildings
from skyroute.map.format import sniff
from skyroute.map.height import DEFAULT_UNKNOWN_HEIGHT, building_height, parse_unknown_height
from skyroute.map.projection import LocalProjection
from skyroute.map.repair import clip_to_circle, grow_by_clearance, repair_footprints, simplify_outward
from skyroute.map.restriction import restriction_units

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


# -- validation -------------------------------------------------------------------
def _check_center(center: Any, problems: list[str]) -> tuple[float, float] | None:
    if center is None:
        return None
    try:
        lon, lat = center
    except (TypeError, ValueError):
        problems.append(f"center must be a (lon, lat) pair, got {center!r}")
        return None
    if not (is_finite_number(lon) and is_finite_number(lat)):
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
    clearance_m: Any,
) -> tuple[float, float | None, tuple[float, float] | None, float | None, float | None, float]:
    problems: list[str] = []

    def positive(name: str, value: Any, *, optional: bool = False, zero: bool = False) -> None:
        if value is None and optional:
            return
        ok = is_finite_number(value) and (value >= 0 if zero else value > 0)
        if not ok:
            problems.append(f"{name} must be a finite number {'>= 0' if zero else '> 0'}, got {value!r}")

    positive("altitude_m", altitude_m)
    positive("band_m", band_m, optional=True, zero=True)
    positive("radius_m", radius_m, optional=True)
    positive("level_height_m", level_height_m)
    positive("default_height_m", default_height_m)
    positive("simplify_m", simplify_m, optional=True)
    positive("clearance_m", clearance_m, zero=True)
    try:
        parse_unknown_height(unknown_height)
    except InvalidInputError as exc:
        problems.append(str(exc))
    lonlat = _check_center(center, problems)
    if problems:
        raise InvalidInputError("invalid load_city arguments", problems=problems)
    return (
        float(altitude_m),
        None if band_m is None else float(band_m),
        lonlat,
        None if radius_m is None else float(radius_m),
        None if simplify_m is None else float(simplify_m),
        float(clearance_m),
    )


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
        altitude_m, band_m, center, radius_m, level_height_m, default_height_m,
        unknown_height, simplify_m, clearance_m,
    )  # fmt: skip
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
        records, heights, footprints, clipped[heights.index],
        altitude_m=altitude, band_m=band, clearance_m=clearance, repulsion=a,
    )  # fmt: skip
    if tallest is not None:
        stats["tallest_m"], stats["tallest_id"] = tallest
    extra, exact_restrictions = _restriction_units(restrictions, projection, a, clearance_m=clearance)
    stats["restrictions"] = len(extra)
    extent = _extent(footprints, radius)
    if not units and not extra:
        raise _open_sky_error(source, projection, extent, radius, altitude, len(table), tallest)
    metadata = _metadata(
        records, source, fmt, projection, lonlat,
        altitude_m=altitude, band_m=band, radius_m=radius, clearance_m=clearance,
        unknown_height=stats["unknown_height"],
    )  # fmt: skip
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
        source, time.perf_counter() - t0, len(table), len(units), altitude, len(field),
    )  # fmt: skip
    return city


# -- the stages of load_city, in order ----------------------------------------------
def _refuse_geographic_options(source: Path, **given: Any) -> None:
    """Refuse the options an RGeoJSON map (local metres, no geographic reference) cannot take.

    Raises
    ------
    InvalidInputError
        Naming every option of ``given`` that is not None.
    """
    bad = [k for k, v in given.items() if v is not None]
    if bad:
        raise InvalidInputError(
            f"{source} is RGeoJSON (local metres, no geographic reference); "
            f"{', '.join(bad)} cannot be applied to it"
        )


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


def _project(
    records: BuildingRecords, lonlat: tuple[float, float] | None, source: Path
) -> tuple[tuple[float, float], LocalProjection, NDArray[np.object_]]:
    """Project stage: choose the centre (:func:`_choose_center`) and project the footprints.

    Returns
    -------
    tuple
        The centre (lon, lat) [degrees, WGS84], the :class:`LocalProjection` around it and
        the (B,) footprints in its local metres.
    """
    bounds = shapely.total_bounds(records.geometries)
    lonlat = _choose_center(lonlat, bounds, records.metadata, source, _antimeridian_span(records.geometries))
    projection = LocalProjection.from_center(*lonlat)
    return lonlat, projection, projection.project_geometries(records.geometries)


def _clip(
    geoms: NDArray[np.object_], radius: float | None
) -> tuple[NDArray[np.object_], NDArray[np.bool_]]:
    """Clip stage: cut the (B,) local footprints [m] (None where dropped) to the circle of ``radius``.

    Returns
    -------
    tuple
        The footprints (None outside the circle; ``geoms`` itself when ``radius`` is None)
        and a (B,) mask of the ones the circle cut.
    """
    clipped = np.zeros(len(geoms), dtype=bool)
    if radius is not None:
        geoms = geoms.copy()
        present = np.array([g is not None for g in geoms], dtype=bool)
        cut, part = clip_to_circle(geoms[present], radius)
        geoms[present] = cut
        clipped[present] = part
    return geoms, clipped


def _kept(
    geoms: NDArray[np.object_],
    records: BuildingRecords,
    source: Path,
    *,
    radius: float | None,
    lonlat: tuple[float, float],
) -> NDArray[np.intp]:
    """The indices of the footprints left after repair and clip.

    Raises
    ------
    MapDataError
        If none is left (naming the circle, or the lack of a usable footprint, and the
        data's bounds).
    """
    keep = np.array([g is not None for g in geoms], dtype=bool)
    if not keep.any():
        bounds = shapely.total_bounds(records.geometries)
        where = (f"within {radius:g} m of center ({lonlat[0]!r}, {lonlat[1]!r})"
                 if radius is not None else "with a usable footprint")  # fmt: skip
        raise MapDataError(
            f"no building data in the area: none of the {len(records)} buildings in {source} "
            f"lie {where}; the data covers lon {bounds[0]:.5f} to {bounds[2]:.5f}, "
            f"lat {bounds[1]:.5f} to {bounds[3]:.5f}"
        )
    return np.flatnonzero(keep)


@dataclasses.dataclass(frozen=True, eq=False)
class _Heights:
    """The buildings kept by :func:`_heights`, as a struct of arrays.

    ``index`` (K,) into the file's records; ``tops`` / ``bottoms`` (K,) [m] (``inf`` top
    for an unknown height treated as an obstacle); ``source`` (K,) height sources;
    ``unknown`` how many of the candidates had no usable height, ``ignored`` how many of
    them were dropped.
    """

    index: NDArray[np.intp]
    tops: NDArray[np.float64]
    bottoms: NDArray[np.float64]
    source: NDArray[np.str_]
    unknown: int
    ignored: int


def _heights(
    records: BuildingRecords,
    idx: NDArray[np.intp],
    source: Path,
    *,
    level_height_m: float,
    policy: str,
    assumed_m: float | None,
) -> _Heights:
    """Heights stage: top and bottom [m] of the buildings ``idx``, unknown ones by ``policy``.

    ``policy`` and ``assumed_m`` come from :func:`~skyroute.map.height.parse_unknown_height`:
    ``"assume"`` gives an unknown height ``assumed_m``, ``"obstacle"`` an infinite top,
    ``"ignore"`` drops the building (with a warning in the log). A bottom at or above its
    top becomes 0.

    Raises
    ------
    MapDataError
        If ``"ignore"`` dropped every building.
    """
    heights = [building_height(records.tags[int(i)], level_height_m=level_height_m) for i in idx]
    tops = np.array([np.nan if h.top_m is None else h.top_m for h in heights])
    bottoms = np.array([h.bottom_m for h in heights])
    src = np.array([h.source for h in heights], dtype="<U8")
    unknown = src == "unknown"
    if policy == "assume":
        tops[unknown] = assumed_m
        src[unknown] = "default"
    elif policy == "obstacle":
        tops[unknown] = math.inf
        src[unknown] = "obstacle"
    ignored = int(unknown.sum()) if policy == "ignore" else 0
    if ignored:
        log.warning(
            "%s: %d buildings without a usable height were dropped (unknown_height='ignore'); "
            "routes may cross them", source, ignored,
        )  # fmt: skip
    bad_bottom = bottoms >= tops
    bottoms[bad_bottom] = 0.0
    sel = ~unknown if policy == "ignore" else np.ones(len(idx), dtype=bool)
    if not sel.any():
        raise MapDataError(
            f"no building data in the area: all {ignored} buildings in the area of "
            f"{source} have unknown heights, and unknown_height='ignore' dropped them"
        )
    return _Heights(idx[sel], tops[sel], bottoms[sel], src[sel], int(unknown.sum()), ignored)


def _simplify(footprints: NDArray[np.object_], simplify_m: float) -> tuple[NDArray[np.object_], int]:
    """Simplify the footprints outward by ``simplify_m`` [m]; also how many lost vertices."""
    simplified = simplify_outward(footprints, simplify_m)
    fewer = shapely.get_num_coordinates(simplified) < shapely.get_num_coordinates(footprints)
    return simplified, int(fewer.sum())


def _building_units(
    records: BuildingRecords,
    heights: _Heights,
    footprints: NDArray[np.object_],
    clipped: NDArray[np.bool_],
    *,
    altitude_m: float,
    band_m: float | None,
    clearance_m: float,
    repulsion: NDArray[np.float64],
) -> tuple[BuildingTable, list[Unit], tuple[float, Any] | None]:
    """Units stage: the building table and a unit for each building reaching the flight band.

    A building blocks when its bottom is below ``altitude_m + band_m`` and its top at or
    above ``altitude_m``; its unit is its footprint (local metres) grown by ``clearance_m``.

    Returns
    -------
    tuple
        The :class:`BuildingTable`, the units of the blocking buildings (in table order)
        and (height [m], id) of the tallest building of finite height (None if none).
    """
    tops, bottoms, src = heights.tops, heights.bottoms, heights.source
    blocking = (bottoms < altitude_m + (band_m or 0.0)) & (tops >= altitude_m)
    ids = np.empty(len(heights.index), dtype=object)
    ids[:] = [records.ids[i] for i in heights.index]
    names = np.empty(len(heights.index), dtype=object)
    names[:] = [records.tags[i].get("name") for i in heights.index]
    finite = np.isfinite(tops)
    tallest = None
    if finite.any():
        j = int(np.argmax(np.where(finite, tops, -np.inf)))
        tallest = (float(tops[j]), ids[j])
    table = BuildingTable(footprints, tops, bottoms, blocking, ids, names, src, clipped)
    grown = grow_by_clearance(footprints[blocking], clearance_m)
    units = [
        Unit(
            g,
            repulsion,
            properties={
                "osm_id": ids[k],
                "name": names[k],
                "height": float(tops[k]) if finite[k] else None,
                "bottom": float(bottoms[k]),
                "height_source": str(src[k]),
            },
        )
        for k, g in zip(np.flatnonzero(blocking), grown, strict=True)
    ]
    return table, units, tallest


def _restriction_units(
    restrictions: str | os.PathLike[str] | Mapping[str, Any] | None,
    projection: LocalProjection,
    repulsion: NDArray[np.float64],
    *,
    clearance_m: float,
) -> tuple[list[Unit], tuple[Any, ...]]:
    """Restrictions stage: the no-fly units (grown by ``clearance_m`` [m]) and their exact shapes.

    Raises
    ------
    InvalidInputError
        As :func:`~skyroute.map.restriction.restriction_units`.
    """
    extra = [] if restrictions is None else restriction_units(restrictions, projection, repulsion)
    exact = tuple(u.geometry for u in extra)
    if clearance_m:
        extra = [dataclasses.replace(u, geometry=grow_by_clearance(u.geometry, clearance_m), kind="")
                 for u in extra]  # fmt: skip
    return extra, exact


def _extent(footprints: NDArray[np.object_], radius: float | None) -> tuple[float, float, float, float]:
    """The map's extent [m]: the clip circle's square, else the footprints' bounds (>= 2 m wide)."""
    if radius is not None:
        return (-radius, -radius, radius, radius)
    x0, y0, x1, y1 = (float(v) for v in shapely.total_bounds(footprints))
    if x1 - x0 < 1.0 or y1 - y0 < 1.0:
        x0, y0, x1, y1 = x0 - 1.0, y0 - 1.0, x1 + 1.0, y1 + 1.0
    return (x0, y0, x1, y1)


def _open_sky_error(
    source: Path,
    projection: LocalProjection,
    extent: tuple[float, float, float, float],
    radius: float | None,
    altitude: float,
    buildings: int,
    tallest: tuple[float, Any] | None,
) -> OpenSkyError:
    """The error of a map where nothing blocks: it names the tallest building, carries the area."""
    said = (
        f"the tallest of the {buildings} buildings is {tallest[0]:g} m ({tallest[1]})"
        if tallest is not None else "no building has a height"
    )  # fmt: skip
    return OpenSkyError(
        f"no building reaches altitude {altitude:g} m in the area: {said}; the planner "
        "needs at least one obstacle: lower altitude_m (CLI --altitude), or add restrictions "
        "(every straight line in the area is clear: skyroute plan flies it)",
        area={
            "source": str(source), "projection": projection, "extent": extent, "radius_m": radius,
            "altitude_m": altitude, "buildings": buildings,
            "tallest_m": None if tallest is None else tallest[0],
            "tallest_id": None if tallest is None else tallest[1],
        },
    )  # fmt: skip


def _metadata(
    records: BuildingRecords,
    source: Path,
    fmt: str,
    projection: LocalProjection,
    lonlat: tuple[float, float],
    *,
    altitude_m: float,
    band_m: float | None,
    radius_m: float | None,
    clearance_m: float,
    unknown_height: str,
) -> dict[str, Any]:
    """Metadata stage: what the field of the map records about its origin.

    The attribution is the file's, else OpenStreetMap's for every format but GeoJSON.
    """
    attribution = records.metadata.get("attribution")
    if attribution is None and fmt != "geojson":
        attribution = "© OpenStreetMap contributors, ODbL 1.0"
    return {
        "name": records.metadata.get("name"),
        "source": str(source),
        "format": fmt,
        "center_lonlat": list(lonlat),
        "projection": projection.to_dict(),
        "altitude_m": altitude_m,
        "band_m": band_m,
        "radius_m": radius_m,
        "clearance_m": clearance_m,
        "unknown_height": unknown_height,
        "attribution": attribution,
    }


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


def _choose_center(
    lonlat: tuple[float, float] | None,
    bounds: NDArray[np.float64],
    metadata: Mapping[str, Any],
    source: Path,
    lon_wrapped: tuple[float, float] | None = None,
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
    if isinstance(declared, Sequence) and len(declared) == 2 and all(map(is_finite_number, declared)):
        lon, lat = float(declared[0]), float(declared[1])
        if -180 <= lon <= 180 and -90 <= lat <= 90:
            return (lon, lat)
        log.warning("%s: ignoring invalid center_lonlat %r", source, declared)
    if lon_wrapped is not None:  # data across the antimeridian: centre on the short side
        mid = 0.5 * (lon_wrapped[0] + lon_wrapped[1])
        return (((mid + 180.0) % 360.0) - 180.0, 0.5 * (y0 + y1))
    return (0.5 * (x0 + x1), 0.5 * (y0 + y1))


def _antimeridian_span(geometries: NDArray[np.object_]) -> tuple[float, float] | None:
    """(west, east) longitudes in [0, 360) when the data straddle the antimeridian, else None.

    Data spanning more than 180 degrees of longitude whose longitudes taken in
    [0, 360) span less than 180 lie across the antimeridian (Fiji, Chukotka,
    the Aleutians): their centre is on that short side, not at lon 0.
    """
    lons = shapely.get_coordinates(geometries)[:, 0]
    if not len(lons) or float(lons.max() - lons.min()) <= 180.0:
        return None
    wrapped = np.mod(lons, 360.0)
    if float(wrapped.max() - wrapped.min()) >= 180.0:
        return None
    return float(wrapped.min()), float(wrapped.max())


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
            units=[dataclasses.replace(u, geometry=grow_by_clearance(u.geometry, clearance), kind="")
                   for u in units]
        )  # fmt: skip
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
