"""skyroute's own USS endpoints: ``POST /v1/maps/{map_id}/flights`` plans a deconflicted flight;
``GET /v1/maps/{map_id}/intents`` lists the stored intents over the map.

``GET /v1/maps/{map_id}/intents?time_start=&time_end=`` (RFC 3339, default now .. now + 6 h):
the stored plans with a counted volume over the map's extent in that window, as a JSON array
of F3548 ``OperationalIntent`` objects (``reference`` + ``details``; what ``--intents FILE``
reads and the web planner draws). Every replica on one store answers the same list.

``POST /v1/maps/{map_id}/flights`` takes a :class:`~skyroute.serve.schemas.FlightRequest`. The
flight is planned against the stored plans over the map's area (its extent grown by
:data:`AREA_MARGIN_DEG`) and the flight's time range by part 1's deconfliction planner
(:meth:`skyroute.serve.catalog.ServedMap.plan_deconflicted`: detours and later departures,
the map's live zones applied, the route through the checked-route step and verified against
the map's exact blocking geometry), and answered as a GeoJSON Feature (WGS84 [lon, lat])
whose properties hold the schedule, the deconfliction outcome and the flight's own F3548
``OperationalIntentDetails`` (``operational_intent``, W84 altitudes).

With ``submit: true`` the read of the stored plans, the planning and the write are one store
transaction (:meth:`skyroute.store.AirspaceStore.accept_planned`): the area is locked before
the stored plans are read, so no other replica can take the airspace between the read and the
write (201). A plan of equal or higher priority elsewhere in the transaction's view is avoided
by the planner; should the store's own exact test still find one meeting the published
volumes, nothing is stored and a 409 ``airspace-taken`` names it. Errors are the route
endpoint's (:func:`skyroute.serve.routes.routes.plan_problem`): 422 for a bad point or
option, 409 with ``conflicts[]`` when no way out exists, 503 when the store is unreachable.
"""

from __future__ import annotations

import datetime as dt
import logging
import time
import uuid
from typing import Annotated, Any

import numpy as np

from skyroute._errors import MissingDependencyError, StoreUnavailableError
from skyroute.serve.catalog import PlannedRoute, ServedMap
from skyroute.serve.deps import CatalogDep, LimitsDep, MetricsDep, PoolDep, StoreDep, served_map
from skyroute.serve.problem import ServiceProblem
from skyroute.serve.responses import json_response
from skyroute.serve.routes.flight_planning import store_problem
from skyroute.serve.routes.routes import plan_problem, route_options, route_schedule
from skyroute.serve.schemas import FlightRequest
from skyroute.store import FlightPlanRecord, Volume4, parse_time, parse_volumes

try:
    from fastapi import APIRouter, Query
    from fastapi.responses import Response
except ImportError as exc:  # pragma: no cover - exercised when the extra is missing
    raise MissingDependencyError(getattr(exc, "name", None) or "fastapi", "serve", "skyroute serve") from exc

__all__ = ["AREA_MARGIN_DEG", "FlightRequest", "plan_flight", "router", "stored_intents"]

log = logging.getLogger(__name__)

AREA_MARGIN_DEG = 0.002
"""[deg] The map's extent is grown by this much (over 100 m) for the stored plans read and locked:
a flight's own volumes (its route plus buffers) stay inside."""
_HORIZON_S = 6 * 3600.0  # [s] a flight's volumes end before depart + depart_within_s + this
_BEFORE_S = 600.0  # [s] and start after depart - this (the time buffer)

router = APIRouter()
"""``/v1/maps/{map_id}/flights`` and ``/v1/maps/{map_id}/intents``."""


def _area(m: ServedMap, t0: float, t1: float, *, margin_deg: float = 0.0) -> Volume4:
    """The map's extent (its decomposition's: every place a route can be) as a (lon, lat) box
    (grown by ``margin_deg``) x every altitude x [t0, t1]."""
    x0, y0, x1, y1 = m.decomposition.extent
    corners = np.asarray(m.geo.to_lonlat(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])))
    lo, hi = corners.min(axis=0) - margin_deg, corners.max(axis=0) + margin_deg
    square = [(lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])]
    return Volume4({"polygon": [(float(a), float(b)) for a, b in square]}, (-1e5, 1e5), (t0, t1))


def _record(pid: str, route: PlannedRoute, body: FlightRequest) -> FlightPlanRecord:
    """The store record of a planned flight: its published volumes, as the store will check them."""
    assert route.intent is not None  # ground_wgs84_m is required
    problems: list[str] = []
    vols = parse_volumes(route.intent["volumes"], "operational_intent.volumes", problems)
    if problems:  # never expected: the intent writer rounds outward, within range
        raise RuntimeError("the planned flight's intent does not read back: " + "; ".join(problems))
    return FlightPlanRecord(
        pid,
        tuple(vols),
        priority=body.priority,
        owner="v1/flights",
        document={"request": body.model_dump(by_alias=True), "details": route.intent},
    )


def _feature(
    route: PlannedRoute, pid: str | None, record: FlightPlanRecord | None, considered: int
) -> dict[str, Any]:
    feat = route.feature()
    feat["properties"].update(
        {
            "operational_intent": route.intent,
            "stored_plans_considered": considered,
            "submitted": record is not None,
            "flight_plan_id": pid,
            "version": record.version if record is not None else None,
        }
    )
    return feat


@router.post(
    "/v1/maps/{map_id}/flights", tags=["flights"], summary="plan a deconflicted flight (and submit it)"
)
async def plan_flight(
    map_id: str,
    body: FlightRequest,
    catalog: CatalogDep,
    limits: LimitsDep,
    metrics: MetricsDep,
    store: StoreDep,
    pool: PoolDep,
) -> Response:
    m = served_map(catalog, map_id)
    weight, snap, _ = route_options(limits, body)
    schedule = route_schedule(body)
    pid = body.flight_plan_id or f"skyroute-{uuid.uuid4()}"
    t = schedule.depart.timestamp()
    area = _area(m, t - _BEFORE_S, t + body.depart_within_s + _HORIZON_S, margin_deg=AREA_MARGIN_DEG)
    made: dict[str, Any] = {}

    def plan(stored: list[FlightPlanRecord]) -> FlightPlanRecord:
        others = [r.to_intent() for r in stored if r.id != pid]  # an update never meets itself
        route = m.plan_deconflicted(
            [body.from_, body.to],
            intents=others,
            schedule=schedule,
            priority=body.priority,
            depart_within_s=body.depart_within_s,
            risk_weight=weight,
            snap_m=snap,
            ground_wgs84_m=body.ground_wgs84_m,
        )
        made.update(route=route, considered=len(others))
        return _record(pid, route, body)

    def work() -> dict[str, Any]:
        if not body.submit:
            plan(store.query(area))
            return _feature(made["route"], None, None, made["considered"])
        result = store.accept_planned(area, plan, plan_id=pid)
        if not result.accepted:
            ids = sorted({c.plan_id for c in result.conflicts})
            raise ServiceProblem(
                409,
                "airspace-taken",
                f"the planned flight meets stored flight plan(s) {', '.join(ids)} by the store's exact "
                "4D test; nothing was stored",
            )
        return _feature(made["route"], pid, result.record, made["considered"])

    t0 = time.perf_counter()
    try:
        feature = await pool.run_admitted(work)
    except StoreUnavailableError as exc:
        raise store_problem(exc) from exc
    except ServiceProblem:
        raise
    except Exception as exc:
        problem = plan_problem(exc, altitude_m=m.altitude_m)
        metrics.observe_plan(m.map_id, problem.code, time.perf_counter() - t0)
        raise problem from exc
    metrics.observe_plan(m.map_id, "ok", time.perf_counter() - t0)
    return json_response(feature, media_type="application/geo+json", status=201 if body.submit else 200)


@router.get("/v1/maps/{map_id}/intents", tags=["flights"], summary="stored operational intents over the map")
async def stored_intents(
    map_id: str,
    catalog: CatalogDep,
    store: StoreDep,
    pool: PoolDep,
    time_start: Annotated[str | None, Query(description="RFC 3339 (default now)")] = None,
    time_end: Annotated[str | None, Query(description="RFC 3339 (default time_start + 6 h)")] = None,
) -> Response:
    m = served_map(catalog, map_id)
    now = dt.datetime.now(dt.UTC).timestamp()
    problems: list[str] = []
    t0 = parse_time({"value": time_start}, "time_start", problems) if time_start else now
    t1 = parse_time({"value": time_end}, "time_end", problems) if time_end else t0 + _HORIZON_S
    if not problems and not t0 < t1:
        problems.append("time_end: must be after time_start")
    if problems:
        raise ServiceProblem(
            422, "invalid-input", "; ".join(problems), errors=[(p.split(":")[0], p) for p in problems]
        )
    try:
        records = await pool.run(store.query, _area(m, t0, t1))
    except StoreUnavailableError as exc:
        raise store_problem(exc) from exc
    return json_response([r.to_intent() for r in records])
