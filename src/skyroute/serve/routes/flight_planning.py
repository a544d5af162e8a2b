"""InterUSS automated-testing ``flight_planning`` v1, mounted at ``/flight_planning/v1``.

The interface a test driver (InterUSS ``uss_qualifier``) uses to act as a USS's user: plan,
update and close flight plans, clear an area, read user notifications. Request and response
bodies are the models of ``uas_standards.interuss.automated_testing.flight_planning.v1.api``
(parsed with ``ImplicitDict.parse``; nothing re-typed here).

``PUT /flight_plans/{id}`` validates the plan's area (every problem named with its field:
time_end not after time_start, fewer than 3 vertices, lower above upper altitude, ended in the
past, no area), then accepts it in the airspace store in one transaction that checks F3548
strategic conflicts (:meth:`skyroute.store.AirspaceStore.accept`): a plan meeting a stored
plan of equal or higher priority is ``Rejected`` (the notes name the plans); it may meet lower
priority ones. Invalid plans are ``Rejected`` with notes (HTTP 200, as the interface asks); a
body that is not an ``UpsertFlightPlanRequest`` is a 400 problem; a store that cannot be
reached is a 503 problem; nothing is ever a 5xx otherwise. ``execution_style: Hypothetical``
checks without storing.

Plan state (F3548): ``usage_state`` ``Planned`` -> ``Accepted``, ``InUse`` -> ``Activated``;
``uas_state`` ``OffNominal`` -> ``Nonconforming``, ``Contingent`` -> ``Contingent`` (its area
becomes the off-nominal volumes); ``Closed`` closes (deletes) the plan. Priority:
``astm_f3548_21.priority`` (default 0).

Scopes: ``interuss.flight_planning.plan`` for everything but ``clear_area_requests``
(``interuss.flight_planning.direct_automated_test``).
"""

from __future__ import annotations

import json
import logging
import time
from typing import Annotated, Any

from skyroute._errors import InvalidInputError, MissingDependencyError, StoreUnavailableError
from skyroute.serve.auth import SCOPE_DIRECT_AUTOMATED_TEST, SCOPE_PLAN, Principal, require_scope
from skyroute.serve.deps import PoolDep, StoreDep
from skyroute.serve.problem import ServiceProblem
from skyroute.serve.responses import json_response
from skyroute.store import FlightPlanRecord, Volume4, parse_time, parse_volumes

try:
    from fastapi import APIRouter, Depends, Query, Request
    from fastapi.responses import Response
    from implicitdict import ImplicitDict
    from uas_standards.interuss.automated_testing.flight_planning.v1 import api
except ImportError as exc:  # pragma: no cover - exercised when the extra is missing
    raise MissingDependencyError(getattr(exc, "name", None) or "fastapi", "serve", "skyroute serve") from exc

__all__ = ["PREFIX", "router", "store_problem"]

log = logging.getLogger(__name__)

PREFIX = "/flight_planning/v1"
router = APIRouter(prefix=PREFIX, tags=["flight_planning"])
"""The InterUSS flight_planning v1 interface."""

Planner = Annotated[Principal, Depends(require_scope(SCOPE_PLAN))]
Tester = Annotated[Principal, Depends(require_scope(SCOPE_DIRECT_AUTOMATED_TEST))]

_STATUS_OF_STATE = {
    "Accepted": api.FlightPlanStatus.Planned,
    "Activated": api.FlightPlanStatus.OkToFly,
    "Nonconforming": api.FlightPlanStatus.OffNominal,
    "Contingent": api.FlightPlanStatus.OffNominal,
}
_WIDE_TIME_S = (0.0, 253_402_300_799.0)  # [s] 1970 .. 9999: a clear-area extent without times
_WIDE_ALT_M = (-1e5, 1e5)  # [m W84] a clear-area extent without altitudes


def store_problem(exc: StoreUnavailableError) -> ServiceProblem:
    """The 503 problem of a store that cannot be reached (logged)."""
    log.warning("airspace store unavailable: %s", exc)
    return ServiceProblem(
        503,
        "store-unavailable",
        f"the airspace store ({exc.backend}) is unavailable; retry later",
        headers={"Retry-After": "1"},
    )


def _json(model: Any, status: int = 200) -> Response:
    return json_response(json.loads(json.dumps(model)), status=status)


async def _parse(request: Request, model: type) -> Any:
    try:
        raw = json.loads(await request.body())
    except (ValueError, UnicodeDecodeError) as exc:
        raise ServiceProblem(400, "malformed-json", f"the request body is not JSON: {exc}") from exc
    if not isinstance(raw, dict):
        raise ServiceProblem(400, "invalid-input", f"the request body must be a {model.__name__} object")
    try:
        return ImplicitDict.parse(raw, model)
    except (ValueError, TypeError, KeyError, AttributeError) as exc:
        raise ServiceProblem(
            400, "invalid-input", f"the request body is not a valid {model.__name__}: {exc}"
        ) from exc


@router.get("/status", summary="interface status")
async def status(who: Planner) -> Response:
    return _json(
        api.StatusResponse(
            status=api.StatusResponseStatus.Ready,
            api_name="Flight Planning Automated Testing Interface",
            api_version=api.API_VERSION,
        )
    )


def _record(plan_id: str, body: dict[str, Any], owner: str, problems: list[str]) -> FlightPlanRecord | None:
    """The store record of an upsert request, or None with the problems (field named)."""
    fp = body.get("flight_plan") or {}
    basic = fp.get("basic_information") or {}
    where = "flight_plan.basic_information"
    area = basic.get("area")
    if not area:
        problems.append(f"{where}.area: no volumes (a flight plan needs at least one)")
        return None
    usage, uas = str(basic.get("usage_state", "")), str(basic.get("uas_state") or "Nominal")
    state = {"OffNominal": "Nonconforming", "Contingent": "Contingent"}.get(
        uas, "Activated" if usage == "InUse" else "Accepted"
    )
    vols = parse_volumes(
        area, f"{where}.area", problems, off_nominal=state == "Contingent", now_s=time.time()
    )
    prio = (fp.get("astm_f3548_21") or {}).get("priority", 0) or 0
    if not isinstance(prio, int) or isinstance(prio, bool):
        problems.append(f"flight_plan.astm_f3548_21.priority: an integer expected, got {prio!r}")
    if problems:
        return None
    try:
        return FlightPlanRecord(
            plan_id,
            tuple(vols),
            priority=int(prio),
            state=state,
            usage_state=usage,
            owner=owner,
            document=json.loads(json.dumps(fp)),
        )
    except InvalidInputError as exc:
        problems.extend(exc.problems or (str(exc),))
        return None


def _status_of(record: FlightPlanRecord | None) -> Any:
    return api.FlightPlanStatus.NotPlanned if record is None else _STATUS_OF_STATE[record.state]


@router.put("/flight_plans/{flight_plan_id}", summary="create or update a flight plan")
async def upsert_flight_plan(
    flight_plan_id: str, request: Request, store: StoreDep, pool: PoolDep, who: Planner
) -> Response:
    body = await _parse(request, api.UpsertFlightPlanRequest)
    basic = body.flight_plan.basic_information
    try:
        if basic.usage_state == api.BasicFlightPlanInformationUsageState.Closed:
            old = await pool.run(store.delete, flight_plan_id)
            return _json(
                api.UpsertFlightPlanResponse(
                    planning_result=api.PlanningActivityResult.Completed,
                    flight_plan_status=api.FlightPlanStatus.Closed,
                    notes="closed" if old is not None else "no such flight plan: nothing to close",
                )
            )
        problems: list[str] = []
        record = _record(flight_plan_id, body, who.subject, problems)
        if record is None:
            old = await pool.run(store.get, flight_plan_id)
            return _json(
                api.UpsertFlightPlanResponse(
                    planning_result=api.PlanningActivityResult.Rejected,
                    flight_plan_status=_status_of(old),
                    notes="invalid flight plan: " + "; ".join(problems),
                )
            )
        dry = body.execution_style == api.ExecutionStyle.Hypothetical
        result = await pool.run(lambda: store.accept(record, dry_run=dry))
        if not result.accepted:
            old = await pool.run(store.get, flight_plan_id)
            ids = sorted({c.plan_id for c in result.conflicts})
            return _json(
                api.UpsertFlightPlanResponse(
                    planning_result=api.PlanningActivityResult.Rejected,
                    flight_plan_status=_status_of(old),
                    notes=f"conflicts with {len(ids)} flight plan(s) of equal or higher priority: "
                    + ", ".join(ids[:20]),
                )
            )
    except StoreUnavailableError as exc:
        raise store_problem(exc) from exc
    stored = result.record
    assert stored is not None
    return _json(
        api.UpsertFlightPlanResponse(
            planning_result=api.PlanningActivityResult.Completed,
            flight_plan_status=_status_of(stored),
            notes=("checked only (Hypothetical): " if dry else "") + f"version {stored.version}",
            as_planned=body.flight_plan,
            includes_advisories=api.AdvisoryInclusion.NoAdvisoriesOrConditions,
        )
    )


@router.delete("/flight_plans/{flight_plan_id}", summary="close a flight plan")
async def delete_flight_plan(flight_plan_id: str, store: StoreDep, pool: PoolDep, who: Planner) -> Response:
    try:
        old = await pool.run(store.delete, flight_plan_id)
    except StoreUnavailableError as exc:
        raise store_problem(exc) from exc
    if old is None:
        raise ServiceProblem(404, "not-found", f"no flight plan with id {flight_plan_id!r}")
    return _json(
        api.DeleteFlightPlanResponse(
            planning_result=api.PlanningActivityResult.Completed,
            flight_plan_status=api.FlightPlanStatus.Closed,
            notes=f"closed version {old.version}",
        )
    )


def _extent(req: Any) -> Volume4:
    """The clear-area extent as a :class:`Volume4` (missing times or altitudes: unbounded)."""
    ext = json.loads(json.dumps(req.extent))
    v3 = ext.get("volume") or {}
    ext = {
        "volume": {
            **v3,
            "altitude_lower": v3.get("altitude_lower") or {"value": _WIDE_ALT_M[0], "reference": "W84"},
            "altitude_upper": v3.get("altitude_upper") or {"value": _WIDE_ALT_M[1], "reference": "W84"},
        },
        "time_start": ext.get("time_start") or {"value": "1970-01-01T00:00:00Z"},
        "time_end": ext.get("time_end") or {"value": "9999-12-31T23:59:59Z"},
    }
    problems: list[str] = []
    vols = parse_volumes([ext], "extent", problems)
    if problems:
        raise ServiceProblem(400, "invalid-input", "; ".join(problems))
    return vols[0]


@router.post("/clear_area_requests", summary="remove every flight plan in an area")
async def clear_area(request: Request, store: StoreDep, pool: PoolDep, who: Tester) -> Response:
    req = await _parse(request, api.ClearAreaRequest)
    area = _extent(req)
    try:
        ids = await pool.run(store.clear_area, area)
    except StoreUnavailableError as exc:
        raise store_problem(exc) from exc
    log.info("clear area request %s removed %d flight plans", req.request_id, len(ids))
    return _json(
        api.ClearAreaResponse(
            outcome=api.ClearAreaOutcome(success=True, message=f"removed {len(ids)} flight plan(s)")
        )
    )


@router.get("/user_notifications", summary="notifications shown to the user in a time range")
async def user_notifications(
    who: Planner,
    after: Annotated[str | None, Query(description="RFC 3339 start of the range (required)")] = None,
    before: Annotated[str | None, Query(description="RFC 3339 end of the range (required)")] = None,
) -> Response:
    problems: list[str] = [
        f"{n}: a required query parameter" for n, v in (("after", after), ("before", before)) if v is None
    ]
    if problems:
        raise ServiceProblem(400, "invalid-input", "; ".join(problems))
    t0 = parse_time({"value": after}, "after", problems)
    t1 = parse_time({"value": before}, "before", problems)
    if not problems and t1 < t0:
        problems.append("before: must not be earlier than after")
    if problems:
        raise ServiceProblem(400, "invalid-input", "; ".join(problems))
    return _json(api.QueryUserNotificationsResponse(user_notifications=[]))
