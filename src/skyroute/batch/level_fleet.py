"""A batch of 3D routes as a fleet: each deconflicted against others' intents and the earlier flights.

``skyroute batch --levels ... --intents FILE`` plans the requests in request order (as
:mod:`skyroute.batch.fleet` does at one altitude): each request's departure (``depart``
column, default ``--depart``) and priority (``priority``, default ``--priority``) are read by
:func:`~skyroute.batch.fleet.request_schedule`; the route is planned by
:func:`~skyroute.airspace.level_deconflict.deconflict_levels` (level change, detour, later
departure), passed through the checked-route step
(:func:`skyroute.route.checked.check_level_route`: rounded, verified in 3D, measured, timed) and
its own volumes checked once more against every intent; an accepted flight then becomes an
operational intent of priority :data:`~skyroute.batch.fleet.FLEET_PRIORITY` every later request
avoids, so the fleet never conflicts with itself.

Coordinates: the map's local metres; WGS84 (lon, lat) in the intents; times UTC.
"""

from __future__ import annotations

from typing import Any

from skyroute.airspace.conflict import Buffers, IntentIndex, own_volumes
from skyroute.airspace.deconflict import ConflictError
from skyroute.airspace.flight import deconfliction_properties
from skyroute.airspace.intent import IntentSet, merge, read_intents
from skyroute.airspace.level_deconflict import ObstaclePlanners, deconflict_levels
from skyroute.export.intent import intent_details
from skyroute.route.checked import CheckedRoute, check_level_route
from skyroute.route.schedule import Schedule

from .fleet import _fleet_intent, request_schedule
from .request import BatchRequest

__all__ = ["LevelFleet"]


class LevelFleet:
    """Others' intents and the fleet's accepted 3D flights, and the deconfliction of the next request.

    Parameters
    ----------
    intents
        Others' operational intents (:func:`~skyroute.airspace.intent.read_intents`).
    projection
        The map's :class:`~skyroute.map.projection.LocalProjection`.
    schedule
        Speeds, and the departure of requests without a ``depart``.
    priority
        Priority of requests without a ``priority``.
    depart_within_s, buffers
        As in :func:`~skyroute.airspace.level_deconflict.deconflict_levels`.
    ground_wgs84_m
        Ground height above the WGS84 ellipsoid [m]; None: intent volumes span every altitude
        (the fleet's own intents are then written with ground 0).
    """

    def __init__(
        self,
        intents: IntentSet,
        projection: Any,
        *,
        schedule: Schedule,
        priority: int = 0,
        depart_within_s: float = 0.0,
        buffers: Buffers | None = None,
        ground_wgs84_m: float | None = None,
    ) -> None:
        self.base = intents
        self.projection = projection
        self.schedule = schedule
        self.priority = int(priority)
        self.depart_within_s = float(depart_within_s)
        self.buffers = Buffers() if buffers is None else buffers
        self.ground_wgs84_m = ground_wgs84_m
        self.index = IntentIndex(intents, projection, ground_wgs84_m=ground_wgs84_m)
        self._fleet: list[dict[str, Any]] = []
        self._obstacles: dict[int, ObstaclePlanners] = {}

    def _planners(self, planner: Any) -> ObstaclePlanners:
        held = self._obstacles.get(id(planner))
        if held is None or held.base is not planner:
            held = self._obstacles[id(planner)] = ObstaclePlanners(planner)
        return held

    def plan(
        self, request: BatchRequest, planner: Any, start: Any, goal: Any, *, smooth: bool = True
    ) -> CheckedRoute:
        """Deconflict, check and accept one request (start, goal (x, y) [m]); its properties end with
        ``deconfliction``.

        Raises
        ------
        ConflictError
            When no way out exists (the message names the intents); nothing is accepted.
        InvalidInputError, NoRouteError, UnsafeRouteError
            As :func:`~skyroute.airspace.level_deconflict.deconflict_levels` and the checked step.
        """
        schedule, priority = request_schedule(request, self.schedule, self.priority)
        d = deconflict_levels(
            self._planners(planner),
            start,
            goal,
            self.index,
            schedule,
            priority=priority,
            depart_within_s=self.depart_within_s,
            buffers=self.buffers,
            smooth=smooth,
        )
        tail = deconfliction_properties(d, priority=priority, intents=len(self.index.intents))
        checked = check_level_route(
            d.route, planner.airspace, names=("start", "goal"), tail=tail, schedule=d.timed.schedule
        )
        assert checked.timed is not None
        own = own_volumes(checked.timed, self.buffers)
        left = self.index.conflicts(own, priority=priority)
        if left:  # the written (rounded) route: never expected to differ from the planned one
            raise ConflictError(f"the written route meets {left[0].describe()}", conflicts=left)
        ground = 0.0 if self.ground_wgs84_m is None else float(self.ground_wgs84_m)
        details = intent_details(own, self.projection, ground_wgs84_m=ground, priority=0)
        self._fleet.append(_fleet_intent(request.id, details, own))
        fleet = read_intents(self._fleet, name="the batch's accepted flights")
        every = merge([self.base, fleet])
        self.index = IntentIndex(every, self.projection, ground_wgs84_m=self.ground_wgs84_m)
        return checked
