"""Strategic deconfliction of 3D routes over flight levels: detour, level change, later departure.

The 3D counterpart of :func:`~skyroute.airspace.deconflict.deconflict` (issue 25, item 4, with the
flight levels of issue 24). :func:`deconflict_levels` plans A -> B with a
:class:`~skyroute.route.level_planner.LevelPlanner`, times it
(:class:`~skyroute.route.schedule.TimedRoute`: cruise speed on the horizontal legs, climb and
descent rates on the vertical ones), builds its own volumes
(:func:`~skyroute.airspace.conflict.own_volumes`: each leg's altitude band follows the 3D route)
and looks for conflicts in the 4D index. The ways out, each searched, the cheapest kept:

- **level change** (``"level"``): the best route that cruises at one other level of the stack
  (:meth:`~skyroute.route.level_planner.LevelPlanner.plan_single_level`), as it is;
- **detour** (``"detour"``): every intent volume the flight would meet *while it is active*,
  grown by the flight's buffers, becomes a PROHIBITED zone in its own altitude band; the levels
  it covers are cut again (:func:`~skyroute.map.level_airspace.level_airspace`; a level it does
  not reach keeps its decomposition) and the 3D search runs again, so it goes around the volume,
  or over or under it by a level change, whichever is cheaper; repeated (at most ``max_rounds``)
  until nothing conflicts. The route's ``levels_m`` say which levels it flies;
- **later departure** (``"delay"``), every ``step_s`` up to ``depart_within_s``: the
  unconstrained route delayed, and when no other way out exists the detour at each later
  departure (``"delay+detour"``).

Candidates are compared by ``J + delay_cost * delay``, ``J`` being the route's objective on the
airspace without intents (:func:`~skyroute.route.verify3d.evaluate_route_3d`: risk-weighted
length plus the climb and descent costs) and ``delay_cost`` the cruise speed (waiting costs what
flying would). Each level's decomposition for a set of obstacle zones is kept
(:class:`ObstaclePlanners`), so repeated rounds and queries with the same obstacles decompose
nothing new.

Coordinates: the map's local metres; altitudes above ground; times UTC.
"""

from __future__ import annotations

import logging
import math
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from skyroute._errors import InvalidInputError, NoRouteError
from skyroute.airspace.conflict import Buffers, IntentIndex, OwnVolumes, own_volumes
from skyroute.airspace.deconflict import (
    ZONE_PREFIX,
    ConflictError,
    Deconfliction,
    intent_obstacle,
    no_way_out,
)
from skyroute.common.validate import is_finite_number
from skyroute.decomposition.open_sky import one_cell_decomposition
from skyroute.decomposition.quadtree import Decomposition, decompose
from skyroute.map.geozone import Zone
from skyroute.map.level_airspace import LevelAirspace, level_airspace
from skyroute.route.level_planner import LevelPlanner
from skyroute.route.route3d import Route3D
from skyroute.route.schedule import Schedule, TimedRoute, format_time
from skyroute.route.verify3d import evaluate_route_3d

__all__ = ["ObstaclePlanners", "deconflict_levels"]

log = logging.getLogger(__name__)

_MAX_CACHED = 64
"""Level decompositions with obstacles kept per :class:`ObstaclePlanners` (least recently used dropped)."""


class ObstaclePlanners:
    """Level planners of one map and stack with extra obstacle zones, each level cut once per zone set.

    Parameters
    ----------
    planner
        The planner without extra zones (its airspace from
        :func:`~skyroute.map.level_airspace.level_airspace`, not a saved level build whose zones
        are baked into its fields).

    Raises
    ------
    InvalidInputError
        For a saved level build with zones (its zones cannot be cut again).
    """

    def __init__(self, planner: LevelPlanner) -> None:
        if not isinstance(planner, LevelPlanner):
            raise InvalidInputError(f"planner must be a LevelPlanner, got {type(planner).__name__}")
        air = planner.airspace
        if any(air.zones_applied) and not air.zones:
            raise InvalidInputError(
                "this airspace's zones are baked into its fields (a saved level build): deconflict on "
                "the map file's airspace"
            )
        self.base = planner
        like = planner.decompositions[0]
        self._options = {"min_cell_m": float(like.min_cell_m), "bound": like.bound, "zones": like.zone_bounds}
        self._decs: OrderedDict[tuple[float, tuple[str, ...]], Decomposition] = OrderedDict()
        for z, applied, dec in zip(air.levels, air.zones_applied, planner.decompositions, strict=True):
            self._decs[(float(z), tuple(applied))] = dec

    def airspace(self, extra: Sequence[Zone]) -> LevelAirspace:
        """The base airspace with ``extra`` zones too (same map, stack, time, ground, authorisations)."""
        air = self.base.airspace
        return level_airspace(
            air.city,
            air.levels,
            zones=(*air.zones, *extra),
            at=air.at,
            ground=air.ground,
            authorisations=air.authorisations,
            repulsion=air.repulsion,
        )

    def planner(self, extra: Sequence[Zone]) -> LevelPlanner:
        """A :class:`~skyroute.route.level_planner.LevelPlanner` of the airspace with ``extra`` zones."""
        if not extra:
            return self.base
        air = self.airspace(extra)
        o = self._options
        decs: list[Decomposition | None] = []
        for z, applied, f in zip(air.levels, air.zones_applied, air.fields, strict=True):
            key = (float(z), tuple(applied))
            dec = self._decs.get(key)
            if dec is None and f is not None:
                dec = decompose(
                    f, extent=air.extent, zones=o["zones"], min_cell_m=o["min_cell_m"], bound=o["bound"]
                )
                self._decs[key] = dec
                while len(self._decs) > _MAX_CACHED:
                    self._decs.popitem(last=False)
            elif dec is not None:
                self._decs.move_to_end(key)
            decs.append(dec)
        like = next((d for d in decs if d is not None), self.base.decompositions[0])
        full = [
            d
            if d is not None
            else one_cell_decomposition(
                like, air.extent, min_cell_m=o["min_cell_m"], zone_bounds=o["zones"], bound=o["bound"]
            )
            for d in decs
        ]
        b = self.base
        return LevelPlanner(
            air,
            min_cell_m=o["min_cell_m"],
            bound=o["bound"],
            zones=o["zones"],
            risk_weight=b.risk_weight,
            vertical=b.vertical,
            decompositions=full,
        )


@dataclass
class _Search:
    planners: ObstaclePlanners
    index: IntentIndex
    start: Any
    goal: Any
    schedule: Schedule
    priority: int
    buffers: Buffers
    smooth: bool
    refine: bool
    max_rounds: int
    rounds: int = 0

    def timed(self, route: Route3D, delay_s: float) -> tuple[TimedRoute, OwnVolumes]:
        tr = TimedRoute.of(route.waypoints, self.schedule.delayed(delay_s))
        return tr, own_volumes(tr, self.buffers)

    def conflicts(self, route: Route3D, delay_s: float) -> list[int]:
        """The intent volumes the route's own volumes meet, departing ``delay_s`` late."""
        _, volumes = self.index.pairs(self.timed(route, delay_s)[1], priority=self.priority)
        return sorted(set(volumes.tolist()))

    def plan(self, planner: LevelPlanner) -> Route3D:
        self.rounds += 1
        return planner.plan(self.start, self.goal, smooth=self.smooth, refine=self.refine)

    def objective(self, route: Route3D) -> float:
        return float(evaluate_route_3d(route, self.planners.base.airspace).objective)

    def levels(self, base: Route3D) -> list[Route3D]:
        """The single-level routes at the stack's levels, other than ``base`` itself."""
        out = []
        for z in self.planners.base.airspace.levels:
            if base.levels_m == (float(z),):
                continue
            self.rounds += 1
            try:
                lp = self.planners.base
                out.append(lp.plan_single_level(self.start, self.goal, float(z), smooth=self.smooth))
            except (NoRouteError, InvalidInputError):
                continue  # that level cannot be reached at an end, or has no route
        return out

    def detour(self, delay_s: float, first: Route3D | None) -> tuple[Route3D, list[str]] | None:
        """Plan around every volume met in time, repeatedly; None when no route remains."""
        added: dict[int, Zone] = {}
        try:
            route = first if first is not None else self.plan(self.planners.base)
            for _ in range(self.max_rounds + 1):
                found = self.conflicts(route, delay_s)
                if not found:
                    return route, [z.identifier for z in added.values()]
                new = sorted(set(found) - set(added))
                if not new:  # met again although it is an obstacle: take-off or landing inside it
                    return None
                for v in new:
                    added[v] = intent_obstacle(self.index, v, self.buffers)
                route = self.plan(self.planners.planner(list(added.values())))
            return None
        except (NoRouteError, InvalidInputError):
            # the base route was planned from the same points: the obstacles' doing (no free path,
            # or an end point whose column meets an intent volume made an obstacle)
            return None


def deconflict_levels(
    planner: LevelPlanner | ObstaclePlanners,
    start: ArrayLike,
    goal: ArrayLike,
    index: IntentIndex,
    schedule: Schedule,
    *,
    priority: int = 0,
    depart_within_s: float = 0.0,
    step_s: float = 60.0,
    buffers: Buffers | None = None,
    smooth: bool = True,
    refine: bool = False,
    max_rounds: int = 8,
    progress: Callable[[str], None] | None = None,
) -> Deconfliction:
    """Plan a 3D route ``start`` -> ``goal`` (x, y) [m] whose own volumes meet no conflicting intent.

    Parameters
    ----------
    planner
        The level planner of the map's airspace without intents, or its
        :class:`ObstaclePlanners` (to keep the obstacle decompositions between calls).
    start, goal
        Take-off and landing points (x, y) [m, local metres].
    index
        Others' intents on this map (:class:`~skyroute.airspace.conflict.IntentIndex`).
    schedule
        Requested departure and speeds (climb and descent rates time the vertical legs).
    priority, depart_within_s, step_s, buffers, max_rounds
        As in :func:`~skyroute.airspace.deconflict.deconflict`.
    smooth, refine
        As :meth:`~skyroute.route.level_planner.LevelPlanner.plan`.
    progress
        Called with one line per way out tried.

    Returns
    -------
    Deconfliction
        Its ``route`` a :class:`~skyroute.route.route3d.Route3D`; ``strategy`` one of ``"none"``,
        ``"level"``, ``"detour"``, ``"delay"``, ``"delay+detour"``.

    Raises
    ------
    ConflictError
        When every candidate conflicts; its message names the intents, when and where they block.
    InvalidInputError, NoRouteError
        As :meth:`~skyroute.route.level_planner.LevelPlanner.plan` (without intents), or for
        out-of-range options.
    """
    if not (is_finite_number(depart_within_s) and 0 <= depart_within_s <= 7 * 86400):
        raise InvalidInputError(f"depart_within_s must be in [0, 7 days], got {depart_within_s!r}")
    if not (is_finite_number(step_s) and step_s > 0):
        raise InvalidInputError(f"step_s must be > 0 s, got {step_s!r}")
    if not (isinstance(priority, int) and not isinstance(priority, bool)):
        raise InvalidInputError(f"priority must be an integer, got {priority!r}")
    if not isinstance(schedule, Schedule):
        raise InvalidInputError(f"schedule must be a Schedule, got {type(schedule).__name__}")
    planners = planner if isinstance(planner, ObstaclePlanners) else ObstaclePlanners(planner)
    buffers = Buffers() if buffers is None else buffers
    say = progress or (lambda _msg: None)
    s = _Search(
        planners, index, start, goal, schedule, priority, buffers, bool(smooth), bool(refine), int(max_rounds)
    )
    base = s.plan(planners.base)  # errors here: no route even without intents
    delay_cost = schedule.speed_m_s
    candidates: list[tuple[float, float, str, Route3D, tuple[str, ...]]] = []

    def offer(route: Route3D, delay: float, strategy: str, avoided: Sequence[str]) -> float:
        score = s.objective(route) + delay_cost * delay
        candidates.append((score, delay, strategy, route, tuple(avoided)))
        return score

    first = s.conflicts(base, 0.0)
    if not first:
        offer(base, 0.0, "none", ())
    else:
        say(
            f"{len({int(index.intents.volume_intent[v]) for v in first})} intents conflict: trying other "
            "levels and a detour"
        )
        for r in s.levels(base):
            if not s.conflicts(r, 0.0):
                offer(r, 0.0, "level", ())
        hit = s.detour(0.0, base)
        if hit is not None:
            offer(hit[0], 0.0, "detour", _ids(hit[1]))
        j_base = s.objective(base)
        best = min((c[0] for c in candidates), default=math.inf)
        delays = [float(d) for d in np.arange(step_s, depart_within_s + 1e-9, step_s)]
        for d in delays:
            if j_base + delay_cost * d >= best:
                break  # no later departure can beat what we have
            if not s.conflicts(base, d):
                best = min(best, offer(base, d, "delay", ()))
                break
        if not candidates:
            say("no way out at the requested time: trying later departures with detours")
            for d in delays:
                hit = s.detour(d, base)
                if hit is not None:
                    offer(hit[0], d, "delay+detour", _ids(hit[1]))
                    break
    seen = index.conflicts(s.timed(base, 0.0)[1], priority=priority) if first else []
    if not candidates:
        raise no_way_out(seen, priority=priority, depart_within_s=depart_within_s)
    score, delay, strategy, route, avoided = min(candidates, key=lambda c: (c[0], c[1]))
    timed, own = s.timed(route, delay)
    left = index.conflicts(own, priority=priority)
    if left:  # never expected: every candidate was checked free
        msg = f"internal check: the chosen route still meets {left[0].describe()}"
        raise ConflictError(msg, conflicts=left)
    log.info(
        "3D route deconflicted by %s: departs %s (delay %.0f s), levels %s, J %.1f, %d planning rounds",
        strategy,
        format_time(timed.schedule.depart),
        delay,
        route.levels_m,
        score - delay_cost * delay,
        s.rounds,
    )
    return Deconfliction(
        route=route,
        timed=timed,
        volumes=own,
        delay_s=delay,
        strategy=strategy,
        avoided=avoided,
        objective=score - delay_cost * delay,
        score=score,
        rounds=s.rounds,
        conflicts_seen=tuple(seen),
    )


def _ids(zone_ids: Sequence[str]) -> tuple[str, ...]:
    return tuple(sorted({z[len(ZONE_PREFIX) :].rsplit("#", 1)[0] for z in zone_ids}))
