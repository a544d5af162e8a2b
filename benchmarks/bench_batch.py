"""Batch planning throughput and memory (issue 15).

Part 1 (default): N requests (default 10,000) on the embedded demo map
(skyroute.default_map_path(), DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M,
min cell 3 m): single process, the local engine with W workers (default 2)
and the Ray engine with W actors; throughput, speed-up, and each worker's
resident / unique (USS) / proportional (PSS) memory from /proc/PID/smaps_rollup.

Part 2 (``--big``): M requests (default 100,000) on the largest shared city
(/work/shared/data/cities, by file size) with the local engine, written
through the batch writer like ``skyroute batch``; the resident memory of the
driver and of every worker is sampled over the run, to show it does not grow.

Requests are random (seeded) start/goal pairs drawn uniformly over the map, so
some fall in buildings or enclosed yards: they count in the throughput as the
requests they are (status rows), and the status counts are printed.

    PYTHONPATH=src python benchmarks/bench_batch.py                 # part 1
    PYTHONPATH=src python benchmarks/bench_batch.py --big --no-demo # part 2
"""

from __future__ import annotations

import argparse
import collections
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

import skyroute
from skyroute.batch import BatchRequest, BatchWriter, iter_batch, memory_usage
from skyroute.build import load_build, save_build

ROOT = Path(__file__).resolve().parents[1]
MB = 1024 * 1024


def shared_cities() -> Path:
    env = os.environ.get("SKYROUTE_SHARED_DATA")
    if env:
        return Path(env)
    for cand in (ROOT.parent / "shared" / "data" / "cities", Path("/work/shared/data/cities")):
        if cand.is_dir():
            return cand
    return ROOT.parent / "shared" / "data" / "cities"


def load_avg() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "?"


def make_requests(bundle, n: int, seed: int) -> list[BatchRequest]:  # type: ignore[no-untyped-def]
    """n random (start, goal) pairs over the map: uniform in the clip disk, else in the extent."""
    rng = np.random.default_rng(seed)
    xmin, ymin, xmax, ymax = bundle.extent
    if bundle.radius_m:
        r = bundle.radius_m * np.sqrt(rng.uniform(0, 1, (n, 2)))
        th = rng.uniform(0, 2 * np.pi, (n, 2))
        xy = np.stack([r * np.cos(th), r * np.sin(th)], axis=-1)
    else:
        xy = rng.uniform([xmin, ymin], [xmax, ymax], (n, 2, 2))
    ll = np.asarray(bundle.to_lonlat(xy.reshape(-1, 2))).reshape(n, 2, 2)
    return [BatchRequest(f"r{i}", ((ll[i, 0, 0], ll[i, 0, 1]), (ll[i, 1, 0], ll[i, 1, 1]))) for i in range(n)]


def run(requests, build: Path, *, engine: str, workers: int, chunk: int, sink=None):  # type: ignore[no-untyped-def]
    engines: list[object] = []
    counts: collections.Counter[str] = collections.Counter()
    t0 = time.perf_counter()
    for res in iter_batch(
        requests, build, engine=engine, workers=workers, chunk_size=chunk, on_engine=engines.append
    ):  # type: ignore[arg-type]
        counts[res.status] += 1
        if sink is not None:
            sink(requests[res.index], res)
    took = time.perf_counter() - t0
    return took, counts, engines[0].worker_memory  # type: ignore[attr-defined]


def fmt_mem(mem: dict[int, dict[str, int]]) -> str:
    rows = []
    for pid, m in sorted(mem.items()):
        if m:
            rows.append(
                f"    pid {pid}: rss {m['rss'] / MB:7.1f} MB  uss {m['uss'] / MB:7.1f} MB  pss {m['pss'] / MB:7.1f} MB"
            )
    return "\n".join(rows) or "    (not available)"


def build_demo(tmp: Path) -> Path:
    """The demo map as ``skyroute build`` makes it (clip circle fenced, so routes stay on the map)."""
    from skyroute.cli.common import fence_clip_circle

    city = fence_clip_circle(
        skyroute.load_city(
            skyroute.default_map_path(),
            altitude_m=skyroute.DEFAULT_MAP_ALTITUDE_M,
            radius_m=skyroute.DEFAULT_MAP_RADIUS_M,
        )
    )
    dec = skyroute.decompose(city.field, min_cell_m=3.0)
    path = tmp / "demo.skyroute"
    save_build(path, city, dec)
    return path


def sizes(build: Path) -> str:
    b = load_build(build)
    dec = b.decomposition
    planner = skyroute.Planner(dec)
    dec_bytes = sum(
        np.asarray(getattr(dec, k)).nbytes
        for k in (
            "ix",
            "iy",
            "level",
            "zones",
            "risk_m",
            "centers",
            "sizes",
            "upper_risk",
            "max_risk",
            "span",
        )
    )
    adj = planner.adjacency
    g_bytes = (
        adj.indptr.nbytes + adj.indices.nbytes + planner.graph.data.nbytes * 2 + planner.graph.indices.nbytes
    )
    return (
        f"build file {build.stat().st_size / MB:.1f} MB; {len(dec)} leaves, {adj.n_edges} edges; "
        f"decomposition arrays {dec_bytes / MB:.1f} MB, graph arrays ~{g_bytes / MB:.1f} MB; {len(b.field)} field units"
    )


def part1(args: argparse.Namespace, tmp: Path) -> None:
    build = build_demo(tmp)
    bundle = load_build(build)
    reqs = make_requests(bundle, args.requests, seed=1)
    print(f"demo map: {sizes(build)}")
    print(f"{len(reqs)} requests, chunks of {args.chunk}; machine: {os.cpu_count()} CPUs, load {load_avg()}")
    # warm the numba cache so no engine pays for compilation
    list(iter_batch(reqs[:20], build, workers=1))
    results = {}
    t, counts, mem = run(reqs, build, engine="local", workers=1, chunk=args.chunk)
    results["single"] = t
    print(
        f"\nsingle process : {t:7.1f} s  {len(reqs) / t:7.1f} req/s   statuses {dict(counts)}   load {load_avg()}"
    )
    print(fmt_mem(mem))
    t, counts2, mem = run(reqs, build, engine="local", workers=args.workers, chunk=args.chunk)
    results["local"] = t
    assert counts2 == counts, (counts, counts2)
    print(
        f"local x{args.workers}       : {t:7.1f} s  {len(reqs) / t:7.1f} req/s   "
        f"speed-up {results['single'] / t:.2f}x (target >= 1.7x)   load {load_avg()}"
    )
    print("  workers (after their last chunk):")
    print(fmt_mem(mem))
    if not args.skip_ray:
        import ray

        t0 = time.perf_counter()
        ray.init(num_cpus=args.workers, include_dashboard=False, log_to_driver=False)
        print(f"ray.init: {time.perf_counter() - t0:.1f} s (not counted)")
        try:
            t, counts3, mem = run(reqs, build, engine="ray", workers=args.workers, chunk=args.chunk)
        finally:
            ray.shutdown()
        assert counts3 == counts, (counts, counts3)
        print(
            f"ray x{args.workers}         : {t:7.1f} s  {len(reqs) / t:7.1f} req/s   "
            f"{(len(reqs) / t) / (len(reqs) / results['local']) * 100:.0f} % of local (target >= 80 %)   load {load_avg()}"
        )
        print("  actors (after their last chunk):")
        print(fmt_mem(mem))
    print(baseline())
    print(f"driver: {fmt_mem({os.getpid(): memory_usage()}).strip()}")


def _baseline_worker() -> dict[str, int]:
    """Memory of a process that imported skyroute and ran its kernels, but opened no build."""
    field = skyroute.synthetic_city(n_buildings=5, size_m=100, seed=0)
    skyroute.Planner(skyroute.decompose(field, min_cell_m=4.0)).plan((2.0, 2.0), (95.0, 95.0))
    skyroute.evaluate_route(np.array([[2.0, 2.0], [95.0, 95.0]]), field)
    return memory_usage()


def baseline() -> str:
    """One line: a bare worker's memory, to subtract from the workers' figures."""
    import concurrent.futures
    import multiprocessing

    with concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        m = pool.submit(_baseline_worker).result()
    return f"bare worker (skyroute imported, kernels run, no build): rss {m['rss'] / MB:.1f} MB, uss {m['uss'] / MB:.1f} MB"


def _children(pid: int) -> list[int]:
    out = []
    try:
        for task in Path(f"/proc/{pid}/task").iterdir():
            out += [int(c) for c in (task / "children").read_text().split()]
    except OSError:
        pass
    return out


def part2(args: argparse.Namespace, tmp: Path) -> None:
    cities = sorted(shared_cities().glob("*.geojson"), key=lambda p: p.stat().st_size, reverse=True)
    cities = [c for c in cities if not c.name.startswith("sf_")]  # the simulator map is for tests only
    if not cities:
        print(f"part 2 skipped: no shared cities in {shared_cities()}")
        return
    src = cities[0]
    t0 = time.perf_counter()
    from skyroute.cli.common import fence_clip_circle

    city = fence_clip_circle(skyroute.load_city(src, altitude_m=args.big_altitude, radius_m=args.big_radius))
    dec = skyroute.decompose(city.field, min_cell_m=3.0)
    build = tmp / "big.skyroute"
    save_build(build, city, dec)
    print(
        f"\n{src.name} at {args.big_altitude} m, radius {args.big_radius} m: {sizes(build)} (built in {time.perf_counter() - t0:.1f} s)"
    )
    bundle = load_build(build)
    reqs = make_requests(bundle, args.big_requests, seed=2)
    del bundle
    print(f"{len(reqs)} requests, local engine x{args.workers}, chunks of {args.chunk}, load {load_avg()}")
    me = os.getpid()
    samples: list[tuple[float, int, int, int]] = []
    done = [0]
    stop = threading.Event()
    t_start = time.perf_counter()

    print("  time [s]    done   driver RSS [MB]   worker RSS [MB] (each)   load", flush=True)

    def sample() -> None:
        while not stop.wait(args.sample_s):
            kids = [
                k for k in _children(me) if memory_usage(k).get("uss", 0) > 20 * MB
            ]  # the planning workers
            worker = [memory_usage(k)["rss"] for k in kids]
            s = (time.perf_counter() - t_start, done[0], memory_usage(me)["rss"], max(worker, default=0))
            samples.append(s)
            each = " ".join(f"{w / MB:6.1f}" for w in worker)
            print(f"  {s[0]:8.0f} {s[1]:7d}   {s[2] / MB:15.1f}   {each:>24}   {load_avg()}", flush=True)

    thread = threading.Thread(target=sample, daemon=True)
    thread.start()
    out = tmp / "big-routes.geojson"
    writer = BatchWriter(out, fingerprint={"bench": "big"}, altitude_m=args.big_altitude, resume=False)

    def sink(req: BatchRequest, res) -> None:  # type: ignore[no-untyped-def]
        writer.write(req, res)
        done[0] += 1

    try:
        t, counts, mem = run(reqs, build, engine="local", workers=args.workers, chunk=args.chunk, sink=sink)
    finally:
        stop.set()
        thread.join()
    writer.close()
    print(
        f"done: {t:.1f} s, {len(reqs) / t:.1f} req/s, statuses {dict(counts)}, output {out.stat().st_size / MB:.0f} MB, load {load_avg()}"
    )
    if samples:
        tail = [s for s in samples if 0.1 * len(reqs) <= s[1] < len(reqs) and s[3] > 0]
        if tail:
            w = [s[3] for s in tail]
            d = [s[2] for s in tail]
            print(
                f"  after 10 % done: worker RSS {min(w) / MB:.1f} .. {max(w) / MB:.1f} MB, "
                f"driver RSS {min(d) / MB:.1f} .. {max(d) / MB:.1f} MB (peak over the whole run: "
                f"worker {max(s[3] for s in samples) / MB:.1f} MB, driver {max(s[2] for s in samples) / MB:.1f} MB)"
            )
    print("  " + baseline())
    print("  workers at the end:")
    print(fmt_mem(mem))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--requests", type=int, default=10_000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--chunk", type=int, default=32)
    ap.add_argument("--skip-ray", action="store_true")
    ap.add_argument("--no-demo", action="store_true", help="skip part 1")
    ap.add_argument("--big", action="store_true", help="run part 2")
    ap.add_argument("--big-requests", type=int, default=100_000)
    ap.add_argument(
        "--big-altitude", type=float, default=50.0, help="SOURCES.md's flight altitude for the city"
    )
    ap.add_argument("--big-radius", type=float, default=1000.0)
    ap.add_argument("--sample-s", type=float, default=5.0)
    args = ap.parse_args()
    print(f"skyroute {skyroute.__version__}, python {sys.version.split()[0]}, {os.cpu_count()} CPUs")
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
        if not args.no_demo:
            part1(args, Path(tmp))
        if args.big:
            part2(args, Path(tmp))
    return 0


if __name__ == "__main__":
    sys.exit(main())
