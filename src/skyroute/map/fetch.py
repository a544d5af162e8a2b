"""Download OpenStreetMap buildings with osmnx (the optional ``fetch`` extra).

This is the only place in skyroute that touches the network. It writes a
GeoJSON file in the layout of the shared city files, which
:func:`skyroute.map.load.load_city` then reads offline, like any other map.
"""

from __future__ import annotations

import datetime as _dt
import importlib
import logging
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from skyroute._errors import InvalidInputError, MapDataError, MissingDependencyError, SkyrouteError
from skyroute.map.footprint import polygonal_part, write_buildings_geojson
from skyroute.map.height import parse_height, parse_levels
from skyroute.map.projection import LocalProjection

__all__ = ["BUILDING_TAGS", "fetch_buildings"]

log = logging.getLogger(__name__)

BUILDING_TAGS: Mapping[str, bool] = {"building": True, "building:part": True}
"""The osmnx tag query: every way / relation tagged ``building`` or ``building:part``."""

_ATTRIBUTION = "© OpenStreetMap contributors, ODbL 1.0"
_KEPT_TAGS = ("name", "building", "building:part", "roof:height", "roof:levels", "start_date")
_NETWORK_ERRORS = ("ConnectionError", "Timeout", "ConnectTimeout", "ReadTimeout", "HTTPError")


def _import_osmnx() -> Any:
    try:
        return importlib.import_module("osmnx")
    except ImportError as exc:
        raise MissingDependencyError("osmnx", "fetch", "downloading OpenStreetMap buildings") from exc


def _is_network_error(exc: BaseException) -> bool:
    for cls in type(exc).__mro__:
        if cls.__name__ in _NETWORK_ERRORS or cls.__module__.startswith(("requests", "urllib3")):
            return True
    return isinstance(exc, OSError)


def _value(row: Any, key: str) -> Any:
    """A tag value from a GeoDataFrame row; None for missing / NaN."""
    try:
        value = row[key]
    except (KeyError, IndexError):
        return None
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    if type(value).__name__ in ("NAType", "NaTType"):  # pandas missing values
        return None
    return value


def _osm_id(index: Any) -> str | None:
    """``"way/123"`` from an osmnx index entry ((element, id) in osmnx 2, (element_type, osmid) in 1)."""
    if isinstance(index, tuple) and len(index) == 2:
        return f"{index[0]}/{index[1]}"
    return None if index is None else str(index)


def fetch_buildings(
    center: tuple[float, float],
    radius_m: float,
    path: str | os.PathLike[str],
    *,
    timeout_s: float = 180.0,
) -> Path:
    """Download the buildings within ``radius_m`` of a point and save them as GeoJSON.

    Uses ``osmnx.features_from_point`` (an Overpass API query for the square of
    half-side ``radius_m``), then clips to the circle of ``radius_m`` in the
    local azimuthal-equidistant frame, and writes a FeatureCollection in WGS84
    (lon, lat) with the shared city files' layout: properties ``osm_id``,
    ``name``, ``building``, ``height`` (numeric [m]), ``height_tag`` (raw),
    ``building:levels``, ``min_height``, ``building:min_level``, ``roof:height``,
    ``roof:levels``, ``clipped``; top-level ``name``, ``center_lonlat``,
    ``clip``, ``attribution``, ``source``. The file is written atomically.

    Parameters
    ----------
    center
        Centre (lon, lat) [degrees, WGS84], in the same order as every other
        skyroute Python API (the CLI's ``--point`` takes ``LAT,LON``).
    radius_m
        Radius [m] (> 0).
    path
        Output GeoJSON file.
    timeout_s
        Overpass request timeout [s].

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    MissingDependencyError
        If osmnx is not installed (``pip install 'skyroute[fetch]'``).
    InvalidInputError
        For a centre out of range or a non-positive radius.
    SkyrouteError
        If the download fails for lack of a network connection (the message says so).
    MapDataError
        If OpenStreetMap has no buildings there.
    """
    try:
        lon, lat = center
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"center must be a (lon, lat) pair, got {center!r}") from exc
    problems = []
    for name, value, limit in (("lat", lat, 90.0), ("lon", lon, 180.0)):
        if isinstance(value, bool) or not isinstance(value, int | float) or not abs(value) <= limit:
            problems.append(f"{name} must be a number in [-{limit:g}, {limit:g}], got {value!r}")
    if isinstance(radius_m, bool) or not isinstance(radius_m, int | float) or not radius_m > 0:
        problems.append(f"radius_m must be > 0, got {radius_m!r}")
    elif math.isinf(radius_m):
        problems.append(f"radius_m must be finite, got {radius_m!r}")
    if problems:
        raise InvalidInputError("invalid fetch_buildings arguments", problems=problems)
    ox = _import_osmnx()
    settings = getattr(ox, "settings", None)
    for name in ("requests_timeout", "timeout"):  # osmnx 2 / osmnx 1
        if settings is not None and hasattr(settings, name):
            setattr(settings, name, timeout_s)
            break
    log.info("downloading OSM buildings within %g m of (lat %g, lon %g)", radius_m, lat, lon)
    try:
        gdf = ox.features_from_point((lat, lon), tags=dict(BUILDING_TAGS), dist=radius_m)
    except Exception as exc:
        if type(exc).__name__ == "InsufficientResponseError":
            raise MapDataError(
                f"OpenStreetMap has no buildings within {radius_m:g} m of (lat {lat}, lon {lon})"
            ) from exc
        if _is_network_error(exc):
            raise SkyrouteError(
                "could not download OpenStreetMap buildings: no network connection, or the "
                f"Overpass API is unreachable ({type(exc).__name__}: {exc}); skyroute works "
                "offline from map files, so use a local .osm/.pbf/.geojson file instead"
            ) from exc
        raise
    projection = LocalProjection.from_center(float(lon), float(lat))
    circle = shapely.Point(0.0, 0.0).buffer(float(radius_m), quad_segs=64)
    geoms: list[shapely.Geometry] = []
    props: list[dict[str, Any]] = []
    for index, row in gdf.iterrows():
        geom = row["geometry"]
        if geom is None or geom.geom_type not in ("Polygon", "MultiPolygon"):
            continue
        local = projection.project_geometries(geom)
        if not local.is_valid:
            local = polygonal_part(shapely.make_valid(local))
            if local is None:
                continue
        if not circle.intersects(local):
            continue
        clipped = not circle.covers(local)
        if clipped:
            local = polygonal_part(local.intersection(circle))
            if local is None or local.is_empty:
                continue
        height_tag = _value(row, "height")
        p: dict[str, Any] = {
            "osm_id": _osm_id(index),
            "height": parse_height(height_tag),
            "height_tag": None if height_tag is None else str(height_tag),
            "building:levels": parse_levels(_value(row, "building:levels")),
            "min_height": parse_height(_value(row, "min_height"), allow_zero=True),
            "building:min_level": parse_levels(_value(row, "building:min_level"), allow_zero=True),
        }
        for key in _KEPT_TAGS:
            value = _value(row, key)
            if value is not None:
                p[key] = str(value)
        p["clipped"] = clipped
        geoms.append(projection.project_geometries(local, inverse=True))
        props.append(p)
    if not geoms:
        raise MapDataError(
            f"OpenStreetMap has no building footprints within {radius_m:g} m of (lat {lat}, lon {lon})"
        )
    version = getattr(ox, "__version__", "unknown")
    now = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    members = {
        "name": Path(path).stem,
        "center_lonlat": [float(lon), float(lat)],
        "clip": f"circle radius {float(radius_m):g} m",
        "attribution": _ATTRIBUTION,
        "source": {"fetched_with": f"osmnx {version}", "fetched_at": now, "tags": dict(BUILDING_TAGS)},
    }
    out = write_buildings_geojson(path, np.array(geoms, dtype=object), props, members=members)
    log.info("wrote %d buildings to %s", len(props), out)
    return out
