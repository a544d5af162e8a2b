"""The ``local`` batch engine: this machine's cores, as worker processes.

Each worker process opens the saved build once (:func:`~skyroute.batch.worker.open_build`)
and then plans chunks of requests; the driver keeps a bounded window of chunks in
flight and yields results in request order, so memory stays flat however long
the batch. ``workers=1`` plans in the calling process (no pool).
"""

from __future__ import annotations

import collections
import logging
import multiprocessing
import os
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any

from .result import BatchResult
from .worker import BatchOptions, PlanningContext, WorkItem, memory_usage, single_threaded_kernels, timed_open

__all__ = ["LocalEngine", "chunked"]

log = logging.getLogger(__name__)

_CONTEXT: PlanningContext | None = None  # the worker process's planning state


def chunked(items: Iterable[WorkItem], size: int) -> Iterator[list[WorkItem]]:
    """Consecutive chunks of at most ``size`` items."""
    chunk: list[WorkItem] = []
    for item in items:
        chunk.append(item)
        if len(chunk) >= size:
            yield chunk
            chunk = []
    if chunk:
        yield chunk


def _init_worker(build_path: str, options: BatchOptions, level: int) -> None:
    global _CONTEXT
    logging.getLogger("skyroute").setLevel(level)
    single_threaded_kernels()
    _CONTEXT, took = timed_open(build_path, options)
    log.debug("worker %d opened %s in %.2f s", os.getpid(), build_path, took)


def _plan_chunk(items: Sequence[WorkItem]) -> tuple[int, list[BatchResult], dict[str, int]]:
    if _CONTEXT is None:  # pragma: no cover - the initializer always runs first
        raise RuntimeError("batch worker used before it opened its build")
    results = _CONTEXT.plan_chunk(items)
    return os.getpid(), results, memory_usage()


class LocalEngine:
    """Plan work items with ``workers`` processes on this machine.

    Parameters
    ----------
    build_path
        A saved build (``skyroute build``); every worker opens it itself.
    options
        Planning options.
    workers
        Number of worker processes; 1 plans in this process.
    chunk_size
        Requests per task.
    context
        For ``workers=1``: an already-open planning context to use instead of opening the file.

    Attributes
    ----------
    worker_memory : dict
        Latest :func:`~skyroute.batch.worker.memory_usage` of each worker process, by pid.
    """

    name = "local"

    def __init__(
        self,
        build_path: str | os.PathLike[str],
        *,
        options: BatchOptions,
        workers: int,
        chunk_size: int,
        context: PlanningContext | None = None,
    ) -> None:
        self.build_path = os.fspath(build_path)
        self.options = options
        self.workers = workers
        self.chunk_size = chunk_size
        self._context = context
        self.worker_memory: dict[int, dict[str, int]] = {}

    def run(self, items: Iterable[WorkItem]) -> Iterator[BatchResult]:
        """Plan ``items``; yield their results in the items' order."""
        if self.workers == 1:
            if self._context is None:
                self._context, _ = timed_open(self.build_path, self.options)
            for chunk in chunked(items, self.chunk_size):
                yield from self._context.plan_chunk(chunk)
            self.worker_memory[os.getpid()] = memory_usage()
            return
        # spawn, not fork: the driver may hold threads (progress bar, Ray) that fork would copy broken
        mp = multiprocessing.get_context("spawn")
        level = logging.getLogger("skyroute").getEffectiveLevel()
        window = 4 * self.workers
        with ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=mp,
            initializer=_init_worker,
            initargs=(self.build_path, self.options, level),
        ) as pool:
            pending: collections.deque[Future[Any]] = collections.deque()
            try:
                for chunk in chunked(items, self.chunk_size):
                    pending.append(pool.submit(_plan_chunk, chunk))
                    if len(pending) >= window:
                        yield from self._collect(pending.popleft())
                while pending:
                    yield from self._collect(pending.popleft())
            finally:
                for fut in pending:
                    fut.cancel()

    def _collect(self, fut: Future[Any]) -> list[BatchResult]:
        pid, results, mem = fut.result()
        self.worker_memory[pid] = mem
        return results  # type: ignore[no-any-return]
