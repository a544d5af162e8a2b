"""Map stage: a building file -> :class:`CityMap` (footprints, heights, risk field).

Formats (:mod:`~skyroute.map.format`), footprints (:mod:`~skyroute.map.footprint`),
OpenStreetMap XML/PBF and Overpass JSON (:mod:`~skyroute.map.osm`), heights
(:mod:`~skyroute.map.height`), the local metric projection
(:mod:`~skyroute.map.projection`), repair and clipping (:mod:`~skyroute.map.repair`),
no-fly restrictions (:mod:`~skyroute.map.restriction`), the embedded Helsinki map
(:mod:`~skyroute.map.embedded`), loading (:mod:`~skyroute.map.load`) and, as the
only network code, :mod:`~skyroute.map.fetch`. Geographic input is (lon, lat) WGS84.
"""

from skyroute.map.city_map import TABLE_HEIGHT_SOURCES, BuildingTable, CityMap
from skyroute.map.embedded import DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M, default_map_path
from skyroute.map.format import FORMATS, sniff_format
from skyroute.map.level import DEFAULT_LEVELS_M, FlightLevels, parse_levels
from skyroute.map.load import UNKNOWN_HEIGHT_MODES, load_city, read_buildings, summarize_buildings
from skyroute.map.projection import LocalProjection

__all__ = [
    "DEFAULT_LEVELS_M",
    "DEFAULT_MAP_ALTITUDE_M",
    "DEFAULT_MAP_RADIUS_M",
    "FORMATS",
    "TABLE_HEIGHT_SOURCES",
    "UNKNOWN_HEIGHT_MODES",
    "BuildingTable",
    "CityMap",
    "FlightLevels",
    "LocalProjection",
    "default_map_path",
    "load_city",
    "parse_levels",
    "read_buildings",
    "sniff_format",
    "summarize_buildings",
]
