"""The planning service: a FastAPI application (run it on uvicorn with ``skyroute serve``).

Endpoints (JSON, versioned under ``/v1``; the OpenAPI document is at
``/openapi.json``, its browsable form at ``/docs``):

- ``GET /v1/maps``: every map's id, name, altitude, (lon, lat) extent and leaf statistics.
- ``POST /v1/maps/{id}/routes``: ``{"from": [lon, lat], "to": [lon, lat], "via": [[lon, lat], ...],
  "risk_weight": w, "snap_m": m, "suboptimality": e}`` -> an RFC 7946 GeoJSON Feature
  (LineString of [lon, lat], as ``skyroute plan`` writes it; ``properties.altitude_m`` is the
  altitude above ground) with the route's metrics; ``?format=plan|kml|gpx`` returns that file
  instead.
- ``POST /v1/maps/{id}/routes:batch``: ``{"pairs": [{"from", "to", "via"?}, ...], "risk_weight"?,
  "snap_m"?, "suboptimality"?}`` -> one result per pair (a Feature, or a problem object), at most
  :attr:`ServiceLimits.max_batch` pairs.
- ``GET /v1/maps/{id}/cells?bbox=minlon,minlat,maxlon,maxlat``: the leaves meeting the box (GeoJSON).
- ``GET /v1/maps/{id}/buildings``: the buildings (GeoJSON) the web page draws.
- ``GET /v1/maps/{id}/zones``: the live no-fly zones (GeoJSON, lon/lat); ``POST`` the same
  path with a zone document (GeoJSON no-fly areas, ED-269 or ED-318, as
  :func:`skyroute.map.geozone_file.read_zones` reads) adds its zones (201);
  ``DELETE /v1/maps/{id}/zones/{zone_id}`` removes one. Plans that start after the
  answer avoid the new zones and are verified against their exact shapes
  (:mod:`skyroute.serve.zones`).
- ``GET /healthz``, ``GET /metrics`` (Prometheus text), ``GET /`` (the web planner page).

Errors are RFC 9457 problem details (:mod:`skyroute.serve.problem`): 400 malformed
JSON, 422 invalid input (the ``errors`` member names each field), 401 missing or
wrong API key, 404 unknown map, zone or path, 409 no route (or a zone identifier
already held, or live zones on a saved build), 413 body too large, 500
(never with a traceback). Planning runs in a thread pool, never on the event
loop. Routes are planned as ``skyroute plan`` plans them (the library's default
objective), and every route returned has been verified against the map's exact
blocking geometry (:func:`skyroute.route.verify.verify_route`, through
:meth:`skyroute.serve.catalog.ServedMap.verify`).
"""

from __future__ import annotations

import asyncio
import hmac
import json
import logging
import os
import time
from collections.abc import AsyncIterator, Awaitable, Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from contextlib import asynccontextmanager
from typing import Annotated, Any, Literal

from skyroute._errors import InvalidInputError, MissingDependencyError, NoRouteError
from skyroute.serve.catalog import (
    DEFAULT_RISK_WEIGHT,
    MapCatalog,
    PlannedRoute,
    PointError,
    RouteVerificationError,
    ServedMap,
)
from skyroute.serve.limits import ServiceLimits
from skyroute.serve.metrics import Metrics
from skyroute.serve.problem import PROBLEM_JSON, ServiceProblem, problem_body, problem_bytes
from skyroute.serve.zones import (
    LiveZones,
    UnknownZoneError,
    ZoneConflictError,
    ZoneInputError,
    ZonesUnavailableError,
)
from skyroute.web import layers
from skyroute.web.page import STATIC_DIR

try:
    from fastapi import Body, FastAPI, Query, Request
    from fastapi.exceptions import RequestValidationError
    from fastapi.responses import HTMLResponse, PlainTextResponse, Response
    from fastapi.staticfiles import StaticFiles
    from pydantic import BaseModel, ConfigDict, Field
    from starlette.exceptions import HTTPException as StarletteHTTPException
    from starlette.routing import Match
except ImportError as exc:  # pragma: no cover - exercised when the extra is missing
    raise MissingDependencyError(getattr(exc, "name", None) or "fastapi", "serve", "skyroute serve") from exc

__all__ = ["API_KEY_HEADER", "create_app"]

log = logging.getLogger(__name__)

API_KEY_HEADER = "X-API-Key"
"""Request header holding the API key, when the service was started with one."""
_PROTECTED_PREFIXES = ("/v1/", "/metrics")

# -- request models ------------------------------------------------------------------------------
Lon = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-180.0, le=180.0)]
Lat = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-90.0, le=90.0)]
LonLat = tuple[Lon, Lat]
_WEIGHT = Field(default=None, strict=True, allow_inf_nan=False, ge=0.0,
                description="risk weight w of the objective J = integral of (1 + w r) ds, as "
                f"`skyroute plan --risk-weight` (default {DEFAULT_RISK_WEIGHT:g})")  # fmt: skip
_SNAP = Field(default=None, strict=True, allow_inf_nan=False, ge=0.0,
              description="move endpoints in obstacle cells this far at most [m]")  # fmt: skip
_SUBOPT = Field(default=None, strict=True, allow_inf_nan=False, ge=0.0,
                description="weighted A* for long routes on large maps: the leaf path costs at "
                "most (1 + e) times the optimum, as `skyroute plan --suboptimality` "
                "(default 0: optimal)")  # fmt: skip


class RouteRequest(BaseModel):
    """A route from ``from`` to ``to`` through ``via`` (all WGS84 [lon, lat] degrees)."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True)

    from_: LonLat = Field(alias="from", description="start [lon, lat] (WGS84 degrees)")
    to: LonLat = Field(description="goal [lon, lat] (WGS84 degrees)")
    via: list[LonLat] = Field(default_factory=list, description="points to pass, in order")
    risk_weight: float | None = _WEIGHT
    snap_m: float | None = _SNAP
    suboptimality: float | None = _SUBOPT


class RoutePair(BaseModel):
    """One pair of a batch."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True)

    from_: LonLat = Field(alias="from")
    to: LonLat
    via: list[LonLat] = Field(default_factory=list)


class BatchRequest(BaseModel):
    """Many routes on one map, with shared options."""

    model_config = ConfigDict(extra="forbid")

    pairs: list[RoutePair] = Field(min_length=1)
    risk_weight: float | None = _WEIGHT
    snap_m: float | None = _SNAP
    suboptimality: float | None = _SUBOPT


# -- helpers ---------------------------------------------------------------------------------------
def _json(doc: Any, *, media_type: str = "application/json", status: int = 200) -> Response:
    body = json.dumps(doc, ensure_ascii=False, allow_nan=False, separators=(",", ":")).encode("utf-8")
    return Response(content=body, media_type=media_type, status_code=status)


def _problem_response(exc: ServiceProblem, instance: str | None = None) -> Response:
    body = problem_body(exc.status, exc.code, exc.detail, errors=exc.errors, instance=instance)
    return Response(content=problem_bytes(body), status_code=exc.status, media_type=PROBLEM_JSON,
                    headers=exc.headers)  # fmt: skip


def _field_of(loc: Iterable[Any]) -> str:
    parts = [str(p) for p in loc]
    if parts and parts[0] in ("body", "query", "path", "header"):
        parts = parts[1:]
    return ".".join(parts) or "body"


def _options(
    catalog_limits: ServiceLimits, body: RouteRequest | BatchRequest
) -> tuple[float, float | None, float]:
    """(risk weight, snap [m], suboptimality) of a request, checked against the limits."""
    risk_weight, snap_m, sub = body.risk_weight, body.snap_m, body.suboptimality
    errors = []
    if risk_weight is not None and risk_weight > catalog_limits.max_risk_weight:
        errors.append(("risk_weight", f"must be <= {catalog_limits.max_risk_weight:g}, got {risk_weight!r}"))
    if snap_m is not None and snap_m > catalog_limits.max_snap_m:
        errors.append(("snap_m", f"must be <= {catalog_limits.max_snap_m:g} m, got {snap_m!r}"))
    if sub is not None and sub > catalog_limits.max_suboptimality:
        errors.append(("suboptimality", f"must be <= {catalog_limits.max_suboptimality:g}, got {sub!r}"))
    if errors:
        raise ServiceProblem(422, "invalid-input", "; ".join(f"{f} {m}" for f, m in errors), errors=errors)
    weight = DEFAULT_RISK_WEIGHT if risk_weight is None else float(risk_weight)
    return weight, snap_m, 0.0 if sub is None else float(sub)


def _points(
    pair: RouteRequest | RoutePair, limits: ServiceLimits, prefix: str = ""
) -> tuple[list[tuple[float, float]], list[str]]:
    if len(pair.via) > limits.max_via:
        msg = f"at most {limits.max_via} points, got {len(pair.via)}"
        raise ServiceProblem(422, "invalid-input", f"{prefix}via: {msg}", errors=[(f"{prefix}via", msg)])
    pts = [tuple(pair.from_), *[tuple(v) for v in pair.via], tuple(pair.to)]
    names = [f"{prefix}from", *[f"{prefix}via.{i}" for i in range(len(pair.via))], f"{prefix}to"]
    return [(float(a), float(b)) for a, b in pts], names


def _plan_problem(exc: Exception) -> ServiceProblem:
    """The problem-details error of a planning failure."""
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


def _export(route: PlannedRoute, fmt: str) -> Response:
    from skyroute import export as route_export

    lonlat, alt, props = route.waypoints_lonlat, route.altitude_m, route.properties
    stem = f"skyroute-{props.get('map', 'route')}"
    if fmt == "plan":
        body, media, ext = (
            json.dumps(route_export.route_plan(lonlat, altitude_m=alt), indent=1),
            "application/json",
            "plan",
        )
    elif fmt == "kml":
        body, media, ext = (
            route_export.route_kml(lonlat, altitude_m=alt, properties=props),
            "application/vnd.google-earth.kml+xml",
            "kml",
        )
    else:
        body, media, ext = (
            route_export.route_gpx(lonlat, altitude_m=alt, properties=props),
            "application/gpx+xml",
            "gpx",
        )
    return Response(content=body.encode("utf-8"), media_type=media,
                    headers={"Content-Disposition": f'attachment; filename="{stem}.{ext}"'})  # fmt: skip


# -- the ASGI guard: body size, API key, metrics ---------------------------------------------------
class _Guard:
    """Outermost middleware: times and counts requests, enforces the API key and the body limit."""

    def __init__(self, app: Any, *, service: FastAPI, limits: ServiceLimits, metrics: Metrics,
                 api_key: str | None) -> None:  # fmt: skip
        self.app = app
        self.service = service
        self.limits = limits
        self.metrics = metrics
        self.api_key = api_key

    def _template(self, scope: dict[str, Any]) -> str:
        for route in self.service.router.routes:
            match, _ = route.matches(scope)
            if match == Match.FULL:
                return str(getattr(route, "path", "other"))
        return "unmatched"

    async def __call__(self, scope: dict[str, Any], receive: Callable[[], Awaitable[dict[str, Any]]],
                       send: Callable[[dict[str, Any]], Awaitable[None]]) -> None:  # fmt: skip
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        t0 = time.perf_counter()
        status = {"code": 500}

        async def send_tracked(message: dict[str, Any]) -> None:
            if message["type"] == "http.response.start":
                status["code"] = int(message["status"])
            await send(message)

        self.metrics.request_started()
        try:
            await self._handle(scope, receive, send_tracked)
        finally:
            self.metrics.request_finished()
            self.metrics.observe_request(scope.get("method", ""), self._template(scope), status["code"],
                                         time.perf_counter() - t0)  # fmt: skip

    async def _reject(self, send: Callable[[dict[str, Any]], Awaitable[None]], exc: ServiceProblem,
                      path: str) -> None:  # fmt: skip
        body = problem_bytes(problem_body(exc.status, exc.code, exc.detail, instance=path))
        headers = [(b"content-type", PROBLEM_JSON.encode()), (b"content-length", str(len(body)).encode())]
        headers += [(k.lower().encode(), v.encode()) for k, v in exc.headers.items()]
        await send({"type": "http.response.start", "status": exc.status, "headers": headers})
        await send({"type": "http.response.body", "body": body})

    async def _handle(self, scope: dict[str, Any], receive: Callable[[], Awaitable[dict[str, Any]]],
                      send: Callable[[dict[str, Any]], Awaitable[None]]) -> None:  # fmt: skip
        path = scope.get("path", "")
        if (
            self.api_key is not None
            and path.startswith(_PROTECTED_PREFIXES)
            and scope.get("method") != "OPTIONS"
        ):
            given = dict(scope.get("headers") or []).get(API_KEY_HEADER.lower().encode(), b"")
            if not hmac.compare_digest(given, self.api_key.encode()):
                what = "missing" if not given else "wrong"
                await self._reject(send, ServiceProblem(
                    401, "unauthorized", f"the {API_KEY_HEADER} header is {what}; this service needs a key",
                    headers={"WWW-Authenticate": f'ApiKey header="{API_KEY_HEADER}"'}), path)  # fmt: skip
                return
        limit = self.limits.max_body_bytes
        too_big = ServiceProblem(
            413, "body-too-large", f"the request body is larger than the limit of {limit} bytes"
        )
        headers = dict(scope.get("headers") or [])
        declared = headers.get(b"content-length")
        if declared is not None:
            try:
                if int(declared) > limit:
                    await self._reject(send, too_big, path)
                    return
            except ValueError:
                pass
        if scope.get("method") in ("GET", "HEAD", "OPTIONS"):
            await self.app(scope, receive, send)
            return
        chunks, size = [], 0
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > limit:
                await self._reject(send, too_big, path)
                return
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        sent = {"done": False}

        async def replay() -> dict[str, Any]:
            if not sent["done"]:
                sent["done"] = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


# -- the application ---------------------------------------------------------------------------------
def create_app(
    maps: Iterable[ServedMap],
    *,
    limits: ServiceLimits | None = None,
    api_key: str | None = None,
    cors_origins: Iterable[str] = (),
    page: bool = True,
) -> FastAPI:
    """Build the planning service over a fixed set of maps.

    Parameters
    ----------
    maps
        The :class:`~skyroute.serve.catalog.ServedMap` objects to serve (ids unique).
    limits
        Request limits (default :class:`ServiceLimits`).
    api_key
        If given, every ``/v1`` and ``/metrics`` request must carry it in the
        ``X-API-Key`` header (401 otherwise). ``skyroute serve`` requires one
        when binding beyond loopback.
    cors_origins
        Origins allowed to call the API from a browser (CORS); none by default
        (CORS off).
    page
        Serve the web planner page at ``/`` and its static files at ``/static``.

    Returns
    -------
    fastapi.FastAPI
        The application; run it with uvicorn.

    Raises
    ------
    InvalidInputError
        For no maps, duplicate ids, an empty API key or bad limits.
    """
    catalog = MapCatalog(maps)
    for m in catalog:
        m.warm()
    limits = limits if limits is not None else ServiceLimits()
    if not isinstance(limits, ServiceLimits):
        raise InvalidInputError(f"limits must be a ServiceLimits, got {type(limits).__name__}")
    if api_key is not None and (not isinstance(api_key, str) or len(api_key) < 8):
        raise InvalidInputError("api_key must be a string of at least 8 characters")
    origins = [str(o) for o in cors_origins]
    threads = limits.planning_threads or max(2, os.cpu_count() or 2)
    metrics = Metrics()
    executor = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="skyroute-plan")

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        yield
        executor.shutdown(wait=False, cancel_futures=True)

    from skyroute import __version__

    app = FastAPI(
        title="skyroute planning service",
        version=__version__,
        description=(
            "Risk-aware drone route planning over city maps. Coordinates in and out are WGS84 "
            "[lon, lat] degrees; altitudes (properties.altitude_m) are metres above ground. Errors are "
            "RFC 9457 problem details. When started with an API key, /v1 and /metrics need the "
            f"{API_KEY_HEADER} header."
        ),
        lifespan=lifespan,
    )
    app.state.catalog = catalog
    app.state.limits = limits
    app.state.metrics = metrics
    app.state.executor = executor

    async def run(fn: Callable[..., Any], *args: Any) -> Any:
        return await asyncio.get_running_loop().run_in_executor(executor, fn, *args)

    def get_map(map_id: str) -> ServedMap:
        m = catalog.get(map_id)
        if m is None:
            raise ServiceProblem(
                404, "unknown-map", f"no map with id {map_id!r}; known maps: {', '.join(catalog.ids)}"
            )
        return m

    # -- error handlers ---------------------------------------------------------------------------
    @app.exception_handler(ServiceProblem)
    async def _on_problem(request: Request, exc: ServiceProblem) -> Response:
        return _problem_response(exc, request.url.path)

    @app.exception_handler(RequestValidationError)
    async def _on_validation(request: Request, exc: RequestValidationError) -> Response:
        errs = exc.errors()
        if any(e.get("type") == "json_invalid" for e in errs):
            e = next(e for e in errs if e.get("type") == "json_invalid")
            ctx = e.get("ctx") or {}
            detail = f"the request body is not valid JSON ({ctx.get('error', e.get('msg', ''))})"
            return _problem_response(ServiceProblem(400, "malformed-json", detail, errors=[("body", detail)]),
                                     request.url.path)  # fmt: skip
        pairs = [(_field_of(e.get("loc", ())), str(e.get("msg", "invalid"))) for e in errs]
        if any(e.get("type") == "model_attributes_type" or e.get("loc") == ("body",) for e in errs):
            pairs = pairs if pairs else [("body", "the body must be a JSON object")]
        detail = "invalid input: " + "; ".join(f"{f}: {m}" for f, m in pairs[:5])
        return _problem_response(ServiceProblem(422, "invalid-input", detail, errors=pairs), request.url.path)

    @app.exception_handler(StarletteHTTPException)
    async def _on_http(request: Request, exc: StarletteHTTPException) -> Response:
        code = {404: "not-found", 405: "method-not-allowed"}.get(exc.status_code, "http-error")
        detail = str(exc.detail) if exc.status_code != 404 else f"no such path: {request.url.path}"
        problem = ServiceProblem(exc.status_code, code, detail, headers=dict(exc.headers or {}))
        return _problem_response(problem,
                                 request.url.path)  # fmt: skip

    @app.exception_handler(Exception)
    async def _on_error(request: Request, exc: Exception) -> Response:
        log.exception("unhandled error on %s %s", request.method, request.url.path, exc_info=exc)
        return _problem_response(ServiceProblem(500, "internal-error", "internal error; see the server log"),
                                 request.url.path)  # fmt: skip

    # -- endpoints --------------------------------------------------------------------------------
    @app.get("/healthz", tags=["service"], summary="liveness")
    async def healthz() -> Response:
        return _json({"status": "ok", "maps": len(catalog), "version": __version__, "pid": os.getpid()})

    @app.get("/metrics", tags=["service"], summary="Prometheus metrics", response_class=PlainTextResponse)
    async def metrics_text() -> Response:
        return PlainTextResponse(metrics.render(), media_type="text/plain; version=0.0.4; charset=utf-8")

    @app.get("/v1/maps", tags=["maps"], summary="the maps served")
    async def list_maps() -> Response:
        return _json({"maps": [m.info() for m in catalog]})

    @app.get("/v1/maps/{map_id}/buildings", tags=["maps"], summary="buildings (GeoJSON, lon/lat)")
    async def buildings(map_id: str) -> Response:
        m = get_map(map_id)
        doc = await run(m.buildings)
        return _json(doc, media_type="application/geo+json")

    @app.get("/v1/maps/{map_id}/cells", tags=["maps"], summary="the leaves in a box (GeoJSON, lon/lat)")
    async def cells(
        map_id: str,
        bbox: Annotated[
            str | None, Query(description="min lon,min lat,max lon,max lat [degrees]; default the whole map")
        ] = None,
        format: Annotated[
            Literal["geojson", "compact"],
            Query(description="geojson (default) or compact: every leaf as integer arrays, for the web page"),
        ] = "geojson",
    ) -> Response:
        m = get_map(map_id)
        box_m = None
        if bbox is not None:
            box_m = _parse_bbox(m, bbox)
        if format == "compact":
            if bbox is not None:
                raise ServiceProblem(
                    422,
                    "invalid-input",
                    "bbox: the compact format is always the whole map",
                    errors=[("bbox", "not allowed with format=compact")],
                )
            return _json(await run(m.cells_compact))

        def work() -> dict[str, Any]:
            dec = m.view().decomposition  # with the live zones
            return layers.cells_geojson(dec, m.geo, box_m=box_m, max_cells=limits.max_cells)

        try:
            doc = await run(work)
        except InvalidInputError as exc:
            raise ServiceProblem(422, "invalid-input", f"bbox: {exc}", errors=[("bbox", str(exc))]) from exc
        return _json(doc, media_type="application/geo+json")

    route_responses: dict[int | str, dict[str, Any]] = {
        200: {"description": "the route: a GeoJSON Feature (or the file asked for with ?format=)"},
        400: {"description": "malformed JSON"}, 401: {"description": "API key missing or wrong"},
        404: {"description": "unknown map"}, 409: {"description": "no route joins the points"},
        413: {"description": "body too large"}, 422: {"description": "invalid input (see errors[].field)"},
    }  # fmt: skip

    @app.post(
        "/v1/maps/{map_id}/routes", tags=["routes"], summary="plan one route", responses=route_responses
    )
    async def plan_route(
        map_id: str,
        body: RouteRequest,
        format: Annotated[
            Literal["geojson", "plan", "kml", "gpx"], Query(description="response format")
        ] = "geojson",
    ) -> Response:
        m = get_map(map_id)
        weight, snap, sub = _options(limits, body)
        pts, names = _points(body, limits)
        t0 = time.perf_counter()
        try:
            route = await run(
                lambda: m.plan(pts, names=names, risk_weight=weight, snap_m=snap, suboptimality=sub)
            )
        except Exception as exc:
            problem = _plan_problem(exc)
            metrics.observe_plan(m.map_id, problem.code, time.perf_counter() - t0)
            raise problem from exc
        metrics.observe_plan(m.map_id, "ok", time.perf_counter() - t0)
        if format == "geojson":
            return _json(route.feature(), media_type="application/geo+json")
        return _export(route, format)

    @app.post("/v1/maps/{map_id}/routes:batch", tags=["routes"], summary="plan many routes",
              responses=route_responses)  # fmt: skip
    async def plan_batch(map_id: str, body: BatchRequest) -> Response:
        m = get_map(map_id)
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
                    feat = m.plan(
                        pts, names=names, risk_weight=weight, snap_m=snap, suboptimality=sub
                    ).feature()
                    metrics.observe_plan(m.map_id, "ok", time.perf_counter() - t0)
                    out.append({"index": i, "status": 200, "route": feat})
                except Exception as exc:
                    p = _plan_problem(exc)
                    metrics.observe_plan(m.map_id, p.code, time.perf_counter() - t0)
                    pb = problem_body(p.status, p.code, p.detail, errors=p.errors)
                    out.append({"index": i, "status": p.status, "problem": pb})
            return out

        results = await run(work)
        ok = sum(1 for r in results if r["status"] == 200)
        return _json({"map": m.map_id, "count": len(results), "ok": ok, "failed": len(results) - ok,
                      "results": results})  # fmt: skip

    # -- live zones ---------------------------------------------------------------------------
    def zones_of(m: ServedMap) -> LiveZones:
        try:
            return m.zones
        except ZonesUnavailableError as exc:
            raise ServiceProblem(409, "zones-unavailable", str(exc)) from exc

    zone_responses: dict[int | str, dict[str, Any]] = {
        400: {"description": "malformed JSON"}, 401: {"description": "API key missing or wrong"},
        404: {"description": "unknown map or zone"},
        409: {"description": "a zone with that identifier is held, or the map takes no live zones"},
        413: {"description": "body too large"}, 422: {"description": "invalid zone (see errors[].field)"},
    }  # fmt: skip

    @app.get("/v1/maps/{map_id}/zones", tags=["zones"], summary="the live no-fly zones (GeoJSON, lon/lat)",
             responses=zone_responses)  # fmt: skip
    async def list_zones(map_id: str) -> Response:
        zones = zones_of(get_map(map_id))
        return _json(await run(zones.listing), media_type="application/geo+json")

    @app.post("/v1/maps/{map_id}/zones", tags=["zones"], summary="add live no-fly zones", status_code=201,
              responses={201: {"description": "the zones added (GeoJSON Features, lon/lat)"},
                         **zone_responses})  # fmt: skip
    async def add_zones(
        map_id: str,
        body: Annotated[
            Any,
            Body(description="a zone document: GeoJSON no-fly areas (a Feature or FeatureCollection: "
                 "Polygon, MultiPolygon, or Point with radius_m; optional id, name, restriction, "
                 "lower_m, upper_m, start, end), an ED-269 UASZoneList or an ED-318 FeatureCollection; "
                 "WGS84 [lon, lat]"),
        ],
    ) -> Response:  # fmt: skip
        m = get_map(map_id)
        zones = zones_of(m)
        try:
            out = await run(lambda: zones.add(body, warm_risk_weight=DEFAULT_RISK_WEIGHT))
        except ZoneInputError as exc:
            raise ServiceProblem(422, "invalid-zone", str(exc), errors=exc.errors) from exc
        except ZoneConflictError as exc:
            raise ServiceProblem(409, "zone-exists", str(exc)) from exc
        log.info("map %s: zones added: %s", m.map_id, ", ".join(f["id"] for f in out["zones"]))
        return _json({"map": m.map_id, **out}, status=201)

    @app.delete("/v1/maps/{map_id}/zones/{zone_id:path}", tags=["zones"], summary="remove a live zone",
                responses=zone_responses)  # fmt: skip
    async def delete_zone(map_id: str, zone_id: str) -> Response:
        m = get_map(map_id)
        zones = zones_of(m)
        try:
            out = await run(lambda: zones.remove(zone_id, warm_risk_weight=DEFAULT_RISK_WEIGHT))
        except UnknownZoneError as exc:
            raise ServiceProblem(404, "unknown-zone", str(exc)) from exc
        log.info("map %s: zone removed: %s", m.map_id, zone_id)
        return _json({"map": m.map_id, **out})

    if page:
        from skyroute.web import page as _page

        @app.get("/", include_in_schema=False)
        async def index() -> Response:
            html = _page.service_page(catalog, api_key_required=api_key is not None)
            return HTMLResponse(html, headers={"Cache-Control": "no-cache"})

        app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")

    if origins:
        from fastapi.middleware.cors import CORSMiddleware

        app.add_middleware(CORSMiddleware, allow_origins=origins, allow_methods=["GET", "POST", "DELETE"],
                           allow_headers=["Content-Type", API_KEY_HEADER])  # fmt: skip
    app.add_middleware(_Guard, service=app, limits=limits, metrics=metrics, api_key=api_key)
    return app


def _parse_bbox(m: ServedMap, text: str) -> tuple[float, float, float, float]:
    """``min lon,min lat,max lon,max lat`` [degrees] -> the local box (x0, y0, x1, y1) [m] it covers."""
    import numpy as np

    def bad(msg: str) -> ServiceProblem:
        return ServiceProblem(422, "invalid-input", f"bbox: {msg}", errors=[("bbox", msg)])

    parts = [p.strip() for p in text.split(",")]
    try:
        v = [float(p) for p in parts]
    except ValueError as exc:
        raise bad(f"must be 4 numbers min lon,min lat,max lon,max lat, got {text!r}") from exc
    if len(v) != 4 or not all(np.isfinite(v)):
        raise bad(f"must be 4 finite numbers min lon,min lat,max lon,max lat, got {text!r}")
    lon0, lat0, lon1, lat1 = v
    if not (-180 <= lon0 < lon1 <= 180 and -90 <= lat0 < lat1 <= 90):
        raise bad(f"needs -180 <= min lon < max lon <= 180 and -90 <= min lat < max lat <= 90, got {text!r}")
    t = np.linspace(0.0, 1.0, 9)
    lons = np.concatenate(
        [lon0 + (lon1 - lon0) * t, np.full(9, lon1), lon0 + (lon1 - lon0) * t, np.full(9, lon0)]
    )
    lats = np.concatenate(
        [np.full(9, lat0), lat0 + (lat1 - lat0) * t, np.full(9, lat1), lat0 + (lat1 - lat0) * t]
    )
    xy = np.asarray(m.geo.to_local(np.column_stack([lons, lats])), dtype=np.float64)
    return float(xy[:, 0].min()), float(xy[:, 1].min()), float(xy[:, 0].max()), float(xy[:, 1].max())
