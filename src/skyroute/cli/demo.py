"""``skyroute demo`` (the main job, offline, on the embedded map) and ``skyroute fetch``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from skyroute.cli.common import EXIT_OK, Progress, count_arg, parse_latlon, positive_arg

__all__ = ["add_parsers", "cmd_demo", "cmd_fetch"]


def add_parsers(sub: Any, common: argparse.ArgumentParser) -> None:
    """Register ``demo`` and ``fetch`` on the CLI's subparsers."""
    p = sub.add_parser("demo", parents=[common], help="plan deliveries on the embedded Helsinki map")
    p.add_argument("-o", "--output", default="skyroute-demo", help="output folder (default ./skyroute-demo)")
    p.add_argument("--deliveries", type=count_arg, default=6, help="number of deliveries to plan (1-50)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(run=cmd_demo)

    p = sub.add_parser(
        "fetch", parents=[common], help="download OpenStreetMap buildings (needs skyroute[fetch])"
    )
    p.add_argument("--point", required=True, metavar="LAT,LON")
    p.add_argument("--radius", type=positive_arg("--radius"), required=True, help="[m]")
    p.add_argument("-o", "--output", required=True)
    p.set_defaults(run=cmd_fetch)


def cmd_fetch(args: argparse.Namespace, progress: Progress) -> int:
    from skyroute.map.fetch import fetch_buildings

    lon, lat = parse_latlon(args.point, what="--point")
    fetch_buildings((lon, lat), args.radius, args.output)
    if not args.quiet:
        print(f"wrote {args.output}")
    return EXIT_OK


def cmd_demo(args: argparse.Namespace, progress: Progress) -> int:
    from skyroute.demo import run_demo

    run_demo(
        Path(args.output),
        deliveries=args.deliveries,
        seed=args.seed,
        quiet=args.quiet,
        progress=progress,
        echo=print,
    )
    return EXIT_OK
