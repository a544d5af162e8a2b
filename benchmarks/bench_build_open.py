"""Opening a saved build with and without stored landmarks: what the landmark member adds.

Run: python benchmarks/bench_build_open.py [--size-km 4] [--min-cell 4] [--landmarks 32] [--repeat 5]
Setting: synthetic_city(size_m=S, n_buildings=200 * (S / 1 km)^2, seed=1, repulsion=100 I),
decomposed at min cell M, saved twice with ``save_build``: without landmarks, and with K
landmarks. Each file is opened ``--repeat`` times with ``load_build(mmap=True)`` (the page cache
warm after the first open: the time is the checks and the SHA-256 digest, no copy), median
printed; then with ``verify=False`` (the checks without the digest), and the time a planner
takes the mapped landmarks (its fingerprint check). With ``--real`` the landmarks are computed
(``Planner(dec, landmarks=K)``, minutes at metro scale); by default their levels are
pseudo-random uint16 (seeded) with the planner's fingerprint, which opens exactly like real ones
(opening cost depends on the member's size, not its values) but is never planned on here.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

import skyroute
from skyroute.build import load_build, save_build
from skyroute.graph.cost import DEFAULT_RISK_WEIGHT, objective_scale
from skyroute.graph.landmarks import Landmarks, cost_fingerprint


def _median_open(path: Path, repeat: int, *, verify: bool) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        load_build(path, verify=verify)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size-km", type=float, default=4.0)
    ap.add_argument("--min-cell", type=float, default=4.0)
    ap.add_argument("--landmarks", type=int, default=32)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument(
        "--real", action="store_true", help="compute the landmarks (slow) instead of random levels"
    )
    args = ap.parse_args()
    size_m = 1000.0 * args.size_km
    n_b = int(round(200 * args.size_km**2))
    t0 = time.perf_counter()
    field = skyroute.synthetic_city(size_m=size_m, n_buildings=n_b, seed=1, repulsion=100.0)
    dec = skyroute.decompose(field, min_cell_m=args.min_cell)
    n = len(dec)
    print(
        f"synthetic city {args.size_km:g} km, {n_b} buildings, min cell {args.min_cell:g} m: "
        f"{n} leaves ({time.perf_counter() - t0:.1f} s)"
    )
    k = args.landmarks
    t0 = time.perf_counter()
    if args.real:
        lm = skyroute.Planner(dec, landmarks=k).landmarks
        assert lm is not None
        what = "computed"
    else:
        rng = np.random.default_rng(1)
        free = np.flatnonzero(np.asarray(dec.zones) > 0)
        lm = Landmarks(
            leaves=np.sort(rng.choice(free, k, replace=False)).astype(np.int64),
            levels=rng.integers(0, 65535, size=(n, k), dtype=np.uint16),
            step_m=np.ones(k),
            fingerprint=cost_fingerprint(dec, objective_scale(dec, risk_weight=DEFAULT_RISK_WEIGHT)),
        )
        what = "random levels"
    print(f"{k} landmarks ({what}): {lm.levels.nbytes / 2**20:.0f} MiB, {time.perf_counter() - t0:.1f} s")
    city = SimpleNamespace(field=field, extent=dec.extent, summary={})
    with tempfile.TemporaryDirectory(dir=os.environ.get("TMPDIR")) as tmp:
        plain, with_lm = Path(tmp) / "plain.skyroute", Path(tmp) / "lm.skyroute"
        t0 = time.perf_counter()
        save_build(plain, city, dec)
        t1 = time.perf_counter()
        save_build(with_lm, city, dec, landmarks=lm, landmarks_risk_weight=DEFAULT_RISK_WEIGHT)
        t2 = time.perf_counter()
        print(
            f"save: {t1 - t0:.2f} s without, {t2 - t1:.2f} s with landmarks; files "
            f"{plain.stat().st_size / 2**20:.0f} MiB and {with_lm.stat().st_size / 2**20:.0f} MiB"
        )
        del lm
        rows = []
        for name, path in (("without landmarks", plain), (f"with {k} landmarks", with_lm)):
            rows.append(
                (
                    name,
                    _median_open(path, args.repeat, verify=True),
                    _median_open(path, args.repeat, verify=False),
                )
            )
        print(f"open (load_build, mmap=True, median of {args.repeat}, warm page cache):")
        for name, full, quick in rows:
            print(f"  {name:22s} {full:6.3f} s   (verify=False: {quick:.3f} s)")
        print(f"  the landmark member adds {rows[1][1] - rows[0][1]:.3f} s to the digest check")
        b = load_build(with_lm)
        skyroute.Planner(b.decomposition)  # warm: derived arrays, compiled kernels from the cache
        t0 = time.perf_counter()
        skyroute.Planner(b.decomposition)
        t1 = time.perf_counter()
        skyroute.Planner(b.decomposition, landmarks=b.landmarks_for(DEFAULT_RISK_WEIGHT))
        t2 = time.perf_counter()
        print(
            f"Planner on the opened build: {t1 - t0:.2f} s without landmarks, {t2 - t1:.2f} s with its "
            "landmarks (the fingerprint check)"
        )
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs; load {os.getloadavg()}"
    )


if __name__ == "__main__":
    main()
