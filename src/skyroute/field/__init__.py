"""Risk field: units (point, line, polygon, collection, rectangle) and the field."""

from skyroute.field.risk_field import DEFAULT_TOLERANCE, RiskField
from skyroute.field.synthetic import synthetic_city
from skyroute.field.unit import UNIT_KINDS, Unit, influence_radius, validate_repulsion

__all__ = [
    "DEFAULT_TOLERANCE",
    "UNIT_KINDS",
    "RiskField",
    "Unit",
    "influence_radius",
    "synthetic_city",
    "validate_repulsion",
]
