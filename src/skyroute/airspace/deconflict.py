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

Candidates are compared by ``J + delay_cost * delay`` where ``J = length + w * cumulative risk``
is the route's objective on the map's field (intents excluded, so routes compare like for like)
and waiting costs what flying would over the same time (``delay_cost`` = cruise speed, metres of
objective per second). When no candidate is free: :class:`ConflictError` names the intents, when
and where they block.

Every accepted route is checked again, independently of the planner, by the index's exact test.
Coordinates: the map's local metres; times UTC.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import ArrayLike

from skyroute._errors import InvalidInputError, NoRouteError
from skyroute.airspace.conflict import Buffers, Conflict, IntentIndex, OwnVolumes, own_volumes
from skyroute.airspace.live import LiveAirspace
from skyroute.common.validate import is_finite_number
from skyroute.map.geozone import VerticalLimit, Volume, Zone
from skyroute.route.metrics import evaluate_route
from skyroute.route.route import Route
from skyroute.route.route3d import Route3D
from skyroute.route.schedule import Schedule, TimedRoute, format_time

__all__ = ["ZONE_PREFIX", "ConflictError", "Deconfliction", "deconflict", "intent_obstacle", "no_way_out"]

log = logging.getLogger(__name__)

_GROW_M = 0.5
"""Extra margin [m] around an intent volume made an obstacle (on top of the flight's buffer)."""
ZONE_PREFIX = "intent:"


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


def _objective(way: ArrayLike, live: LiveAirspace, risk_weight: float) -> float:
    m = evaluate_route(way, live.city.field)
    return float(m.length_m + risk_weight * m.cumulative_risk)


def intent_obstacle(index: IntentIndex, v: int, buffers: Buffers) -> Zone:
    """Intent volume ``v`` grown by the flight's buffers, as a PROHIBITED zone (permanent: it is
    only ever added while the flight would meet it).

    The outline grows by ``buffers.lateral_m`` plus 0.5 m, the altitude band (above ground) by
    ``buffers.vertical_m`` plus 0.5 m each way: a route outside the zone has own volumes that
    miss the intent volume. Its identifier is ``intent:<intent id>#<volume index>``.
    """
    it = index.intents.intents[int(index.intents.volume_intent[v])]
    local = shapely.buffer(index.shapes[v], buffers.lateral_m + _GROW_M, quad_segs=8)
    shape = index.projection.project_geometries(np.array([local], dtype=object), inverse=True)[0]
    lo, hi = index.altitude_m[v]
    lower = VerticalLimit(None if not math.isfinite(lo) else float(lo) - buffers.vertical_m - _GROW_M)
    upper = VerticalLimit(None if not math.isfinite(hi) else float(hi) + buffers.vertical_m + _GROW_M)
    if lower.value_m is None:
        lower = VerticalLimit(-1e4)
    return Zone(
        identifier=f"{ZONE_PREFIX}{it.id}#{v}",
        restriction="PROHIBITED",
        volumes=(Volume(shape, lower=lower, upper=upper),),
        name=f"operational intent {it.id}",
        source=f"{index.intents.source}: intent {it.index}",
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

    def timed(self, route: Route, delay_s: float) -> tuple[TimedRoute, OwnVolumes]:
        tr = TimedRoute.of(route.waypoints, self.schedule.delayed(delay_s), altitude_m=self.altitude_m)
        return tr, own_volumes(tr, self.buffers)

    def plan(self) -> Route:
        self.rounds += 1
        return self.live.plan(self.start, self.goal, **self.plan_options)

    def detour(self, delay_s: float, first: Route | None) -> tuple[Route, list[str], list[Conflict]] | None:
        """Plan around every volume met in time, repeatedly; None when no route remains."""
        added: list[str] = []
        seen: list[Conflict] = []
        with self.live.trial():  # the obstacles go again on leaving
            try:
                route = first if first is not None else self.plan()
                for _ in range(self.max_rounds):
                    _, own = self.timed(route, delay_s)
                    found = self.index.conflicts(own, priority=self.priority)
                    if not found:
                        return route, added, seen
                    seen += found
                    new = sorted({c.volume for c in found} - {int(z.rsplit("#", 1)[1]) for z in added})
                    if not new:  # met again although it is an obstacle: take-off or landing inside it
                        return None
                    added += self.live.add_many(intent_obstacle(self.index, v, self.buffers) for v in new)
                    route = self.plan()
                return None
            except (NoRouteError, InvalidInputError):
                # the base route was planned from the same points, so this is the obstacles' doing:
                # no free path, or an end point inside an intent volume made an obstacle
                return None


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
    buffers: Buffers = Buffers(),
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
        Own volumes' navigation and timing buffers.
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
        live, index, start, goal, schedule, float(altitude_m), priority, buffers, float(risk_weight),
        dict(plan_options or {}), int(max_rounds),
    )  # fmt: skip
    base = s.plan()  # NoRouteError here: no route even without intents
    delay_cost = schedule.speed_m_s
    candidates: list[tuple[float, float, str, Route, tuple[str, ...]]] = []
    best_conflicts: list[Conflict] = []

    def offer(route: Route, delay: float, strategy: str, avoided: Sequence[str]) -> None:
        j = _objective(route.waypoints, live, s.risk_weight)
        candidates.append((j + delay_cost * delay, delay, strategy, route, tuple(avoided)))

    _, own = s.timed(base, 0.0)
    first = index.conflicts(own, priority=priority)
    if not first:
        offer(base, 0.0, "none", ())
    else:
        best_conflicts = first
        say(f"{len({c.intent_id for c in first})} intents conflict: trying a detour")
        hit = s.detour(0.0, base)
        if hit is not None:
            offer(hit[0], 0.0, "detour", _ids(hit[1]))
        j_base = _objective(base.waypoints, live, s.risk_weight)
        best_score = min((c[0] for c in candidates), default=math.inf)
        delays = np.arange(step_s, depart_within_s + 1e-9, step_s)
        for d in delays:
            d = float(d)
            if j_base + delay_cost * d >= best_score:
                break  # no later departure can beat what we have
            _, own = s.timed(base, d)
            if not index.conflicts(own, priority=priority, first_only=True):
                offer(base, d, "delay", ())
                break
        best_score = min((c[0] for c in candidates), default=math.inf)
        if not candidates:
            say("no detour at the requested time: trying later departures with detours")
            for d in delays:
                d = float(d)
                if j_base + delay_cost * d >= best_score:
                    break
                hit = s.detour(d, None)
                if hit is not None:
                    offer(hit[0], d, "delay+detour", _ids(hit[1]))
                    break
    if not candidates:
        raise no_way_out(best_conflicts, priority=priority, depart_within_s=depart_within_s)
    score, delay, strategy, route, avoided = min(candidates, key=lambda c: (c[0], c[1]))
    timed, own = s.timed(route, delay)
    left = index.conflicts(own, priority=priority)
    if left:  # never expected: the detour loop stops only when nothing conflicts
        raise ConflictError(f"internal check: the chosen route still meets {left[0].describe()}", conflicts=left)
    log.info(
        "deconflicted by %s: departs %s (delay %.0f s), J %.1f, %d planning rounds",
        strategy, format_time(timed.schedule.depart), delay, score - delay_cost * delay, s.rounds,
    )  # fmt: skip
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


def _ids(zone_ids: Sequence[str]) -> tuple[str, ...]:
    return tuple(sorted({z[len(ZONE_PREFIX):].rsplit("#", 1)[0] for z in zone_ids}))
