"""``skyroute batch``: plan a file of route requests, locally or on a Ray cluster."""

from __future__ import annotations

import argparse
import collections
import hashlib
import logging
import tempfile
import time
from pathlib import Path
from typing import Any

from skyroute._errors import InvalidInputError

__all__ = ["add_parser", "run_batch"]

log = logging.getLogger(__name__)


def _workers(text: str) -> int:
    try:
        v = int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--workers must be an integer, got {text!r}") from exc
    if v < 1:
        raise argparse.ArgumentTypeError(f"--workers must be >= 1, got {text!r}")
    return v


def add_parser(sub: Any, name: str, common: argparse.ArgumentParser) -> None:
    """Register the ``batch`` command."""
    from skyroute.cli.common import add_map_options, nonnegative_arg, positive_arg

    p = sub.add_parser(
        name,
        parents=[common],
        help="plan many routes from a CSV or GeoJSON request file (local processes or Ray)",
        description="Plan every request of REQUESTS over one map; write the verified routes (GeoJSON, "
        "lon, lat; the altitude above ground in properties) to OUT and one status row per request to "
        "OUT's .status.csv. Re-running with the same OUT resumes where it stopped.",
    )
    p.add_argument(
        "requests",
        metavar="REQUESTS",
        help="CSV (id,from_lat,from_lon,to_lat,to_lon[,via][,risk_weight], extra columns kept) "
        "or GeoJSON (a LineString/MultiPoint Feature per request)",
    )
    p.add_argument(
        "--map",
        required=True,
        metavar="MAP_OR_BUILD",
        help="building map or a file saved by `skyroute build` (recommended: workers open it)",
    )
    add_map_options(p, altitude_required=False)
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="routes GeoJSON to write")
    p.add_argument("--engine", choices=("local", "ray"), default="local", help="default: local")
    p.add_argument(
        "--workers",
        type=_workers,
        default=None,
        help="worker processes / Ray actors (default: all CPUs; 1 = in this process)",
    )
    p.add_argument(
        "--address",
        default=None,
        help="Ray cluster address (auto, HOST:6379 or ray://HOST:10001); needs --engine ray",
    )
    p.add_argument("--chunk-size", type=_workers, default=None, help="requests per task (default 32)")
    p.add_argument(
        "--snap",
        type=positive_arg("--snap"),
        default=None,
        help="move endpoints in obstacle cells up to this far [m]",
    )
    p.add_argument(
        "--metrics-step",
        type=positive_arg("--metrics-step"),
        default=1.0,
        help="sampling step of each route's peak risk [m] (default 1)",
    )
    p.add_argument(
        "--suboptimality",
        type=nonnegative_arg("--suboptimality"),
        default=0.0,
        metavar="E",
        help="weighted A*: each leg's cell path costs at most (1 + E) times the optimum, far faster "
        "on long routes over large maps (default 0: optimal)",
    )
    p.add_argument("--no-smooth", action="store_true", help="keep the raw cell-path waypoints")
    p.add_argument("--restart", action="store_true", help="ignore an earlier run's OUT instead of resuming")
    from skyroute.cli.levels import add_level_options

    add_level_options(p)  # 3D routes over flight levels (issue 24): --levels, or a levels column

    from skyroute.cli.timed import add_schedule_options

    # --intents: each request (its depart and priority columns; defaults --depart, --priority) is
    # deconflicted in request order against the intents and the batch's earlier flights
    add_schedule_options(p)
    p.set_defaults(run=run_batch)


def _digest(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def run_batch(args: argparse.Namespace, progress: Any) -> int:
    """Run ``skyroute batch`` (see :func:`add_parser`)."""
    from skyroute import build
    from skyroute.batch import DEFAULT_CHUNK_SIZE, BatchOptions, BatchWriter, iter_batch, read_requests
    from skyroute.cli.common import is_saved_build, load_map

    if args.address is not None and args.engine != "ray":
        raise InvalidInputError("--address is a Ray cluster address; add --engine ray")
    from skyroute.cli.levels import run_batch_levels
    from skyroute.decomposition.level_build import is_level_build

    if getattr(args, "levels", None) is not None or (is_saved_build(args.map) and is_level_build(args.map)):
        return run_batch_levels(args, progress)  # 3D routes over flight levels (issue 24)
    requests = read_requests(args.requests)
    options = BatchOptions(
        snap_m=args.snap,
        smooth=not args.no_smooth,
        metrics_step_m=args.metrics_step,
        suboptimality=args.suboptimality,
    )
    if args.intents:
        return _run_fleet(args, progress, requests, options)
    if args.depart_within is not None:
        raise InvalidInputError(
            "--depart-within is how much later flights may leave to avoid --intents: give --intents FILE"
        )
    fingerprint: dict[str, Any] = {
        "map": Path(args.map).name,
        "map_sha256": _digest(args.map) if Path(args.map).is_file() else None,
        "snap_m": options.snap_m,
        "smooth": options.smooth,
        "metrics_step_m": options.metrics_step_m,
        "suboptimality": options.suboptimality,
    }
    with tempfile.TemporaryDirectory(prefix="skyroute-batch-") as tmp:
        t0 = time.perf_counter()
        if is_saved_build(args.map):
            build_path = Path(args.map)
            b = build.load_build(build_path)
            altitude = b.altitude_m
        else:
            names = ("altitude", "band", "center", "radius", "restrictions", "repulsion", "min_cell", "bound",
                     "zones", "at", "authorisation")  # fmt: skip
            map_options = {k: getattr(args, k, None) for k in names}
            if args.restrictions:
                map_options["restrictions_sha256"] = _digest(args.restrictions)
            zone_files = getattr(args, "zones", None) or []
            map_options["zones_sha256"] = [_digest(z) for z in zone_files if Path(z).is_file()]
            fingerprint["map_options"] = map_options
            city, dec = load_map(args, progress)
            build_path = Path(tmp) / "build.skyroute"
            build.save_build(build_path, city, dec)
            altitude = getattr(city, "altitude_m", None)
            log.info("map loaded and decomposed in %.2f s", time.perf_counter() - t0)
        if altitude is None:
            altitude = args.altitude
        if altitude is None:
            raise InvalidInputError(f"{args.map}: the map has no flight altitude; pass --altitude")
        writer = BatchWriter(
            args.output, fingerprint=fingerprint, altitude_m=float(altitude), resume=not args.restart
        )
        todo = [i for i, r in enumerate(requests) if r.id not in writer.done]
        counts: collections.Counter[str] = collections.Counter()
        bar = None
        if not args.quiet:
            from tqdm import tqdm

            bar = tqdm(total=len(todo), desc="planning", unit="route", smoothing=0.1, dynamic_ncols=True)
            if writer.done:
                bar.write(f"resuming: {len(writer.done)} of {len(requests)} requests already done")
        chunk = args.chunk_size or DEFAULT_CHUNK_SIZE
        t1 = time.perf_counter()
        try:
            for k, result in enumerate(
                iter_batch(
                    requests,
                    build_path,
                    engine=args.engine,
                    workers=args.workers,
                    chunk_size=chunk,
                    address=args.address,
                    options=options,
                    indices=todo,
                )
            ):
                writer.write(requests[result.index], result)
                counts[result.status] += 1
                if bar is not None:
                    bar.update(1)
                if (k + 1) % chunk == 0:
                    writer.flush()
        except BaseException:
            writer.abort()
            if bar is not None:
                bar.close()
            log.warning("batch stopped; partial output kept: re-run the same command to resume")
            raise
        writer.close()
        if bar is not None:
            bar.close()
    took = time.perf_counter() - t1
    if not args.quiet:
        planned = sum(counts.values())
        rate = planned / took if took > 0 else float("nan")
        by_status = ", ".join(f"{s} {n}" for s, n in sorted(counts.items())) or "nothing to plan"
        print(
            f"planned {planned} requests in {took:.1f} s ({rate:.1f} routes/s, {args.engine} engine): "
            f"{by_status}; {len(writer.done)} kept from an earlier run"
        )
        print(f"wrote {writer.out} ({writer.routes_written} routes) and {writer.status_path}")
    return 0


def _run_fleet(args: argparse.Namespace, progress: Any, requests: list[Any], options: Any) -> int:
    """``skyroute batch --intents``: deconflict the requests in order (in this process, see batch.fleet)."""
    from skyroute.airspace.intent import read_intents
    from skyroute.batch import BatchWriter, plan_fleet
    from skyroute.cli import timed
    from skyroute.cli.common import is_saved_build, load_map_with_airspace
    from skyroute.route.schedule import parse_duration

    if is_saved_build(args.map):
        raise InvalidInputError(f"{args.map} is a saved build; --intents needs the building map")
    if args.engine != "local" or (args.workers or 1) != 1:
        log.info("--intents plans the requests in order in this process (each depends on the earlier ones)")
    within = 0.0 if args.depart_within is None else parse_duration(args.depart_within, what="--depart-within")
    schedule = timed.schedule_from_args(args)
    intents = read_intents(args.intents, name=f"--intents {args.intents}")  # malformed: exit 2 first
    city, _, live = load_map_with_airspace(args, progress, decompose=False)
    live = timed.intent_airspace(args, city, live, schedule)
    fingerprint = {
        "map": Path(args.map).name, "map_sha256": _digest(args.map), "intents_sha256": _digest(args.intents),
        "depart": args.depart, "options": [options.snap_m, options.smooth, options.suboptimality],
    }  # fmt: skip
    # resume would not know the earlier flights' volumes: a fleet run always starts afresh
    writer = BatchWriter(
        args.output, fingerprint=fingerprint, altitude_m=float(city.altitude_m), resume=False
    )
    counts: collections.Counter[str] = collections.Counter()
    t1 = time.perf_counter()
    try:
        for result in plan_fleet(
            requests,
            live,
            intents=intents,
            schedule=schedule,
            priority=args.priority,
            depart_within_s=within,
            buffers=timed.buffers_from_args(args),
            ground_wgs84_m=getattr(args, "ground_wgs84", None),
            options=options,
        ):
            writer.write(requests[result.index], result)
            counts[result.status] += 1
    except BaseException:
        writer.abort()
        raise
    writer.close()
    if not args.quiet:
        by_status = ", ".join(f"{s} {n}" for s, n in sorted(counts.items())) or "nothing to plan"
        print(
            f"deconflicted {sum(counts.values())} requests in {time.perf_counter() - t1:.1f} s against "
            f"{len(intents)} intents and each other: {by_status}"
        )
        print(f"wrote {writer.out} ({writer.routes_written} routes) and {writer.status_path}")
    return 0
