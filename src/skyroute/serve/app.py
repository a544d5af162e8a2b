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
- With an airspace store (``store=``, ``skyroute serve --store``): the InterUSS automated-testing
  flight_planning v1 interface at ``/flight_planning/v1`` (:mod:`skyroute.serve.routes.flight_planning`),
  bearer-token auth when a :class:`~skyroute.serve.auth.TokenVerifier` is given;
  ``POST /v1/maps/{id}/flights``: a flight deconflicted against the store, optionally submitted
  in the same store transaction that read the airspace it was planned on; and
  ``GET /v1/maps/{id}/intents``: the stored intents over the map (:mod:`skyroute.serve.routes.flights`).

Errors are RFC 9457 problem details (:mod:`skyroute.serve.problem`): 400 malformed
JSON, 422 invalid input (the ``errors`` member names each field), 401 missing or
wrong API key, 404 unknown map, zone or path, 409 no route (or a zone identifier
already held, or live zones on a saved build), 413 body too large, 429 over a client's
rate limit and 503 when the planning queue is full (both with ``Retry-After``;
:mod:`skyroute.serve.admission`), 500 (never with a traceback). Planning runs in a thread pool,
never on the event loop. Routes are planned as ``skyroute plan`` plans them (the library's default
objective), and every route returned has been verified against the map's exact blocking geometry
(:func:`skyroute.route.verify.verify_route`, through
:meth:`skyroute.serve.catalog.ServedMap.verify`).
"""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator, Iterable
from contextlib import asynccontextmanager

from skyroute._errors import MissingDependencyError
from skyroute.serve.auth import TokenVerifier
from skyroute.serve.catalog import MapCatalog, ServedMap
from skyroute.serve.deps import API_KEY_HEADER, PlanningPool, Service, ServiceSettings
from skyroute.serve.guard import ServiceGuard
from skyroute.serve.handlers import add_exception_handlers
from skyroute.serve.limits import ServiceLimits
from skyroute.serve.metrics import Metrics
from skyroute.serve.routes import flight_planning as fp_routes
from skyroute.serve.routes import flights as flight_routes
from skyroute.serve.routes import maps as maps_routes
from skyroute.serve.routes import ops
from skyroute.serve.routes import routes as route_routes
from skyroute.serve.routes import zones as zone_routes
from skyroute.store.base import AirspaceStore

try:
    from fastapi import FastAPI
except ImportError as exc:  # pragma: no cover - exercised when the extra is missing
    raise MissingDependencyError(getattr(exc, "name", None) or "fastapi", "serve", "skyroute serve") from exc

__all__ = ["API_KEY_HEADER", "create_app"]

log = logging.getLogger(__name__)

_DESCRIPTION = (
    "Risk-aware drone route planning over city maps. Coordinates in and out are WGS84 "
    "[lon, lat] degrees; altitudes (properties.altitude_m) are metres above ground. Errors are "
    "RFC 9457 problem details. When started with an API key, /v1 and /metrics need the "
    f"{API_KEY_HEADER} header."
)


def create_app(
    maps: Iterable[ServedMap],
    *,
    limits: ServiceLimits | None = None,
    api_key: str | None = None,
    cors_origins: Iterable[str] = (),
    page: bool = True,
    store: AirspaceStore | None = None,
    auth: TokenVerifier | None = None,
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
    store
        The airspace store; with one, the USS interfaces are served (closed with the app).
    auth
        Verifies the USS interfaces' bearer tokens; None: they are open (``skyroute serve``
        allows that only on loopback).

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
    settings = ServiceSettings.from_options(limits, api_key=api_key, cors_origins=cors_origins, page=page)
    metrics = Metrics()
    pool = PlanningPool.for_limits(settings.limits, metrics=metrics)
    service = Service(catalog, settings, metrics, pool, store, auth)
    if store is not None and auth is None:
        log.warning("the USS interfaces (%s) are served without authentication", fp_routes.PREFIX)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        yield
        service.pool.shutdown()
        if store is not None:
            store.close()

    from skyroute import __version__

    app = FastAPI(
        title="skyroute planning service", version=__version__, description=_DESCRIPTION, lifespan=lifespan
    )
    app.state.service = service
    # the parts, as before the split into routers
    app.state.catalog, app.state.limits = catalog, settings.limits
    app.state.metrics, app.state.executor = service.metrics, service.pool.executor
    _mount(app, service)
    return app


def _mount(app: FastAPI, service: Service) -> None:
    """The routers, static files and middleware of ``service`` on ``app``."""
    add_exception_handlers(app)
    _include_routers(app, service)
    _add_middleware(app, service)


def _include_routers(app: FastAPI, service: Service) -> None:
    """The routers (one per resource): the USS ones with a store, the page when asked for."""
    for router in (ops.router, maps_routes.router, route_routes.router, zone_routes.router):
        app.include_router(router)
    if service.store is not None:
        app.include_router(fp_routes.router)
        app.include_router(flight_routes.router)
    if service.settings.page:
        app.include_router(ops.page_router)
        app.mount("/static", ops.static_files(), name="static")


def _add_middleware(app: FastAPI, service: Service) -> None:
    """CORS (when origins are named) and the guard (limits, API key, metrics) outermost."""
    settings = service.settings
    if settings.cors_origins:
        from fastapi.middleware.cors import CORSMiddleware

        app.add_middleware(
            CORSMiddleware,
            allow_origins=list(settings.cors_origins),
            allow_methods=["GET", "POST", "DELETE"],
            allow_headers=["Content-Type", API_KEY_HEADER],
        )
    app.add_middleware(
        ServiceGuard, service=app, limits=settings.limits, metrics=service.metrics, api_key=settings.api_key
    )
