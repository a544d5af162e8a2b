"""Flight levels against one level (issue 24): route quality, safety, build and query time.

Scenes: the 2 km synthetic city (``skyroute.synthetic_city`` footprints, seeded heights: most
8-30 m, one in eight a 40-150 m tower) and the shared real maps Boston Seaport, Marina Bay and
Hong Kong TST (/work/shared/data/cities, clipped to ``--radius`` m; unknown heights are
obstacles at every level, the safe default). On each, random (seeded) start/goal pairs:

- ``J`` of the multi-level route (one search over the stack) against the best single-level route
  of the same stack (each with its take-off and landing; the same graph restricted to one level):
  the share of queries where levels win by >= 0.5 %, the mean and max gain, and the worst loss
  (it must stay within 0.1 %: the multi-level optimum is never worse);
- collisions: every route (multi-level and single-level) checked exactly in 3D against the
  map's solids (``verify_route_3d``); the target is 0 over >= 1,000 routes;
- build time (map, airspace, decompositions, graph) and query median time of the stack against a
  one-level stack (``--ref-level``) built in the same run.

Times are wall-clock on this machine: run it on a quiet one for figures.

    PYTHONPATH=src python benchmarks/bench_levels.py                    # 250 queries per scene
    PYTHONPATH=src python benchmarks/bench_levels.py --queries 40 --scenes synthetic,boston_seaport
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

import numpy as np

from skyroute import synthetic_city
from skyroute._errors import InvalidInputError, NoRouteError
from skyroute.field.risk_field import RiskField
from skyroute.field.unit import Unit
from skyroute.graph.vertical import DEFAULT_VERTICAL_COST, VerticalCost
from skyroute.map.city_map import BuildingTable, CityMap
from skyroute.map.level import FlightLevels, parse_levels
from skyroute.map.level_airspace import level_airspace, load_city_levels
from skyroute.map.repair import grow_by_clearance
from skyroute.route.level_planner import LevelPlanner
from skyroute.route.verify3d import verify_route_3d

ROOT = Path(__file__).resolve().parents[1]
REAL = ("boston_seaport", "marina_bay", "hongkong_tst")


def shared_cities() -> Path:
    env = os.environ.get("SKYROUTE_SHARED_DATA")
    if env:
        return Path(env)
    for cand in (ROOT.parent / "shared" / "data" / "cities", Path("/work/shared/data/cities")):
        if cand.is_dir():
            return cand
    return Path("/work/shared/data/cities")


def synthetic_height_city(*, size_m: float, clearance_m: float, seed: int) -> CityMap:
    """The synthetic city's footprints with seeded heights [m], all in its field (grown by the clearance)."""
    field = synthetic_city(size_m=size_m, n_buildings=300, seed=seed)
    rng = np.random.default_rng(seed)
    geoms = [u.geometry for u in field.units]
    n = len(geoms)
    tower = rng.random(n) < 0.125
    heights = np.where(tower, rng.uniform(40.0, 150.0, n), rng.uniform(8.0, 30.0, n)).round(1)
    ids = [f"s{i}" for i in range(n)]
    table = BuildingTable(geoms, heights, np.zeros(n), np.ones(n, bool), ids, [None] * n, ["tagged"] * n,
                          np.zeros(n, bool))  # fmt: skip
    units = [Unit(grow_by_clearance(g, clearance_m), 20.0, properties={"osm_id": ids[i], "height_source": "tagged"})
             for i, g in enumerate(geoms)]  # fmt: skip
    pad = 20.0
    extent = (-pad, -pad, size_m + pad, size_m + pad)
    return CityMap(RiskField(units, extent=extent), table, None, None, extent, 1e-3, 500.0, None,
                   Path("synthetic"), "geojson", clearance_m=clearance_m)  # fmt: skip


def load(scene: str, levels: FlightLevels, args: argparse.Namespace) -> CityMap:
    if scene == "synthetic":
        return synthetic_height_city(size_m=2000.0, clearance_m=args.clearance, seed=args.seed)
    path = shared_cities() / f"{scene}.geojson"
    return load_city_levels(path, levels=levels, clearance_m=args.clearance, radius_m=args.radius)


def build(scene: str, levels: FlightLevels, args: argparse.Namespace) -> tuple[LevelPlanner, float]:
    t0 = time.perf_counter()
    city = load(scene, levels, args)
    vertical = DEFAULT_VERTICAL_COST
    if args.climb_cost is not None or args.descent_cost is not None:
        vertical = VerticalCost(
            climb_cost=vertical.climb_cost if args.climb_cost is None else args.climb_cost,
            descent_cost=vertical.descent_cost if args.descent_cost is None else args.descent_cost,
        )
    planner = LevelPlanner(level_airspace(city, levels), min_cell_m=args.min_cell, vertical=vertical)
    return planner, time.perf_counter() - t0


def pairs(planner: LevelPlanner, n: int, rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    x0, y0, x1, y1 = planner.airspace.extent
    radius = planner.airspace.city.radius_m
    out = []
    while len(out) < n:
        s, g = rng.uniform((x0, y0), (x1, y1)), rng.uniform((x0, y0), (x1, y1))
        if radius is not None and max(math.hypot(*s), math.hypot(*g)) > 0.97 * radius:
            continue
        if math.hypot(*(g - s)) < 50.0:
            continue
        out.append((s, g))
    return out


def run_scene(scene: str, args: argparse.Namespace) -> dict[str, object]:
    levels = parse_levels(args.levels)
    ref = FlightLevels((args.ref_level,))
    multi, build_multi = build(scene, levels, args)
    one, build_one = build(scene, ref, args)
    rng = np.random.default_rng(args.seed + 1)
    gains, q_multi, q_one = [], [], []
    routes = collisions = planned = refused = 0
    for s, g in pairs(multi, args.queries, rng):
        try:
            t = time.perf_counter()
            route = multi.plan(s, g)
            q_multi.append(time.perf_counter() - t)
        except (InvalidInputError, NoRouteError):
            refused += 1
            continue
        planned += 1
        checked = [route]
        best = math.inf
        for z in levels:
            try:
                single = multi.plan_single_level(s, g, z)
            except (InvalidInputError, NoRouteError):
                continue
            checked.append(single)
            best = min(best, single.cost)
        for r in checked:
            routes += 1
            collisions += not verify_route_3d(r, multi.airspace).ok
        if math.isfinite(best):
            gains.append(1.0 - route.cost / best)
        try:
            t = time.perf_counter()
            one.plan(s, g)
            q_one.append(time.perf_counter() - t)
        except (InvalidInputError, NoRouteError):
            pass
    gains_a = np.array(gains) if gains else np.zeros(1)
    return {
        "scene": scene, "levels": levels.text(), "nodes": len(multi.graph), "transitions": multi.graph.transitions,
        "planned": planned, "refused": refused, "routes": routes, "collisions": collisions,
        "better": float(np.mean(gains_a >= 0.005)), "mean_gain": float(gains_a.mean()),
        "max_gain": float(gains_a.max()), "worst": float(gains_a.min()),
        "build_multi_s": build_multi, "build_one_s": build_one,
        "query_multi_ms": 1e3 * float(np.median(q_multi)) if q_multi else math.nan,
        "query_one_ms": 1e3 * float(np.median(q_one)) if q_one else math.nan,
    }  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", default=",".join(("synthetic", *REAL)))
    p.add_argument("--levels", default="30,45,60,90", help="the stack [m] (default 4 levels)")
    p.add_argument("--ref-level", type=float, default=45.0, help="the one-level stack timed against [m]")
    p.add_argument("--queries", type=int, default=250, help="random queries per scene")
    p.add_argument("--min-cell", type=float, default=2.0)
    p.add_argument("--radius", type=float, default=800.0, help="clip radius of the real maps [m]")
    p.add_argument("--clearance", type=float, default=1.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--climb-cost", type=float, default=None, help="metres of level flight per metre up "
                   "(default: the energy model's)")  # fmt: skip
    p.add_argument("--descent-cost", type=float, default=None, help="... per metre down")
    args = p.parse_args()
    rows = [run_scene(s.strip(), args) for s in args.scenes.split(",") if s.strip()]
    climb = args.climb_cost if args.climb_cost is not None else DEFAULT_VERTICAL_COST.climb_cost
    descent = args.descent_cost if args.descent_cost is not None else DEFAULT_VERTICAL_COST.descent_cost
    print(f"climb cost {climb:.2f}, descent cost {descent:.2f} (metres of level flight per metre)")
    print(f"levels {args.levels} m vs one level {args.ref_level:g} m; min cell {args.min_cell:g} m, "
          f"clearance {args.clearance:g} m, real maps within {args.radius:g} m; {os.cpu_count()} CPUs\n")  # fmt: skip
    print("| scene | nodes | routes | collisions | levels better >= 0.5 % | mean gain | max gain | worst "
          "| build 1 / K [s] | ratio | query 1 / K [ms] | ratio |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['scene']} | {r['nodes']} | {r['routes']} | {r['collisions']} | {100 * r['better']:.1f} % "
            f"| {100 * r['mean_gain']:.2f} % | {100 * r['max_gain']:.2f} % | {100 * r['worst']:.3f} % "
            f"| {r['build_one_s']:.2f} / {r['build_multi_s']:.2f} | {r['build_multi_s'] / r['build_one_s']:.2f} "
            f"| {r['query_one_ms']:.1f} / {r['query_multi_ms']:.1f} "
            f"| {r['query_multi_ms'] / r['query_one_ms']:.2f} |"
        )
    total = sum(int(r["routes"]) for r in rows)  # type: ignore[call-overload]
    bad = sum(int(r["collisions"]) for r in rows)  # type: ignore[call-overload]
    print(f"\n{bad} collisions in 3D over {total} routes; 'worst' is the largest loss of levels against the "
          "best single level (the multi-level optimum is never worse: >= -0.1 %)")  # fmt: skip


if __name__ == "__main__":
    main()
