"""``skyroute bench``: the paper's Section IV comparison on the shared city maps.

Loaded by :mod:`skyroute.cli` as a plugin (``add_parser(sub, name, common)``).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import logging
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

from skyroute._errors import InvalidInputError
from skyroute.bench import report, runner, scenarios
from skyroute.cli.common import nonnegative_arg, positive_arg
from skyroute.graph.cost import DEFAULT_RISK_WEIGHT

__all__ = ["add_parser", "run"]

log = logging.getLogger(__name__)

EXIT_OK, EXIT_INTERRUPTED = 0, 130


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text!r}")
    return v


def _weights_arg(text: str) -> tuple[float, ...]:
    conv = nonnegative_arg("--risk-weights")
    parts = [t.strip() for t in text.split(",") if t.strip()]
    if not parts:
        raise argparse.ArgumentTypeError(f"--risk-weights must list numbers >= 0, got {text!r}")
    return tuple(dict.fromkeys(conv(t) for t in parts))


def add_parser(sub: Any, name: str, common: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Register the ``bench`` subcommand."""
    p = sub.add_parser(
        name,
        parents=[common],
        help="benchmark the planners on city maps (paper Section IV)",
        description="Run adaptive, adaptive-paper, grid, M-APF and Informed RRT* on the same seeded "
        "queries and write queries.json, results.csv, summary.json, table.md and plots.",
    )
    shared = scenarios.shared_cities_dir()
    here = str(shared).replace("%", "%%") + ("" if shared.is_dir() else ", absent")
    p.add_argument(
        "maps",
        nargs="*",
        metavar="MAP",
        help="building files (default: every *.geojson in the shared city folder, then the "
        "embedded map; the folder is $SKYROUTE_SHARED_DATA, else ../shared/data/cities "
        f"beside the checkout: here {here})",
    )
    p.add_argument(
        "--altitude",
        type=positive_arg("--altitude"),
        default=None,
        help="flight altitude [m] for the named maps (default: the paper's, else 50)",
    )
    p.add_argument(
        "--radius",
        type=positive_arg("--radius"),
        default=None,
        help="clip radius [m] for the named maps (default: the paper's, else file's)",
    )
    p.add_argument("--queries", type=_positive_int, default=150, help="queries per map (default 150)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--planners",
        default=",".join(runner.ALL_PLANNERS),
        help="comma-separated, from " + ",".join(runner.ALL_PLANNERS),
    )
    p.add_argument(
        "--rrt-time",
        type=positive_arg("--rrt-time"),
        default=5.0,
        help="Informed RRT* wall-clock budget per query [s] (default 5)",
    )
    p.add_argument(
        "--apf-time",
        type=positive_arg("--apf-time"),
        default=10.0,
        help="M-APF wall-clock budget per query [s] (default 10)",
    )
    p.add_argument(
        "--min-cell",
        type=positive_arg("--min-cell"),
        default=runner.DEFAULT_MIN_CELL_M,
        help="smallest cell side of the adaptive decompositions [m] (default 2)",
    )
    p.add_argument(
        "--risk-weight",
        type=nonnegative_arg("--risk-weight"),
        default=DEFAULT_RISK_WEIGHT,
        help=f"risk weight w of adaptive, adaptive-paper and grid (default {DEFAULT_RISK_WEIGHT:g})",
    )
    p.add_argument(
        "--risk-weights",
        type=_weights_arg,
        default=(),
        help="comma-separated weights: also run each of adaptive, adaptive-paper and grid "
        "(those in --planners) at each w, and plot length vs cumulative risk "
        "(pareto.png)",
    )
    p.add_argument("--queries-file", default=None, help="reuse the maps and queries of a queries.json")
    p.add_argument(
        "--include-unlicensed",
        action="store_true",
        help="also benchmark shared files of unclear licence (sf_downtown)",
    )
    p.add_argument(
        "-o", "--output", default="skyroute-bench", help="output folder (default ./skyroute-bench)"
    )
    p.set_defaults(run=run)
    return p


def _versions() -> dict[str, str]:
    from importlib import metadata

    out = {"python": platform.python_version()}
    for pkg in ("skyroute", "numpy", "scipy", "shapely", "numba", "ompl", "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "absent"
    return out


def _machine() -> dict[str, Any]:
    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "system": platform.platform()}


def run(args: argparse.Namespace, progress: Any) -> int:
    """Run the benchmark; 0 when done, 130 when interrupted (partial results written)."""
    planners = tuple(p.strip() for p in str(args.planners).split(",") if p.strip())
    weights = tuple(getattr(args, "risk_weights", ()) or ())
    planners += tuple(runner.weighted_name(p, w) for p in planners if p in runner.WEIGHTED for w in weights)
    config = runner.BenchConfig(
        planners=planners,
        min_cell_m=args.min_cell,
        rrt_time_s=args.rrt_time,
        apf_time_s=args.apf_time,
        seed=args.seed,
        risk_weight=getattr(args, "risk_weight", DEFAULT_RISK_WEIGHT),
    )
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise InvalidInputError(f"-o {str(out)!r} exists and is not a folder")
    if args.queries_file:
        if args.maps:
            raise InvalidInputError("give either MAP files or --queries-file, not both")
        loaded = scenarios.load_queries(args.queries_file)
        pairs: list[tuple[scenarios.MapSpec, Any]] = [(spec, q) for spec, q in loaded]
    else:
        if args.maps:
            specs = [scenarios.spec_for(m, altitude_m=args.altitude, radius_m=args.radius) for m in args.maps]
        else:
            if args.altitude is not None or args.radius is not None:
                raise InvalidInputError("--altitude and --radius apply to named MAP files only")
            specs = scenarios.default_maps(include_unlicensed=args.include_unlicensed)
        pairs = [(spec, None) for spec in specs]
    out.mkdir(parents=True, exist_ok=True)
    scs = []
    for spec, q in progress.iterate(pairs, "loading maps"):
        scs.append(scenarios.load_scenario(spec, n_queries=args.queries, seed=args.seed, queries=q))
    scenarios.save_queries(out / "queries.json", scs, seed=args.seed)
    _, skipped = runner.available_planners(config.planners)
    if skipped and not args.quiet:
        for k, why in skipped.items():
            print(f"skyroute bench: planner {k} skipped: {why}", file=sys.stderr)
    started = _dt.datetime.now(_dt.UTC)
    t0 = time.perf_counter()
    result = runner.run_bench(scs, config, out / "results.csv", iterate=progress.iterate)
    meta = {
        "command": "skyroute bench " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["bench"] else None,
        "started_utc": started.isoformat(timespec="seconds"),
        "wall_s": time.perf_counter() - t0,
        "machine": _machine(),
        "versions": _versions(),
        "config": {
            "planners": list(config.planners),
            "min_cell_m": config.min_cell_m,
            "rrt_time_s": config.rrt_time_s,
            "apf_time_s": config.apf_time_s,
            "seed": config.seed,
            "risk_weight": config.risk_weight,
            "risk_weights": list(weights),
            "queries_per_map": args.queries,
        },
        "maps": [dict(sc.spec.to_json(), queries=len(sc.queries), units=len(sc.field)) for sc in scs],
    }
    summary = report.write_report(result, out, meta=meta)
    if not args.quiet:
        files = ", ".join(["queries.json", "results.csv", "summary.json", "table.md", *summary["plots"]])
        print(report.table_markdown(summary).split("\n### ")[0].rstrip())
        print(f"\nwrote {out}/ ({files})")
    if result.interrupted:
        print("skyroute bench: interrupted; partial results written", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_OK
