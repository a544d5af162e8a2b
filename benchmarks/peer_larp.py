"""Peer comparison: the paper authors' `larp` package vs skyroute on one setting.

Run (in a separate virtualenv that has both skyroute and larp 0.3.1):
    python benchmarks/peer_larp.py [--queries 50] [--seed 0] [--budget-s 420]

Setting: that of benchmarks/bench_planner.py -- synthetic_city(size_m=2000,
n_buildings=300, repulsion=100 I, seed=0), a 2 km root square on (0, 0)-(2000,
2000), smallest cell 2000 / 2^9 = 3.906 m, seeded queries between free points
(risk <= 0.2) at least 500 m apart (the same query generator).

Both planners read the same RGeoJSON file (skyroute.write_rgeojson of the
field), so "build" is field load + decomposition/quadtree + graph for both.
Both are judged by the same rules: skyroute.route_collides and
skyroute.evaluate_route on the original skyroute field.

larp is driven only through its documented public API (PyPI README and
example notebooks): larp.io.loadRGeoJSONFile, RiskField.center_point/size,
RiskField.enable_quadtree, larp.pp.QuadPlanner, select_alg("a*"), find_path.
larp is GPL-3.0; this script only calls it and is never imported by skyroute.
If larp is not importable the script prints a message and exits 0.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import resource
import sys
import tempfile
import time
from importlib import metadata
from pathlib import Path

import numpy as np

import skyroute
from skyroute import Planner, decompose, evaluate_route, read_rgeojson, route_collides, write_rgeojson

EXTENT = (0.0, 0.0, 2000.0, 2000.0)
SMALLEST_CELL_M = 2000.0 / 2**9  # 3.906 m


def _bench_queries():
    """The query generator of bench_planner.py (same seed -> same pairs)."""
    spec = importlib.util.spec_from_file_location(
        "bench_planner", Path(__file__).with_name("bench_planner.py")
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.queries


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "n/a"


def _judge(route, a, b, field) -> tuple[bool, float, float, float, bool]:
    """(ok, length, peak, cumulative, collides): ok = ends within 1 m of start/goal and no collision."""
    w = np.asarray(route, dtype=float)
    if w.ndim != 2 or w.shape[0] < 2 or w.shape[1] != 2:
        return False, np.nan, np.nan, np.nan, False
    m = evaluate_route(w, field)
    col = bool(route_collides(w, field))
    ends = np.hypot(*(w[0] - a)) <= 1.0 and np.hypot(*(w[-1] - b)) <= 1.0
    return bool(ends and not col), m.length_m, m.peak_risk, m.cumulative_risk, col


def _report(name: str, build: dict[str, float], times: list[float], judged: list, n_asked: int) -> dict:
    ms = np.array(times) * 1e3
    ok = [j for j in judged if j is not None and j[0]]
    fails = sum(1 for j in judged if j is None)
    cols = sum(1 for j in judged if j is not None and j[4])
    total = sum(build.values())
    parts = ", ".join(f"{k} {v:.3f} s" for k, v in build.items())
    print(f"== {name}")
    print(f"   build: {parts}; total {total:.3f} s")
    print(
        f"   query ms ({len(ms)} of {n_asked}): median {np.median(ms):.2f}, "
        f"p95 {np.percentile(ms, 95):.2f}, max {ms.max():.2f}"
    )
    print(
        f"   success {len(ok)}/{len(judged)} (no route {fails}, colliding {cols}); over successes: "
        f"length {np.mean([j[1] for j in ok]):.1f} m, peak risk {np.mean([j[2] for j in ok]):.3f}, "
        f"cumulative risk {np.mean([j[3] for j in ok]):.2f}\n"
    )
    return {
        "build": total,
        "median": np.median(ms),
        "p95": np.percentile(ms, 95),
        "max": ms.max(),
        "ok": f"{len(ok)}/{len(judged)}",
        "length": np.mean([j[1] for j in ok]) if ok else np.nan,
        "peak": np.mean([j[2] for j in ok]) if ok else np.nan,
        "cum": np.mean([j[3] for j in ok]) if ok else np.nan,
    }


def run_skyroute(
    path: str,
    field,
    qs,
    bound: str,
    *,
    extent=EXTENT,
    min_cell_m: float = 3.91,
    give_field: bool = False,
    **planner_options,
) -> dict:
    build = lambda: decompose(read_rgeojson(path), extent=extent, min_cell_m=min_cell_m, bound=bound)  # noqa: E731
    Planner(build())  # warm-up: numba kernels compiled / loaded from cache, as in bench_planner.py
    t0 = time.perf_counter()
    f = read_rgeojson(path)
    t1 = time.perf_counter()
    dec = decompose(f, extent=extent, min_cell_m=min_cell_m, bound=bound)
    t2 = time.perf_counter()
    planner = Planner(dec, **planner_options, **({"field": f} if give_field else {}))
    t3 = time.perf_counter()
    planner.plan(*qs[0])  # warm-up of the search kernels
    times, judged = [], []
    for a, b in qs:
        t = time.perf_counter()
        try:
            route = planner.plan(a, b)
        except skyroute.SkyrouteError:
            times.append(time.perf_counter() - t)
            judged.append(None)
            continue
        times.append(time.perf_counter() - t)
        judged.append(_judge(route.waypoints, a, b, field))
    st = dec.stats()
    print(
        f"   [skyroute {bound}] {st['leaves']} leaves (smallest {st['min_leaf_m']:.3f} m, largest "
        f"{st['max_leaf_m']:.1f} m), zones {dec.zone_bounds}, {planner.adjacency.n_edges} directed edges"
    )
    opts = "".join(f", {k}={v!r}" for k, v in planner_options.items())
    return _report(
        f"skyroute {skyroute.__version__} (bound={bound!r}{opts})",
        {"field load": t1 - t0, "decomposition": t2 - t1, "graph": t3 - t2},
        times,
        judged,
        len(qs),
    )


def run_larp(
    larp,
    lpio,
    path: str,
    field,
    qs,
    budget_s: float,
    *,
    extent=EXTENT,
    smallest_cell_m: float = SMALLEST_CELL_M,
) -> dict:
    t0 = time.perf_counter()
    lf = lpio.loadRGeoJSONFile(path)
    # root square = the square around the benchmark extent, as skyroute's (the README sets
    # field.size directly)
    side = max(extent[2] - extent[0], extent[3] - extent[1])
    lf.center_point = np.array([0.5 * (extent[0] + extent[2]), 0.5 * (extent[1] + extent[3])])
    lf.size = np.array([side, side])
    t1 = time.perf_counter()
    lf.enable_quadtree(minimum_cell_size=smallest_cell_m, risk_epsilon=0.01)
    qt = lf.quadtree
    t2 = time.perf_counter()
    planner = larp.pp.QuadPlanner(qt)
    planner.select_alg("a*")
    t3 = time.perf_counter()
    sizes = np.array([leaf.size for leaf in qt.leaves], dtype=float)
    zones, counts = np.unique(np.asarray(qt.get_quad_zones()), return_counts=True)
    print(
        f"   [larp] {len(sizes)} leaves (smallest {sizes.min():.3f} m, largest {sizes.max():.1f} m), "
        f"leaf zone values {dict(zip(zones.tolist(), counts.tolist(), strict=True))}, "
        f"min_sector_size {qt.min_sector_size}, risk_epsilon {qt.risk_epsilon}, conservative {qt.conservative}"
    )
    times, judged = [], []
    start = time.perf_counter()
    for i, (a, b) in enumerate(qs):
        if time.perf_counter() - start > budget_s:
            print(
                f"   [larp] query budget of {budget_s:.0f} s reached: stopped after {i} of {len(qs)} queries"
            )
            break
        t = time.perf_counter()
        try:
            path_ = planner.find_path(a, b)
        except Exception as exc:  # the peer's failure modes are not documented
            print(f"   [larp] query {i}: {type(exc).__name__}: {exc}")
            path_ = None
        times.append(time.perf_counter() - t)
        judged.append(None if path_ is None else _judge(path_, a, b, field))
    return _report(
        f"larp {_version('larp')} (QuadPlanner, a*)",
        {"field load": t1 - t0, "quadtree": t2 - t1, "graph": t3 - t2},
        times,
        judged,
        len(qs),
    )


REAL_MAPS = {
    # name: (file stem, altitude [m], clip radius [m]) -- the issue-11 real-map setting
    "boston": ("boston_seaport", 40.0, 500.0),
    "marina_bay": ("marina_bay", 50.0, 600.0),
    "lucky_plaza": ("lucky_plaza", 50.0, 1000.0),
}
REAL_MIN_CELL_M = 2.0  # skyroute's bench default; larp gets skyroute's resulting smallest leaf


def _cities_dir() -> Path:
    from skyroute.bench.scenarios import shared_cities_dir

    return shared_cities_dir()  # $SKYROUTE_SHARED_DATA, else ../shared/data/cities


def _setting(name: str, n_queries: int, seed: int):
    """(field, queries, extent, skyroute min cell, larp smallest cell, description) of a map."""
    if name == "synthetic":
        field = skyroute.synthetic_city(size_m=2000, n_buildings=300, repulsion=100.0, seed=0)
        qs = _bench_queries()(field, n_queries, seed, 500.0)
        desc = (
            f"synthetic: {len(field)} buildings, A = 100 I; {len(qs)} queries >= 500 m apart (seed {seed}); "
            f"root (0,0)-(2000,2000), smallest cell {SMALLEST_CELL_M:.3f} m"
        )
        return field, qs, EXTENT, 3.91, SMALLEST_CELL_M, desc
    from skyroute.bench.scenarios import make_queries

    stem, alt, radius = REAL_MAPS[name]
    path = _cities_dir() / f"{stem}.geojson"
    if not path.exists():
        return None
    city = skyroute.load_city(path, altitude_m=alt, radius_m=radius)
    field = city.field
    ext = field.extent if field.extent is not None else city.extent
    pairs = make_queries(field, np.zeros(2), radius, n_queries, seed=[seed, 11], connected_in=ext)
    qs = [(p[0], p[1]) for p in pairs]
    side = max(ext[2] - ext[0], ext[3] - ext[1])
    depth = max(0, int(np.ceil(np.log2(side / REAL_MIN_CELL_M) - 1e-12)))
    leaf = side / 2**depth
    desc = (
        f"{stem}: {len(field)} blocking buildings at {alt:g} m, clip radius {radius:g} m, A = 20 I "
        f"(load_city); {len(qs)} queries >= 200 m apart in free space (seed {seed}); smallest cell {leaf:.3f} m"
    )
    return field, qs, ext, REAL_MIN_CELL_M, leaf, desc


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--queries", type=int, default=None, help="queries per map (default 50 synthetic, 30 real)"
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--maps",
        default="synthetic," + ",".join(REAL_MAPS),
        help="comma-separated, from synthetic," + ",".join(REAL_MAPS),
    )
    ap.add_argument("--budget-s", type=float, default=420.0, help="wall-time cap for larp's queries [s]")
    ap.add_argument(
        "--larp-cache",
        default=None,
        help="JSON file of larp results per map and query set: reused when the queries match",
    )
    ap.add_argument("--no-larp", action="store_true", help="run skyroute only")
    args = ap.parse_args()
    larp = lpio = None
    if not args.no_larp:
        try:
            import larp
            import larp.io as lpio
            import larp.pp
        except ImportError as exc:
            print(f"larp is not importable ({exc}); skipping the peer benchmark.")
            print("Install it in a separate virtualenv: pip install --no-deps larp==0.3.1 osqp ...")
            return
    cache = {}
    if args.larp_cache and os.path.exists(args.larp_cache):
        with open(args.larp_cache, encoding="utf-8") as fh:
            cache = json.load(fh)
    print(
        f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
        f"skyroute {skyroute.__version__}, larp {_version('larp')}, numpy {_version('numpy')}, "
        f"scipy {_version('scipy')}, numba {_version('numba')}, jax {_version('jax')}\n"
    )
    summary = []
    for name in [m.strip() for m in args.maps.split(",") if m.strip()]:
        n = args.queries or (50 if name == "synthetic" else 30)
        setting = _setting(name, n, args.seed)
        if setting is None:
            print(f"{name}: shared city file absent, skipped\n")
            continue
        field, qs, ext, min_cell, leaf, desc = setting
        print(f"#### {desc}\n")
        rows = {}
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "city.rgeojson")
            write_rgeojson(field, path)
            rows["skyroute (default)"] = run_skyroute(
                path, field, qs, "exact", extent=ext, min_cell_m=min_cell, give_field=True
            )
            rows["skyroute (no refine)"] = run_skyroute(
                path, field, qs, "exact", extent=ext, min_cell_m=min_cell, give_field=True, refine=False
            )
            rows["skyroute (cost=paper)"] = run_skyroute(
                path, field, qs, "exact", extent=ext, min_cell_m=min_cell, cost="paper"
            )
            key = f"{name}|{n}|{args.seed}|{_version('larp')}"
            if key in cache:
                print(f"== larp: rows read from {args.larp_cache} (measured {cache[key]['when']})\n")
                rows["larp"] = cache[key]["row"]
            elif larp is not None:
                rows["larp"] = run_larp(
                    larp, lpio, path, field, qs, args.budget_s, extent=ext, smallest_cell_m=leaf
                )
                if args.larp_cache:
                    cache[key] = {"when": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                                  "row": {k: (float(v) if not isinstance(v, str) else v) for k, v in rows["larp"].items()}}  # fmt: skip
                    with open(args.larp_cache, "w", encoding="utf-8") as fh:
                        json.dump(cache, fh, indent=1)
        print("side by side (build = field load + tree + graph; query over all timed queries; route figures")
        print("over successes, judged by skyroute.route_collides / evaluate_route on the same field):")
        print(
            f"{'planner':<24}{'build s':>9}{'median ms':>11}{'p95 ms':>10}{'max ms':>10}"
            f"{'success':>9}{'length m':>10}{'peak':>7}{'cum':>7}"
        )
        for rname, r in rows.items():
            print(
                f"{rname:<24}{r['build']:>9.2f}{r['median']:>11.2f}{r['p95']:>10.2f}{r['max']:>10.1f}"
                f"{r['ok']:>9}{r['length']:>10.1f}{r['peak']:>7.3f}{r['cum']:>7.2f}"
            )
        if "larp" in rows:
            d, lp = rows["skyroute (default)"], rows["larp"]
            summary.append((name, d["cum"] / lp["cum"], d["length"] / lp["length"], d["ok"], lp["ok"]))
            print(
                f"skyroute default / larp: cumulative risk x{summary[-1][1]:.3f} (target <= 0.8), "
                f"length x{summary[-1][2]:.3f} (target <= 1.02)"
            )
        print()
    if summary:
        print(f"{'map':<14}{'cum ratio':>10}{'len ratio':>10}{'skyroute ok':>13}{'larp ok':>9}")
        for name, cr, lr, a, b in summary:
            print(f"{name:<14}{cr:>10.3f}{lr:>10.3f}{a:>13}{b:>9}")
    print(f"\npeak RSS (whole process): {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
