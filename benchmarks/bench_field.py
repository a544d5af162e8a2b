"""Throughput of RiskField.risk on the synthetic city (issue: risk field).

Run: python benchmarks/bench_field.py
Prints points/s at 10^4, 10^5 and 10^6 points (best of 3, after a warm-up that
compiles the kernels).
"""

from __future__ import annotations

import os
import platform
import resource
import time

import numpy as np

import skyroute


def main() -> None:
    field = skyroute.synthetic_city()
    n_seg = len(field.flat.seg)
    print(
        f"skyroute {skyroute.__version__}; {platform.processor() or platform.machine()}, {os.cpu_count()} cores"
    )
    print(f"field: {len(field)} units, {n_seg} segments, tolerance {field.tolerance:g}")
    rng = np.random.default_rng(0)
    pts = rng.uniform(0.0, 2000.0, (1_000_000, 2))
    field.risk(pts[:100])  # compile / load the cached kernels
    print(f"{'points':>10} {'best [s]':>10} {'points/s':>14}")
    for n in (10**4, 10**5, 10**6):
        best = min(_timed(field, pts[:n]) for _ in range(3))
        print(f"{n:>10} {best:>10.4f} {n / best:>14,.0f}")
    print(f"peak RSS: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


def _timed(field: skyroute.RiskField, pts: np.ndarray) -> float:
    t = time.perf_counter()
    field.risk(pts)
    return time.perf_counter() - t


if __name__ == "__main__":
    main()
