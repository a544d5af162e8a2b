"""Decomposition, graph and query times on the synthetic city (issue: planner).

Run: python benchmarks/bench_planner.py [--queries 50] [--seed 0]
Setting: synthetic_city(size_m=2000, n_buildings=300, repulsion=100 I, seed=0),
extent = the city's 2 km square, min_cell_m = 3.91 so the smallest leaf is
2000 / 2^9 = 3.906 m; 50 seeded queries between free points (risk <= 0.2) at
least 500 m apart. Builds are timed after one warm-up build (numba kernels are
compiled and cached on first use). Planners get the field, as the CLI and the benchmark
runner do, so routes are refined against it (the library default; issue 11); query times
include search, smoothing and refinement.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import time

import numpy as np

import skyroute
from skyroute import Planner, decompose, evaluate_route, grid, route_collides


def queries(
    field: skyroute.RiskField, n: int, seed: int, min_sep_m: float
) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out: list[tuple[np.ndarray, np.ndarray]] = []
    while len(out) < n:
        cand = rng.uniform(0.0, 2000.0, (4096, 2))
        cand = cand[np.asarray(field.risk(cand)) <= 0.2]
        for a, b in zip(cand[0::2], cand[1::2], strict=False):
            if np.hypot(*(a - b)) >= min_sep_m and len(out) < n:
                out.append((a, b))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--queries", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    field = skyroute.synthetic_city(size_m=2000, n_buildings=300, repulsion=100.0, seed=0)
    extent = (0.0, 0.0, 2000.0, 2000.0)
    qs = queries(field, args.queries, args.seed, 500.0)
    print(
        f"skyroute {skyroute.__version__}; {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    )
    print(
        f"field: {len(field)} buildings, {len(field.flat.seg)} segments, A = 100 I; {len(qs)} queries >= 500 m apart\n"
    )
    builders = {
        # (decomposition, planner options): the library defaults (split_risk=0.01, the objective
        # with w = 6, refinement against the field), then refinement off, the paper bound, the grid
        "adaptive (exact)": (lambda: decompose(field, extent=extent, min_cell_m=3.91, bound="exact"), {}),
        "adaptive (exact), no refinement": (
            lambda: decompose(field, extent=extent, min_cell_m=3.91, bound="exact"),
            {"refine": False},
        ),
        "adaptive (paper)": (lambda: decompose(field, extent=extent, min_cell_m=3.91, bound="paper"), {}),
        "fixed grid": (lambda: grid(field, extent=extent, cell_m=2000.0 / 512), {}),
    }
    for name, (build, options) in builders.items():
        Planner(build())  # warm-up: compiles or loads cached kernels
        t0 = time.perf_counter()
        dec = build()
        t1 = time.perf_counter()
        planner = Planner(dec, field=field, **options)
        t2 = time.perf_counter()
        planner.plan(*qs[0])  # warm-up of the search kernels
        times, lengths, peaks, cums, collisions = [], [], [], [], 0
        for a, b in qs:
            t = time.perf_counter()
            route = planner.plan(a, b)
            times.append(time.perf_counter() - t)
            m = evaluate_route(route.waypoints, field)
            lengths.append(m.length_m)
            peaks.append(m.peak_risk)
            cums.append(m.cumulative_risk)
            collisions += route_collides(route.waypoints, field)
        st = dec.stats()
        ms = np.array(times) * 1e3
        print(
            f"== {name}: {st['leaves']} leaves (smallest {st['min_leaf_m']:.3f} m, largest {st['max_leaf_m']:.1f} m)"
        )
        print("   leaves per zone: " + ", ".join(f"z{z}={c}" for z, c in st["leaves_per_zone"].items()))
        print(
            f"   decomposition {t1 - t0:.3f} s, graph {t2 - t1:.3f} s, total {t2 - t0:.3f} s, {planner.adjacency.n_edges} directed edges"
        )
        print(
            f"   query ms: median {np.median(ms):.2f}, p95 {np.percentile(ms, 95):.2f}, "
            f"p99 {np.percentile(ms, 99):.2f}, max {ms.max():.2f}"
        )
        print(
            f"   length {np.mean(lengths):.1f} m, peak risk {np.mean(peaks):.3f}, "
            f"cumulative risk {np.mean(cums):.2f}, collisions {collisions}/{len(qs)}"
        )
        print(f"   peak RSS so far: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB\n")
    print(f"peak RSS: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


if __name__ == "__main__":
    main()
