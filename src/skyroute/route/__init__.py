"""Route stage: the planner (:mod:`~skyroute.route.planner`), line-of-sight smoothing
(:mod:`~skyroute.route.smoothing`), continuous refinement against the field
(:mod:`~skyroute.route.refine`), the :class:`Route` value (:mod:`~skyroute.route.route`),
route metrics with exact collision checks (:mod:`~skyroute.route.metrics`) and the
exact safety check every user-facing route passes (:mod:`~skyroute.route.verify`), and the
one checked-route step every entry point hands routes out through
(:mod:`~skyroute.route.checked`: plan, round, verify, metrics, properties).
Coordinates are local metres [m]."""

from skyroute.route.checked import CheckedRoute, check_waypoints, checked_route
from skyroute.route.metrics import RouteMetrics, evaluate_route, route_clearance, route_collides
from skyroute.route.planner import Planner
from skyroute.route.route import Route, polyline_length
from skyroute.route.verify import RouteVerification, Violation, verify_route

__all__ = [
    "CheckedRoute",
    "Planner",
    "Route",
    "RouteMetrics",
    "RouteVerification",
    "Violation",
    "check_waypoints",
    "checked_route",
    "evaluate_route",
    "polyline_length",
    "route_clearance",
    "route_collides",
    "verify_route",
]
