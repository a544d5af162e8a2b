"""Metro scale (issue 12): decomposition, graph, memory and long queries from 1 km to 10 km.

Run: python benchmarks/bench_scale.py [--sizes 1,2,5,10] [--min-cells 2,4] [--queries 50]
     [--exact-queries 50] [--suboptimality 0.2,0.5] [--landmarks K] [--one-way]
     [--out docs/bench-results] [--no-save]

Setting: synthetic_city(size_m=S, n_buildings=200 * (S / 1 km)^2, seed=1, repulsion=100 I),
so 20,000 buildings at 10 km; decompose(field, min_cell_m=M) with the default extent
(the city plus the largest influence radius), exact bound. Each (S, M) runs in a fresh
child process, one after the other, so "peak RSS" is that configuration's own peak
(ru_maxrss: map, decomposition, graph, queries). After one warm-up of the compiled
kernels on a small map, it times the decomposition, the graph (Planner: adjacency,
costs), saving the build and opening it memory-mapped, and --queries seeded queries
between free points (risk <= 0.2) at least half the city width apart: plain A*
(optimal; the first --exact-queries of them) and weighted A* at each --suboptimality
(``Planner.plan(..., suboptimality=e)``: leaf-path cost at most (1 + e) x the optimum;
the measured excess over the optimum is printed). With --landmarks K the planner also
computes ALT landmark distances from K boundary leaves (``Planner(dec, landmarks=K)``;
their time and memory are printed, not counted in "graph") and the optimal queries use
them (same costs, fewer expansions), searching from both ends (the planner's default with
landmarks; --one-way: the one-way search, for comparison). Prints one table row per
configuration, writes scale.json and scale.png (time and memory against leaves)
to --out.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _rss_gib() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20  # Linux: KiB


def _queries(field, size_m: float, n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out: list[tuple[np.ndarray, np.ndarray]] = []
    while len(out) < n:
        cand = rng.uniform(0.0, size_m, (4096, 2))
        cand = cand[np.asarray(field.risk(cand)) <= 0.2]
        for a, b in zip(cand[0::2], cand[1::2], strict=False):
            if np.hypot(*(a - b)) >= size_m / 2 and len(out) < n:
                out.append((a, b))
    return out


def run_one(
    size_km: float,
    min_cell_m: float,
    n_queries: int,
    save: bool,
    n_exact: int,
    subs: list[float],
    n_landmarks: int = 0,
    one_way: bool = False,
) -> dict:
    """One configuration, in this (fresh) process."""
    import skyroute
    from skyroute import Planner, decompose, synthetic_city
    from skyroute.decomposition.decomposition_file import load_decomposition, save_decomposition
    from skyroute.route.refine import route_objective

    warm = synthetic_city(size_m=300.0, n_buildings=10, seed=1, repulsion=100.0)
    wp = Planner(decompose(warm, min_cell_m=min_cell_m))
    wp.plan((5.0, 5.0), (290.0, 290.0))
    wp.plan((5.0, 5.0), (290.0, 290.0), suboptimality=0.2)
    if n_landmarks:
        Planner(wp.decomposition, landmarks=2).plan((5.0, 5.0), (290.0, 290.0))
        Planner(wp.decomposition, landmarks=2, graph="implicit").plan((5.0, 5.0), (290.0, 290.0))
    size_m = size_km * 1000.0
    n_b = round(200 * size_km**2)
    field = synthetic_city(size_m=size_m, n_buildings=n_b, seed=1, repulsion=100.0)
    field.flat  # noqa: B018 - flatten outside the timed build
    c0, t0 = time.process_time(), time.perf_counter()
    dec = decompose(field, min_cell_m=min_cell_m)
    c1, t1 = time.process_time(), time.perf_counter()
    planner = Planner(dec, landmarks=n_landmarks or None, bidirectional=False if one_way else None)
    c2, t2 = time.process_time(), time.perf_counter()
    zones = np.bincount(dec.zones, minlength=dec.n_zones)
    row = {
        "size_km": size_km,
        "buildings": n_b,
        "min_cell_m": min_cell_m,
        "smallest_leaf_m": float(dec.unit_m),
        "leaves": len(dec),
        "free_leaves": int(len(dec) - zones[0]),
        "zone0_leaves": int(zones[0]),
        "graph": planner.graph_kind,  # "implicit" from IMPLICIT_GRAPH_MIN_LEAVES leaves: no edges stored
        # (reading planner.adjacency would build the CSR arrays of an implicit-graph planner)
        "edges": planner.adjacency.n_edges if planner.graph_kind == "csr" else None,
        "decompose_s": t1 - t0,
        "graph_s": t2 - t1 - planner.landmarks_s,
        "landmarks": n_landmarks,
        "bidirectional": planner.bidirectional,
        "landmarks_s": planner.landmarks_s,
        "landmarks_bytes": planner.landmarks.nbytes if planner.landmarks is not None else 0,
        "decompose_cpu_s": c1 - c0,  # CPU time of all threads: a load-independent measure
        "graph_cpu_s": c2 - c1,  # includes the landmarks when --landmarks
        "graph_bytes": planner.adjacency.nbytes if planner.graph_kind == "csr" else 0,
        "rss_after_graph_gib": _rss_gib(),
        "skyroute": skyroute.__version__,
    }
    if save:
        with tempfile.TemporaryDirectory(dir=os.environ.get("TMPDIR")) as tmp:
            path = Path(tmp) / "build.skyroute"
            t = time.perf_counter()
            save_decomposition(path, dec)
            row["save_s"] = time.perf_counter() - t
            row["file_bytes"] = path.stat().st_size
            c, t = time.process_time(), time.perf_counter()
            opened, _ = load_decomposition(path, mmap=True)
            row["open_s"] = time.perf_counter() - t
            row["open_cpu_s"] = time.process_time() - c
            assert len(opened) == len(dec)
            del opened
    qs = _queries(field, size_m, n_queries, seed=0)
    costs: dict[str, list[float]] = {}
    row["modes"] = []
    for key, sub in (("exact", 0.0), *((f"w{e:g}", e) for e in subs)):
        times, cpus, cost, expanded, route_j = [], [], [], [], []
        if qs:  # warm-up, untimed: a fresh kernel cache compiles on the first search
            planner.plan(*qs[0], suboptimality=sub)
        for a, b in qs[:n_exact] if key == "exact" else qs:
            c, t = time.process_time(), time.perf_counter()
            r = planner.plan(a, b, suboptimality=sub)
            times.append(time.perf_counter() - t)
            cpus.append(time.process_time() - c)
            cost.append(r.cost)
            expanded.append(r.expanded)
            # the smoothed route's objective against the true field (what a user flies), untimed
            route_j.append(route_objective(r.waypoints, field, risk_weight=planner.risk_weight))
        if not times:
            continue
        ms = np.array(times) * 1e3
        row["modes"].append(key)
        row[f"query_{key}_n"] = len(times)
        row[f"query_{key}_median_ms"] = float(np.median(ms))
        row[f"query_{key}_p99_ms"] = float(np.percentile(ms, 99))
        row[f"query_{key}_cpu_median_ms"] = float(np.median(cpus) * 1e3)
        row[f"query_{key}_cpu_p99_ms"] = float(np.percentile(cpus, 99) * 1e3)
        row[f"query_{key}_expanded_median"] = float(np.median(expanded))
        costs[key] = cost
        costs[key + ":J"] = route_j
    for key in row["modes"]:
        if key != "exact" and "exact" in costs:
            ex = np.array(costs[key][: len(costs["exact"])]) / np.array(costs["exact"]) - 1.0
            row[f"query_{key}_cost_excess_max"] = float(ex.max())
            row[f"query_{key}_cost_excess_mean"] = float(ex.mean())
            jx = np.array(costs[key + ":J"][: len(costs["exact:J"])]) / np.array(costs["exact:J"]) - 1.0
            row[f"query_{key}_route_j_excess_max"] = float(jx.max())
            row[f"query_{key}_route_j_excess_mean"] = float(jx.mean())
    row["query_min_dist_m"] = float(min(np.hypot(*(a - b)) for a, b in qs))
    row["queries"] = len(qs)
    row["peak_rss_gib"] = _rss_gib()
    return row


def _plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    for mc in sorted({r["min_cell_m"] for r in rows}):
        rs = sorted((r for r in rows if r["min_cell_m"] == mc), key=lambda r: r["leaves"])
        leaves = [r["leaves"] / 1e6 for r in rs]
        ax1.plot(leaves, [r["decompose_s"] for r in rs], "o-", label=f"decomposition, min cell {mc:g} m")
        ax1.plot(leaves, [r["graph_s"] for r in rs], "s--", label=f"graph, min cell {mc:g} m")
        ax2.plot(leaves, [r["peak_rss_gib"] for r in rs], "o-", label=f"peak RSS, min cell {mc:g} m")
    ax1.set(xlabel="leaves [millions]", ylabel="time [s]", title="build time vs leaves")
    ax2.set(xlabel="leaves [millions]", ylabel="peak RSS [GiB]", title="memory vs leaves")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1,2,5,10", help="city sizes [km], comma separated")
    ap.add_argument("--min-cells", default="2,4", help="min_cell_m values, comma separated")
    ap.add_argument("--queries", type=int, default=50)
    ap.add_argument(
        "--exact-queries", type=int, default=None, help="how many of them also run plain A* (default: all)"
    )
    ap.add_argument("--suboptimality", default="0.2,0.5", help="weighted A* settings, comma separated")
    ap.add_argument(
        "--landmarks", type=int, default=0, help="ALT landmarks for the optimal queries (0: none)"
    )
    ap.add_argument(
        "--one-way",
        action="store_true",
        help="optimal queries search one way (default: both ways with landmarks)",
    )
    ap.add_argument("--out", default="docs/bench-results", help="folder for scale.json and scale.png")
    ap.add_argument("--no-save", action="store_true", help="skip timing save/open of the build")
    ap.add_argument("--one", help=argparse.SUPPRESS)  # internal: run one configuration, print JSON
    args = ap.parse_args()
    if args.one:
        size, mc = (float(v) for v in args.one.split(":"))
        n_exact = args.queries if args.exact_queries is None else args.exact_queries
        subs = [float(v) for v in args.suboptimality.split(",") if v.strip()]
        row = run_one(size, mc, args.queries, not args.no_save, n_exact, subs, args.landmarks, args.one_way)
        print(json.dumps(row))
        return
    print(
        f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
        f"load average at start {os.getloadavg()[0]:.1f}"
    )
    print("size | buildings | min cell | leaves | free | decompose | graph | peak RSS | open")
    rows = []
    for mc in (float(v) for v in args.min_cells.split(",")):
        for size in (float(v) for v in args.sizes.split(",")):
            cmd = [sys.executable, __file__, "--one", f"{size}:{mc}", "--queries", str(args.queries),
                   "--suboptimality", args.suboptimality, "--landmarks", str(args.landmarks)]  # fmt: skip
            if args.exact_queries is not None:
                cmd += ["--exact-queries", str(args.exact_queries)]
            if args.no_save:
                cmd.append("--no-save")
            if args.one_way:
                cmd.append("--one-way")
            out = subprocess.run(cmd, capture_output=True, text=True)
            if out.returncode != 0:
                print(f"{size:g} km, min cell {mc:g} m: failed (exit {out.returncode})\n{out.stderr[-2000:]}")
                continue
            r = json.loads(out.stdout.strip().splitlines()[-1])
            r["load_average"] = os.getloadavg()[0]
            rows.append(r)
            open_s = f"{r['open_s']:.2f} s" if "open_s" in r else "-"
            print(
                f"{size:g} km | {r['buildings']} | {mc:g} m ({r['smallest_leaf_m']:.2f}) | {r['leaves']:,} | "
                f"{r['free_leaves']:,} | {r['decompose_s']:.1f} s | {r['graph_s']:.1f} s | "
                f"{r['peak_rss_gib']:.2f} GiB | {open_s} | {r['graph']}",
                flush=True,
            )
            print(
                f"    CPU time: decompose {r['decompose_cpu_s']:.1f} s, graph "
                f"{'+ landmarks ' if r['landmarks'] else ''}{r['graph_cpu_s']:.1f} s, "
                f"open {r.get('open_cpu_s', float('nan')):.2f} s; peak RSS after the graph "
                f"{r['rss_after_graph_gib']:.2f} GiB (then save, open, queries)",
                flush=True,
            )
            if r["landmarks"]:
                print(
                    f"    landmarks: {r['landmarks']}, {r['landmarks_s']:.1f} s, "
                    f"{r['landmarks_bytes'] / 2**20:.0f} MiB ({r['landmarks_bytes'] / r['leaves']:.0f} B per leaf)",
                    flush=True,
                )
            for key in r["modes"]:
                name = "A* (optimal)" if key == "exact" else f"weighted A*, suboptimality {key[1:]}"
                if key == "exact" and r["landmarks"]:
                    name = f"A* (optimal, {r['landmarks']} landmarks"
                    name += ", bidirectional)" if r.get("bidirectional") else ")"
                excess = (
                    f"; cost over the optimum +{100 * r[f'query_{key}_cost_excess_mean']:.1f} % mean, "
                    f"+{100 * r[f'query_{key}_cost_excess_max']:.1f} % max; smoothed route's J "
                    f"+{100 * r[f'query_{key}_route_j_excess_mean']:.1f} % mean, "
                    f"+{100 * r[f'query_{key}_route_j_excess_max']:.1f} % max"
                    if f"query_{key}_route_j_excess_max" in r
                    else ""
                )
                print(
                    f"    queries, {name}: {r[f'query_{key}_n']} of >= {r['query_min_dist_m']:.0f} m, "
                    f"median {r[f'query_{key}_median_ms']:.0f} ms, p99 {r[f'query_{key}_p99_ms']:.0f} ms "
                    f"(CPU {r[f'query_{key}_cpu_median_ms']:.0f} / {r[f'query_{key}_cpu_p99_ms']:.0f} ms), "
                    f"expanded median {r[f'query_{key}_expanded_median']:.0f}{excess}",
                    flush=True,
                )
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "scale.json").write_text(json.dumps(rows, indent=1))
    if rows:
        _plot(rows, out_dir / "scale.png")
    print(f"queries: {args.queries} per configuration, each >= half the city width; wrote {out_dir}/scale.*")


if __name__ == "__main__":
    main()
