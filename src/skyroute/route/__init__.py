"""Route stage: the planner (:mod:`~skyroute.route.planner`), line-of-sight smoothing
(:mod:`~skyroute.route.smoothing`), continuous refinement against the field
(:mod:`~skyroute.route.refine`), the :class:`Route` value (:mod:`~skyroute.route.route`),
route metrics with exact collision checks (:mod:`~skyroute.route.metrics`) and the
exact safety check every user-facing route passes (:mod:`~skyroute.route.verify`).
Coordinates are local metres [m]."""

from skyroute.route.metrics import RouteMetrics, evaluate_route, route_clearance, route_collides
from skyroute.route.planner import Planner
from skyroute.route.route import Route, polyline_length
from skyroute.route.verify import RouteVerification, Violation, verify_route

__all__ = [
    "Planner",
    "Route",
    "RouteMetrics",
    "RouteVerification",
    "Violation",
    "evaluate_route",
    "polyline_length",
    "route_clearance",
    "route_collides",
    "verify_route",
]
