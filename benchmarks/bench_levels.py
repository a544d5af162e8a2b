"""Flight levels against one level (issue 24): route quality, safety, build and query time.

Scenes: the 2 km synthetic city (``skyroute.synthetic_city`` footprints, seeded heights: most
8-30 m, one in eight a 40-150 m tower) and the shared real maps Boston Seaport, Marina Bay and
Hong Kong TST (/work/shared/data/cities, clipped to ``--radius`` m; unknown heights are
obstacles at every level, the safe default). On each, random (seeded) start/goal pairs:

- ``J`` of the multi-level route (one search over the stack) against the best single-level route
  of the same stack (each with its take-off and landing; the same graph restricted to one level):
  the share of queries where levels win by >= 0.5 %, the mean and max gain, and the worst loss
  (it must stay within 0.1 %: the multi-level optimum is never worse);
- collisions: every route (multi-level and single-level) checked in 3D by an *independent*
  shapely extrusion test (``tests/level_helpers.extrusion_violation``: the map's building
  footprints as read, each a prism from its bottom to its top, unknown heights without a top,
  restrictions at every altitude; no code shared with the planner or its verifier) and by the
  library's own ``verify_route_3d``; the target is 0 over >= 1,000 routes;
- build time (map, airspace, decompositions, graph) and query median time of the stack against a
  one-level stack (``--ref-level``) built in the same run (wall and process CPU time);
- with ``--whole-runs N`` (real maps): the whole ``skyroute plan`` command (a new process: imports,
  map, decompositions, plan, 3D check, write) over the stack against ``--levels REF`` and
  ``--altitude REF``, N times each, alternating, on routes the bench planned; median wall and
  CPU time (the child's user + system time, less sensitive to a loaded machine).

Times are measured on this machine: the CPU-time ratios are the ones to quote on a loaded one.

    PYTHONPATH=src python benchmarks/bench_levels.py                    # 250 queries per scene
    PYTHONPATH=src python benchmarks/bench_levels.py --queries 40 --scenes synthetic,boston_seaport
    PYTHONPATH=src python benchmarks/bench_levels.py --queries 100 --whole-runs 3
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import subprocess
import sys
import tempfile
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

sys.path.insert(0, str(ROOT / "tests"))
from level_helpers import extrusion_violation  # noqa: E402  (the tests' independent 3D check)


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
    table = BuildingTable(
        geoms, heights, np.zeros(n), np.ones(n, bool), ids, [None] * n, ["tagged"] * n, np.zeros(n, bool)
    )
    units = [
        Unit(
            grow_by_clearance(g, clearance_m), 20.0, properties={"osm_id": ids[i], "height_source": "tagged"}
        )
        for i, g in enumerate(geoms)
    ]
    pad = 20.0
    extent = (-pad, -pad, size_m + pad, size_m + pad)
    return CityMap(
        RiskField(units, extent=extent),
        table,
        None,
        None,
        extent,
        1e-3,
        500.0,
        None,
        Path("synthetic"),
        "geojson",
        clearance_m=clearance_m,
    )


def load(scene: str, levels: FlightLevels, args: argparse.Namespace) -> CityMap:
    if scene == "synthetic":
        return synthetic_height_city(size_m=2000.0, clearance_m=args.clearance, seed=args.seed)
    path = shared_cities() / f"{scene}.geojson"
    return load_city_levels(path, levels=levels, clearance_m=args.clearance, radius_m=args.radius)


def build(scene: str, levels: FlightLevels, args: argparse.Namespace) -> tuple[LevelPlanner, float, float]:
    t0, c0 = time.perf_counter(), time.process_time()
    city = load(scene, levels, args)
    vertical = DEFAULT_VERTICAL_COST
    if args.climb_cost is not None or args.descent_cost is not None:
        vertical = VerticalCost(
            climb_cost=vertical.climb_cost if args.climb_cost is None else args.climb_cost,
            descent_cost=vertical.descent_cost if args.descent_cost is None else args.descent_cost,
        )
    planner = LevelPlanner(level_airspace(city, levels), min_cell_m=args.min_cell, vertical=vertical)
    return planner, time.perf_counter() - t0, time.process_time() - c0


class Extrusions:
    """The map's solids as the independent check reads them: footprints as read, bottoms, tops [m]."""

    def __init__(self, city: CityMap) -> None:
        b = city.buildings
        restr = list(city.restriction_footprints)
        self.geoms = [*b.footprints, *restr]
        self.tops = [*b.heights, *([math.inf] * len(restr))]
        self.bottoms = [*b.bottoms, *([-math.inf] * len(restr))]
        self.clearance_m = city.clearance_m

    def violation(self, waypoints: np.ndarray) -> tuple[int, int] | None:
        return extrusion_violation(waypoints, self.geoms, self.tops, self.bottoms, self.clearance_m)  # type: ignore[no-any-return]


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
    multi, build_multi, cpu_multi = build(scene, levels, args)
    one, build_one, cpu_one = build(scene, ref, args)
    solids = Extrusions(multi.airspace.city)
    rng = np.random.default_rng(args.seed + 1)
    gains, j_gains, q_multi, q_one, c_multi, c_one = [], [], [], [], [], []
    routes = collisions = own = planned = refused = 0
    both: list[tuple[np.ndarray, np.ndarray]] = []
    for s, g in pairs(multi, args.queries, rng):
        try:
            t, c = time.perf_counter(), time.process_time()
            route = multi.plan(s, g)
            q_multi.append(time.perf_counter() - t)
            c_multi.append(time.process_time() - c)
        except (InvalidInputError, NoRouteError):
            refused += 1
            continue
        planned += 1
        checked = [route]
        best, best_j = math.inf, math.inf
        for z in levels:
            try:
                single = multi.plan_single_level(s, g, z)
            except (InvalidInputError, NoRouteError):
                continue
            checked.append(single)
            best, best_j = min(best, single.cost), min(best_j, single.objective)
        for r in checked:
            routes += 1
            collisions += solids.violation(r.waypoints) is not None
            own += not verify_route_3d(r, multi.airspace).ok
        if math.isfinite(best):
            gains.append(1.0 - route.cost / best)
            j_gains.append(1.0 - route.objective / best_j)
        try:
            t, c = time.perf_counter(), time.process_time()
            one.plan(s, g)
            q_one.append(time.perf_counter() - t)
            c_one.append(time.process_time() - c)
            both.append((s, g))
        except (InvalidInputError, NoRouteError):
            pass
    gains_a = np.array(gains) if gains else np.zeros(1)
    j_a = np.array(j_gains) if j_gains else np.zeros(1)
    return {
        "scene": scene,
        "levels": levels.text(),
        "nodes": len(multi.graph),
        "transitions": multi.graph.transitions,
        "planned": planned,
        "refused": refused,
        "routes": routes,
        "collisions": collisions,
        "own": own,
        "better": float(np.mean(gains_a >= 0.005)),
        "mean_gain": float(gains_a.mean()),
        "max_gain": float(gains_a.max()),
        "worst": float(gains_a.min()),
        "worst_j": float(j_a.min()),
        "j_losses": float(np.mean(j_a < -0.001)),
        "mean_j": float(j_a.mean()),
        "build_multi_s": build_multi,
        "build_one_s": build_one,
        "cpu_multi_s": cpu_multi,
        "cpu_one_s": cpu_one,
        "query_multi_ms": 1e3 * float(np.median(q_multi)) if q_multi else math.nan,
        "query_one_ms": 1e3 * float(np.median(q_one)) if q_one else math.nan,
        "cpu_q_multi_ms": 1e3 * float(np.median(c_multi)) if c_multi else math.nan,
        "cpu_q_one_ms": 1e3 * float(np.median(c_one)) if c_one else math.nan,
        "city": multi.airspace.city,
        "pairs": both,
    }


def _cli_run(argv: list[str]) -> tuple[float, float]:
    """Wall and CPU time [s] of one ``skyroute`` process (CPU: the child's user + system time)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    done = subprocess.run([sys.executable, "-m", "skyroute", *argv], capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise RuntimeError(f"skyroute {' '.join(argv)} exited {done.returncode}: {done.stderr.strip()}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def whole_runs(row: dict[str, object], args: argparse.Namespace) -> dict[str, float]:
    """Median wall / CPU time of ``skyroute plan`` over the stack, ``--levels REF`` and ``--altitude REF``."""
    city = row["city"]
    pts = row["pairs"][: args.whole_runs]  # type: ignore[index]
    path = shared_cities() / f"{row['scene']}.geojson"
    ref = f"{args.ref_level:g}"
    modes = {"stack": ["--levels", args.levels], "one": ["--levels", ref], "altitude": ["--altitude", ref]}
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in modes}
    with tempfile.TemporaryDirectory() as tmp:
        for k, (s, g) in enumerate(pts):
            (lon_a, lat_a), (lon_b, lat_b) = city.to_lonlat(np.array([s, g]))  # type: ignore[attr-defined]
            common = [
                "plan", str(path), "--radius", f"{args.radius:g}", "--min-cell", f"{args.min_cell:g}",
                "--clearance", f"{args.clearance:g}", "--from", f"{lat_a:.7f},{lon_a:.7f}",
                "--to", f"{lat_b:.7f},{lon_b:.7f}", "-q",
            ]  # fmt: skip
            for mode, extra in modes.items():
                out = str(Path(tmp) / f"{mode}{k}.geojson")
                times[mode].append(_cli_run([*common, *extra, "-o", out]))
    med = {f"{m}_{i}": float(np.median([t[i] for t in v])) for m, v in times.items() for i in (0, 1)}
    med["runs"] = len(pts)
    return med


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
    p.add_argument(
        "--climb-cost",
        type=float,
        default=None,
        help="metres of level flight per metre up (default: the energy model's)",
    )
    p.add_argument("--descent-cost", type=float, default=None, help="... per metre down")
    p.add_argument(
        "--whole-runs",
        type=int,
        default=0,
        help="time N whole skyroute plan runs per real map "
        "and mode (stack, one level, --altitude), on N of the routes (default 0: none)",
    )
    args = p.parse_args()
    rows = []
    for s in (s.strip() for s in args.scenes.split(",")):
        if s:
            rows.append(run_scene(s, args))
            r = rows[-1]
            print(
                f"{s}: {r['planned']} planned, {r['refused']} refused, {r['routes']} routes checked",
                flush=True,
            )
    climb = args.climb_cost if args.climb_cost is not None else DEFAULT_VERTICAL_COST.climb_cost
    descent = args.descent_cost if args.descent_cost is not None else DEFAULT_VERTICAL_COST.descent_cost
    print(f"climb cost {climb:.2f}, descent cost {descent:.2f} (metres of level flight per metre)")
    print(
        f"levels {args.levels} m vs one level {args.ref_level:g} m; min cell {args.min_cell:g} m, "
        f"clearance {args.clearance:g} m, real maps within {args.radius:g} m; {os.cpu_count()} CPUs; "
        f"load average {' '.join(f'{v:.2f}' for v in os.getloadavg())}\n"
    )
    print(
        "Quality and safety (gain = 1 - J(levels) / J(best single level); J: search cost, and of the "
        "smoothed waypoints)\n"
    )
    print(
        "| scene | nodes | queries | routes | collisions (independent / verify_route_3d) | levels better "
        ">= 0.5 % | mean gain | max gain | worst (search J) | worst (waypoint J) | waypoint J worse "
        "> 0.1 % |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['scene']} | {r['nodes']} | {r['planned']} | {r['routes']} | {r['collisions']} / {r['own']} "
            f"| {100 * r['better']:.1f} % | {100 * r['mean_gain']:.2f} % | {100 * r['max_gain']:.2f} % "
            f"| {100 * r['worst']:.3f} % | {100 * r['worst_j']:.3f} % | {100 * r['j_losses']:.1f} % |"
        )
    print("\nTime, one level vs the stack (wall; CPU = process time)\n")
    print(
        "| scene | build wall 1 / K [s] | ratio | build CPU 1 / K [s] | ratio | query median wall 1 / K "
        "[ms] | ratio | query median CPU 1 / K [ms] | ratio |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['scene']} | {r['build_one_s']:.2f} / {r['build_multi_s']:.2f} "
            f"| {r['build_multi_s'] / r['build_one_s']:.2f} | {r['cpu_one_s']:.2f} / {r['cpu_multi_s']:.2f} "
            f"| {r['cpu_multi_s'] / r['cpu_one_s']:.2f} | {r['query_one_ms']:.1f} / {r['query_multi_ms']:.1f} "
            f"| {r['query_multi_ms'] / r['query_one_ms']:.2f} | {r['cpu_q_one_ms']:.1f} / {r['cpu_q_multi_ms']:.1f} "
            f"| {r['cpu_q_multi_ms'] / r['cpu_q_one_ms']:.2f} |"
        )
    total = sum(int(r["routes"]) for r in rows)  # type: ignore[call-overload]
    bad = sum(int(r["collisions"]) for r in rows)  # type: ignore[call-overload]
    own = sum(int(r["own"]) for r in rows)  # type: ignore[call-overload]
    print(
        f"\n{bad} collisions in 3D over {total} routes by the independent extrusion check ({own} by "
        "verify_route_3d); 'worst' is the largest loss of levels against the best single level (the "
        "multi-level optimum is never worse: >= -0.1 %)"
    )
    real = [r for r in rows if r["scene"] in REAL and r["pairs"]]
    if args.whole_runs > 0 and real:
        print(
            f"\nWhole skyroute plan runs (new process each; median of N; load average "
            f"{' '.join(f'{v:.2f}' for v in os.getloadavg())})\n"
        )
        print(
            f"| scene | N | --levels {args.levels} wall / CPU [s] | --levels {args.ref_level:g} wall / CPU [s] "
            f"| --altitude {args.ref_level:g} wall / CPU [s] | ratio to --levels {args.ref_level:g} wall / CPU "
            f"| ratio to --altitude {args.ref_level:g} wall / CPU |"
        )
        print("|---|---|---|---|---|---|---|")
        for r in real:
            w = whole_runs(r, args)
            print(
                f"| {r['scene']} | {w['runs']:.0f} | {w['stack_0']:.2f} / {w['stack_1']:.2f} "
                f"| {w['one_0']:.2f} / {w['one_1']:.2f} | {w['altitude_0']:.2f} / {w['altitude_1']:.2f} "
                f"| {w['stack_0'] / w['one_0']:.2f} / {w['stack_1'] / w['one_1']:.2f} "
                f"| {w['stack_0'] / w['altitude_0']:.2f} / {w['stack_1'] / w['altitude_1']:.2f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
