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

from skyroute._errors import InvalidInputError
from skyroute.common.geojson import Context, load_document, parse_features

__all__ = ["read_routes"]

log = logging.getLogger(__name__)

_ROUTE_TYPES = ("LineString", "MultiLineString")
_HINT = "routes are read from GeoJSON LineStrings in (lon, lat), as `skyroute plan -o route.geojson` writes"
_XML_ROOTS = {b"<gpx": "a GPX file", b"<kml": "a KML file", b"<osm": "an OpenStreetMap XML map"}


def _refuse_other_formats(path: str | os.PathLike[str]) -> None:
    """Name the format of a file that is not GeoJSON (GPX, KML, .plan, OSM) instead of a JSON syntax error."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError:
        return  # load_document reports it
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    what = None
    if text.startswith(b"<"):
        low = text.lower()
        what = next((w for tag, w in _XML_ROOTS.items() if tag in low), "an XML file")
    elif text.startswith(b"PK\x03\x04"):
        what = "a zip archive (a saved build or KMZ?)"
    elif text.startswith(b"{") and b'"fileType"' in text and b'"Plan"' in text:
        what = "a QGroundControl .plan mission"
    if what is not None:
        raise InvalidInputError(f"{os.fspath(path)}: is {what}, not GeoJSON; {_HINT}")


def _refuse_maps(doc: Any, source: str) -> None:
    """A GeoJSON document with polygons and no line: a building map given as routes."""
    if not isinstance(doc, Mapping):
        return
    feats = doc.get("features") if doc.get("type") == "FeatureCollection" else [doc]
    if not isinstance(feats, list) or not feats:
        return
    geometries = [f.get("geometry") if isinstance(f, Mapping) else None for f in feats]
    kinds = [g.get("type") if isinstance(g, Mapping) else None for g in geometries]
    if any(k in _ROUTE_TYPES for k in kinds):
        return
    polygons = sum(k in ("Polygon", "MultiPolygon") for k in kinds)
    if polygons:
        raise InvalidInputError(
            f"{source}: holds {polygons} polygon feature(s) and no LineString: a building map or "
            f"zones, not routes; {_HINT}"
        )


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
        For an unreadable file, a file in another format (GPX, KML, a
        QGroundControl plan, OpenStreetMap: named as such, with what to do), a
        building map (polygons only), a geometry that is not a LineString, a route with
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
    if isinstance(path_or_dict, str | os.PathLike):
        _refuse_other_formats(path_or_dict)
    doc, source = load_document(path_or_dict, "GeoJSON routes")
    _refuse_maps(doc, source)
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
