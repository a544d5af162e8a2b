"""Search time on the demo map with and without ALT landmarks (plain A*, one-way and bidirectional ALT).

Run: python benchmarks/bench_demo_search.py [--pairs 150] [--landmarks 16] [--seed 1]
Setting: the map ``skyroute serve`` loads by default (embedded Helsinki, default altitude and
radius, min cell 3 m), the default objective; random pairs of free leaf centres; each query is
``Planner.plan(a, b, refine=False)`` (search and smoothing), one numba thread. Pairs without a
route are skipped. Prints the landmark preprocessing time, expanded leaves and query times.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import time

import numba
import numpy as np

import skyroute
from skyroute.cli import _build_parser
from skyroute.cli.serve import served_maps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=150)
    ap.add_argument("--landmarks", type=int, default=16)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    numba.set_num_threads(1)
    served = served_maps(_build_parser().parse_args(["serve", "-q"]), None)[0]
    dec = served.decomposition
    plain = skyroute.Planner(dec)
    skyroute.Planner(dec, landmarks=2)  # compile the landmark kernels outside the timing
    t0 = time.perf_counter()
    alt = skyroute.Planner(dec, landmarks=args.landmarks)  # bidirectional: the default with landmarks
    lm_s = time.perf_counter() - t0
    one_way = skyroute.Planner(dec, landmarks=alt.landmarks, bidirectional=False)
    free = np.flatnonzero(np.asarray(dec.zones) != 0)
    centres = np.asarray(dec.centers)
    rng = np.random.default_rng(args.seed)
    pairs = [centres[rng.choice(free, 2, replace=False)] for _ in range(args.pairs)]
    print(
        f"demo map search: {platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}; "
        f"{len(dec)} leaves; {args.landmarks} landmarks in {lm_s:.2f} s"
    )
    k = args.landmarks
    for name, planner in (("plain A*", plain), (f"ALT {k} one-way", one_way), (f"ALT {k} both ways", alt)):
        for a, b in pairs[:5]:  # warm-up
            with contextlib.suppress(skyroute.SkyrouteError):
                planner.plan(a, b, refine=False)
        times, expanded = [], []
        for a, b in pairs:
            t = time.perf_counter()
            try:
                r = planner.plan(a, b, refine=False)
            except skyroute.SkyrouteError:
                continue
            times.append(time.perf_counter() - t)
            expanded.append(r.expanded)
        ms = np.array(times) * 1e3
        print(
            f"  {name:17s}: {len(ms)} routes, median {np.median(ms):.2f} ms, mean {ms.mean():.2f} ms, "
            f"expanded median {np.median(expanded):.0f}"
        )


if __name__ == "__main__":
    main()
