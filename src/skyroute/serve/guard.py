"""The service's outermost ASGI middleware: request metrics, the API key, the rate limit and the body limit.

These checks run before routing, so they hold for every path (an unknown
``/v1`` path without a key is a 401, an oversized body a 413 whatever the
endpoint), and a rejected body is never read past the limit.
"""

from __future__ import annotations

import re
import time
from collections.abc import Awaitable, Callable, Iterable, Iterator
from typing import Any

from skyroute._errors import MissingDependencyError
from skyroute.serve.admission import RateLimiter
from skyroute.serve.deps import API_KEY_HEADER, api_key_problem
from skyroute.serve.limits import ServiceLimits
from skyroute.serve.metrics import Metrics
from skyroute.serve.problem import PROBLEM_JSON, ServiceProblem, problem_body, problem_bytes

try:
    from fastapi import FastAPI
    from starlette.routing import BaseRoute, Match
except ImportError as exc:  # pragma: no cover - exercised when the extra is missing
    raise MissingDependencyError(getattr(exc, "name", None) or "fastapi", "serve", "skyroute serve") from exc

__all__ = ["PROTECTED_PREFIXES", "ServiceGuard"]

PROTECTED_PREFIXES = ("/v1/", "/metrics")
"""Path prefixes that need the API key (when the service has one)."""

_PLANNING_PATH = re.compile(r"^/v1/maps/[^/]+/(routes|routes:batch|flights)$")
"""Requests that plan (admitted through the planning pool's bounded queue)."""

_Receive = Callable[[], Awaitable[dict[str, Any]]]
_Send = Callable[[dict[str, Any]], Awaitable[None]]


def _leaf_routes(routes: Iterable[BaseRoute]) -> Iterator[BaseRoute]:
    """The routes of ``routes``, those of included routers in their place (in matching order).

    Recent FastAPI keeps an included router as one route holding the router
    (``original_router``); older FastAPI copies its routes. The service includes
    its routers without a prefix, so their routes match the full path.
    """
    for route in routes:
        inner = getattr(route, "original_router", None)
        if inner is not None:
            yield from _leaf_routes(inner.routes)
        else:
            yield route


class ServiceGuard:
    """Outermost middleware: times and counts requests, enforces the API key and the body limit.

    Parameters
    ----------
    app
        The ASGI application it wraps.
    service
        The FastAPI application whose routes name the request metrics (by path template).
    limits
        Request limits (``max_body_bytes``).
    metrics
        The registry requests are counted in.
    api_key
        The key requests to :data:`PROTECTED_PREFIXES` need, or None for none.

    A planning request (:data:`_PLANNING_PATH`) that the planning pool's queue would refuse is
    answered 503 here at once (:meth:`~skyroute.serve.admission.Admission.refuse_early`).

    With ``limits.rate_limit_per_s`` > 0, each client (its API key and peer address) may send
    that many ``/v1`` requests a second on average (a token bucket,
    :class:`~skyroute.serve.admission.RateLimiter`); beyond it, 429 with ``Retry-After``.
    """

    def __init__(
        self, app: Any, *, service: FastAPI, limits: ServiceLimits, metrics: Metrics, api_key: str | None
    ) -> None:
        self.app = app
        self.service = service
        self.limits = limits
        self.metrics = metrics
        self.api_key = api_key
        rate = limits.rate_limit_per_s
        self.rate_limiter = RateLimiter(rate) if rate > 0 else None

    def _pool_full(self) -> ServiceProblem | None:
        service = getattr(self.service.state, "service", None)
        admission = getattr(getattr(service, "pool", None), "admission", None)
        return admission.refuse_early() if admission is not None else None

    def _template(self, scope: dict[str, Any]) -> str:
        for route in _leaf_routes(self.service.router.routes):
            match, _ = route.matches(scope)
            if match == Match.FULL:
                return str(getattr(route, "path", "other"))
        return "unmatched"

    async def __call__(self, scope: dict[str, Any], receive: _Receive, send: _Send) -> None:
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
            self.metrics.observe_request(
                scope.get("method", ""), self._template(scope), status["code"], time.perf_counter() - t0
            )

    async def _reject(self, send: _Send, exc: ServiceProblem, path: str) -> None:
        body = problem_bytes(problem_body(exc.status, exc.code, exc.detail, instance=path))
        headers = [(b"content-type", PROBLEM_JSON.encode()), (b"content-length", str(len(body)).encode())]
        headers += [(k.lower().encode(), v.encode()) for k, v in exc.headers.items()]
        await send({"type": "http.response.start", "status": exc.status, "headers": headers})
        await send({"type": "http.response.body", "body": body})

    async def _handle(self, scope: dict[str, Any], receive: _Receive, send: _Send) -> None:
        path = scope.get("path", "")
        if (
            self.api_key is not None
            and path.startswith(PROTECTED_PREFIXES)
            and scope.get("method") != "OPTIONS"
        ):
            problem = api_key_problem(dict(scope.get("headers") or []), self.api_key)
            if problem is not None:
                await self._reject(send, problem, path)
                return
        if self.rate_limiter is not None and path.startswith("/v1/") and scope.get("method") != "OPTIONS":
            raw = dict(scope.get("headers") or [])
            peer = (scope.get("client") or ("?", 0))[0]
            wait = self.rate_limiter.check((raw.get(API_KEY_HEADER.lower().encode(), b""), peer))
            if wait is not None:
                self.metrics.observe_shed("rate-limited")
                await self._reject(send, self.rate_limiter.problem(wait), path)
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
        if scope.get("method") == "POST" and _PLANNING_PATH.match(path):
            shed = self._pool_full()  # answered before routing and validation: the cheapest 503
            if shed is not None:
                await self._reject(send, shed, path)
                return
        sent = {"done": False}

        async def replay() -> dict[str, Any]:
            if not sent["done"]:
                sent["done"] = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)
