"""GeoJSON route export: a ``Feature`` / ``FeatureCollection`` of ``LineString`` [lon, lat(, z)]."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from numpy.typing import ArrayLike

from skyroute.export._document import (
    _DEFAULT_NAME,
    _ground,
    _many_routes,
    _one_route,
    _Route,
)
from skyroute.map.geozone import Ground

__all__ = ["route_geojson", "routes_geojson"]


def _feature(route: _Route, ground: Ground | None = None) -> dict[str, Any]:
    props = dict(route.properties)
    wgs84 = None if ground is None else ground.wgs84_m
    if wgs84 is None:  # RFC 7946 z is above the ellipsoid: unknown here, so no z
        coords = [[float(lon), float(lat)] for lon, lat in route.lonlat]
    else:
        z = wgs84 + route.altitude_m
        coords = [[float(lon), float(lat), z] for lon, lat in route.lonlat]
        props["ground_wgs84_m"] = wgs84
    return {"type": "Feature", "properties": props, "geometry": {"type": "LineString", "coordinates": coords}}


def _feature_collection(routes: Sequence[_Route], ground: Ground | None = None) -> dict[str, Any]:
    return {"type": "FeatureCollection", "features": [_feature(r, ground) for r in routes]}


def route_geojson(
    waypoints_lonlat: ArrayLike,
    *,
    altitude_m: float,
    properties: Mapping[str, Any] | None = None,
    name: str = _DEFAULT_NAME,
    ground: Ground | None = None,
) -> dict[str, Any]:
    """Build an RFC 7946 GeoJSON ``Feature`` holding the route as a ``LineString``.

    Parameters
    ----------
    waypoints_lonlat
        ``(K, 2)`` waypoints, ``K >= 2``, as WGS 84 ``(lon, lat)`` [deg]; lon in
        [-180, 180], lat in [-90, 90], finite.
    altitude_m
        Cruise altitude [m] above the take-off point / ground level, finite and > 0.
    properties
        Metadata copied into the feature's ``properties`` (for example
        ``length_m``, ``peak_risk``, ``cumulative_risk``, ``altitude_m``,
        ``bound``, ``min_cell_m``, ``planner_version``). Values must be JSON
        values; numpy scalars and arrays are converted; NaN and infinities are
        rejected. The mapping is copied, never modified.
    name
        Route name, stored as ``properties["name"]``.
    ground
        Elevation of the take-off ground (:class:`~skyroute.airspace.Ground`).
        With ``ground.wgs84_m`` (its height above the WGS 84 ellipsoid [m]) the
        positions get RFC 7946's third coordinate, ``wgs84_m + altitude_m``,
        and ``properties["ground_wgs84_m"]`` records it; otherwise positions are
        ``[lon, lat]`` and the altitude above take-off is only in
        ``properties["altitude_m"]``.

    Returns
    -------
    dict
        ``{"type": "Feature", "properties": {..., "name", "altitude_m"},
        "geometry": {"type": "LineString", "coordinates": [[lon, lat], ...]}}``
        (``[lon, lat, z]`` with ``ground.wgs84_m``); ready for
        ``json.dumps(..., allow_nan=False)``.

    Raises
    ------
    InvalidInputError
        Listing every problem at once: bad waypoint (with its index and value, and
        a hint when the pair looks like ``(lat, lon)`` or metres), fewer than two
        waypoints, bad ``altitude_m``, non-JSON or non-finite property values,
        ``properties["altitude_m"]`` or ``properties["name"]`` disagreeing with the
        arguments.

    Notes
    -----
    No ``crs`` member is written: RFC 7946 §4 fixes the CRS to WGS 84
    (``urn:ogc:def:crs:OGC::CRS84``) lon/lat. RFC 7946 §4 defines an optional third
    coordinate as height above the WGS 84 *ellipsoid*, so it is written only when
    the ground's ellipsoidal height is known (``ground``); a height above mean sea
    level is not enough (the geoid lies up to about 100 m off the ellipsoid).
    Routes crossing the antimeridian are not split (RFC 7946 §3.1.9).

    Examples
    --------
    >>> doc = route_geojson([(103.85, 1.29), (103.86, 1.30)], altitude_m=60.0)
    >>> doc["geometry"]["coordinates"][0]
    [103.85, 1.29]
    >>> from skyroute.airspace import Ground
    >>> route_geojson([(103.85, 1.29), (103.86, 1.30)], altitude_m=60.0,
    ...               ground=Ground(wgs84_m=25.0))["geometry"]["coordinates"][0]
    [103.85, 1.29, 85.0]
    >>> doc["properties"]
    {'name': 'skyroute route', 'altitude_m': 60.0}
    >>> route_geojson([(1.29, 103.85), (103.86, 1.30)], altitude_m=60.0)
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: cannot build GeoJSON route: 1 problem
      - waypoints_lonlat[0] = (1.29, 103.85): lat 103.85 is outside [-90, 90] (looks like (lat, lon) order; waypoints_lonlat expects (lon, lat))
    """  # noqa: E501
    context = "cannot build GeoJSON route"
    checked = _ground(ground, context)
    route = _one_route(waypoints_lonlat, altitude_m, properties, name, xml=False, context=context)
    return _feature(route, checked)


def routes_geojson(routes: Sequence[Any], *, ground: Ground | None = None) -> dict[str, Any]:
    """Build a GeoJSON ``FeatureCollection`` with one ``LineString`` feature per route.

    Parameters
    ----------
    routes
        Non-empty sequence of routes, each a mapping or an object with
        ``waypoints_lonlat`` and ``altitude_m`` (required) and ``properties``,
        ``name`` (optional; a missing name becomes ``"skyroute route <i+1>"``),
        as in :func:`route_geojson`. Unknown mapping keys are rejected.
    ground
        As in :func:`route_geojson`, for every route.

    Returns
    -------
    dict
        ``{"type": "FeatureCollection", "features": [...]}``, features in input order.

    Raises
    ------
    InvalidInputError
        Listing every problem of every route, each prefixed ``routes[i]:``.

    Examples
    --------
    >>> fc = routes_geojson([
    ...     {"waypoints_lonlat": [(103.85, 1.29), (103.86, 1.30)], "altitude_m": 60.0},
    ...     {"waypoints_lonlat": [(103.86, 1.30), (103.87, 1.31)], "altitude_m": 80.0},
    ... ])
    >>> [f["properties"]["name"] for f in fc["features"]]
    ['skyroute route 1', 'skyroute route 2']
    """
    context = "cannot build GeoJSON routes"
    checked = _ground(ground, context)
    return _feature_collection(_many_routes(routes, xml=False, context=context), checked)
