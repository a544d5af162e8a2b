"""Load, decomposition, graph and query times on every shared city (and the embedded map).

Run: python benchmarks/bench_cities.py [--altitude 50] [--min-cell 2] [--queries 100]
Reads ../shared/data/cities (or $SKYROUTE_SHARED_DATA); cities that are absent are skipped.
The whole file of each city is loaded (no clip), so the Singapore maps are 4 km wide.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np

import skyroute
from skyroute.map import DEFAULT_MAP_ALTITUDE_M, default_map_path, load_city


def cities_dir() -> Path:
    env = os.environ.get("SKYROUTE_SHARED_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[2] / "shared" / "data" / "cities"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--altitude", type=float, default=50.0)
    ap.add_argument("--min-cell", type=float, default=2.0)
    ap.add_argument("--queries", type=int, default=100)
    args = ap.parse_args()
    print(f"skyroute {skyroute.__version__}; {platform.machine()}, {os.cpu_count()} cores")
    maps = [(p, args.altitude) for p in sorted(cities_dir().glob("*.geojson"))]
    maps.append((default_map_path(), DEFAULT_MAP_ALTITUDE_M))
    skyroute.Planner(skyroute.decompose(skyroute.synthetic_city(n_buildings=5, size_m=200), min_cell_m=2.0))
    print(
        f"{'map':<26} {'load s':>7} {'dec s':>6} {'graph s':>7} {'leaves':>8} {'blocking':>8} "
        f"{'q median ms':>11} {'q p95 ms':>8}"
    )
    for path, altitude in maps:
        t0 = time.perf_counter()
        # the README's timings were measured with unknown heights taken as 12 m
        city = load_city(path, altitude_m=altitude, unknown_height="assume:12")
        t1 = time.perf_counter()
        dec = skyroute.decompose(city.field, min_cell_m=args.min_cell)
        t2 = time.perf_counter()
        planner = skyroute.Planner(dec)
        t3 = time.perf_counter()
        rng = np.random.default_rng(0)
        xmin, ymin, xmax, ymax = city.extent
        pts = rng.uniform([xmin, ymin], [xmax, ymax], (20 * args.queries, 2))
        pts = pts[np.asarray(city.field.risk(pts)) <= 0.2]
        times = []
        for a, b in zip(pts[0 : 2 * args.queries : 2], pts[1 : 2 * args.queries : 2], strict=False):
            t = time.perf_counter()
            try:
                planner.plan(a, b)
            except skyroute.NoRouteError:
                continue
            times.append(time.perf_counter() - t)
        ms = np.array(times) * 1e3
        print(
            f"{path.name:<26} {t1 - t0:>7.2f} {t2 - t1:>6.2f} {t3 - t2:>7.2f} {len(dec):>8} "
            f"{city.summary()['blocking']:>8} {np.median(ms):>11.2f} {np.percentile(ms, 95):>8.2f}"
        )


if __name__ == "__main__":
    main()
