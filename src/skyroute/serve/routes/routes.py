"""Route planning: ``POST /v1/maps/{map_id}/routes`` (one route) and ``routes:batch`` (many).

Planning runs in the service's thread pool; every route returned has been
verified against the map's exact blocking geometry
(:meth:`skyroute.serve.catalog.ServedMap.plan`).
"""

from __future__ import annotations

import logging
import time
from typing import Annotated, Any, Literal

from skyroute._errors import InvalidInputError, MissingDependencyError, NoRouteError
from skyroute.serve.catalog import DEFAULT_RISK_WEIGHT, PointError, RouteVerificationError
from skyroute.serve.deps import CatalogDep, LimitsDep, MetricsDep, PoolDep, served_map
from skyroute.serve.limits import ServiceLimits
from skyroute.serve.problem import ServiceProblem, problem_body
from skyroute.serve.responses import export_response, json_response
from skyroute.serve.schemas import ROUTE_RESPONSES, BatchRequest, RoutePair, RouteRequest

try:
    from fastapi import APIRouter, Query
    from fastapi.responses import Response
except ImportError as exc:  # pragma: no cover - exercised when the extra is missing
    raise MissingDependencyError(getattr(exc, "name", None) or "fastapi", "serve", "skyroute serve") from exc

__all__ = ["plan_problem", "router"]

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
    weight, snap, sub = _options(limits, body)
    pts, names = _points(body, limits)
    t0 = time.perf_counter()
    try:
        route = await pool.run_admitted(
            lambda: m.plan(pts, names=names, risk_weight=weight, snap_m=snap, suboptimality=sub)
        )
    except ServiceProblem:  # shed (503): it never planned
        raise
    except Exception as exc:
        problem = plan_problem(exc)
        metrics.observe_plan(m.map_id, problem.code, time.perf_counter() - t0)
        raise problem from exc
    metrics.observe_plan(m.map_id, "ok", time.perf_counter() - t0)
    if format == "geojson":
        return json_response(route.feature(), media_type="application/geo+json")
    return export_response(route, format)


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
    weight, snap, sub = _options(limits, body)
    jobs = [_points(p, limits, prefix=f"pairs.{i}.") for i, p in enumerate(body.pairs)]

    def work() -> list[dict[str, Any]]:
        out = []
        for i, (pts, names) in enumerate(jobs):
            t0 = time.perf_counter()
            try:
                feat = m.plan(pts, names=names, risk_weight=weight, snap_m=snap, suboptimality=sub).feature()
                metrics.observe_plan(m.map_id, "ok", time.perf_counter() - t0)
                out.append({"index": i, "status": 200, "route": feat})
            except Exception as exc:
                p = plan_problem(exc)
                metrics.observe_plan(m.map_id, p.code, time.perf_counter() - t0)
                pb = problem_body(p.status, p.code, p.detail, errors=p.errors)
                out.append({"index": i, "status": p.status, "problem": pb})
        return out

    results = await pool.run_admitted(work)  # one admission: a batch holds one thread
    ok = sum(1 for r in results if r["status"] == 200)
    return json_response(
        {"map": m.map_id, "count": len(results), "ok": ok, "failed": len(results) - ok, "results": results}
    )


def plan_problem(exc: Exception) -> ServiceProblem:
    """The problem-details error of a planning failure (logged when unexpected: a 500)."""
    if isinstance(exc, PointError):
        return ServiceProblem(422, "invalid-input", str(exc), errors=[(exc.field, exc.message)])
    if isinstance(exc, NoRouteError):
        return ServiceProblem(409, "no-route", str(exc))
    if isinstance(exc, RouteVerificationError):
        return ServiceProblem(500, "route-failed-verification", str(exc))
    if isinstance(exc, InvalidInputError):
        return ServiceProblem(422, "invalid-input", str(exc))
    log.exception("planning failed", exc_info=exc)
    return ServiceProblem(500, "internal-error", "planning failed on the server; see its log")


def _options(limits: ServiceLimits, body: RouteRequest | BatchRequest) -> tuple[float, float | None, float]:
    """(risk weight, snap [m], suboptimality) of a request, checked against the limits."""
    risk_weight, snap_m, sub = body.risk_weight, body.snap_m, body.suboptimality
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
