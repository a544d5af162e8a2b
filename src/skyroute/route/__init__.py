"""Route stage: the planner (:mod:`~skyroute.route.planner`), line-of-sight smoothing
(:mod:`~skyroute.route.smoothing`), continuous refinement against the field
(:mod:`~skyroute.route.refine`), the :class:`Route` value (:mod:`~skyroute.route.route`),
route metrics with exact collision checks (:mod:`~skyroute.route.metrics`) and the
exact safety check every user-facing route passes (:mod:`~skyroute.route.verify`), and the
one checked-route step every entry point hands routes out through
(:mod:`~skyroute.route.checked`: plan, round, verify, metrics, properties).
3D routes over flight levels (issue 24): :class:`LevelPlanner` (:mod:`~skyroute.route.level_planner`),
:class:`Route3D` (:mod:`~skyroute.route.route3d`), their exact 3D check and metrics
(:mod:`~skyroute.route.verify3d`). Coordinates are local metres [m]."""

from skyroute.route.checked import CheckedRoute, check_waypoints, checked_level_route, checked_route
from skyroute.route.level_planner import LevelPlanner
from skyroute.route.metrics import RouteMetrics, evaluate_route, route_clearance, route_collides
from skyroute.route.planner import Planner
from skyroute.route.route import Route, polyline_length
from skyroute.route.route3d import Route3D
from skyroute.route.verify import RouteVerification, Violation, verify_route
from skyroute.route.verify3d import RouteMetrics3D, evaluate_route_3d, verify_route_3d

__all__ = [
    "CheckedRoute",
    "LevelPlanner",
    "Planner",
    "Route",
    "Route3D",
    "RouteMetrics",
    "RouteMetrics3D",
    "RouteVerification",
    "Violation",
    "check_waypoints",
    "checked_level_route",
    "checked_route",
    "evaluate_route",
    "evaluate_route_3d",
    "polyline_length",
    "route_clearance",
    "route_collides",
    "verify_route",
    "verify_route_3d",
]
