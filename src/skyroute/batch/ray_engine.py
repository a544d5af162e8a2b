"""The ``ray`` batch engine: a Ray cluster (one machine or many), extra ``skyroute[ray]``.

The driver reads the saved build once and puts its arrays into Ray's object
store (``ray.put``); each worker is a Ray actor that gets them from the store
(numpy arrays are read zero-copy by every actor on a node) and plans chunks of
requests. Chunks go to whichever actor is free; results come back in request
order, with a bounded number of chunks in flight.

With ``address=None`` a Ray instance already running in this process is used,
else a local one is started (and shut down at the end); ``address="auto"`` or
``"ray://host:10001"`` / ``"host:6379"`` joins an existing cluster.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable, Iterator
from typing import Any

from skyroute._errors import MissingDependencyError, SkyrouteError

from .local import chunked
from .result import BatchResult
from .worker import (
    BatchOptions,
    PlanningContext,
    WorkItem,
    build_from_parts,
    build_parts,
    memory_usage,
    single_threaded_kernels,
)

__all__ = ["RayEngine", "import_ray"]

log = logging.getLogger(__name__)


def import_ray() -> Any:
    """Import Ray, or raise :class:`~skyroute.MissingDependencyError` naming the ``ray`` extra."""
    try:
        import ray
    except ImportError as exc:
        raise MissingDependencyError("ray", "ray", "the ray batch engine") from exc
    return ray


class _RayWorker:
    """Actor body: rebuilds the build from the object store once, then plans chunks."""

    def __init__(self, arrays: dict[str, Any], rest: dict[str, Any], options: BatchOptions) -> None:
        single_threaded_kernels()
        self.context = PlanningContext(build_from_parts({"arrays": arrays, **rest}), options=options)
        self.context.planner(None)

    def plan_chunk(
        self, seq: int, items: list[WorkItem]
    ) -> tuple[int, int, list[BatchResult], dict[str, int]]:
        return seq, os.getpid(), self.context.plan_chunk(items), memory_usage()


class RayEngine:
    """Plan work items on Ray actors.

    Parameters
    ----------
    build_path
        A saved build, read by the driver only (workers may be on other machines).
    options
        Planning options.
    workers
        Number of actors (one CPU each); None: the cluster's CPU count.
    chunk_size
        Requests per task.
    address
        Ray cluster address (see the module docs); None: this process's Ray, or a new local one.

    Attributes
    ----------
    worker_memory : dict
        Latest memory use of each actor process, by pid (see
        :func:`~skyroute.batch.worker.memory_usage`; only meaningful on this node).
    """

    name = "ray"

    def __init__(
        self,
        build_path: str | os.PathLike[str],
        *,
        options: BatchOptions,
        workers: int | None,
        chunk_size: int,
        address: str | None = None,
    ) -> None:
        self.build_path = os.fspath(build_path)
        self.options = options
        self.workers = workers
        self.chunk_size = chunk_size
        self.address = address
        self.worker_memory: dict[int, dict[str, int]] = {}

    def _start(self) -> tuple[Any, bool]:
        ray = import_ray()
        if ray.is_initialized():
            if self.address is not None:
                log.info("ray: already connected in this process; address %r not used", self.address)
            return ray, False
        kwargs: dict[str, Any] = {"include_dashboard": False, "logging_level": logging.WARNING}
        if self.address is not None:
            kwargs["address"] = self.address
        elif self.workers is not None:
            kwargs["num_cpus"] = self.workers
        try:
            ray.init(**kwargs)
        except Exception as exc:  # Ray raises plain Exception when a node does not start in time
            where = self.address or "a local Ray instance"
            raise SkyrouteError(f"cannot start or join Ray at {where}: {exc}") from exc
        return ray, True

    def run(self, items: Iterable[WorkItem]) -> Iterator[BatchResult]:
        """Plan ``items`` on the cluster; yield their results in the items' order."""
        parts = build_parts(self.build_path)  # validates the file before Ray starts
        ray, owned = self._start()
        try:
            n = self.workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
            arrays_ref = ray.put(parts.pop("arrays"))
            rest_ref = ray.put(parts)
            actor_cls = ray.remote(num_cpus=1)(_RayWorker)
            actors = [actor_cls.remote(arrays_ref, rest_ref, self.options) for _ in range(n)]
            log.info("ray: %d actors, chunks of %d", n, self.chunk_size)
            try:
                yield from self._schedule(ray, actors, items)
            finally:
                for actor in actors:
                    ray.kill(actor)
        finally:
            if owned:
                ray.shutdown()

    def _schedule(self, ray: Any, actors: list[Any], items: Iterable[WorkItem]) -> Iterator[BatchResult]:
        window = 4 * len(actors)
        chunks = chunked(items, self.chunk_size)
        idle = list(actors) * 2  # two chunks per actor in flight: no idle gap between chunks
        running: dict[Any, Any] = {}  # object ref -> actor
        done: dict[int, list[BatchResult]] = {}
        submitted = next_out = 0
        exhausted = False
        while True:
            while idle and not exhausted and submitted - next_out < window:
                chunk = next(chunks, None)
                if chunk is None:
                    exhausted = True
                    break
                actor = idle.pop()
                running[actor.plan_chunk.remote(submitted, chunk)] = actor
                submitted += 1
            if not running:
                break
            ready, _ = ray.wait(list(running), num_returns=1)
            for ref in ready:
                idle.append(running.pop(ref))
                try:
                    seq, pid, results, mem = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    raise SkyrouteError(f"a Ray batch worker failed: {exc}") from exc
                self.worker_memory[pid] = mem
                done[seq] = results
            while next_out in done:
                yield from done.pop(next_out)
                next_out += 1
