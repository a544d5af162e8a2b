"""Run every planner on the same queries under the same rules (paper Section IV).

A planner is an adapter with ``prepare(scenario) -> dict`` (one-time build,
reported apart) and ``query(start, goal) -> (waypoints or None, reason)``.
:func:`judge` applies the success rules to whatever came back, and
:func:`run_bench` streams one row per map x planner x query to a CSV.
"""

from __future__ import annotations

import csv
import logging
import math
import os
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError, MissingDependencyError, SkyrouteError
from skyroute.baselines import Problem
from skyroute.bench.scenarios import Scenario
from skyroute.decomposition.quadtree import Decomposition, decompose, grid
from skyroute.graph.cost import DEFAULT_RISK_WEIGHT
from skyroute.route.metrics import evaluate_route, route_collides
from skyroute.route.planner import Planner

__all__ = [
    "ALL_PLANNERS",
    "CSV_FIELDS",
    "DEFAULT_MIN_CELL_M",
    "GOAL_TOLERANCE_M",
    "BenchConfig",
    "BenchRun",
    "available_planners",
    "judge",
    "make_planner",
    "run_bench",
    "split_weighted",
    "weighted_name",
]

log = logging.getLogger(__name__)

ALL_PLANNERS = ("adaptive", "adaptive-paper", "grid", "apf", "irrt")
"""Planner names, in table order."""
GOAL_TOLERANCE_M = 1.0
"""A successful path ends within this distance of the goal [m]."""
START_TOLERANCE_M = 1e-6
DEFAULT_MIN_CELL_M = 2.0
"""Smallest cell side of the adaptive decompositions [m] (the quadtree stops at
the first power-of-two subdivision of the root at or below it)."""
CSV_FIELDS = (
    "map", "planner", "query", "success", "reason", "time_s", "peak_risk",
    "cumulative_risk", "length_m", "waypoints", "min_clearance_m",
)  # fmt: skip


@dataclass(frozen=True)
class BenchConfig:
    """Options of a benchmark run (validated)."""

    planners: tuple[str, ...] = ALL_PLANNERS
    min_cell_m: float = DEFAULT_MIN_CELL_M
    rrt_time_s: float = 5.0
    apf_time_s: float = 10.0
    seed: int = 0
    extra_planners: dict[str, Callable[[BenchConfig], Any]] = field(default_factory=dict)
    risk_weight: float = DEFAULT_RISK_WEIGHT
    """Risk weight ``w`` of the skyroute planners (``adaptive``, ``adaptive-paper``, ``grid``)."""

    def __post_init__(self) -> None:
        known = set(ALL_PLANNERS) | set(self.extra_planners)
        bad = [p for p in self.planners if p not in known and split_weighted(p) is None]
        if bad or not self.planners:
            raise InvalidInputError(f"unknown planners {bad!r}; expected some of {sorted(known)}")
        for name in ("min_cell_m", "rrt_time_s", "apf_time_s"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise InvalidInputError(f"{name} must be > 0, got {v!r}")
        w = self.risk_weight
        if isinstance(w, bool) or not (isinstance(w, int | float) and math.isfinite(w) and w >= 0):
            raise InvalidInputError(f"risk_weight must be a finite number >= 0, got {w!r}")


WEIGHTED = ("adaptive", "adaptive-paper", "grid")
"""Planners that take a risk weight: ``NAME@w=W`` runs NAME with ``risk_weight=W``."""


def weighted_name(planner: str, risk_weight: float) -> str:
    """The planner name of ``planner`` run at ``risk_weight`` (``adaptive@w=2``)."""
    return f"{planner}@w={risk_weight:g}"


def split_weighted(name: str) -> tuple[str, float] | None:
    """``("adaptive", 2.0)`` for ``"adaptive@w=2"``; None when ``name`` is not such a name."""
    base, sep, rest = name.partition("@w=")
    if not sep or base not in WEIGHTED:
        return None
    try:
        w = float(rest)
    except ValueError:
        return None
    return (base, w) if math.isfinite(w) and w >= 0 else None


# -- planner adapters -------------------------------------------------------------


class _SkyroutePlanner:
    """skyroute's planner on an adaptive decomposition or a fixed grid."""

    def __init__(self, kind: str, config: BenchConfig, risk_weight: float | None = None) -> None:
        self.kind = kind
        self.config = config
        self.risk_weight = config.risk_weight if risk_weight is None else risk_weight
        self.planner: Planner | None = None

    def prepare(self, scenario: Scenario, cache: dict[str, Any]) -> dict[str, Any]:
        t0 = time.perf_counter()
        ext = scenario.extent
        if self.kind in ("adaptive", "grid"):
            dec = cache.get("adaptive-dec")
            if dec is None:
                dec = decompose(scenario.field, extent=ext, min_cell_m=self.config.min_cell_m, bound="exact")
                cache["adaptive-dec"] = dec
                cache["adaptive-dec-s"] = time.perf_counter() - t0
            if self.kind == "grid":
                cell = float(dec.sizes.min())
                dec = cache.get("grid-dec")
                if dec is None:
                    dec = grid(scenario.field, cell_m=cell, extent=ext, bound="exact")
                    cache["grid-dec"] = dec
            dec_s = dec.build_s if self.kind == "grid" else cache["adaptive-dec-s"]
        else:
            dec = cache.get("paper-dec")
            if dec is None:
                dec = decompose(scenario.field, extent=ext, min_cell_m=self.config.min_cell_m, bound="paper")
                cache["paper-dec"] = dec
            dec_s = dec.build_s
        # the field goes with the planner: routes are refined against it (the library default)
        self.planner = Planner(dec, risk_weight=self.risk_weight, field=scenario.field)
        return _dec_info(dec, dec_s, self.planner.build_s)

    def query(
        self, start: NDArray[np.float64], goal: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64] | None, str]:
        assert self.planner is not None
        try:
            route = self.planner.plan(start, goal)
        except SkyrouteError as exc:
            reason = "no route" if type(exc).__name__ == "NoRouteError" else "invalid endpoint"
            log.debug("%s: %s", self.kind, exc)
            return None, reason
        return np.asarray(route.waypoints), ""

    def release(self) -> None:
        self.planner = None


def _dec_info(dec: Decomposition, dec_s: float, graph_s: float) -> dict[str, Any]:
    st = dec.stats()
    return {
        "build_s": float(dec_s + graph_s),
        "decompose_s": float(dec_s),
        "graph_s": float(graph_s),
        "leaves": int(len(dec)),
        "smallest_cell_m": float(dec.sizes.min()),
        "leaves_per_zone": [int(n) for _, n in sorted(st["leaves_per_zone"].items())],
    }


class _BaselinePlanner:
    """An OMPL-shaped baseline (:mod:`skyroute.baselines`): build per map, solve per query."""

    def __init__(self, kind: str, config: BenchConfig) -> None:
        self.kind = kind
        self.config = config
        self.impl: Any = None
        self.extent: tuple[float, float, float, float] | None = None
        self.budget_s = config.rrt_time_s if kind == "irrt" else config.apf_time_s

    def prepare(self, scenario: Scenario, cache: dict[str, Any]) -> dict[str, Any]:
        t0 = time.perf_counter()
        if self.kind == "apf":
            from skyroute.baselines.apf import MAPF

            self.impl = MAPF(scenario.field)
        else:
            from skyroute.baselines.irrt import InformedRRTStar

            self.impl = InformedRRTStar(scenario.field, seed=self.config.seed)
        self.extent = scenario.extent
        return {"build_s": time.perf_counter() - t0, "time_budget_s": self.budget_s}

    def query(
        self, start: NDArray[np.float64], goal: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64] | None, str]:
        assert self.extent is not None
        res = self.impl.solve(Problem(start, goal, self.extent, GOAL_TOLERANCE_M), time_limit_s=self.budget_s)
        return (np.asarray(res.waypoints), "") if res.success else (None, res.status)

    def release(self) -> None:
        self.impl = None


def make_planner(name: str, config: BenchConfig) -> Any:
    """The adapter for planner ``name``."""
    if name in config.extra_planners:
        return config.extra_planners[name](config)
    if name == "adaptive":
        return _SkyroutePlanner("adaptive", config)
    if name == "adaptive-paper":
        return _SkyroutePlanner("adaptive-paper", config)
    if name == "grid":
        return _SkyroutePlanner("grid", config)
    if name in ("apf", "irrt"):
        return _BaselinePlanner(name, config)
    weighted = split_weighted(name)
    if weighted is not None:
        return _SkyroutePlanner(weighted[0], config, risk_weight=weighted[1])
    raise InvalidInputError(f"unknown planner {name!r}")


def available_planners(names: Iterable[str]) -> tuple[list[str], dict[str, str]]:
    """(planners that can run, {skipped planner: why})."""
    ok, skipped = [], {}
    for name in names:
        if name == "irrt":
            from skyroute.baselines.irrt import ompl_available

            if not ompl_available():
                skipped[name] = str(MissingDependencyError("ompl", "rrt", "the irrt planner (Informed RRT*)"))
                continue
        ok.append(name)
    return ok, skipped


# -- judging ----------------------------------------------------------------------


def judge(
    waypoints: NDArray[np.float64] | None,
    start: NDArray[np.float64],
    goal: NDArray[np.float64],
    scenario: Scenario,
    reason: str = "",
) -> dict[str, Any]:
    """Apply the success rules; metrics (evaluate_route) for successful paths.

    Success: a path came back, it starts at ``start``, ends within
    :data:`GOAL_TOLERANCE_M` of ``goal``, and does not touch any unit's
    geometry (:func:`~skyroute.route.route_collides`).
    """
    out: dict[str, Any] = {"success": False, "reason": reason or "no path", "waypoints": 0}
    if waypoints is None or len(waypoints) < 2 or not np.isfinite(waypoints).all():
        return out
    out["waypoints"] = len(waypoints)
    if np.hypot(*(waypoints[0] - start)) > START_TOLERANCE_M:
        out["reason"] = "wrong start"
    elif np.hypot(*(waypoints[-1] - goal)) > GOAL_TOLERANCE_M:
        out["reason"] = "goal missed"
    elif route_collides(waypoints, scenario.field):
        out["reason"] = "collision"
    else:
        out["success"], out["reason"] = True, ""
        m = evaluate_route(waypoints, scenario.field)
        out.update(
            peak_risk=m.peak_risk,
            cumulative_risk=m.cumulative_risk,
            length_m=m.length_m,
            min_clearance_m=m.min_clearance_m,
        )
    return out


# -- the run ----------------------------------------------------------------------


@dataclass
class BenchRun:
    """What a run produced: rows (dicts with :data:`CSV_FIELDS`), builds, skipped planners."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    builds: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)
    interrupted: bool = False
    wall_s: float = 0.0


def _fmt(v: Any) -> Any:
    if isinstance(v, float):
        return f"{v:.6g}" if math.isfinite(v) else str(v)
    return v


def _one(adapter: Any, sc: Scenario, name: str, qi: int) -> dict[str, Any]:
    start, goal = sc.queries[qi]
    t0 = time.perf_counter()
    try:
        way, reason = adapter.query(start, goal)
    except SkyrouteError as exc:
        way, reason = None, f"error: {type(exc).__name__}"
    elapsed = time.perf_counter() - t0
    row: dict[str, Any] = {"map": sc.spec.name, "planner": name, "query": qi, "time_s": elapsed}
    row.update(judge(way, start, goal, sc, reason))
    return row


def run_bench(
    scenarios: Sequence[Scenario],
    config: BenchConfig,
    csv_path: str | os.PathLike[str],
    *,
    iterate: Callable[[Sequence[Any], str], Iterable[Any]] | None = None,
) -> BenchRun:
    """Run ``config.planners`` on every scenario's queries; stream rows to ``csv_path``.

    Rows are appended to ``<csv_path>.partial`` and flushed one by one; the
    file is renamed to ``csv_path`` at the end, also on KeyboardInterrupt (the
    run then stops, keeps the rows finished so far and sets
    ``interrupted``). ``iterate(jobs, desc)`` wraps the job list (a progress bar).
    """
    t_run = time.perf_counter()
    names, skipped = available_planners(config.planners)
    for name, why in skipped.items():
        log.warning("planner %s skipped: %s", name, why)
    run = BenchRun(skipped=skipped)
    jobs = [
        (si, name, qi) for si, sc in enumerate(scenarios) for name in names for qi in range(len(sc.queries))
    ]
    target = Path(csv_path)
    partial = target.with_name(target.name + ".partial")
    current: tuple[int, str] | None = None
    adapter: Any = None
    cache: dict[str, Any] = {}
    cache_for = -1
    wrapped = iterate(jobs, "bench") if iterate is not None else jobs
    try:
        with open(partial, "w", encoding="utf-8", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=CSV_FIELDS, extrasaction="ignore")
            writer.writeheader()
            fh.flush()
            try:
                for si, name, qi in wrapped:
                    sc = scenarios[si]
                    if current != (si, name):
                        if adapter is not None:
                            adapter.release()
                        if cache_for != si:
                            cache, cache_for = {}, si
                        adapter = make_planner(name, config)
                        info = adapter.prepare(sc, cache)
                        run.builds.setdefault(sc.spec.name, {})[name] = info
                        log.info("%s / %s: built in %.3f s", sc.spec.name, name, info.get("build_s", 0.0))
                        current = (si, name)
                    run.rows.append(_one(adapter, sc, name, qi))
                    writer.writerow({k: _fmt(run.rows[-1].get(k, "")) for k in CSV_FIELDS})
                    fh.flush()
            except KeyboardInterrupt:
                run.interrupted = True
                log.warning("interrupted: keeping %d of %d rows", len(run.rows), len(jobs))
    finally:
        os.replace(partial, target)
        run.wall_s = time.perf_counter() - t_run
    return run
