"""Reading routes back: GeoJSON LineStrings (lon, lat[, alt]) WGS84, as written by the exporters.

Parsed with the project's one GeoJSON parser (:mod:`skyroute.common.geojson`), so
every problem is reported with its feature path, all at once.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from typing import Any

import numpy as np
import shapely

from skyroute.common.geojson import Context, load_document, parse_features

__all__ = ["read_routes"]

log = logging.getLogger(__name__)

_ROUTE_TYPES = ("LineString", "MultiLineString")


def read_routes(path_or_dict: str | os.PathLike[str] | Mapping[str, Any]) -> list[dict[str, Any]]:
    """Routes of a GeoJSON file: a FeatureCollection (or Feature) of LineStrings in WGS84.

    Parameters
    ----------
    path_or_dict
        A GeoJSON file or its parsed mapping; positions are ``[lon, lat]`` or
        ``[lon, lat, alt]`` [deg, deg, m] (the altitude is not used).

    Returns
    -------
    list of dict
        One ``{"name", "waypoints_lonlat" (K, 2) [deg], "properties"}`` per
        LineString (a MultiLineString gives one per part, named ``"name (k)"``).

    Raises
    ------
    InvalidInputError
        For an unreadable file, a geometry that is not a LineString, a route with
        fewer than two positions, coordinates that are not (lon, lat) degrees, or
        no route at all; every problem is listed with its feature path.

    Examples
    --------
    >>> line = {"type": "LineString", "coordinates": [[24.94, 60.17], [24.95, 60.171]]}
    >>> routes = read_routes({"type": "Feature", "geometry": line, "properties": {"name": "a"}})
    >>> routes[0]["name"], routes[0]["waypoints_lonlat"].shape
    ('a', (2, 2))
    >>> read_routes({"type": "Feature", "geometry": {"type": "Point", "coordinates": [0, 0]}})
    ... # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: <dict>: invalid GeoJSON routes (1 problem)
      - geometry.type: unknown geometry type 'Point'; expected one of LineString, MultiLineString
    """
    doc, source = load_document(path_or_dict, "GeoJSON routes")
    ctx = Context(
        source=source,
        fmt="GeoJSON routes",
        strict=False,
        log=log,
        geometry_types=_ROUTE_TYPES,
        read_repulsion=False,
    )
    features, _, _ = parse_features(doc, ctx, allow_single=True)
    out: list[dict[str, Any]] = []
    for f in features:
        parts = list(shapely.get_parts(f.node.geometry))
        for k, part in enumerate(parts):
            lonlat = shapely.get_coordinates(part)
            where = f.node.path or "geometry"
            if len(lonlat) < 2:
                ctx.add(where, "a route needs at least 2 positions")
                continue
            lon, lat = lonlat[:, 0], lonlat[:, 1]
            if not ((lon >= -180) & (lon <= 180) & (lat >= -90) & (lat <= 90)).all():
                ctx.add(where, "coordinates are not (lon, lat) degrees")
                continue
            name = str(f.properties.get("name") or f"route {len(out) + 1}")
            if len(parts) > 1:
                name = f"{name} ({k + 1})"
            out.append(
                {"name": name, "waypoints_lonlat": np.ascontiguousarray(lonlat), "properties": f.properties}
            )
    if not ctx.problems and not out:
        ctx.add("", "no routes in the file")
    if ctx.problems:
        raise ctx.fail()
    return out
