"""GPX 1.1 route export: an ``<rte>`` of ``<rtept>`` with ``<ele>``."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from typing import Any

from numpy.typing import ArrayLike

from skyroute.export._document import (
    _DEFAULT_NAME,
    _GPX_NS,
    _fmt,
    _many_routes,
    _one_route,
    _Route,
    _summary,
    _xml,
)

__all__ = ["route_gpx", "routes_gpx"]


def _gpx(routes: Sequence[_Route]) -> str:
    root = ET.Element("gpx", {"version": "1.1", "creator": "skyroute", "xmlns": _GPX_NS})
    for route in routes:
        rte = ET.SubElement(root, "rte")  # GPX 1.1 rteType order: name, desc, ..., rtept
        ET.SubElement(rte, "name").text = route.name
        ET.SubElement(rte, "desc").text = _summary(route.properties, "; ")
        ele = _fmt(route.altitude_m)
        for lon, lat in route.lonlat:
            # GPX longitudeType is [-180, 180): the meridian 180 is written as -180.
            lon_text = _fmt(-180.0 if lon == 180.0 else lon)
            point = ET.SubElement(rte, "rtept", {"lat": _fmt(lat), "lon": lon_text})
            ET.SubElement(point, "ele").text = ele
    return _xml(root)


def route_gpx(
    waypoints_lonlat: ArrayLike,
    *,
    altitude_m: float,
    properties: Mapping[str, Any] | None = None,
    name: str = _DEFAULT_NAME,
) -> str:
    """Build a GPX 1.1 document with the route as an ``<rte>`` of ``<rtept>``.

    Parameters
    ----------
    waypoints_lonlat, altitude_m, properties, name
        As in :func:`route_geojson`. ``name`` becomes ``<rte><name>``; the
        properties are summarised as ``key: value`` pairs in ``<rte><desc>``.

    Returns
    -------
    str
        UTF-8 XML text: ``<gpx version="1.1" creator="skyroute"
        xmlns="http://www.topografix.com/GPX/1/1"><rte><name/><desc/>
        <rtept lat=.. lon=..><ele>alt</ele></rtept>...</rte></gpx>``.

    Raises
    ------
    InvalidInputError
        As :func:`route_kml`.

    Notes
    -----
    GPX 1.1 schema (https://www.topografix.com/GPX/1/1/). ``<ele>`` is meant as
    elevation above mean sea level; this exporter writes ``altitude_m``, the
    height above take-off / ground level, as most drone tools expect - the
    ``desc`` records ``altitude_m`` too. GPX longitudes lie in [-180, 180), so
    lon 180 is written as -180 (the same meridian).

    Examples
    --------
    >>> text = route_gpx([(103.85, 1.29), (103.86, 1.30)], altitude_m=60.0)
    >>> '<rtept lat="1.29" lon="103.85">' in text
    True
    """
    route = _one_route(
        waypoints_lonlat, altitude_m, properties, name, xml=True, context="cannot build GPX route"
    )
    return _gpx([route])


def routes_gpx(routes: Sequence[Any]) -> str:
    """Build a GPX 1.1 document with one ``<rte>`` per route, in input order.

    Parameters
    ----------
    routes
        Non-empty sequence of routes, as in :func:`routes_geojson`.

    Returns
    -------
    str
        UTF-8 XML text (see :func:`route_gpx`).

    Raises
    ------
    InvalidInputError
        Listing every problem of every route, each prefixed ``routes[i]:``.
    """
    return _gpx(_many_routes(routes, xml=True, context="cannot build GPX routes"))
