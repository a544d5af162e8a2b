"""Route planning: ``POST /v1/maps/{map_id}/routes`` (one route) and ``routes:batch`` (many).

Planning runs in the service's thread pool; every route returned has been
verified against the map's exact blocking geometry
(:meth:`skyroute.serve.catalog.ServedMap.plan`).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from typing import Annotated, Any, Literal

import numpy as np

from skyroute._errors import InvalidInputError, MissingDependencyError, NoRouteError
from skyroute.route.checked import schedule_properties
from skyroute.route.schedule import TimedRoute
from skyroute.serve.catalog import DEFAULT_RISK_WEIGHT, PlannedRoute, PointError, RouteVerificationError
from skyroute.serve.deps import CatalogDep, LimitsDep, MetricsDep, PoolDep, served_map
from skyroute.serve.limits import ServiceLimits
from skyroute.serve.problem import ServiceProblem, problem_body
from skyroute.serve.responses import export_response, json_response
from skyroute.serve.schemas import ROUTE_RESPONSES, BatchRequest, RouteExport, RoutePair, RouteRequest
from skyroute.serve.wording import risk_profile, route_points, user_message
from skyroute.web.airspace import route_schedule as props_schedule
from skyroute.web.airspace import route_volumes

try:
    from fastapi import APIRouter, Query
    from fastapi.responses import Response
except ImportError as exc:  # pragma: no cover - exercised when the extra is missing
    raise MissingDependencyError(getattr(exc, "name", None) or "fastapi", "serve", "skyroute serve") from exc

__all__ = ["plan_problem", "route_options", "route_schedule", "router"]

_EXPORT_PROPERTIES = (
    "name", "map", "altitude_m", "length_m", "peak_risk", "cumulative_risk", "min_clearance_m",
    "flight_time_s", "cruise_speed_m_s", "waypoints", "risk_weight", "verified", "airspace_version",
    "planner",
)  # fmt: skip
"""The route properties an export file carries (scalars the service wrote)."""

log = logging.getLogger(__name__)

router = APIRouter()
"""``/v1/maps/{map_id}/routes`` and ``/v1/maps/{map_id}/routes:batch``."""


@router.post("/v1/maps/{map_id}/routes", tags=["routes"], summary="plan one route", responses=ROUTE_RESPONSES)
async def plan_route(
    map_id: str,
    body: RouteRequest,
    catalog: CatalogDep,
    limits: LimitsDep,
    metrics: MetricsDep,
    pool: PoolDep,
    format: Annotated[
        Literal["geojson", "plan", "kml", "gpx"], Query(description="response format")
    ] = "geojson",
) -> Response:
    m = served_map(catalog, map_id)
    weight, snap, sub = route_options(limits, body)
    pts, names = _points(body, limits)
    _refuse_same_place(m, pts, names)
    schedule = route_schedule(body)
    if (
        body.levels is not None or m.levels is not None
    ):  # a 3D route over flight levels (issue 24), timed, deconflicted
        return await _plan_levels(m, body, pts, names, weight, snap, sub, metrics, pool, format, schedule)
    t0 = time.perf_counter()

    def work() -> tuple[Any, dict[str, Any] | None]:
        if body.intents is not None:  # deconflicted against others' intents, then checked as every route
            route = m.plan_deconflicted(
                pts,
                intents=body.intents,
                schedule=schedule,
                priority=body.priority,
                depart_within_s=body.depart_within_s,
                risk_weight=weight,
                snap_m=snap,
                ground_wgs84_m=body.ground_wgs84_m,
            )
        else:
            route = m.plan(
                pts, names=names, risk_weight=weight, snap_m=snap, suboptimality=sub, schedule=schedule
            )
        if format != "geojson":
            return route, None
        feat = route.feature()
        feat["properties"]["points"] = route_points(
            pts, names, route.waypoints_lonlat, route.waypoints_m, m.geo.to_local
        )
        view = m.view()
        feat["properties"]["risk_profile"] = risk_profile(
            route.waypoints_m, view.field, view.metrics_map(m.geo), m.geo.to_lonlat
        )
        feat["properties"]["volumes"] = _volumes(route.waypoints_m, feat["properties"], m, m.altitude_m)
        return route, feat

    try:
        route, feat = await pool.run_admitted(work)
    except ServiceProblem:  # shed (503): it never planned
        raise
    except Exception as exc:
        problem = plan_problem(exc, names=names, altitude_m=m.altitude_m)
        metrics.observe_plan(m.map_id, problem.code, time.perf_counter() - t0)
        raise problem from exc
    metrics.observe_plan(m.map_id, "ok", time.perf_counter() - t0)
    if feat is not None:
        return json_response(feat, media_type="application/geo+json")
    return export_response(route, format)


@router.post(
    "/v1/maps/{map_id}/routes:export",
    tags=["routes"],
    summary="a route the service planned, as a file (verified again; no new plan)",
    responses=ROUTE_RESPONSES,
)
async def export_route(
    map_id: str,
    body: RouteExport,
    catalog: CatalogDep,
    pool: PoolDep,
    format: Annotated[Literal["plan", "kml", "gpx"], Query(description="file format")] = "plan",
) -> Response:
    """The route of ``body`` (a GeoJSON LineString Feature, WGS84 [lon, lat]) written as ``format``.

    The waypoints are checked against the map's exact blocking geometry and live
    zones first (a route that fails is refused with a 422 naming ``geometry``),
    so the file is the route the page shows, verified, and never a new plan.
    """
    m = served_map(catalog, map_id)
    coords = [(float(c[0]), float(c[1])) for c in body.geometry.coordinates]
    props = {
        k: body.properties[k]
        for k in _EXPORT_PROPERTIES
        if isinstance(body.properties.get(k), str | int | float | bool)
    }
    if body.properties.get("altitudes_m") is not None:  # a 3D route over flight levels (issue 24)
        return await _export_levels(m, coords, body.properties, props, pool, format)

    def work() -> PlannedRoute:
        lonlat = np.asarray(coords, dtype=np.float64)
        for i, ll in enumerate(coords):
            m.to_local(ll, f"geometry.coordinates.{i}")
        way = np.asarray(m.geo.to_local(lonlat), dtype=np.float64)
        m.verify(way)
        props["map"] = m.map_id
        alt = m.altitude_m
        return PlannedRoute(waypoints_m=way, waypoints_lonlat=lonlat, altitude_m=alt, properties=props)

    try:
        route = await pool.run(work)
    except PointError as exc:
        raise ServiceProblem(422, "invalid-input", str(exc), errors=[(exc.field, exc.message)]) from exc
    except RouteVerificationError as exc:
        msg = "this route touches a building or a no-fly zone of the map as it is now: plan it again"
        raise ServiceProblem(422, "invalid-input", f"geometry: {msg}", errors=[("geometry", msg)]) from exc
    return export_response(route, format)


_EXPORT_PROPERTIES_3D = (
    "length_m", "climb_m", "descent_m", "objective", "search_cost", "peak_risk", "cumulative_risk",
    "flight_levels_m", "levels_m",
)  # fmt: skip
"""The properties of a 3D route an export file carries besides :data:`_EXPORT_PROPERTIES`."""


async def _export_levels(
    m: Any,
    coords: list[tuple[float, float]],
    body_props: dict[str, Any],
    props: dict[str, Any],
    pool: Any,
    format: str,
) -> Response:
    """A 3D route sent back (``properties.altitudes_m``, one per coordinate) as a file, verified in 3D."""
    from skyroute.serve.levels import PlannedRoute3D, verify_levels_route

    raw = body_props.get("altitudes_m")
    alt: list[Any] = raw if isinstance(raw, list) else []
    ok = len(alt) == len(coords)
    ok = ok and all(isinstance(a, int | float) and not isinstance(a, bool) and math.isfinite(a) for a in alt)
    if not ok:
        msg = f"must be one finite altitude [m above ground] per coordinate ({len(coords)})"
        raise ServiceProblem(
            422, "invalid-input", f"properties.altitudes_m {msg}", errors=[("properties.altitudes_m", msg)]
        )
    for k in _EXPORT_PROPERTIES_3D:
        v = body_props.get(k)
        scalars = isinstance(v, list) and all(isinstance(x, int | float) for x in v)
        if isinstance(v, int | float | str) or scalars:
            props[k] = v

    def work() -> PlannedRoute3D:
        lonlat = np.asarray(coords, dtype=np.float64)
        for i, ll in enumerate(coords):
            m.to_local(ll, f"geometry.coordinates.{i}")
        xy = np.asarray(m.geo.to_local(lonlat), dtype=np.float64)
        xyz = np.column_stack([xy, np.asarray(alt, dtype=np.float64)])
        if not verify_levels_route(m, xyz).ok:
            raise RouteVerificationError("3D route fails the check")
        props["map"] = m.map_id
        return PlannedRoute3D(waypoints_m=xyz, waypoints_lonlat=lonlat, properties=props)

    try:
        route = await pool.run(work)
    except PointError as exc:
        raise ServiceProblem(422, "invalid-input", str(exc), errors=[(exc.field, exc.message)]) from exc
    except RouteVerificationError as exc:
        msg = "this route comes too close to a building or a no-fly area of the map in 3D: plan it again"
        raise ServiceProblem(422, "invalid-input", f"geometry: {msg}", errors=[("geometry", msg)]) from exc
    except InvalidInputError as exc:  # e.g. altitudes the export refuses (below ground, never airborne)
        raise ServiceProblem(
            422,
            "invalid-input",
            f"properties.altitudes_m: {exc}",
            errors=[("properties.altitudes_m", str(exc))],
        ) from exc
    return _document_response(m, route, format)


def _document_response(m: Any, route: Any, format: str) -> Response:
    stem = f"skyroute-{m.map_id}"
    return Response(
        content=route.document(format).encode("utf-8"),
        media_type=_MEDIA_3D[format],
        headers={"Content-Disposition": f'attachment; filename="{stem}.{format}"'},
    )


_MEDIA_3D = {
    "plan": "application/json", "kml": "application/vnd.google-earth.kml+xml", "gpx": "application/gpx+xml",
}  # fmt: skip


async def _plan_levels(
    m: Any,
    body: RouteRequest,
    pts: Any,
    names: Any,
    weight: float,
    snap: Any,
    sub: float,
    metrics: Any,
    pool: Any,
    format: str,
    schedule: Any,
) -> Response:
    """The 3D route of a request with ``levels`` or on a map with levels (``serve.levels.plan_levels``)."""
    from skyroute.serve.levels import plan_levels

    levels = body.levels
    _refuse_with_levels(snap, sub)
    _check_levels(m, levels)
    t0 = time.perf_counter()
    try:
        route = await pool.run_admitted(
            lambda: plan_levels(
                m,
                pts,
                levels=levels,
                names=names,
                risk_weight=weight,
                schedule=schedule,
                intents=body.intents,
                priority=body.priority,
                depart_within_s=body.depart_within_s,
                ground_wgs84_m=body.ground_wgs84_m,
            )
        )
    except ServiceProblem:  # shed (503): it never planned
        raise
    except Exception as exc:
        problem = plan_problem(exc, names=names)
        metrics.observe_plan(m.map_id, problem.code, time.perf_counter() - t0)
        raise problem from exc
    metrics.observe_plan(m.map_id, "ok", time.perf_counter() - t0)
    if format == "geojson":
        feat = route.feature()
        p = feat["properties"]
        if "times" not in p:
            p.update(schedule_properties(TimedRoute.of(route.waypoints_m, schedule)))
        p["points"] = route_points(
            pts, names, route.waypoints_lonlat, route.waypoints_m[:, :2], m.geo.to_local
        )
        p["volumes"] = _volumes(route.waypoints_m, p, m, None)
        return json_response(feat, media_type="application/geo+json")
    return _document_response(m, route, format)


def _refuse_with_levels(snap: Any, sub: float, prefix: str = "") -> None:
    given = [f"{prefix}{f}" for f, v in (("snap_m", snap), ("suboptimality", sub)) if v]
    if given:
        msg = "is not taken with levels (yet)"
        errors = [(f, msg) for f in given]
        raise ServiceProblem(422, "invalid-input", f"{', '.join(given)} {msg}", errors=errors)


def _check_levels(m: Any, levels: list[float] | None) -> None:
    """A request's ``levels`` as a stack (422 naming ``levels`` when bad); None: the map's own."""
    from skyroute.map.level import FlightLevels
    from skyroute.serve.levels import MAX_LEVELS

    if levels is None:
        return
    try:
        if len(levels) > MAX_LEVELS:
            raise InvalidInputError(f"at most {MAX_LEVELS} levels, got {len(levels)}")
        FlightLevels(tuple(levels)).check_clearance(float(getattr(m.geo, "clearance_m", 0.0) or 0.0))
    except InvalidInputError as exc:
        raise ServiceProblem(422, "invalid-input", f"levels: {exc}", errors=[("levels", str(exc))]) from exc


@router.post(
    "/v1/maps/{map_id}/routes:batch", tags=["routes"], summary="plan many routes", responses=ROUTE_RESPONSES
)
async def plan_batch(
    map_id: str,
    body: BatchRequest,
    catalog: CatalogDep,
    limits: LimitsDep,
    metrics: MetricsDep,
    pool: PoolDep,
) -> Response:
    m = served_map(catalog, map_id)
    if len(body.pairs) > limits.max_batch:
        msg = f"at most {limits.max_batch} pairs, got {len(body.pairs)}"
        raise ServiceProblem(422, "invalid-input", f"pairs: {msg}", errors=[("pairs", msg)])
    weight, snap, sub = route_options(limits, body)
    jobs = [_points(p, limits, prefix=f"pairs.{i}.") for i, p in enumerate(body.pairs)]
    levels = body.levels is not None or m.levels is not None  # 3D routes over flight levels (issue 24)
    if levels:
        from skyroute.serve.levels import plan_levels

        _refuse_with_levels(snap, sub)
        _check_levels(m, body.levels)

    def one(pts: Any, names: Any) -> dict[str, Any]:
        if levels:
            return plan_levels(m, pts, levels=body.levels, names=names, risk_weight=weight).feature()
        return m.plan(pts, names=names, risk_weight=weight, snap_m=snap, suboptimality=sub).feature()

    def work() -> list[dict[str, Any]]:
        out = []
        for i, (pts, names) in enumerate(jobs):
            t0 = time.perf_counter()
            try:
                feat = one(pts, names)
                metrics.observe_plan(m.map_id, "ok", time.perf_counter() - t0)
                out.append({"index": i, "status": 200, "route": feat})
            except Exception as exc:
                p = plan_problem(exc, names=names, altitude_m=m.altitude_m)
                metrics.observe_plan(m.map_id, p.code, time.perf_counter() - t0)
                pb = problem_body(p.status, p.code, p.detail, errors=p.errors)
                out.append({"index": i, "status": p.status, "problem": pb})
        return out

    results = await pool.run_admitted(work)  # one admission: a batch holds one thread
    ok = sum(1 for r in results if r["status"] == 200)
    return json_response(
        {"map": m.map_id, "count": len(results), "ok": ok, "failed": len(results) - ok, "results": results}
    )


_SAME_PLACE_M = 1.0  # [m] a route whose points all lie this close to A goes nowhere


def _refuse_same_place(m: Any, pts: Sequence[tuple[float, float]], names: Sequence[str]) -> None:
    """A 422 for a route that goes nowhere (every point within 1 m of A): never a verified 0 m route."""
    xy = np.asarray(m.geo.to_local(np.asarray(pts, dtype=np.float64)), dtype=np.float64)
    if np.all(np.hypot(*(xy - xy[0]).T) < _SAME_PLACE_M):
        msg = "B is the same place as A: a route needs somewhere to go; move B"
        raise ServiceProblem(422, "invalid-input", msg, errors=[(names[-1], msg)])


def _volumes(way: Any, props: dict[str, Any], m: Any, altitude_m: float | None) -> list[dict[str, Any]]:
    """The route's own 4D volumes for the page (:func:`skyroute.web.airspace.route_volumes`)."""
    alt = altitude_m if altitude_m is not None and math.isfinite(altitude_m) else None
    if alt is None and np.asarray(way).shape[1] == 2:
        return []
    return route_volumes(way, props_schedule(props), to_lonlat=m.geo.to_lonlat, altitude_m=alt)


def route_schedule(body: Any) -> Any:
    """The request's :class:`~skyroute.route.schedule.Schedule` (``depart`` default: now)."""
    from skyroute.route.schedule import Schedule

    speeds = {} if body.speed_m_s is None else {"speed_m_s": body.speed_m_s}
    try:
        return Schedule(body.depart, **speeds) if body.depart is not None else Schedule.now(**speeds)
    except InvalidInputError as exc:
        raise ServiceProblem(422, "invalid-input", f"depart: {exc}", errors=[("depart", str(exc))]) from exc


def _conflicts(exc: Exception) -> list[dict[str, Any]]:
    from skyroute.route.schedule import format_time

    return [
        {
            "intent_id": c.intent_id,
            "priority": c.priority,
            "state": c.state,
            "start": format_time(c.start),
            "end": format_time(c.end),
            "where": list(c.where_lonlat) if c.where_lonlat else None,
            "altitude_m": [v if v == v and abs(v) != float("inf") else None for v in c.altitude_m],
        }
        for c in getattr(exc, "conflicts", ())
    ]


def plan_problem(
    exc: Exception, *, names: Sequence[str] = ("from", "to"), altitude_m: float = math.nan
) -> ServiceProblem:
    """The problem-details error of a planning failure (logged when unexpected: a 500).

    Point and no-route errors are told in the user's words
    (:func:`skyroute.serve.wording.user_message`): which point (A, B, via 1),
    what is wrong and what to do; ``errors[].field`` still names the request field.
    """
    from skyroute.airspace.deconflict import ConflictError

    if isinstance(exc, ConflictError):
        return ServiceProblem(409, "intent-conflict", str(exc), members={"conflicts": _conflicts(exc)})
    if isinstance(exc, PointError):
        msg = user_message(exc, exc.field, names, altitude_m)
        return ServiceProblem(422, "invalid-input", msg, errors=[(exc.field, msg)])
    if isinstance(exc, NoRouteError):
        log.info("no route: %s", exc)
        return ServiceProblem(409, "no-route", user_message(exc, None, names, altitude_m))
    if isinstance(exc, RouteVerificationError):
        return ServiceProblem(500, "route-failed-verification", str(exc))
    if isinstance(exc, InvalidInputError):
        return ServiceProblem(422, "invalid-input", str(exc))
    log.exception("planning failed", exc_info=exc)
    return ServiceProblem(500, "internal-error", "planning failed on the server; see its log")


def route_options(limits: ServiceLimits, body: Any) -> tuple[float, float | None, float]:
    """(risk weight, snap [m], suboptimality) of a request, checked against the limits."""
    risk_weight, snap_m, sub = body.risk_weight, body.snap_m, getattr(body, "suboptimality", None)
    errors = []
    if risk_weight is not None and risk_weight > limits.max_risk_weight:
        errors.append(("risk_weight", f"must be <= {limits.max_risk_weight:g}, got {risk_weight!r}"))
    if snap_m is not None and snap_m > limits.max_snap_m:
        errors.append(("snap_m", f"must be <= {limits.max_snap_m:g} m, got {snap_m!r}"))
    if sub is not None and sub > limits.max_suboptimality:
        errors.append(("suboptimality", f"must be <= {limits.max_suboptimality:g}, got {sub!r}"))
    if errors:
        raise ServiceProblem(422, "invalid-input", "; ".join(f"{f} {m}" for f, m in errors), errors=errors)
    weight = DEFAULT_RISK_WEIGHT if risk_weight is None else float(risk_weight)
    return weight, snap_m, 0.0 if sub is None else float(sub)


def _points(
    pair: RouteRequest | RoutePair, limits: ServiceLimits, prefix: str = ""
) -> tuple[list[tuple[float, float]], list[str]]:
    """The points of a route (from, via..., to) as floats, and their field names (``via.0``)."""
    if len(pair.via) > limits.max_via:
        msg = f"at most {limits.max_via} points, got {len(pair.via)}"
        raise ServiceProblem(422, "invalid-input", f"{prefix}via: {msg}", errors=[(f"{prefix}via", msg)])
    pts = [tuple(pair.from_), *[tuple(v) for v in pair.via], tuple(pair.to)]
    names = [f"{prefix}from", *[f"{prefix}via.{i}" for i in range(len(pair.via))], f"{prefix}to"]
    return [(float(a), float(b)) for a, b in pts], names
