"""The service's response bodies: compact JSON, RFC 9457 problems and route files."""

from __future__ import annotations

import json
from typing import Any

from skyroute._errors import MissingDependencyError
from skyroute.serve.catalog import PlannedRoute
from skyroute.serve.problem import PROBLEM_JSON, ServiceProblem, problem_body, problem_bytes

try:
    from fastapi.responses import Response
except ImportError as exc:  # pragma: no cover - exercised when the extra is missing
    raise MissingDependencyError(getattr(exc, "name", None) or "fastapi", "serve", "skyroute serve") from exc

__all__ = ["export_response", "json_response", "problem_response"]


def json_response(doc: Any, *, media_type: str = "application/json", status: int = 200) -> Response:
    """``doc`` as compact UTF-8 JSON (no NaN) with ``media_type`` and ``status``."""
    body = json.dumps(doc, ensure_ascii=False, allow_nan=False, separators=(",", ":")).encode("utf-8")
    return Response(content=body, media_type=media_type, status_code=status)


def problem_response(exc: ServiceProblem, instance: str | None = None) -> Response:
    """The problem-details response of ``exc`` (``instance``: the request path)."""
    body = problem_body(exc.status, exc.code, exc.detail, errors=exc.errors, instance=instance)
    body.update({k: v for k, v in exc.members.items() if k not in body})
    return Response(
        content=problem_bytes(body), status_code=exc.status, media_type=PROBLEM_JSON, headers=exc.headers
    )


def export_response(route: PlannedRoute, fmt: str) -> Response:
    """``route`` as a downloaded file: ``fmt`` ``"plan"`` (QGroundControl), ``"kml"`` or ``"gpx"``."""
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
    return Response(
        content=body.encode("utf-8"),
        media_type=media,
        headers={"Content-Disposition": f'attachment; filename="{stem}.{ext}"'},
    )
