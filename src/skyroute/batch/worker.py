"""What one batch worker does: open a saved build once, then plan chunks of requests.

Every engine (in-process, local worker processes, Ray actors) plans through
:class:`PlanningContext`, so they give identical results. Requests travel to the
workers as :data:`WorkItem` tuples (index, id, (lon, lat) points, risk weight);
planning runs in the build's local metric coordinates [m].
"""

from __future__ import annotations

import collections
import json
import logging
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError, NoRouteError, SkyrouteError, UnsafeRouteError
from skyroute.build import SavedBuild, load_build
from skyroute.decomposition.quadtree import Decomposition
from skyroute.graph.cost import DEFAULT_RISK_WEIGHT, check_risk_weight
from skyroute.graph.landmarks import Landmarks
from skyroute.map.projection import LocalProjection
from skyroute.route.checked import LONLAT_DECIMALS, checked_route
from skyroute.route.planner import Planner
from skyroute.route.verify import RouteVerification, verify_route

from .request import BatchRequest
from .result import BatchResult

__all__ = [
    "LONLAT_DECIMALS",
    "BatchOptions",
    "PlanningContext",
    "WorkItem",
    "build_from_parts",
    "build_parts",
    "memory_usage",
    "open_build",
    "single_threaded_kernels",
    "work_items",
]

log = logging.getLogger(__name__)

WorkItem = tuple[int, str, tuple[tuple[float, float], ...], float | None, str | None]
"""(index, id, (lon, lat) points, risk weight, read error): what a worker receives per request."""

_PLANNER_CACHE = 8  # planners kept per worker, one per distinct risk weight


@dataclass(frozen=True)
class BatchOptions:
    """Planning options shared by every request of a batch.

    Attributes
    ----------
    snap_m : float or None
        Move an endpoint that lies in an obstacle cell up to this far [m] to the
        nearest free cell; None (default) rejects such requests.
    smooth : bool
        Line-of-sight smoothing (default True).
    metrics_step_m : float
        Sampling step [m] of each route's peak risk (see :func:`skyroute.evaluate_route`;
        length and clearance are exact, cumulative risk is integrated by quadrature).
        Default 1 m: the field's exact risk cost ~70 µs per sample on the demo map
        when measured, so the 0.25 m of ``skyroute plan`` cost ten times the planning.
    suboptimality : float
        e > 0 plans by weighted A* (each leg's leaf path costs at most ``1 + e`` times the
        optimum; far fewer cells expanded on long routes over large maps); 0 (default) is
        optimal, as ``skyroute plan --suboptimality``.
    """

    snap_m: float | None = None
    smooth: bool = True
    metrics_step_m: float = 1.0
    suboptimality: float = 0.0

    def __post_init__(self) -> None:
        if self.snap_m is not None and not (math.isfinite(self.snap_m) and self.snap_m >= 0):
            raise InvalidInputError(f"snap_m must be None or finite and >= 0, got {self.snap_m!r}")
        if not isinstance(self.smooth, bool):
            raise InvalidInputError(f"smooth must be a bool, got {self.smooth!r}")
        if not (math.isfinite(self.metrics_step_m) and self.metrics_step_m > 0):
            raise InvalidInputError(f"metrics_step_m must be > 0, got {self.metrics_step_m!r}")
        e = self.suboptimality
        if isinstance(e, bool) or not (isinstance(e, int | float) and math.isfinite(e) and e >= 0):
            raise InvalidInputError(f"suboptimality must be a finite number >= 0, got {e!r}")


def work_items(requests: Sequence[BatchRequest], indices: Sequence[int] | None = None) -> list[WorkItem]:
    """The compact per-request payload sent to workers (properties stay with the caller)."""
    idx = range(len(requests)) if indices is None else indices
    return [(i, requests[i].id, requests[i].points, requests[i].risk_weight, requests[i].error) for i in idx]


# -- opening a build -------------------------------------------------------------


def single_threaded_kernels() -> None:
    """Run the compiled kernels on one thread in this process (a batch worker process).

    The engines run one worker process per core; numba's own threads on top of them
    would oversubscribe the cores, and its parallel kernels slow down many-fold when
    their threads wait for a core (measured: 10,000 demo requests took minutes instead
    of 20 s with two workers of two threads each on 2 cores).
    """
    import numba

    numba.set_num_threads(1)


def open_build(path: str | os.PathLike[str]) -> SavedBuild:
    """Open a saved build for planning (the one function every worker loads builds with).

    The leaf arrays are memory-mapped read-only from the file, so worker processes
    that open the same build share its pages; each parses the risk field (see
    docs/batch.md for the measured per-worker memory).

    Raises
    ------
    InvalidInputError
        If the file is not a valid saved build.
    """
    return load_build(Path(path), mmap=True)


_DEC_ARRAYS = ("ix", "iy", "level", "zones", "risk_m")


def build_parts(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A saved build as plain parts: numpy arrays plus JSON-able headers and texts.

    Made once by the driver for the object store (Ray's shared-memory store
    hands numpy arrays to every reader on a node without a copy); rebuilt in a
    worker by :func:`build_from_parts`. The file is validated by reading it.
    """
    b = load_build(Path(path), mmap=True)  # full validation, as a worker would do
    dec = b.decomposition
    header = {
        "origin": list(dec.origin),
        "root_size": dec.root_size,
        "depth": dec.depth,
        "extent": list(dec.extent),
        "zone_bounds": list(dec.zone_bounds),
        "bound": dec.bound,
        "kind": dec.kind,
        "build_s": dec.build_s,
        "min_cell_m": dec.min_cell_m,
        "max_cell_m": None if math.isinf(dec.max_cell_m) else dec.max_cell_m,
        "split_risk": dec.split_risk,
        "metadata": dec.metadata,
    }
    map_meta = {
        "projection": b.projection.to_dict() if b.projection is not None else None,
        "extent": list(b.extent),
        "altitude_m": b.altitude_m,
        "band_m": b.band_m,
        "radius_m": b.radius_m,
        "source": b.source,
        "summary": b.summary,
    }
    arrays = {name: np.array(dec.stored_array(name)) for name in _DEC_ARRAYS}
    lm = b.landmarks
    if lm is not None:  # the (L, K) levels travel with the leaf arrays (shared by the object store)
        arrays["landmark_levels"] = np.array(lm.levels)
        header["landmarks"] = {
            "leaves": [int(v) for v in lm.leaves],
            "step_m": [float(v) for v in lm.step_m],
            "fingerprint": lm.fingerprint,
            "risk_weight": b.landmarks_risk_weight,
        }
    return {
        "arrays": arrays,
        "header": header,
        "field_rgeojson": b.field_rgeojson,
        "map_json": json.dumps(map_meta, default=str),
        "source": str(path),
    }


def build_from_parts(parts: dict[str, Any]) -> SavedBuild:
    """Rebuild a :class:`~skyroute.build.SavedBuild` from :func:`build_parts` output.

    The integer leaf arrays are used as given (read-only, not copied), so arrays
    that live in a shared object store stay shared.
    """
    h = parts["header"]
    a = parts["arrays"]
    dec = Decomposition(
        origin=(float(h["origin"][0]), float(h["origin"][1])),
        root_size=float(h["root_size"]),
        depth=int(h["depth"]),
        ix=a["ix"],
        iy=a["iy"],
        level=a["level"],
        zones=a["zones"],
        extent=tuple(float(v) for v in h["extent"]),  # type: ignore[arg-type]
        zone_bounds=tuple(float(v) for v in h["zone_bounds"]),
        bound=str(h["bound"]),
        kind=str(h["kind"]),
        build_s=float(h["build_s"]),
        min_cell_m=float(h["min_cell_m"]),
        max_cell_m=math.inf if h["max_cell_m"] is None else float(h["max_cell_m"]),
        metadata=dict(h["metadata"] or {}),
        risk_m=a["risk_m"],
        split_risk=h.get("split_risk"),
    )
    lm = weight = None
    if h.get("landmarks") is not None:
        lh = h["landmarks"]
        lm = Landmarks(
            leaves=np.array(lh["leaves"], dtype=np.int64),
            levels=a["landmark_levels"],
            step_m=np.array(lh["step_m"], dtype=np.float64),
            fingerprint=str(lh["fingerprint"]),
        )
        weight = float(lh["risk_weight"])
    meta = json.loads(parts["map_json"])
    e = [float(v) for v in meta["extent"]]
    extent = (e[0], e[1], e[2], e[3])
    proj = LocalProjection.from_dict(meta["projection"]) if meta.get("projection") else None
    return SavedBuild(
        decomposition=dec,
        projection=proj,
        extent=extent,
        altitude_m=meta.get("altitude_m"),
        band_m=meta.get("band_m"),
        radius_m=meta.get("radius_m"),
        source=str(meta.get("source", "")),
        summary=dict(meta.get("summary") or {}),
        field_rgeojson=parts["field_rgeojson"],
        path=str(parts.get("source", "")),
        landmarks=lm,
        landmarks_risk_weight=weight,
    )


# -- planning --------------------------------------------------------------------


class PlanningContext:
    """A worker's planning state: one build, and a planner per risk weight (built lazily).

    Parameters
    ----------
    build
        The loaded build (its field is the exact blocking geometry routes are verified against).
    options
        Batch planning options.
    """

    def __init__(self, build: SavedBuild, *, options: BatchOptions | None = None) -> None:
        if build.projection is None:
            raise InvalidInputError(
                f"{build.source or 'this build'}: the map has no geographic reference (built from "
                "RGeoJSON), so (lon, lat) requests cannot be placed on it"
            )
        self.build = build
        self.options = options or BatchOptions()
        self._planners: collections.OrderedDict[float, Planner] = collections.OrderedDict()

    def planner(self, risk_weight: float | None) -> Planner:
        """The planner for a risk weight ``w`` (None: :data:`~skyroute.graph.cost.DEFAULT_RISK_WEIGHT`).

        ``Planner(decomposition, risk_weight=w, field=build.field)``: the library's
        objective ``J = integral of (1 + w r) ds``, refined against the build's
        field, exactly as ``skyroute plan --risk-weight w`` on the same build (with the
        build's landmarks when they are for ``w``: :meth:`SavedBuild.landmarks_for`).
        """
        w = check_risk_weight(DEFAULT_RISK_WEIGHT if risk_weight is None else risk_weight)
        p = self._planners.get(w)
        if p is None:
            b = self.build
            p = Planner(b.decomposition, risk_weight=w, field=b.field, landmarks=b.landmarks_for(w))
            self._planners[w] = p
            while len(self._planners) > _PLANNER_CACHE:
                self._planners.popitem(last=False)
        else:
            self._planners.move_to_end(w)
        return p

    def _local(self, lonlat: tuple[float, float], what: str, index: int) -> NDArray[np.float64]:
        b = self.build
        xy = np.asarray(b.to_local(np.array(lonlat, dtype=np.float64)), dtype=np.float64)
        xmin, ymin, xmax, ymax = b.extent
        inside = bool(np.isfinite(xy).all()) and xmin <= xy[0] <= xmax and ymin <= xy[1] <= ymax
        if inside and b.radius_m is not None:
            inside = bool(np.hypot(*xy) <= b.radius_m * (1 + 1e-9) + 1e-6)
        if not inside:
            raise InvalidInputError(
                f"{what} {lonlat[1]:.7g},{lonlat[0]:.7g} (LAT,LON) is outside the map area",
                point=what,
                point_index=index,
                reason="outside",
            )
        if self.options.snap_m is None:
            report = verify_route(xy[None, :], b, check_area=False)
            if not report.ok:
                v = report.violations[0]
                where = f"within {report.clearance_m:g} m of" if v.distance_m > 0 else "inside"
                raise InvalidInputError(
                    f"{what} {lonlat[1]:.7g},{lonlat[0]:.7g} (LAT,LON) is {where} {v.label}; "
                    "pick a point in open air",
                    point=what,
                    point_index=index,
                    reason="obstacle",
                    xy=(float(xy[0]), float(xy[1])),
                    obstacle=v.label,
                )
        return xy

    def plan(self, item: WorkItem) -> BatchResult:
        """Plan, verify and measure one request; failures become a result, never an exception."""
        index, rid, points, weight, read_error = item
        if read_error is not None:
            return BatchResult(index=index, id=rid, status="invalid", error=read_error)
        opts = self.options
        names = ["start"] + [f"via {k}" for k in range(len(points) - 2)] + ["goal"]
        try:
            xy = [self._local(p, n, i) for i, (p, n) in enumerate(zip(points, names, strict=True))]
            # what is written is what is verified: (lon, lat) rounded to 1e-8 degrees (~1 mm), as
            # `skyroute plan` writes them, and the route those rounded waypoints describe; risk from
            # the build's field, clearance to its exact obstacles (as `skyroute plan`)
            checked = checked_route(
                self.planner(weight),
                xy,
                against=self.build,
                names=names,
                smooth=opts.smooth,
                snap_m=opts.snap_m,
                suboptimality=opts.suboptimality,
                decimals=LONLAT_DECIMALS,
                metrics_step_m=opts.metrics_step_m,
            )
        except NoRouteError as exc:
            return BatchResult(index=index, id=rid, status="no_route", error=str(exc))
        except UnsafeRouteError as exc:
            report = exc.report
            assert isinstance(report, RouteVerification)
            text = report.message(what="the planned route", to_lonlat=self.build.to_lonlat)
            return BatchResult(
                index=index, id=rid, status="unsafe", error=f"{text.replace(chr(10), ' ')}; not written"
            )
        except SkyrouteError as exc:  # invalid input: off the map, in a building, ...
            return BatchResult(index=index, id=rid, status="invalid", error=str(exc))
        except Exception as exc:  # never stop the batch; logged with its traceback
            log.exception("request %r (index %d) failed", rid, index)
            return BatchResult(index=index, id=rid, status="error", error=f"{type(exc).__name__}: {exc}")
        route, m = checked.route, checked.metrics
        assert route is not None and checked.waypoints_lonlat is not None
        return BatchResult(
            index=index,
            id=rid,
            status="ok",
            waypoints_m=checked.waypoints_m,
            lonlat=checked.waypoints_lonlat,
            length_m=m.length_m,
            peak_risk=m.peak_risk,
            cumulative_risk=m.cumulative_risk,
            min_clearance_m=m.min_clearance_m,
            time_s=route.time_s,
        )

    def plan_chunk(self, items: Sequence[WorkItem]) -> list[BatchResult]:
        """Plan a chunk of requests, in order."""
        return [self.plan(item) for item in items]


# -- memory accounting ------------------------------------------------------------


def memory_usage(pid: int | None = None) -> dict[str, int]:
    """Resident (``rss``), unique (``uss``: private pages) and proportional (``pss``) memory [bytes].

    Read from ``/proc/PID/smaps_rollup`` (Linux); an empty dict where it is unavailable.
    """
    path = Path(f"/proc/{pid or os.getpid()}/smaps_rollup")
    try:
        text = path.read_text()
    except OSError:
        return {}
    fields: dict[str, int] = {}
    for line in text.splitlines()[1:]:
        parts = line.split()
        if len(parts) >= 2 and parts[0].endswith(":") and parts[1].isdigit():
            fields[parts[0][:-1]] = int(parts[1]) * 1024
    return {
        "rss": fields.get("Rss", 0),
        "pss": fields.get("Pss", 0),
        "uss": fields.get("Private_Clean", 0) + fields.get("Private_Dirty", 0),
    }


def timed_open(path: str | os.PathLike[str], options: BatchOptions) -> tuple[PlanningContext, float]:
    """Open a build and make its context; also return the time it took [s]."""
    t0 = time.perf_counter()
    ctx = PlanningContext(open_build(path), options=options)
    ctx.planner(None)  # build the default graph up front, not in the first chunk
    return ctx, time.perf_counter() - t0
