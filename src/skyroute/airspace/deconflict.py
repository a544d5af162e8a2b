"""Strategic deconfliction: a route whose own volumes meet no intent of equal or higher priority.

ASTM F3548-21 lets a new operational intent intersect no volume of another intent of equal or
higher priority, in space *and* time. :func:`deconflict` plans A -> B, times it
(:class:`~skyroute.route.schedule.TimedRoute`), builds its own volumes
(:func:`~skyroute.airspace.conflict.own_volumes`) and looks for conflicts in the 4D index
(:class:`~skyroute.airspace.conflict.IntentIndex`). Ways out, each searched, the cheapest kept:

- **detour** around the volumes that conflict *while they are active*: each conflicting volume,
  grown by the flight's lateral and vertical buffers, becomes a temporary obstacle zone of the
  live airspace (:class:`~skyroute.airspace.live.LiveAirspace`) and the route is planned again;
  the new route's timing can meet other volumes, so this repeats (at most ``max_rounds``) until
  nothing conflicts. Only volumes the flight would meet in time are added: a volume whose window
  does not meet the flight changes nothing, so obstacles are time-dependent, not static.
  A volume whose altitude band misses the flight's cruise altitude is no obstacle at it (zones
  apply only within their vertical band), so the same mechanism serves levels.
- **later departure**, every ``step_s`` up to ``depart_within_s``: the unconstrained route
  delayed, and (when that still conflicts) the detour at that departure.

Candidates are compared by ``J + delay_cost * delay`` where ``J = integral of (1 + w r) ds`` is
the route's objective on the leaves' risk bounds of the airspace as it was before any intent
obstacle (:func:`~skyroute.route.smoothing.path_cost`; intents excluded, so routes compare like
for like) and waiting costs what flying would over the same time (``delay_cost`` = cruise speed, metres of
objective per second). When no candidate is free: :class:`ConflictError` names the intents, when
and where they block.

Every accepted route is checked again, independently of the planner, by the index's exact test.

What a query costs beyond the unconstrained plan (issue 25's target: at most 3x): the conflict
test is one vectorised pass over the 4D index (:meth:`~skyroute.airspace.conflict.IntentIndex.pairs`);
only volumes the flight meets in space *and* time become obstacles, added to the live airspace
incrementally inside one :meth:`~skyroute.airspace.live.LiveAirspace.trial`; the rounds that add
obstacles plan without refinement and only the conflict-free route is refined (then checked
again); objectives are computed only when two candidates must be compared.

Coordinates: the map's local metres; times UTC.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike

from skyroute._errors import InvalidInputError, NoRouteError
from skyroute.airspace.conflict import Buffers, Conflict, IntentIndex, OwnVolumes, own_volumes
from skyroute.airspace.live import LiveAirspace
from skyroute.common.validate import is_finite_number
from skyroute.map.geozone import VerticalLimit, Volume, Zone
from skyroute.route.refine import RefineOptions, auto_sample_m, refine_path
from skyroute.route.route import Route
from skyroute.route.route3d import Route3D
from skyroute.route.schedule import Schedule, TimedRoute, format_time
from skyroute.route.smoothing import path_cost

__all__ = ["ZONE_PREFIX", "ConflictError", "Deconfliction", "deconflict", "intent_obstacle", "no_way_out"]

log = logging.getLogger(__name__)

_GROW_M = 0.5
"""Extra margin [m] around an intent volume made an obstacle (on top of the flight's buffer)."""
ZONE_PREFIX = "intent:"
_AHEAD_M = 40.0
"""A detour's first round also makes obstacles of volumes this much farther [m] from the route
than its buffer ..."""
_AHEAD_S = 60.0
"""... and this much earlier or later [s] than its legs' windows (not those at the take-off or landing)."""


class ConflictError(NoRouteError):
    """No route within the allowed ways out avoids the intents of equal or higher priority.

    ``conflicts`` holds the conflicts of the best attempt (each names the intent, when, where).
    """

    def __init__(self, message: str, *, conflicts: Sequence[Conflict] = ()) -> None:
        self.conflicts = tuple(conflicts)
        super().__init__(message)


@dataclass(frozen=True, eq=False)
class Deconfliction:
    """A deconflicted flight.

    Attributes
    ----------
    route
        The planned route (local metres): a :class:`~skyroute.route.route.Route` at the flight's
        cruise altitude, or a :class:`~skyroute.route.route3d.Route3D` over flight levels
        (:func:`~skyroute.airspace.level_deconflict.deconflict_levels`).
    timed
        The route in space and time (take-off and landing included).
    volumes
        Its own volumes (what an operational intent publishes).
    delay_s
        Departure delay chosen [s] (0 = as requested).
    strategy
        ``"none"`` (nothing conflicted), ``"detour"``, ``"delay"`` or ``"delay+detour"``; for a 3D
        route also ``"level"`` (a route at another flight level).
    avoided
        Intent ids whose volumes the route detours around.
    objective
        ``J`` of the route on the map's field [m-equivalent].
    score
        ``objective + delay_cost * delay_s``, what the candidates were compared by.
    rounds
        Planning rounds spent (every plan counts).
    """

    route: Route | Route3D
    timed: TimedRoute
    volumes: OwnVolumes
    delay_s: float
    strategy: str
    avoided: tuple[str, ...]
    objective: float
    score: float
    rounds: int
    conflicts_seen: tuple[Conflict, ...] = field(default=())


def _obstacle_volume(index: IntentIndex, v: int, buffers: Buffers) -> Volume:
    local = shapely.buffer(index.shapes[v], buffers.lateral_m + _GROW_M, quad_segs=8)
    shape = index.projection.project_geometries(np.array([local], dtype=object), inverse=True)[0]
    lo, hi = index.altitude_m[v]
    lower = VerticalLimit(None if not math.isfinite(lo) else float(lo) - buffers.vertical_m - _GROW_M)
    upper = VerticalLimit(None if not math.isfinite(hi) else float(hi) + buffers.vertical_m + _GROW_M)
    if lower.value_m is None:
        lower = VerticalLimit(-1e4)
    return Volume(shape, lower=lower, upper=upper)


def intent_obstacle(index: IntentIndex, v: int | Sequence[int], buffers: Buffers) -> Zone:
    """Intent volume ``v`` (or volumes) grown by the flight's buffers, as a PROHIBITED zone
    (permanent: it is only ever added while the flight would meet it).

    The outline grows by ``buffers.lateral_m`` plus 0.5 m, the altitude band (above ground) by
    ``buffers.vertical_m`` plus 0.5 m each way: a route outside the zone has own volumes that
    miss the intent volume. Its identifier is ``intent:<intent id>#<volume index>`` (one volume),
    or ``intent:#<v>+<v>...`` for several volumes in one zone (one update of the live airspace:
    the volumes one detour round makes obstacles).
    """
    vs = [int(v)] if isinstance(v, int | np.integer) else [int(x) for x in v]
    if not vs:
        raise InvalidInputError("intent_obstacle needs at least one intent volume")
    its = [index.intents.intents[int(index.intents.volume_intent[x])] for x in vs]
    ids = sorted({it.id for it in its})
    ident = f"{ZONE_PREFIX}{its[0].id}#{vs[0]}" if len(vs) == 1 else f"{ZONE_PREFIX}#{'+'.join(map(str, vs))}"
    return Zone(
        identifier=ident,
        restriction="PROHIBITED",
        volumes=tuple(_obstacle_volume(index, x, buffers) for x in vs),
        name=f"operational intent {', '.join(ids)}",
        source=f"{index.intents.source}: intent {', '.join(str(it.index) for it in its)}",
    )


@dataclass
class _Search:
    live: LiveAirspace
    index: IntentIndex
    start: ArrayLike
    goal: ArrayLike
    schedule: Schedule
    altitude_m: float
    priority: int
    buffers: Buffers
    risk_weight: float
    plan_options: dict
    max_rounds: int
    rounds: int = 0
    objectives: dict[int, float] = field(default_factory=dict)
    start_field: Any = None  # the live field when the search starts (what refinement evaluates)
    start_leaves: Any = None  # (decomposition, per-leaf cost) when the search starts (what scores)
    own: dict[int, tuple[Route, OwnVolumes]] = field(default_factory=dict)
    refine_options: RefineOptions | None = None

    def timed(self, route: Route, delay_s: float) -> tuple[TimedRoute, OwnVolumes]:
        tr = TimedRoute.of(route.waypoints, self.schedule.delayed(delay_s), altitude_m=self.altitude_m)
        return tr, own_volumes(tr, self.buffers)

    def volumes(self, route: Route, delay_s: float) -> OwnVolumes:
        """The own volumes of ``route`` departing ``delay_s`` late: its outlines built once, the
        windows shifted (a later departure moves the flight in time only)."""
        held = self.own.get(id(route))
        if held is None or held[0] is not route:
            held = self.own[id(route)] = (route, self.timed(route, 0.0)[1])
        v = held[1]
        if not delay_s:
            return v
        shifted = v.time_s + float(delay_s)
        return OwnVolumes(shapes=v.shapes, altitude_m=v.altitude_m, time_s=shifted, leg=v.leg)

    def plan(self, *, refine: bool | None = None) -> Route:
        self.rounds += 1
        options = self.plan_options if refine is None else {**self.plan_options, "refine": refine}
        return self.live.plan(self.start, self.goal, **options)

    def legs_met(self, route: Route, delay_s: float) -> set[int]:
        """The legs of ``route``, departing ``delay_s`` late, whose own volumes meet a counted volume."""
        return set(self.index.pairs(self.volumes(route, delay_s), priority=self.priority)[0].tolist())

    def refined(self, route: Route) -> Route:
        """``route`` refined as a plan with the caller's options would refine it, without planning again.

        The same refinement as :meth:`skyroute.Planner.plan` (:func:`~skyroute.route.refine.refine_path`:
        its ends fixed, every segment kept in free leaves of the current decomposition, so outside
        every intent obstacle), against the field the flight was asked on (the live zones, not the
        intent obstacles: they are exclusions, not risk).
        """
        if route.refined or not self.refines:
            return route
        t0 = time.perf_counter()
        if self.refine_options is None:
            self.refine_options = RefineOptions(sample_m=auto_sample_m(self.start_field))
        planner = self.live.planner()
        way = refine_path(
            self.live.decomposition,
            route.waypoints,
            self.start_field,
            risk_weight=planner.risk_weight,
            options=self.refine_options,
        )
        length = float(np.hypot(*np.diff(way, axis=0).T).sum())
        return dataclasses.replace(
            route,
            waypoints=way,
            length_m=length,
            refined=True,
            refine_s=route.refine_s + time.perf_counter() - t0,
        )

    def nearby(self, route: Route, delay_s: float) -> set[int]:
        """Counted volumes within :data:`_AHEAD_M` of ``route``'s legs and :data:`_AHEAD_S` of their
        windows, away from the take-off and landing columns: made obstacles with the first
        conflicts, they save the rounds a detour beside the route would need to meet them one by one
        (they are still only volumes active about when the flight passes)."""
        tr = TimedRoute.of(route.waypoints, self.schedule.delayed(delay_s), altitude_m=self.altitude_m)
        b = self.buffers
        wide = own_volumes(
            tr, Buffers(lateral_m=b.lateral_m + _AHEAD_M, vertical_m=b.vertical_m, time_s=b.time_s + _AHEAD_S)
        )
        near = np.unique(self.index.pairs(wide, priority=self.priority)[1])
        if not len(near):
            return set()
        ends = shapely.points(np.asarray([route.waypoints[0], route.waypoints[-1]], dtype=np.float64))
        margin = b.lateral_m + _GROW_M + 1.0
        far = (
            np.minimum(
                shapely.distance(self.index.shapes[near], ends[0]),
                shapely.distance(self.index.shapes[near], ends[1]),
            )
            > margin
        )
        return set(near[far].tolist())

    def score(self, route: Route, delay_s: float) -> float:
        """``J`` + what waiting costs: ``J`` on the leaves of the airspace the search started on
        (intents excluded, every candidate alike; :func:`~skyroute.route.smoothing.path_cost`, an
        exact leaf walk on the cells' risk bounds), each route's once."""
        if id(route) not in self.objectives:
            dec, scale = self.start_leaves
            self.objectives[id(route)] = path_cost(dec, np.asarray(route.waypoints, dtype=np.float64), scale)
        return self.objectives[id(route)] + self.schedule.speed_m_s * delay_s

    def detour(
        self,
        delay_s: float,
        first: Route | None,
        *,
        preset: Sequence[int] = (),
        final: bool = False,
        beat: float | None = None,
        prune: float | None = None,
    ) -> _Candidate | None:
        """Plan around every volume met in time, repeatedly; None when no route remains.

        Every round plans without refinement (the search and smoothing only). ``preset`` intent
        volumes are obstacles from the start. With ``final``, or when the conflict-free route
        scores below ``beat`` (it will be the one delivered), it is refined (when the caller's
        options refine) in the same trial airspace and checked again like every round: the
        candidate is then ``finished``. A round whose search cost (``Route.cost``, which more
        obstacles never lower) reaches ``prune`` ends the attempt (None).
        """
        added: list[int] = []
        strategy = "delay+detour" if delay_s else "detour"
        with self.live.trial():  # the obstacles go again on leaving
            try:
                if preset:
                    self.live.add(intent_obstacle(self.index, preset, self.buffers))
                    added += list(preset)
                route = first if first is not None else self.plan(refine=False)
                obstacle_rounds = 0
                while True:
                    _, own = self.timed(route, delay_s)
                    _, found = self.index.pairs(own, priority=self.priority)
                    if not len(found):
                        done = route.refined or not self.refines
                        if not done and (final or (beat is not None and self.score(route, delay_s) < beat)):
                            final = True
                            route = self.refined(route)  # the one delivered; checked on the next pass
                            continue
                        return _Candidate(route, delay_s, strategy, tuple(added), finished=done)
                    new = sorted(set(found.tolist()) - set(added))
                    if not new or obstacle_rounds >= self.max_rounds:
                        return None  # met again although it is an obstacle: take-off or landing inside it
                    if obstacle_rounds == 0:  # those a detour beside this route would meet next
                        new = sorted(set(new) | (self.nearby(route, delay_s) - set(added)))
                    self.live.add(intent_obstacle(self.index, new, self.buffers))  # one update per round
                    added += new
                    obstacle_rounds += 1
                    route = self.plan(refine=False)
                    if prune is not None and route.cost >= prune:
                        return None  # the search's cost only grows with obstacles: waiting is cheaper
            except (NoRouteError, InvalidInputError):
                # the base route was planned from the same points, so this is the obstacles' doing:
                # no free path, or an end point inside an intent volume made an obstacle
                return None

    def finish(self, c: _Candidate) -> _Candidate | None:
        """The candidate as delivered: planned with refinement (when the options refine), checked.

        A refined route may meet a volume its unrefined plan missed: then it detours at the same
        departure (``"detour"`` or ``"delay+detour"``). None when that fails.
        """
        if c.finished or not self.refines:
            return c
        if not c.volumes:
            route = self.refined(c.route)
            if not self.legs_met(route, c.delay_s):
                return _Candidate(route, c.delay_s, c.strategy, (), finished=True)
            return self.detour(c.delay_s, route, final=True)
        return self.detour(c.delay_s, None, preset=c.volumes, final=True)

    @property
    def refines(self) -> bool:
        """Whether a plan with the caller's options refines (so an unrefined plan is not final)."""
        option = self.plan_options.get("refine")
        if option is not None:
            return bool(option)
        smooth = bool(self.plan_options.get("smooth", True))
        return smooth and bool(getattr(self.live.planner(), "refine", False))


@dataclass(frozen=True, eq=False)
class _Candidate:
    route: Route
    delay_s: float
    strategy: str
    volumes: tuple[int, ...]  # intent volumes made obstacles
    finished: bool = False  # planned as delivered (refined when the options refine) and checked


def deconflict(
    live: LiveAirspace,
    start: ArrayLike,
    goal: ArrayLike,
    index: IntentIndex,
    schedule: Schedule,
    *,
    altitude_m: float,
    priority: int = 0,
    depart_within_s: float = 0.0,
    step_s: float = 60.0,
    buffers: Buffers | None = None,
    risk_weight: float = 6.0,
    max_rounds: int = 8,
    plan_options: dict | None = None,
    progress: Callable[[str], None] | None = None,
) -> Deconfliction:
    """Plan ``start`` -> ``goal`` (x, y) [m] with own volumes free of conflicting intents.

    Parameters
    ----------
    live
        The map's live airspace (its zones apply; intent obstacles are added and removed again).
    index
        Others' intents on this map (:class:`~skyroute.airspace.conflict.IntentIndex`).
    schedule
        Requested departure and speeds.
    altitude_m
        Cruise altitude above ground [m] (take-off and landing are vertical legs to it).
    priority
        This flight's priority: intents of equal or higher priority are avoided.
    depart_within_s
        How much later than requested the flight may leave [s] (0: not at all).
    step_s
        Departure delays tried: every ``step_s`` seconds up to ``depart_within_s``.
    buffers
        Own volumes' navigation and timing buffers (None: the documented defaults, ``Buffers()``).
    risk_weight
        ``w`` of the objective used to compare candidates.
    max_rounds
        Planning rounds per detour attempt.
    plan_options
        Passed to :meth:`skyroute.Planner.plan` (``snap_m``, ``suboptimality``...).

    Raises
    ------
    ConflictError
        When every candidate conflicts; its message names the conflicting intents.
    NoRouteError
        When no route exists at all (without intents).
    InvalidInputError
        For out-of-range options.
    """
    if not (is_finite_number(depart_within_s) and 0 <= depart_within_s <= 7 * 86400):
        raise InvalidInputError(f"depart_within_s must be in [0, 7 days], got {depart_within_s!r}")
    if not (is_finite_number(step_s) and step_s > 0):
        raise InvalidInputError(f"step_s must be > 0 s, got {step_s!r}")
    if not (isinstance(priority, int) and not isinstance(priority, bool)):
        raise InvalidInputError(f"priority must be an integer, got {priority!r}")
    say = progress or (lambda _msg: None)
    s = _Search(
        live,
        index,
        start,
        goal,
        schedule,
        float(altitude_m),
        priority,
        Buffers() if buffers is None else buffers,
        float(risk_weight),
        dict(plan_options or {}),
        int(max_rounds),
        start_field=live.field,
        start_leaves=(live.decomposition, live.planner().scale),
    )
    # every candidate is planned without refinement and compared like for like; only the one
    # delivered is refined (and checked again): refinement is most of a query's time
    base = s.plan(refine=False)  # NoRouteError here: no route even without intents
    candidates: list[_Candidate] = []
    met = s.legs_met(base, 0.0)
    if not met:
        candidates.append(_Candidate(base, 0.0, "none", ()))
    else:
        say("intents conflict: trying a detour and later departures")
        delays = [float(d) for d in np.arange(step_s, depart_within_s + 1e-9, step_s)]
        takeoff_met: dict[float, bool] = {0.0: 0 in met}
        waiting = None
        for d in delays:  # the first later departure with nothing in the way (index look-ups only)
            legs = s.legs_met(base, d)
            takeoff_met[d] = 0 in legs
            if not legs:
                waiting = _Candidate(base, d, "delay", ())
                break
        # a detour cannot help while the take-off column itself meets an intent
        if not takeoff_met[0.0]:
            if waiting is None:
                hit = s.detour(0.0, base, beat=math.inf)
            else:
                wait_cost = schedule.speed_m_s * waiting.delay_s
                hit = s.detour(0.0, base, beat=s.score(base, 0.0) + wait_cost, prune=base.cost + wait_cost)
            if hit is not None:
                candidates.append(hit)
        if waiting is not None:
            candidates.append(waiting)
        if not candidates:
            say("no way out at the requested time: trying later departures with detours")
            for d in delays:
                if takeoff_met.get(d, False):
                    continue
                hit = s.detour(d, base, beat=math.inf)
                if hit is not None:
                    candidates.append(hit)
                    break
    chosen = None
    ranked = candidates
    if len(candidates) > 1:  # scored only when there is a choice
        ranked = sorted(candidates, key=lambda c: (s.score(c.route, c.delay_s), c.delay_s))
    for c in ranked:
        chosen = s.finish(c)
        if chosen is not None:
            break
    _, own = s.timed(base, 0.0)
    best_conflicts = index.conflicts(own, priority=priority) if met else []
    if chosen is None:
        raise no_way_out(best_conflicts, priority=priority, depart_within_s=depart_within_s)
    route, delay, strategy = chosen.route, chosen.delay_s, chosen.strategy
    owners = {int(index.intents.volume_intent[v]) for v in chosen.volumes}
    avoided = tuple(sorted({index.intents.intents[i].id for i in owners}))
    objective = s.score(route, 0.0)
    timed, own = s.timed(route, delay)
    left = index.conflicts(own, priority=priority)
    if left:  # never expected: the detour loop stops only when nothing conflicts
        msg = f"internal check: the chosen route still meets {left[0].describe()}"
        raise ConflictError(msg, conflicts=left)
    log.info(
        "deconflicted by %s: departs %s (delay %.0f s), J %.1f, %d planning rounds",
        strategy,
        format_time(timed.schedule.depart),
        delay,
        objective,
        s.rounds,
    )
    return Deconfliction(
        route=route,
        timed=timed,
        volumes=own,
        delay_s=delay,
        strategy=strategy,
        avoided=avoided,
        objective=objective,
        score=objective + schedule.speed_m_s * delay,
        rounds=s.rounds,
        conflicts_seen=tuple(best_conflicts),
    )


def no_way_out(conflicts: Sequence[Conflict], *, priority: int, depart_within_s: float) -> ConflictError:
    """The error of a flight with no way out: one line naming the intents, when and where they block."""
    ids = sorted({c.intent_id for c in conflicts})
    first = sorted(conflicts, key=lambda c: c.start)[:3]
    window = f" within {depart_within_s:g} s of the departure" if depart_within_s else ""
    return ConflictError(
        f"no conflict-free route{window}: {len(ids)} intent(s) of priority >= {priority} block it: "
        + "; ".join(c.describe() for c in first)
        + (f" (and {len(conflicts) - 3} more conflicts)" if len(conflicts) > 3 else ""),
        conflicts=conflicts,
    )
