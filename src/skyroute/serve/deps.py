"""What the service's routers depend on, injected with FastAPI's ``Depends``.

:func:`create_app <skyroute.serve.app.create_app>` builds one :class:`Service`
(the map catalogue, the settings, the metrics registry and the planning thread
pool) and keeps it on ``app.state.service``; the routers ask for the part they
need through the ``Annotated`` aliases :data:`CatalogDep`, :data:`SettingsDep`,
:data:`LimitsDep`, :data:`MetricsDep` and :data:`PoolDep`. The API key is checked
before routing, by :class:`skyroute.serve.guard.ServiceGuard`, with
:func:`api_key_problem`.

None of these dependencies can fail, so a request's errors keep their order:
a malformed body or query is reported before an unknown map
(:func:`served_map` is called by the endpoint, after validation).
"""

from __future__ import annotations

import asyncio
import hmac
import logging
import os
import time
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Annotated, Any, TypeVar

from skyroute._errors import InvalidInputError, MissingDependencyError
from skyroute.serve.admission import DEFAULT_MAX_WAIT_S, Admission, default_max_queue
from skyroute.serve.catalog import MapCatalog, ServedMap
from skyroute.serve.limits import ServiceLimits
from skyroute.serve.metrics import Metrics
from skyroute.serve.problem import ServiceProblem
from skyroute.store.base import AirspaceStore

try:
    from fastapi import Depends, Request
except ImportError as exc:  # pragma: no cover - exercised when the extra is missing
    raise MissingDependencyError(getattr(exc, "name", None) or "fastapi", "serve", "skyroute serve") from exc

__all__ = [
    "API_KEY_HEADER",
    "CatalogDep",
    "LimitsDep",
    "MetricsDep",
    "PlanningPool",
    "PoolDep",
    "Service",
    "ServiceSettings",
    "SettingsDep",
    "StoreDep",
    "api_key_problem",
    "cpu_cores",
    "get_catalog",
    "get_limits",
    "get_metrics",
    "get_pool",
    "get_service",
    "get_settings",
    "get_store",
    "served_map",
]

T = TypeVar("T")

log = logging.getLogger(__name__)

API_KEY_HEADER = "X-API-Key"
"""Request header holding the API key, when the service was started with one."""


@dataclass(frozen=True)
class ServiceSettings:
    """How a service was started: its limits, API key, CORS origins and whether it serves the page.

    Parameters
    ----------
    limits
        Request limits.
    api_key
        The key every ``/v1`` and ``/metrics`` request must carry in the
        ``X-API-Key`` header (at least 8 characters), or None for none.
    cors_origins
        Origins allowed to call the API from a browser (empty: CORS off).
    page
        Serve the web planner page at ``/`` and its static files at ``/static``.

    Raises
    ------
    InvalidInputError
        For limits that are not a :class:`ServiceLimits` or a short API key.
    """

    limits: ServiceLimits
    api_key: str | None = None
    cors_origins: tuple[str, ...] = ()
    page: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.limits, ServiceLimits):
            raise InvalidInputError(f"limits must be a ServiceLimits, got {type(self.limits).__name__}")
        if self.api_key is not None and (not isinstance(self.api_key, str) or len(self.api_key) < 8):
            raise InvalidInputError("api_key must be a string of at least 8 characters")
        object.__setattr__(self, "cors_origins", tuple(str(o) for o in self.cors_origins))

    @classmethod
    def from_options(
        cls,
        limits: ServiceLimits | None,
        *,
        api_key: str | None,
        cors_origins: Iterable[str],
        page: bool,
    ) -> ServiceSettings:
        """The settings of :func:`~skyroute.serve.app.create_app`'s options (no limits: the defaults)."""
        return cls(
            limits if limits is not None else ServiceLimits(),
            api_key=api_key,
            cors_origins=tuple(cors_origins),
            page=page,
        )


def cpu_cores() -> int:
    """The CPU cores this process may run on (its affinity set where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - platforms without affinity
        return max(1, os.cpu_count() or 1)


def _threadsafe_numba() -> bool:
    """Whether numba's parallel kernels may run in several threads at once (its threading layer)."""
    import numba

    try:
        layer = numba.threading_layer()
    except ValueError:  # no parallel kernel has run yet: the layer numba will choose
        layer = str(numba.config.THREADING_LAYER)
        if layer in ("default", "threadsafe"):
            try:
                from numba.np.ufunc import omppool  # noqa: F401
            except ImportError:
                try:
                    from numba.np.ufunc import tbbpool  # noqa: F401
                except ImportError:
                    return False
            return True
    return layer in ("omp", "tbb", "threadsafe", "safe")


def _planning_thread_init() -> None:
    # the planning kernels release the GIL (nogil), so the pool's threads plan in parallel;
    # numba's own parallel threads on top would oversubscribe the cores (its parallel kernels
    # slow down many-fold when their threads wait for a core), so each pool thread runs one
    # (numba's thread count is per calling thread)
    import numba

    numba.set_num_threads(1)


class PlanningPool:
    """The thread pool that planning (and other heavy work) runs in, never the event loop.

    Planning requests go through :meth:`run_admitted`: an :class:`~skyroute.serve.admission.Admission`
    bounds how many run or wait (beyond it, a 503 problem at once).

    Parameters
    ----------
    threads
        Number of threads (> 0).
    max_queue
        Planning requests that may wait for a thread (default: 4 per thread).
    max_wait_s
        Longest wait [s] of an admitted planning request for a thread.
    metrics
        Registry of the queue gauges, shed counts and waits, or None.
    """

    def __init__(
        self,
        threads: int,
        *,
        max_queue: int | None = None,
        max_wait_s: float = DEFAULT_MAX_WAIT_S,
        metrics: Metrics | None = None,
    ) -> None:
        self.threads = int(threads)
        self.executor = ThreadPoolExecutor(
            max_workers=threads, thread_name_prefix="skyroute-plan", initializer=_planning_thread_init
        )
        self.metrics = metrics
        self.admission = Admission(
            self.threads,
            max_queue=default_max_queue(self.threads) if max_queue is None else max_queue,
            max_wait_s=max_wait_s,
            on_change=metrics.set_planning_depth if metrics is not None else None,
            on_shed=metrics.observe_shed if metrics is not None else None,
        )

    @classmethod
    def for_limits(cls, limits: ServiceLimits, *, metrics: Metrics | None = None) -> PlanningPool:
        """A pool of ``limits.planning_threads`` threads (default: one per core) and its queue bound.

        With numba's ``workqueue`` threading layer (no OpenMP or TBB installed), whose parallel
        kernels must not run in two threads at once, the pool has one thread (logged).
        """
        threads = limits.planning_threads or cpu_cores()
        if threads > 1 and not _threadsafe_numba():
            log.warning(
                "numba's threading layer is workqueue (not thread-safe): planning in 1 thread, not %d; "
                "install OpenMP (libgomp) or tbb, or run --workers processes",
                threads,
            )
            threads = 1
        return cls(
            threads,
            max_queue=limits.max_queue,
            max_wait_s=limits.max_queue_wait_s,
            metrics=metrics,
        )

    async def run(self, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(*args)`` in the pool, awaited (not admission-controlled: light or rare work)."""
        return await asyncio.get_running_loop().run_in_executor(self.executor, fn, *args)

    async def run_admitted(self, fn: Callable[[], T]) -> T:
        """``fn()`` in the pool if admitted, awaited.

        Raises
        ------
        ServiceProblem
            503 ``overloaded`` with ``Retry-After``: at once when the queue is full, or when
            the request waited longer than the bound for a thread (it never ran).
        """
        admission = self.admission
        ticket = admission.admit()

        def job() -> T:
            waited = admission.start(ticket)
            if self.metrics is not None:
                self.metrics.observe_queue_wait(waited)
            t0 = time.perf_counter()
            try:
                return fn()
            finally:
                admission.finish(ticket, time.perf_counter() - t0)

        try:
            return await asyncio.get_running_loop().run_in_executor(self.executor, job)
        finally:
            admission.release(ticket)  # a cancelled request gives its slot back (idempotent)

    def shutdown(self) -> None:
        """Stop the pool without waiting; queued work is cancelled."""
        self.executor.shutdown(wait=False, cancel_futures=True)


@dataclass(frozen=True)
class Service:
    """Everything a running service holds: its maps, settings, metrics and planning pool, and for
    the USS interfaces the airspace store and the bearer-token verifier (None: open)."""

    catalog: MapCatalog
    settings: ServiceSettings
    metrics: Metrics
    pool: PlanningPool
    store: AirspaceStore | None = None
    auth: Any = None  # skyroute.serve.auth.TokenVerifier | None


async def get_service(request: Request) -> Service:
    """The :class:`Service` of the application answering ``request``."""
    service: Service = request.app.state.service
    return service


async def get_catalog(request: Request) -> MapCatalog:
    """The maps served."""
    return (await get_service(request)).catalog


async def get_settings(request: Request) -> ServiceSettings:
    """The service's settings."""
    return (await get_service(request)).settings


async def get_limits(request: Request) -> ServiceLimits:
    """The service's request limits."""
    return (await get_service(request)).settings.limits


async def get_metrics(request: Request) -> Metrics:
    """The service's metrics registry."""
    return (await get_service(request)).metrics


async def get_pool(request: Request) -> PlanningPool:
    """The service's planning thread pool."""
    return (await get_service(request)).pool


async def get_store(request: Request) -> AirspaceStore:
    """The airspace store (a 404 problem when the service runs without one)."""
    store = (await get_service(request)).store
    if store is None:
        raise ServiceProblem(404, "not-found", "this service runs without an airspace store (--store)")
    return store


CatalogDep = Annotated[MapCatalog, Depends(get_catalog)]
SettingsDep = Annotated[ServiceSettings, Depends(get_settings)]
LimitsDep = Annotated[ServiceLimits, Depends(get_limits)]
MetricsDep = Annotated[Metrics, Depends(get_metrics)]
PoolDep = Annotated[PlanningPool, Depends(get_pool)]
StoreDep = Annotated[AirspaceStore, Depends(get_store)]


def served_map(catalog: MapCatalog, map_id: str) -> ServedMap:
    """The map ``map_id`` of ``catalog``; a 404 problem (``unknown-map``) if there is none."""
    m = catalog.get(map_id)
    if m is None:
        raise ServiceProblem(
            404, "unknown-map", f"no map with id {map_id!r}; known maps: {', '.join(catalog.ids)}"
        )
    return m


def api_key_problem(headers: Mapping[bytes, bytes], api_key: str) -> ServiceProblem | None:
    """The 401 problem of a request whose raw ASGI ``headers`` lack ``api_key``, or None if they hold it."""
    given = headers.get(API_KEY_HEADER.lower().encode(), b"")
    if hmac.compare_digest(given, api_key.encode()):
        return None
    what = "missing" if not given else "wrong"
    return ServiceProblem(
        401,
        "unauthorized",
        f"the {API_KEY_HEADER} header is {what}; this service needs a key",
        headers={"WWW-Authenticate": f'ApiKey header="{API_KEY_HEADER}"'},
    )
