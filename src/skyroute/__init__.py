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
    SkyrouteError,
)
from skyroute.field import DEFAULT_TOLERANCE, RiskField, Unit, synthetic_city

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_TOLERANCE",
    "InvalidInputError",
    "MapDataError",
    "MissingDependencyError",
    "NoRouteError",
    "RiskField",
    "SkyrouteError",
    "Unit",
    "__version__",
    "synthetic_city",
]

logging.getLogger(__name__).addHandler(logging.NullHandler())
