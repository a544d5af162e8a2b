"""skyroute's own USS endpoints: ``POST /v1/maps/{map_id}/flights`` plans a deconflicted flight;
``GET /v1/maps/{map_id}/intents`` lists the stored intents over the map.

``GET /v1/maps/{map_id}/intents?time_start=&time_end=`` (RFC 3339, default now .. now + 6 h):
the stored plans with a volume over the map's extent in that window, as a JSON array of F3548
``OperationalIntent`` objects (what ``--intents FILE`` reads; the web planner can draw them).

The body names ``from`` and ``to`` (WGS84 [lon, lat]), ``ground_wgs84_m`` (the ground's height
above the WGS84 ellipsoid [m]: F3548 altitudes are W84), and optionally ``depart`` (RFC 3339,
default now), ``depart_within_s``, ``priority``, ``speed_m_s``, ``submit`` and ``flight_plan_id``.
The flight is planned against the airspace store's plans in the map's area and the flight's
time range (part 1's deconfliction planner, :func:`skyroute.airspace.deconflict.deconflict`,
on an :class:`~skyroute.airspace.conflict.IntentIndex` of the stored intents), verified
against the map's exact blocking geometry (:meth:`skyroute.serve.catalog.ServedMap.verify`),
and answered as a GeoJSON Feature whose properties hold the ETAs and the F3548
``OperationalIntentDetails``.

With ``submit: true`` the intent is stored by :meth:`skyroute.store.AirspaceStore.accept`: the
final conflict check runs inside the same transaction as the write, under the store's lock, so
no other replica can take the airspace in between. If another replica took it after planning
(the check then fails), the flight is planned again (at most :data:`MAX_REPLANS` times), and
a 409 problem answers if it still cannot be stored.

The planner's live airspace is private to this endpoint (one per map, built at its first
flight, planning one flight at a time): live zones posted to ``/v1/maps/{id}/zones`` are not
part of it.
"""

from __future__ import annotations

import datetime as dt
import json
import logging
import threading
import uuid
from typing import Annotated, Any

import numpy as np

from skyroute._errors import InvalidInputError, MissingDependencyError, NoRouteError, StoreUnavailableError
from skyroute.serve.catalog import RouteVerificationError, ServedMap
from skyroute.serve.deps import CatalogDep, PoolDep, StoreDep, served_map
from skyroute.serve.problem import ServiceProblem
from skyroute.serve.responses import json_response
from skyroute.serve.routes.flight_planning import store_problem
from skyroute.store import FlightPlanRecord, Volume4, format_rfc3339, parse_time, parse_volumes

try:
    from fastapi import APIRouter, Query, Request
    from fastapi.responses import Response
    from pydantic import BaseModel, ConfigDict, Field
except ImportError as exc:  # pragma: no cover - exercised when the extra is missing
    raise MissingDependencyError(getattr(exc, "name", None) or "fastapi", "serve", "skyroute serve") from exc

__all__ = ["MAX_REPLANS", "FlightRequest", "router", "stored_intents"]

log = logging.getLogger(__name__)

MAX_REPLANS = 3
"""Plans tried when the airspace is taken between planning and storing."""
_HORIZON_S = 6 * 3600.0  # [s] stored plans read: from depart - 1 h to depart + delay + this

router = APIRouter()
"""``/v1/maps/{map_id}/flights``."""


class FlightRequest(BaseModel):
    """A flight to plan (and optionally submit) against the airspace store."""

    model_config = ConfigDict(populate_by_name=True, extra="forbid")

    from_: Annotated[list[float], Field(alias="from", min_length=2, max_length=2)]
    to: Annotated[list[float], Field(min_length=2, max_length=2)]
    ground_wgs84_m: Annotated[
        float, Field(ge=-500, le=9000, description="ground above the WGS84 ellipsoid [m]")
    ]
    depart: str | None = Field(default=None, description="RFC 3339 departure (default now)")
    depart_within_s: Annotated[float, Field(ge=0, le=86400)] = 0.0
    priority: int = 0
    speed_m_s: Annotated[float, Field(gt=0, le=50)] = 10.0
    submit: bool = False
    flight_plan_id: Annotated[str | None, Field(min_length=1, max_length=200)] = None


class _Planner:
    """One map's deconfliction airspace (built once, used by one flight at a time)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.live: Any = None

    def get(self, m: ServedMap) -> Any:
        if self.live is None:
            from skyroute.airspace import LiveAirspace
            from skyroute.map import CityMap

            if not isinstance(m.geo, CityMap):
                raise ServiceProblem(409, "not-supported", f"map {m.map_id!r}: flights need a building map")
            dec = m.decomposition
            self.live = LiveAirspace(
                m.geo, at=dt.datetime.now(dt.UTC), min_cell_m=dec.min_cell_m, max_cell_m=dec.max_cell_m,
                zone_bounds=dec.zone_bounds, bound=dec.bound,
            )  # fmt: skip
        return self.live


_planners: dict[int, dict[str, _Planner]] = {}
_planners_lock = threading.Lock()


def _planner(request: Request, map_id: str) -> _Planner:
    with _planners_lock:
        per_app = _planners.setdefault(id(request.app), {})
        return per_app.setdefault(map_id, _Planner())


def _area(m: ServedMap, t0: float, t1: float) -> Volume4:
    """The map's extent (lon/lat box) x every altitude x [t0, t1]."""
    x0, y0, x1, y1 = m.field.extent
    corners = np.asarray(m.geo.to_lonlat(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])))
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    square = [(lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])]
    return Volume4({"polygon": [(float(a), float(b)) for a, b in square]}, (-1e5, 1e5), (t0, t1))


def _plan_once(
    m: ServedMap, live: Any, body: FlightRequest, store: Any, depart: dt.datetime
) -> dict[str, Any]:
    from skyroute.airspace.conflict import IntentIndex
    from skyroute.airspace.deconflict import deconflict
    from skyroute.airspace.intent import read_intents
    from skyroute.export.intent import intent_details
    from skyroute.route.schedule import Schedule

    t = depart.timestamp()
    stored = store.query(_area(m, t - 3600, t + body.depart_within_s + _HORIZON_S))
    intents = read_intents([r.to_intent() for r in stored], name="<airspace store>")
    proj = m.geo.projection
    index = IntentIndex(intents, proj, ground_wgs84_m=body.ground_wgs84_m)
    start = m.to_local((body.from_[0], body.from_[1]), "from")
    goal = m.to_local((body.to[0], body.to[1]), "to")
    d = deconflict(
        live, start, goal, index, Schedule(depart, speed_m_s=body.speed_m_s),
        altitude_m=m.altitude_m, priority=body.priority, depart_within_s=body.depart_within_s,
    )  # fmt: skip
    m.verify(np.asarray(d.route.waypoints, dtype=np.float64))  # exact blocking geometry, or refused
    details = intent_details(d.volumes, proj, ground_wgs84_m=body.ground_wgs84_m, priority=body.priority)
    return {"d": d, "details": json.loads(json.dumps(details)), "stored": len(stored)}


def _feature(m: ServedMap, out: dict[str, Any], record: FlightPlanRecord | None, submitted: bool) -> dict:
    d = out["d"]
    way = np.asarray(d.timed.waypoints, dtype=np.float64)
    lonlat = np.round(np.asarray(m.geo.to_lonlat(way[:, :2])), 7)
    times = [format_rfc3339(d.timed.schedule.depart.timestamp() + float(s)) for s in d.timed.offsets_s]
    return {
        "type": "Feature",
        "geometry": {"type": "LineString", "coordinates": lonlat.tolist()},
        "properties": {
            "map": m.map_id,
            "altitude_m": way[:, 2].round(2).tolist(),
            "times": times,
            "strategy": d.strategy,
            "delay_s": d.delay_s,
            "avoided": list(d.avoided),
            "stored_plans_considered": out["stored"],
            "operational_intent": out["details"],
            "submitted": submitted,
            "flight_plan_id": record.id if record is not None else None,
            "version": record.version if record is not None else None,
        },
    }


@router.post(
    "/v1/maps/{map_id}/flights", tags=["flights"], summary="plan a deconflicted flight (and submit it)"
)
async def plan_flight(
    map_id: str, body: FlightRequest, request: Request, catalog: CatalogDep, store: StoreDep, pool: PoolDep
) -> Response:
    m = served_map(catalog, map_id)
    try:
        depart = dt.datetime.fromisoformat(body.depart) if body.depart else dt.datetime.now(dt.UTC)
    except ValueError:
        depart = None
    if depart is None or depart.tzinfo is None:
        msg = f"an RFC 3339 date-time with a time zone expected, got {body.depart!r}"
        raise ServiceProblem(422, "invalid-input", f"depart: {msg}", errors=[("depart", msg)])
    planner = _planner(request, m.map_id)
    pid = body.flight_plan_id or f"skyroute-{uuid.uuid4()}"

    def work() -> dict[str, Any]:
        with planner.lock:
            live = planner.get(m)
            for attempt in range(MAX_REPLANS):
                out = _plan_once(m, live, body, store, depart)
                if not body.submit:
                    return _feature(m, out, None, False)
                problems: list[str] = []
                vols = parse_volumes(out["details"]["volumes"], "operational_intent.volumes", problems)
                if problems:  # never expected: the writer rounds outward within range
                    raise InvalidInputError("the planned intent is invalid", problems=problems)
                record = FlightPlanRecord(
                    pid, tuple(vols), priority=body.priority, document=body.model_dump()
                )
                result = store.accept(record)
                if result.accepted:
                    return _feature(m, out, result.record, True)
                log.info(
                    "flight %s: airspace taken before storing (attempt %d); replanning", pid, attempt + 1
                )
            ids = sorted({c.plan_id for c in result.conflicts})
            raise ServiceProblem(
                409, "airspace-taken", f"the airspace was taken by {', '.join(ids)} each time; try again"
            )

    try:
        feature = await pool.run_admitted(work)
    except StoreUnavailableError as exc:
        raise store_problem(exc) from exc
    except ServiceProblem:
        raise
    except NoRouteError as exc:  # ConflictError too: its message names the intents, when and where
        raise ServiceProblem(409, "no-route", str(exc)) from exc
    except RouteVerificationError as exc:
        raise ServiceProblem(500, "route-failed-verification", str(exc)) from exc
    except InvalidInputError as exc:
        field = getattr(exc, "field", None)
        raise ServiceProblem(
            422, "invalid-input", str(exc), errors=[(field, str(exc))] if field else ()
        ) from exc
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
