"""Operations endpoints: liveness, Prometheus metrics and the web planner page."""

from __future__ import annotations

import os

from skyroute._errors import MissingDependencyError
from skyroute.serve.deps import CatalogDep, MetricsDep, SettingsDep, get_service
from skyroute.serve.responses import json_response
from skyroute.web import page as web_page
from skyroute.web.page import STATIC_DIR

try:
    from fastapi import APIRouter, Request
    from fastapi.responses import HTMLResponse, PlainTextResponse, Response
    from fastapi.staticfiles import StaticFiles
except ImportError as exc:  # pragma: no cover - exercised when the extra is missing
    raise MissingDependencyError(getattr(exc, "name", None) or "fastapi", "serve", "skyroute serve") from exc

__all__ = ["STATIC_DIR", "page_router", "router", "static_files"]

"""The web page's static files (the folder beside the page module)."""

router = APIRouter()
"""``/healthz`` and ``/metrics``."""

page_router = APIRouter()
"""The web planner page at ``/`` (not in the OpenAPI document)."""


@router.get("/healthz", tags=["service"], summary="liveness")
async def healthz(catalog: CatalogDep) -> Response:
    from skyroute import __version__

    return json_response({"status": "ok", "maps": len(catalog), "version": __version__, "pid": os.getpid()})


@router.get("/metrics", tags=["service"], summary="Prometheus metrics", response_class=PlainTextResponse)
async def metrics_text(metrics: MetricsDep) -> Response:
    return PlainTextResponse(metrics.render(), media_type="text/plain; version=0.0.4; charset=utf-8")


@page_router.get("/", include_in_schema=False)
async def index(catalog: CatalogDep, settings: SettingsDep, request: Request) -> Response:
    service = await get_service(request)
    html = web_page.service_page(
        catalog, api_key_required=settings.api_key is not None, stored_intents=service.store is not None
    )
    return HTMLResponse(html, headers={"Cache-Control": "no-cache"})


def static_files() -> StaticFiles:
    """The ASGI app serving :data:`STATIC_DIR` (mounted at ``/static``)."""
    return StaticFiles(directory=STATIC_DIR)
