"""GPX 1.1 route export: an ``<rte>`` of ``<rtept>`` (``<ele>`` above mean sea level when known)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from typing import Any

from numpy.typing import ArrayLike

from skyroute.export._document import (
    _DEFAULT_NAME,
    _GPX_NS,
    _fmt,
    _ground,
    _many_routes,
    _one_route,
    _Route,
    _summary,
    _xml,
)
from skyroute.map.geozone import Ground

__all__ = ["SKYROUTE_GPX_NS", "route_gpx", "routes_gpx"]


SKYROUTE_GPX_NS = "urn:skyroute:gpx-extensions:1"
"""Namespace of the GPX ``<extensions>`` skyroute writes (``altitude_above_takeoff_m``)."""


def _gpx(routes: Sequence[_Route], ground: Ground | None = None) -> str:
    root = ET.Element(
        "gpx", {"version": "1.1", "creator": "skyroute", "xmlns": _GPX_NS, "xmlns:skyroute": SKYROUTE_GPX_NS}
    )
    amsl = None if ground is None else ground.amsl_m
    for route in routes:
        rte = ET.SubElement(root, "rte")  # GPX 1.1 rteType order: name, desc, ..., extensions, rtept
        ET.SubElement(rte, "name").text = route.name
        times = route.properties.get("times")
        if not (isinstance(times, list) and len(times) == len(route.lonlat)):
            times = None
        described = {k: v for k, v in route.properties.items() if k != "times" or times is None}
        ET.SubElement(rte, "desc").text = _summary(described, "; ")
        ext = ET.SubElement(rte, "extensions")
        ET.SubElement(ext, "skyroute:altitude_above_takeoff_m").text = _fmt(route.altitude_m)
        if amsl is not None:
            ET.SubElement(ext, "skyroute:ground_amsl_m").text = _fmt(amsl)
        # <ele> is above mean sea level (GPX 1.1): written only when the ground's is known
        ele = None if amsl is None else _fmt(amsl + route.altitude_m)
        for i, (lon, lat) in enumerate(route.lonlat):
            # GPX longitudeType is [-180, 180): the meridian 180 is written as -180.
            lon_text = _fmt(-180.0 if lon == 180.0 else lon)
            point = ET.SubElement(rte, "rtept", {"lat": _fmt(lat), "lon": lon_text})
            if ele is not None:
                ET.SubElement(point, "ele").text = ele
            if times is not None:  # GPX 1.1 wptType order: ele, time
                ET.SubElement(point, "time").text = str(times[i])
    return _xml(root)


def route_gpx(
    waypoints_lonlat: ArrayLike,
    *,
    altitude_m: float,
    properties: Mapping[str, Any] | None = None,
    name: str = _DEFAULT_NAME,
    ground: Ground | None = None,
) -> str:
    """Build a GPX 1.1 document with the route as an ``<rte>`` of ``<rtept>``.

    Parameters
    ----------
    waypoints_lonlat, altitude_m, properties, name
        As in :func:`route_geojson`. ``name`` becomes ``<rte><name>``; the
        properties are summarised as ``key: value`` pairs in ``<rte><desc>``. A timed
        route's ``properties["times"]`` (one RFC 3339 ETA per waypoint, see
        :func:`skyroute.route.checked.schedule_properties`) becomes each ``<rtept>``'s
        ``<time>`` (and is left out of ``<desc>``).
    ground
        Elevation of the take-off ground (:class:`~skyroute.airspace.Ground`).
        With ``ground.amsl_m`` (above mean sea level [m]) every ``<rtept>`` gets
        ``<ele>`` = ``amsl_m + altitude_m``; without it there is no ``<ele>``.

    Returns
    -------
    str
        UTF-8 XML text: ``<gpx version="1.1" creator="skyroute"
        xmlns="http://www.topografix.com/GPX/1/1"><rte><name/><desc/>
        <extensions/><rtept lat=.. lon=..>[<ele/>]</rtept>...</rte></gpx>``;
        the ``<extensions>`` hold ``skyroute:altitude_above_takeoff_m`` (and
        ``skyroute:ground_amsl_m``), namespace :data:`SKYROUTE_GPX_NS`.

    Raises
    ------
    InvalidInputError
        As :func:`route_kml`.

    Notes
    -----
    GPX 1.1 schema (https://www.topografix.com/GPX/1/1/). ``<ele>`` is the
    elevation above mean sea level, so it is written only when the ground's is
    known; the height above take-off is always in the route's extensions and in
    ``<desc>``. GPX longitudes lie in [-180, 180), so lon 180 is written as -180
    (the same meridian).

    Examples
    --------
    >>> text = route_gpx([(103.85, 1.29), (103.86, 1.30)], altitude_m=60.0)
    >>> '<rtept lat="1.29" lon="103.85" />' in text, "<ele>" in text
    (True, False)
    >>> from skyroute.airspace import Ground
    >>> "<ele>72</ele>" in route_gpx([(103.85, 1.29), (103.86, 1.30)], altitude_m=60.0,
    ...                              ground=Ground(amsl_m=12.0))
    True
    """
    checked = _ground(ground, "cannot build GPX route")
    route = _one_route(
        waypoints_lonlat, altitude_m, properties, name, xml=True, context="cannot build GPX route"
    )
    return _gpx([route], checked)


def routes_gpx(routes: Sequence[Any], *, ground: Ground | None = None) -> str:
    """Build a GPX 1.1 document with one ``<rte>`` per route, in input order.

    Parameters
    ----------
    routes
        Non-empty sequence of routes, as in :func:`routes_geojson`.
    ground
        As in :func:`route_gpx`, for every route.

    Returns
    -------
    str
        UTF-8 XML text (see :func:`route_gpx`).

    Raises
    ------
    InvalidInputError
        Listing every problem of every route, each prefixed ``routes[i]:``.
    """
    checked = _ground(ground, "cannot build GPX routes")
    return _gpx(_many_routes(routes, xml=True, context="cannot build GPX routes"), checked)
