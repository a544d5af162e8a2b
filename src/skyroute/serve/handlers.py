"""The service's exception handlers: every error leaves as an RFC 9457 problem, never a traceback.

A :class:`~skyroute.serve.problem.ServiceProblem` is answered as it says;
request validation errors become 400 ``malformed-json`` or 422
``invalid-input`` (one ``errors`` member per field); Starlette's HTTP errors
become ``not-found`` / ``method-not-allowed``; anything else is logged and
answered 500 ``internal-error``.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from typing import Any

from skyroute._errors import MissingDependencyError
from skyroute.serve.problem import ServiceProblem
from skyroute.serve.responses import problem_response

try:
    from fastapi import FastAPI, Request
    from fastapi.exceptions import RequestValidationError
    from fastapi.responses import Response
    from starlette.exceptions import HTTPException as StarletteHTTPException
except ImportError as exc:  # pragma: no cover - exercised when the extra is missing
    raise MissingDependencyError(getattr(exc, "name", None) or "fastapi", "serve", "skyroute serve") from exc

__all__ = ["add_exception_handlers"]

log = logging.getLogger(__name__)


def _field_of(loc: Iterable[Any]) -> str:
    parts = [str(p) for p in loc]
    if parts and parts[0] in ("body", "query", "path", "header"):
        parts = parts[1:]
    return ".".join(parts) or "body"


async def _on_problem(request: Request, exc: ServiceProblem) -> Response:
    return problem_response(exc, request.url.path)


async def _on_validation(request: Request, exc: RequestValidationError) -> Response:
    errs = exc.errors()
    if any(e.get("type") == "json_invalid" for e in errs):
        e = next(e for e in errs if e.get("type") == "json_invalid")
        ctx = e.get("ctx") or {}
        detail = f"the request body is not valid JSON ({ctx.get('error', e.get('msg', ''))})"
        return problem_response(
            ServiceProblem(400, "malformed-json", detail, errors=[("body", detail)]), request.url.path
        )
    pairs = [(_field_of(e.get("loc", ())), str(e.get("msg", "invalid"))) for e in errs]
    if any(e.get("type") == "model_attributes_type" or e.get("loc") == ("body",) for e in errs):
        pairs = pairs if pairs else [("body", "the body must be a JSON object")]
    detail = "invalid input: " + "; ".join(f"{f}: {m}" for f, m in pairs[:5])
    return problem_response(ServiceProblem(422, "invalid-input", detail, errors=pairs), request.url.path)


async def _on_http(request: Request, exc: StarletteHTTPException) -> Response:
    code = {404: "not-found", 405: "method-not-allowed"}.get(exc.status_code, "http-error")
    detail = str(exc.detail) if exc.status_code != 404 else f"no such path: {request.url.path}"
    problem = ServiceProblem(exc.status_code, code, detail, headers=dict(exc.headers or {}))
    return problem_response(problem, request.url.path)


async def _on_error(request: Request, exc: Exception) -> Response:
    log.exception("unhandled error on %s %s", request.method, request.url.path, exc_info=exc)
    return problem_response(
        ServiceProblem(500, "internal-error", "internal error; see the server log"), request.url.path
    )


def add_exception_handlers(app: FastAPI) -> None:
    """Answer every error of ``app`` as a problem-details response."""
    app.add_exception_handler(ServiceProblem, _on_problem)  # type: ignore[arg-type]
    app.add_exception_handler(RequestValidationError, _on_validation)  # type: ignore[arg-type]
    app.add_exception_handler(StarletteHTTPException, _on_http)  # type: ignore[arg-type]
    app.add_exception_handler(Exception, _on_error)
