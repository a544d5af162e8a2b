"""Cost and accuracy of evaluate_route on ~1 km routes (issue 17: cumulative risk).

Run: python benchmarks/bench_route_metrics.py [--routes 20] [--seed 0]
Setting: the bench_planner field (synthetic_city(size_m=2000, n_buildings=300,
repulsion=100 I, seed=0)); routes planned by the default Planner between free
points (risk <= 0.2) 900-1100 m apart, plus the straight line between them.
Each evaluate_route call is timed (best of 5 after a warm-up); the reference
cumulative risk is a trapezoid rule at 1 mm spacing. Only public API is used,
so the script runs unchanged against an older skyroute to compare.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

import skyroute
from skyroute import Planner, decompose, evaluate_route


def reference_integral(field: skyroute.RiskField, w: np.ndarray, step_m: float = 0.001) -> float:
    total = 0.0
    for p, q in zip(w[:-1], w[1:], strict=True):
        length = float(np.hypot(*(q - p)))
        n = max(1, int(np.ceil(length / step_m)))
        for lo in range(0, n, 200_000):  # in chunks: bounded memory
            hi = min(n, lo + 200_000)
            t = np.arange(lo, hi + 1) / n
            r = np.asarray(field.risk(p + t[:, None] * (q - p)))
            total += float(np.sum(0.5 * (r[:-1] + r[1:]))) * length / n
    return total


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--routes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    field = skyroute.synthetic_city(size_m=2000, n_buildings=300, repulsion=100.0, seed=0)
    planner = Planner(decompose(field, extent=(0.0, 0.0, 2000.0, 2000.0), min_cell_m=3.91))
    rng = np.random.default_rng(args.seed)
    paths: list[tuple[str, np.ndarray]] = []
    while len(paths) < 2 * args.routes:
        a, b = rng.uniform(0.0, 2000.0, (2, 2))
        if not 900.0 <= float(np.hypot(*(a - b))) <= 1100.0 or max(field.risk(np.array([a, b]))) > 0.2:
            continue
        paths.append(("planned", planner.plan(a, b).waypoints))
        paths.append(("straight", np.array([a, b])))
    print(
        f"skyroute {skyroute.__version__}; {platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS', 'default')}"
    )
    print(f"{len(paths)} paths (planned + straight), 900-1100 m; reference: trapezoid at 1 mm\n")
    evaluate_route(paths[0][1], field)  # warm-up (kernels, geometry cache)
    rows = []
    for kind, w in paths:
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            m = evaluate_route(w, field)
            times.append(time.perf_counter() - t0)
        ref = reference_integral(field, w)
        rel = abs(m.cumulative_risk - ref) / ref if ref > 0 else abs(m.cumulative_risk)
        rows.append((kind, m.length_m, min(times) * 1e3, m.cumulative_risk, ref, rel))
    for kind in ("planned", "straight"):
        sel = [r for r in rows if r[0] == kind]
        t = np.array([r[2] for r in sel])
        e = np.array([r[5] for r in sel])
        lengths = np.array([r[1] for r in sel])
        print(
            f"{kind:8s}: n={len(sel)}, length mean {lengths.mean():.0f} m; evaluate_route time "
            f"median {np.median(t):.2f} ms, max {t.max():.2f} ms; cumulative risk relative error "
            f"median {np.median(e):.1e}, max {e.max():.1e}"
        )
    # the case
    point = skyroute.RiskField([skyroute.Unit(__import__("shapely").Point(50.0, 50.0), 1.0)])
    c = evaluate_route([(49.0, 50.0), (51.0, 50.0)], point).cumulative_risk
    exact = float(np.sqrt(np.pi)) * __import__("math").erf(1.0)
    print(
        f"\npoint A = I, (49,50) -> (51,50): {c:.6f} (exact sqrt(pi) erf(1) = {exact:.6f}, rel {abs(c - exact) / exact:.1e})"
    )


if __name__ == "__main__":
    main()
