"""Export stage: routes out, in (lon, lat) WGS84.

Builders return documents and touch no file: :func:`route_geojson` /
:func:`routes_geojson` (:mod:`~skyroute.export.geojson`), :func:`route_plan`
with :class:`MissionOptions` (QGroundControl ``.plan``, :mod:`~skyroute.export.mission`),
:func:`route_kml` / :func:`routes_kml`, :func:`route_gpx` / :func:`routes_gpx`.
:func:`write_route` and :func:`write_routes` (:mod:`~skyroute.export.writer`) validate
everything, then write atomically. :func:`read_routes` (:mod:`~skyroute.export.reader`)
reads routes back from GeoJSON.
"""

from skyroute.export.geojson import route_geojson, routes_geojson
from skyroute.export.gpx import route_gpx, routes_gpx
from skyroute.export.kml import route_kml, routes_kml
from skyroute.export.mission import Firmware, MissionOptions, route_plan
from skyroute.export.reader import read_routes
from skyroute.export.writer import EXTENSIONS, FORMATS, ExportFormat, write_route, write_routes

__all__ = [
    "EXTENSIONS",
    "FORMATS",
    "ExportFormat",
    "Firmware",
    "MissionOptions",
    "read_routes",
    "route_geojson",
    "route_gpx",
    "route_kml",
    "route_plan",
    "routes_geojson",
    "routes_gpx",
    "routes_kml",
    "write_route",
    "write_routes",
]
