"""Fleet planning: many route requests over one map, on this machine or a Ray cluster.

Requests are read from CSV or GeoJSON (:func:`read_requests`, (lon, lat)
WGS84), planned over a saved build by :func:`plan_batch` (results in request
order; every route verified against the map's exact blocking geometry; a
failing request gets a status and an error, never stops the batch) and written
incrementally, atomically and resumably by :class:`BatchWriter`. Engines:
``local`` (worker processes, the default) and ``ray`` (extra ``skyroute[ray]``).
With others' operational intents, :func:`plan_fleet` deconflicts the requests in request
order against them and against the fleet's earlier flights (:mod:`~skyroute.batch.fleet`).
See docs/batch.md and docs/intents.md.
"""

from __future__ import annotations

from .fleet import plan_fleet
from .plan import DEFAULT_CHUNK_SIZE, default_workers, iter_batch, plan_batch
from .request import BatchRequest, read_requests, read_requests_csv, read_requests_geojson
from .result import STATUSES, BatchResult
from .worker import BatchOptions, PlanningContext, memory_usage, open_build
from .writer import BatchWriter, status_path_for

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "STATUSES",
    "BatchOptions",
    "BatchRequest",
    "BatchResult",
    "BatchWriter",
    "PlanningContext",
    "default_workers",
    "iter_batch",
    "memory_usage",
    "open_build",
    "plan_batch",
    "plan_fleet",
    "read_requests",
    "read_requests_csv",
    "read_requests_geojson",
    "status_path_for",
]
