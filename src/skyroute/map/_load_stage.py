"""The stages of :func:`skyroute.map.load.load_city`, each testable on its own.

In the order ``load_city`` calls them: validate the arguments, (read: in
:mod:`skyroute.map.load`), project around the chosen centre, (repair:
:func:`~skyroute.map.repair.repair_footprints`), clip to the circle, keep the
footprints left, work out the heights, simplify, make the building units, add
the restriction units, the extent, and the field's metadata. Internal to
:mod:`skyroute.map`: nothing here is public API.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError, MapDataError, OpenSkyError
from skyroute.common.validate import is_finite_number
from skyroute.field.unit import Unit
from skyroute.map.city_map import BuildingTable
from skyroute.map.footprint import BuildingRecords
from skyroute.map.height import building_height, parse_unknown_height
from skyroute.map.projection import LocalProjection
from skyroute.map.repair import clip_to_circle, grow_by_clearance, simplify_outward
from skyroute.map.restriction import restriction_units

__all__: list[str] = []  # internal to skyroute.map (see skyroute.map.load)

log = logging.getLogger("skyroute.map.load")  # the messages stay those of load_city


# -- validate ---------------------------------------------------------------------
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


# -- the stages after reading, in order ------------------------------------------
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


def _clip(geoms: NDArray[np.object_], radius: float | None) -> tuple[NDArray[np.object_], NDArray[np.bool_]]:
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
        where = (
            f"within {radius:g} m of center ({lonlat[0]!r}, {lonlat[1]!r})"
            if radius is not None
            else "with a usable footprint"
        )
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
            "routes may cross them",
            source,
            ignored,
        )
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
        extra = [
            dataclasses.replace(u, geometry=grow_by_clearance(u.geometry, clearance_m), kind="")
            for u in extra
        ]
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
        if tallest is not None
        else "no building has a height"
    )
    return OpenSkyError(
        f"no building reaches altitude {altitude:g} m in the area: {said}; the planner "
        "needs at least one obstacle: lower altitude_m (CLI --altitude), or add restrictions "
        "(every straight line in the area is clear: skyroute plan flies it)",
        area={
            "source": str(source),
            "projection": projection,
            "extent": extent,
            "radius_m": radius,
            "altitude_m": altitude,
            "buildings": buildings,
            "tallest_m": None if tallest is None else tallest[0],
            "tallest_id": None if tallest is None else tallest[1],
        },
    )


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


# -- the centre of the projection ----------------------------------------------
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
