"""KML 2.2 route export: a ``Placemark`` with a ``LineString`` (``relativeToGround``)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from typing import Any

from numpy.typing import ArrayLike

from skyroute.export._document import (
    _DEFAULT_NAME,
    _KML_NS,
    _XML_ILLEGAL,
    _fmt,
    _many_routes,
    _one_route,
    _raise_if,
    _Route,
    _summary,
    _text,
    _xml,
)

__all__ = ["route_kml", "routes_kml"]


def _kml(routes: Sequence[_Route], document_name: str) -> str:
    # The default namespace is written as a plain attribute so that children serialise
    # unprefixed without ET.register_namespace (which changes process-wide state).
    root = ET.Element("kml", {"xmlns": _KML_NS})
    document = ET.SubElement(root, "Document")
    ET.SubElement(document, "name").text = document_name
    for route in routes:
        placemark = ET.SubElement(document, "Placemark")  # KML 2.2 child order kept
        ET.SubElement(placemark, "name").text = route.name
        ET.SubElement(placemark, "description").text = _summary(route.properties, "\n")
        depart, arrive = route.properties.get("depart"), route.properties.get("arrive")
        if isinstance(depart, str) and isinstance(arrive, str):  # a timed route: KML 2.2 TimeSpan
            span = ET.SubElement(placemark, "TimeSpan")  # after <description>, before <ExtendedData>
            ET.SubElement(span, "begin").text = depart
            ET.SubElement(span, "end").text = arrive
        extended = ET.SubElement(placemark, "ExtendedData")
        for key, value in route.properties.items():
            if key == "name":  # already the Placemark's <name>
                continue
            data = ET.SubElement(extended, "Data", {"name": key})
            ET.SubElement(data, "value").text = _text(value)
        line = ET.SubElement(placemark, "LineString")
        ET.SubElement(line, "altitudeMode").text = "relativeToGround"
        alt = _fmt(route.altitude_m)
        ET.SubElement(line, "coordinates").text = " ".join(
            f"{_fmt(lon)},{_fmt(lat)},{alt}" for lon, lat in route.lonlat
        )
    return _xml(root)


def route_kml(
    waypoints_lonlat: ArrayLike,
    *,
    altitude_m: float,
    properties: Mapping[str, Any] | None = None,
    name: str = _DEFAULT_NAME,
) -> str:
    """Build a KML 2.2 document with the route as a ``Placemark`` ``LineString``.

    Parameters
    ----------
    waypoints_lonlat, altitude_m, properties, name
        As in :func:`route_geojson`; ``name`` names both the ``Document`` and the
        ``Placemark``.

    Returns
    -------
    str
        UTF-8 XML text: ``<kml xmlns="http://www.opengis.net/kml/2.2"><Document>
        <name/><Placemark><name/><description/><ExtendedData><Data name=key>
        <value/></Data>...</ExtendedData><LineString><altitudeMode>relativeToGround
        </altitudeMode><coordinates>lon,lat,alt ...</coordinates></LineString>
        </Placemark></Document></kml>``. ``ExtendedData`` holds every property
        but ``name``; values are text: strings as given, others as JSON. Text
        is XML-escaped by ElementTree.

    Raises
    ------
    InvalidInputError
        As :func:`route_geojson`, and for text holding characters XML 1.0
        cannot represent (most control characters).

    Notes
    -----
    OGC KML 2.2 (OGC 07-147r2), §9.8 ``LineString`` and §16.1 ``altitudeModeEnumType``:
    ``relativeToGround`` is the height above the terrain *under each vertex*,
    which equals the height above take-off only over flat ground.

    Examples
    --------
    >>> text = route_kml([(103.85, 1.29), (103.86, 1.30)], altitude_m=60.0, name="A & B")
    >>> "<name>A &amp; B</name>" in text, "103.85,1.29,60 103.86,1.3,60" in text
    (True, True)
    """
    route = _one_route(
        waypoints_lonlat, altitude_m, properties, name, xml=True, context="cannot build KML route"
    )
    return _kml([route], route.name)


def routes_kml(routes: Sequence[Any], *, name: str = "skyroute routes") -> str:
    """Build a KML 2.2 document with one ``Placemark`` per route.

    Parameters
    ----------
    routes
        Non-empty sequence of routes, as in :func:`routes_geojson`.
    name
        Name of the KML ``Document``.

    Returns
    -------
    str
        UTF-8 XML text, placemarks in input order (see :func:`route_kml`).

    Raises
    ------
    InvalidInputError
        Listing every problem of every route, each prefixed ``routes[i]:``.
    """
    context = "cannot build KML routes"
    problems: list[str] = []
    if not isinstance(name, str) or _XML_ILLEGAL.search(name):
        problems.append(f"name must be a string XML can hold, got {name!r}")
    _raise_if(problems, context)
    return _kml(_many_routes(routes, xml=True, context=context), name)
