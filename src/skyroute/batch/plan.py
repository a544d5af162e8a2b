"""``plan_batch``: many route requests over one saved build, on one machine or a Ray cluster."""

from __future__ import annotations

import logging
import os
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Literal

from skyroute._errors import InvalidInputError
from skyroute.build import SavedBuild, save_build

from .local import LocalEngine
from .request import BatchRequest
from .result import BatchResult
from .worker import BatchOptions, PlanningContext, work_items

__all__ = ["DEFAULT_CHUNK_SIZE", "default_workers", "iter_batch", "plan_batch"]

log = logging.getLogger(__name__)

DEFAULT_CHUNK_SIZE = 32
"""Requests per task (a few hundred milliseconds of planning on a district map)."""

Engine = Literal["local", "ray"]


def default_workers() -> int:
    """The number of CPUs this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _check(engine: str, workers: int | None, chunk_size: int, address: str | None) -> None:
    if engine not in ("local", "ray"):
        raise InvalidInputError(f"engine must be 'local' or 'ray', got {engine!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InvalidInputError(f"workers must be an integer >= 1 or None, got {workers!r}")
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
        raise InvalidInputError(f"chunk_size must be an integer >= 1, got {chunk_size!r}")
    if address is not None and engine != "ray":
        raise InvalidInputError(f"address is a Ray cluster address; it needs engine='ray', got {engine!r}")


def iter_batch(
    requests: Sequence[BatchRequest],
    build: str | os.PathLike[str] | SavedBuild,
    *,
    engine: Engine = "local",
    workers: int | None = None,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    address: str | None = None,
    options: BatchOptions | None = None,
    indices: Sequence[int] | None = None,
    on_engine: Callable[[object], None] | None = None,
) -> Iterator[BatchResult]:
    """Plan requests lazily, yielding results in request order (see :func:`plan_batch`).

    ``indices`` restricts planning to those requests (in the given order; resume
    uses it); ``on_engine`` receives the engine object before planning starts
    (benchmarks read its ``worker_memory``).
    """
    _check(engine, workers, chunk_size, address)
    opts = options or BatchOptions()
    if indices is not None:
        bad = [i for i in indices if not (isinstance(i, int) and 0 <= i < len(requests))]
        if bad:
            raise InvalidInputError(f"indices must be positions in requests, got {bad[:5]!r}")
    items = work_items(requests, indices)
    with tempfile.TemporaryDirectory(prefix="skyroute-batch-") as tmp:
        context = None
        if isinstance(build, SavedBuild):
            in_process = engine == "local" and (workers or default_workers()) == 1
            context = PlanningContext(build, options=opts) if in_process else None
            path = Path(tmp) / "build.skyroute"
            if not in_process:  # workers open a file: write the in-memory build once
                save_build(
                    path,
                    build,
                    build.decomposition,
                    landmarks=build.landmarks,
                    landmarks_risk_weight=build.landmarks_risk_weight,
                )
        else:
            path = Path(os.fspath(build))
            if not path.is_file():
                raise InvalidInputError(f"{path}: no such saved build (make one with `skyroute build`)")
        runner: LocalEngine | object
        if engine == "local":
            runner = LocalEngine(
                path,
                options=opts,
                workers=workers or default_workers(),
                chunk_size=chunk_size,
                context=context,
            )
        else:
            from .ray_engine import RayEngine

            runner = RayEngine(path, options=opts, workers=workers, chunk_size=chunk_size, address=address)
        if on_engine is not None:
            on_engine(runner)
        yield from runner.run(items)  # type: ignore[attr-defined]


def plan_batch(
    requests: Sequence[BatchRequest],
    build: str | os.PathLike[str] | SavedBuild,
    *,
    engine: Engine = "local",
    workers: int | None = None,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    address: str | None = None,
    options: BatchOptions | None = None,
) -> list[BatchResult]:
    """Plan every request over one saved build; results in request order.

    Each request is planned exactly as :meth:`skyroute.Planner.plan_via` plans
    its points (projected to the build's local metric CRS [m]), then verified
    against the map's exact blocking geometry; a request that fails (malformed,
    off the map, in a building, no route, failed verification) gets a result
    with its status and error and never stops the batch.

    Parameters
    ----------
    requests
        The requests (:func:`~skyroute.batch.read_requests`); points are (lon, lat) WGS84.
    build
        A saved build (path of a ``skyroute build`` file) or a loaded
        :class:`~skyroute.build.SavedBuild`.
    engine
        ``"local"`` (worker processes on this machine) or ``"ray"`` (extra ``skyroute[ray]``).
    workers
        Worker processes or Ray actors; default: this machine's CPUs (local) or the
        cluster's CPUs (Ray). ``workers=1`` with the local engine plans in this process.
    chunk_size
        Requests per task.
    address
        Ray cluster address (``"auto"``, ``"host:6379"``, ``"ray://host:10001"``);
        None starts a local Ray instance unless one is running in this process.
    options
        Planning options shared by all requests (snapping, smoothing).

    Returns
    -------
    list of BatchResult
        One per request, ``results[i].index == i``.

    Raises
    ------
    InvalidInputError
        If an option is invalid or the build cannot be read (per-request problems never raise).
    MissingDependencyError
        If ``engine="ray"`` and Ray is not installed.
    """
    return list(
        iter_batch(
            requests,
            build,
            engine=engine,
            workers=workers,
            chunk_size=chunk_size,
            address=address,
            options=options,
        )
    )
