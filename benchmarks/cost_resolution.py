"""Cost resolution of the low-risk band: what `split_risk` costs and what it buys (issue 11).

Run: python benchmarks/cost_resolution.py [--splits 0.2,0.1,0.05,0.02,0.01,0.005] [--weights 2,6,10]
Setting: that of benchmarks/bench_planner.py (synthetic_city(size_m=2000, n_buildings=300,
repulsion=100 I, seed=0), extent (0, 0)-(2000, 2000), min_cell_m=3.91, the same 50 queries),
plus, when the shared city files are present, Boston Seaport at 40 m, clip radius 500 m,
min_cell_m=2 (30 free queries >= 200 m apart, as in benchmarks/peer_larp.py).
For each split threshold: leaves, decomposition and graph time (median of 3 builds after a
warm-up), then for each risk weight the mean cumulative risk, peak risk and length of the
smoothed routes (refinement off, so the figures isolate the decomposition and the cost;
add --refine to see them with refinement on). split 0.2 = the zone boundary: no extra splitting.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import time
from pathlib import Path

import numpy as np

import skyroute
from skyroute import Planner, decompose, evaluate_route, route_collides


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _settings():
    field = skyroute.synthetic_city(size_m=2000, n_buildings=300, repulsion=100.0, seed=0)
    qs = _load("bench_planner").queries(field, 50, 0, 500.0)
    yield "synthetic", field, qs, (0.0, 0.0, 2000.0, 2000.0), 3.91
    real = _load("peer_larp")._setting("boston", 30, 0)
    if real is not None:
        field, qs, ext, min_cell, _, _ = real
        yield "boston", field, qs, ext, min_cell


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--splits", default="0.2,0.1,0.05,0.02,0.01,0.005")
    ap.add_argument("--weights", default="2,6,10")
    ap.add_argument("--refine", action="store_true", help="refine the routes against the field")
    args = ap.parse_args()
    splits = [float(v) for v in args.splits.split(",")]
    weights = [float(v) for v in args.weights.split(",")]
    print(
        f"skyroute {skyroute.__version__}; {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    )
    print(f"refinement {'on' if args.refine else 'off'}\n")
    print(
        f"{'map':<10}{'split':>7}{'leaves':>9}{'dec s':>8}{'graph s':>8}{'w':>5}{'cum':>8}{'peak':>7}{'length':>9}{'q med ms':>9}{'coll':>5}"
    )
    for name, field, qs, ext, min_cell in _settings():
        decompose(field, extent=ext, min_cell_m=min_cell)  # warm-up (kernels)
        for split in splits:
            builds, graphs = [], []
            for _ in range(3):
                t0 = time.perf_counter()
                dec = decompose(field, extent=ext, min_cell_m=min_cell, split_risk=split)
                t1 = time.perf_counter()
                Planner(dec)
                graphs.append(time.perf_counter() - t1)
                builds.append(t1 - t0)
            for w in weights:
                planner = Planner(dec, risk_weight=w, field=field, refine=args.refine)
                planner.plan(*qs[0])
                ms, m, coll = [], [], 0
                for a, b in qs:
                    t = time.perf_counter()
                    route = planner.plan(a, b)
                    ms.append((time.perf_counter() - t) * 1e3)
                    m.append(evaluate_route(route.waypoints, field))
                    coll += route_collides(route.waypoints, field)
                print(
                    f"{name:<10}{split:>7g}{len(dec):>9}{np.median(builds):>8.3f}{np.median(graphs):>8.3f}{w:>5g}"
                    f"{np.mean([x.cumulative_risk for x in m]):>8.3f}{np.mean([x.peak_risk for x in m]):>7.3f}"
                    f"{np.mean([x.length_m for x in m]):>9.1f}{np.median(ms):>9.2f}{coll:>5}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
