"""CPU cost of one service route request, in process (no HTTP): what each planning worker pays.

Run: python benchmarks/bench_service_route.py [--requests 300] [--seed 1] [--profile]
Setting: the map `skyroute serve` loads by default (the embedded Helsinki extract, its default
altitude and radius, min cell 3 m), served as the service serves it
(:class:`skyroute.serve.ServedMap`); random pairs of free leaf centres, converted to (lon, lat)
and planned with :meth:`ServedMap.plan`: search, smoothing, refinement, the CLI's metrics and
the exact verification, as a ``POST /v1/maps/{id}/routes`` does. One numba thread (as service
and batch workers run). Pairs without a route (a point in a closed courtyard) are timed too, as
the service answers them (409). ``--profile`` prints the functions that take the time.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import platform
import pstats
import time

import numba
import numpy as np

from skyroute import SkyrouteError
from skyroute.cli import _build_parser
from skyroute.cli.serve import served_maps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--requests", type=int, default=300)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--profile", action="store_true", help="print the 25 largest cumulative times")
    args = ap.parse_args()
    numba.set_num_threads(1)
    served = served_maps(_build_parser().parse_args(["serve", "-q"]), None)[0]
    served.warm()
    dec = served.decomposition
    free = np.flatnonzero(np.asarray(dec.zones) != 0)
    centres = np.asarray(dec.centers)
    rng = np.random.default_rng(args.seed)
    pairs = []
    for _ in range(args.requests + 20):
        a, b = rng.choice(free, 2, replace=False)
        ll = served.geo.to_lonlat(centres[[a, b]])
        pairs.append([(float(ll[0, 0]), float(ll[0, 1])), (float(ll[1, 0]), float(ll[1, 1]))])

    def run(batch: list) -> tuple[int, list[float]]:  # type: ignore[type-arg]
        ok, times = 0, []
        for pts in batch:
            t0 = time.perf_counter()
            try:
                served.plan(pts)
                ok += 1
            except SkyrouteError:
                pass
            times.append(time.perf_counter() - t0)
        return ok, times

    run(pairs[:20])  # warm-up: compiled kernels, the field's candidate grid
    todo = pairs[20:]
    t0 = time.perf_counter()
    ok, times = run(todo)
    wall = time.perf_counter() - t0
    ms = np.array(times) * 1e3
    print(
        f"skyroute service route cost: {platform.machine()}, {os.cpu_count()} cores, "
        f"load {os.getloadavg()[0]:.2f}; map {served.map_id!r}, {len(dec)} leaves"
    )
    print(
        f"  {len(todo)} requests ({ok} routes, {len(todo) - ok} without a route): "
        f"{wall / len(todo) * 1e3:.2f} ms per request, median {np.median(ms):.2f} ms, "
        f"p99 {np.percentile(ms, 99):.2f} ms (one thread)"
    )
    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        run(todo)
        prof.disable()
        pstats.Stats(prof).sort_stats("cumulative").print_stats(25)


if __name__ == "__main__":
    main()
