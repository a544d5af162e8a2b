"""Export stage: routes out, in (lon, lat) WGS84, as GeoJSON, QGroundControl ``.plan``
(MAVLink missions), KML or GPX (:mod:`~skyroute.export.route_export`); writes are atomic."""

from skyroute.export.route_export import (
    FORMATS,
    ExportFormat,
    Firmware,
    route_geojson,
    route_gpx,
    route_kml,
    route_plan,
    routes_geojson,
    routes_gpx,
    routes_kml,
    write_route,
    write_routes,
)

__all__ = [
    "FORMATS",
    "ExportFormat",
    "Firmware",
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
