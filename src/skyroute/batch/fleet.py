"""A batch as a fleet: each request deconflicted against others' intents and the fleet's earlier flights.

``skyroute batch ... --intents FILE`` plans the requests *in request order* in this process
(deconfliction is sequential: each accepted flight's own volumes become an operational intent
that every later request must avoid, so a fleet never conflicts with itself). Each request
takes its departure from a ``depart`` column/property (RFC 3339; default: the batch's
``--depart``) and its priority from ``priority`` (an integer; default the batch's). The fleet's
own intents are avoided whatever the requests' priorities (they get :data:`FLEET_PRIORITY`).

Each route is planned by :func:`~skyroute.airspace.deconflict.deconflict` on the map's
:class:`~skyroute.airspace.live.LiveAirspace`, then passed through the one checked-route step
(:func:`skyroute.route.checked.check_waypoints`: rounded, verified exactly, measured, timed)
and its own volumes checked once more against every intent. A result carries the schedule
(``depart``, ``arrive``, ``times``...) and the ``deconfliction`` outcome in ``properties``; a
request with no way out gets status ``no_route`` and the error naming the intents.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from skyroute._errors import NoRouteError, SkyrouteError, UnsafeRouteError
from skyroute.airspace.conflict import Buffers, IntentIndex, own_volumes
from skyroute.airspace.deconflict import ConflictError, deconflict
from skyroute.airspace.flight import deconfliction_properties
from skyroute.airspace.intent import IntentSet, merge, read_intents
from skyroute.airspace.live import LiveAirspace
from skyroute.export.intent import intent_details
from skyroute.route.checked import check_waypoints
from skyroute.route.schedule import Schedule, format_time

from .request import BatchRequest
from .result import BatchResult
from .worker import BatchOptions

__all__ = ["FLEET_PRIORITY", "plan_fleet", "request_schedule"]

log = logging.getLogger(__name__)

FLEET_PRIORITY = 2**31 - 1
"""Priority the fleet's own accepted flights carry as intents: every later request avoids them."""


def request_schedule(request: BatchRequest, default: Schedule, default_priority: int) -> tuple[Schedule, int]:
    """The request's schedule (its ``depart`` property, else ``default``'s) and priority.

    Raises
    ------
    InvalidInputError
        Naming the request's source and the field (``depart``, ``priority``).
    """
    from skyroute._errors import InvalidInputError

    depart = request.properties.get("depart")
    schedule = default
    if depart not in (None, ""):
        try:
            schedule = Schedule(
                depart,
                speed_m_s=default.speed_m_s,
                climb_m_s=default.climb_m_s,
                descent_m_s=default.descent_m_s,
            )
        except InvalidInputError as exc:
            raise InvalidInputError(f"{request.source}: depart: {exc}") from exc
    raw = request.properties.get("priority")
    priority = default_priority
    if raw not in (None, ""):
        try:
            priority = int(str(raw).strip()) if not isinstance(raw, bool) else None  # type: ignore[assignment]
        except ValueError:
            priority = None  # type: ignore[assignment]
        if priority is None or (isinstance(raw, float) and not float(raw).is_integer()):
            raise InvalidInputError(f"{request.source}: priority must be an integer, got {raw!r}")
    return schedule, priority


def _fleet_intent(rid: str, details: Any, volumes: Any) -> dict[str, Any]:
    """An F3548 ``OperationalIntent`` (reference + details) of one accepted fleet flight."""
    t0, t1 = float(volumes.time_s[:, 0].min()), float(volumes.time_s[:, 1].max())
    import datetime as dt

    def when(s: float, up: bool) -> dict[str, str]:
        s = math.ceil(s * 1000) / 1000 if up else math.floor(s * 1000) / 1000
        return {"value": format_time(dt.datetime.fromtimestamp(s, dt.UTC)), "format": "RFC3339"}

    return {
        "reference": {
            "id": f"fleet:{rid}",
            "manager": "skyroute batch",
            "uss_availability": "Normal",
            "version": 1,
            "state": "Accepted",
            "ovn": "",
            "time_start": when(t0, False),
            "time_end": when(t1, True),
            "uss_base_url": "https://localhost",
            "subscription_id": "",
        },
        "details": {**details, "priority": FLEET_PRIORITY},
    }


def plan_fleet(
    requests: Sequence[BatchRequest],
    live: LiveAirspace,
    *,
    intents: IntentSet,
    schedule: Schedule,
    priority: int = 0,
    depart_within_s: float = 0.0,
    step_s: float = 60.0,
    buffers: Buffers | None = None,
    ground_wgs84_m: float | None = None,
    options: BatchOptions | None = None,
    indices: Sequence[int] | None = None,
) -> Iterator[BatchResult]:
    """Deconflict ``requests`` in order against ``intents`` and each other; yield results in order.

    Parameters
    ----------
    requests
        The batch's requests ((lon, lat) WGS84 points; ``depart`` and ``priority`` properties).
    live
        The map's live airspace (its zones apply); its map is what routes are verified against.
    intents
        Others' operational intents (:func:`~skyroute.airspace.intent.read_intents`).
    schedule
        Speeds, and the departure of requests without a ``depart``.
    priority
        Priority of requests without a ``priority``.
    depart_within_s, step_s, buffers
        As in :func:`~skyroute.airspace.deconflict.deconflict`.
    ground_wgs84_m
        Ground height above the WGS84 ellipsoid [m]; None: intent volumes span every altitude.
    options
        Snapping, smoothing, suboptimality and the metrics' step (as the other engines).
    indices
        Plan only these requests (resume), in this order; the fleet's earlier flights that were
        already done are not known to this run (say so in the output: resume re-plans nothing).

    Yields
    ------
    BatchResult
        With ``properties`` holding the schedule and the deconfliction outcome.
    """
    buffers = Buffers() if buffers is None else buffers
    opts = options or BatchOptions()
    city = live.city
    altitude = float(city.altitude_m)
    ground = 0.0 if ground_wgs84_m is None else float(ground_wgs84_m)
    base = intents
    fleet: list[dict[str, Any]] = []
    index = IntentIndex(base, city.projection, ground_wgs84_m=ground_wgs84_m)
    plan_options = {"snap_m": opts.snap_m, "smooth": opts.smooth, "suboptimality": opts.suboptimality}
    for i in range(len(requests)) if indices is None else indices:
        r = requests[i]
        if r.error is not None:
            yield BatchResult(index=i, id=r.id, status="invalid", error=r.error)
            continue
        try:
            if len(r.points) != 2:
                raise SkyrouteError(f"{r.source}: via points are not deconflicted; give from and to only")
            sched, prio = request_schedule(r, schedule, priority)
            start, goal = (np.asarray(city.to_local(np.asarray(p)), dtype=np.float64) for p in r.points)
            d = deconflict(
                live,
                start,
                goal,
                index,
                sched,
                altitude_m=altitude,
                priority=prio,
                depart_within_s=depart_within_s,
                step_s=step_s,
                buffers=buffers,
                risk_weight=6.0 if r.risk_weight is None else r.risk_weight,
                plan_options=plan_options,
            )
            checked = check_waypoints(
                d.route.waypoints,
                city,
                route=d.route,
                names=("start", "goal"),
                zones=live,
                metrics_step_m=opts.metrics_step_m,
                schedule=d.timed.schedule,
                altitude_m=altitude,
                tail=deconfliction_properties(d, priority=prio, intents=len(index.intents)),
            )
            assert checked.timed is not None and checked.waypoints_lonlat is not None
            own = own_volumes(checked.timed, buffers)
            left = index.conflicts(own, priority=prio)
            if left:
                raise ConflictError(f"the written route meets {left[0].describe()}", conflicts=left)
        except ConflictError as exc:
            yield BatchResult(index=i, id=r.id, status="no_route", error=str(exc))
            continue
        except NoRouteError as exc:
            yield BatchResult(index=i, id=r.id, status="no_route", error=str(exc))
            continue
        except UnsafeRouteError as exc:
            yield BatchResult(
                index=i, id=r.id, status="unsafe", error=f"{exc}; not written".replace("\n", " ")
            )
            continue
        except SkyrouteError as exc:
            yield BatchResult(index=i, id=r.id, status="invalid", error=str(exc))
            continue
        except Exception as exc:  # never stop the batch; logged with its traceback
            log.exception("request %r (index %d) failed", r.id, i)
            yield BatchResult(index=i, id=r.id, status="error", error=f"{type(exc).__name__}: {exc}")
            continue
        # the accepted flight becomes an intent every later request avoids
        details = intent_details(own, city.projection, ground_wgs84_m=ground, priority=0)
        fleet.append(_fleet_intent(r.id, details, own))
        index = IntentIndex(
            merge([base, read_intents(fleet, name="the batch's accepted flights")]),
            city.projection,
            ground_wgs84_m=ground_wgs84_m,
        )
        m, route = checked.metrics, checked.route
        assert route is not None
        props = {k: v for k, v in checked.properties.items() if k not in ("length_m", "peak_risk")}
        props = {k: v for k, v in props.items() if k not in ("cumulative_risk", "min_clearance_m")}
        yield BatchResult(
            index=i,
            id=r.id,
            status="ok",
            waypoints_m=checked.waypoints_m,
            lonlat=checked.waypoints_lonlat,
            length_m=m.length_m,
            peak_risk=m.peak_risk,
            cumulative_risk=m.cumulative_risk,
            min_clearance_m=m.min_clearance_m,
            time_s=route.time_s,
            properties=props,
        )
