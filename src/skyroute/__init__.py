"""skyroute: risk-aware multi-scale path planning for small drones over cities.

The data flow is ``map -> field -> decomposition -> graph -> route``. All
planning runs in local metric coordinates [m]; GeoJSON in and out is (lon, lat)
WGS84.
"""

from __future__ import annotations

import logging

from skyroute._errors import (
    InvalidInputError,
    MapDataError,
    MissingDependencyError,
    NoRouteError,
    OpenSkyError,
    ResourceLimitError,
    SkyrouteError,
    UnsafeRouteError,
)
from skyroute.airspace import LiveAirspace, Zone, read_zones
from skyroute.decomposition.quadtree import DEFAULT_ZONES, Decomposition, decompose, grid
from skyroute.field import DEFAULT_TOLERANCE, RiskField, Unit, synthetic_city
from skyroute.field.geojson import read_geojson
from skyroute.field.rgeojson import read_rgeojson, write_rgeojson
from skyroute.map import (
    DEFAULT_MAP_ALTITUDE_M,
    DEFAULT_MAP_RADIUS_M,
    BuildingTable,
    CityMap,
    default_map_path,
    load_city,
)
from skyroute.map.projection import LocalProjection
from skyroute.route.metrics import RouteMetrics, evaluate_route, route_collides
from skyroute.route.planner import Planner
from skyroute.route.route import Route
from skyroute.route.verify import RouteVerification, verify_route

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_MAP_ALTITUDE_M",
    "DEFAULT_MAP_RADIUS_M",
    "DEFAULT_TOLERANCE",
    "DEFAULT_ZONES",
    "BuildingTable",
    "CityMap",
    "Decomposition",
    "InvalidInputError",
    "LiveAirspace",
    "LocalProjection",
    "MapDataError",
    "MissingDependencyError",
    "NoRouteError",
    "OpenSkyError",
    "Planner",
    "ResourceLimitError",
    "RiskField",
    "Route",
    "RouteMetrics",
    "RouteVerification",
    "SkyrouteError",
    "Unit",
    "UnsafeRouteError",
    "Zone",
    "__version__",
    "decompose",
    "default_map_path",
    "evaluate_route",
    "grid",
    "load_city",
    "read_geojson",
    "read_rgeojson",
    "read_zones",
    "route_collides",
    "synthetic_city",
    "verify_route",
    "write_rgeojson",
]

logging.getLogger(__name__).addHandler(logging.NullHandler())
