"""``skyroute build`` and ``skyroute info``: a map's saved build, and what a map file holds.

Their parsers stand with ``plan``'s in :mod:`skyroute.cli.plan`.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import numpy as np

import skyroute
from skyroute._errors import InvalidInputError, OpenSkyError
from skyroute.cli import levels as level_cli
from skyroute.cli.common import (
    EXIT_OK,
    Progress,
    check_output_path,
    describe_heights,
    field_summary,
    is_saved_build,
    load_map,
    parse_latlon,
)
from skyroute.graph.cost import DEFAULT_RISK_WEIGHT

__all__ = ["cmd_build", "cmd_info", "peak_rss_bytes"]


def peak_rss_bytes() -> int:
    """Peak resident memory of this process so far [bytes] (0 where the platform does not say)."""
    try:
        import resource
    except ImportError:  # Windows
        return 0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(rss if sys.platform == "darwin" else rss * 1024)


def cmd_build(args: argparse.Namespace, progress: Progress) -> int:
    from skyroute import build

    if getattr(args, "levels", None) is not None:  # every flight level (issue 24)
        return level_cli.cmd_build_levels(args, progress)
    if args.altitude is None:
        raise InvalidInputError("skyroute build needs --altitude M (one flight level) or --levels M,M,...")
    if is_saved_build(args.map):
        raise InvalidInputError(f"{args.map} is already a saved build; give a map file")
    check_output_path(args.output, inputs=[args.map, getattr(args, "restrictions", None)])
    if args.output == "-":
        raise InvalidInputError("-o -: a saved build is a binary file; give a file name")
    if args.risk_weight is not None and not args.landmarks:
        raise InvalidInputError(
            "--risk-weight is the risk weight the build's landmarks are computed for: give --landmarks K "
            "too (plans choose their own risk weight)"
        )
    weight = DEFAULT_RISK_WEIGHT if args.risk_weight is None else float(args.risk_weight)
    t0 = time.perf_counter()
    city, dec = load_map(args, progress)
    t1 = time.perf_counter()
    heights = describe_heights(city)
    if heights and not args.quiet:
        print(heights)
    lm = None
    if args.landmarks:
        if not args.quiet:
            print(
                f"computing {args.landmarks} landmarks over {len(dec)} leaves (risk weight {weight:g}) ...",
                file=sys.stderr,
                flush=True,
            )
        lm = _compute_landmarks(dec, args.landmarks, risk_weight=weight, progress=progress)
    t_lm = time.perf_counter()
    build.save_build(
        args.output, city, dec, landmarks=lm, landmarks_risk_weight=None if lm is None else weight
    )
    t2 = time.perf_counter()
    if not args.quiet:
        st = dec.stats()
        free = len(dec) - st["leaves_per_zone"].get(0, 0)
        print(
            f"saved {args.output}: {st['leaves']} leaves, {free} free "
            f"(bound {dec.bound}, min cell {st['min_leaf_m']:.2f} m, depth {dec.depth})"
        )
        counts = np.bincount(dec.level.astype(np.int64), minlength=dec.depth + 1)
        print("  leaves by level: " + ", ".join(f"{k}: {int(c)}" for k, c in enumerate(counts) if c))
        if lm is not None:
            print(
                f"  landmarks: {lm.count} (risk weight {weight:g}), {t_lm - t1:.2f} s, "
                f"{lm.levels.nbytes / 2**20:.1f} MiB ({2 * lm.count} B per leaf)"
            )
        print(
            f"  time: map + decomposition {t1 - t0:.2f} s (decomposition {dec.build_s:.2f} s), "
            + (f"landmarks {t_lm - t1:.2f} s, " if lm is not None else "")
            + f"write {t2 - t_lm:.2f} s; peak memory {peak_rss_bytes() / 2**30:.2f} GiB"
        )
    return EXIT_OK


def _compute_landmarks(dec: Any, count: int, *, risk_weight: float, progress: Progress | None) -> Any:
    """What ``Planner(dec, risk_weight=w, landmarks=count)`` computes (its graph and cost), with a bar."""
    update = progress.levels("landmarks") if progress is not None else None
    return skyroute.Planner(dec, risk_weight=risk_weight).compute_landmarks(count, progress=update)


def cmd_info(args: argparse.Namespace, progress: Progress) -> int:
    from skyroute import build
    from skyroute.map.format import sniff_format

    if is_saved_build(args.map):
        b = build.load_build(args.map)
        print(b.summary_text())
        return EXIT_OK
    fmt = sniff_format(args.map)
    if fmt == "rgeojson" and args.altitude is None:
        from skyroute.field.rgeojson import read_rgeojson

        print(field_summary(read_rgeojson(args.map), title=args.map))
        return EXIT_OK
    if args.altitude is None:
        from skyroute.map.load import buildings_summary_text, summarize_buildings

        if args.center or args.radius:
            raise InvalidInputError(
                "--center and --radius clip the map's field: give --altitude with them "
                "(without --altitude, info summarises the whole file)"
            )
        print(buildings_summary_text(summarize_buildings(args.map)))
        return EXIT_OK
    from skyroute.map import load_city

    center = parse_latlon(args.center, what="--center") if args.center else None
    try:
        city = load_city(args.map, altitude_m=args.altitude, center=center, radius_m=args.radius)
    except OpenSkyError as exc:
        from skyroute.map.load import buildings_summary_text, summarize_buildings

        print("\n".join(buildings_summary_text(summarize_buildings(args.map)).splitlines()[:-1]))
        print(f"open sky at {args.altitude:g} m: {str(exc).split(';')[0]}; plan flies straight routes")
        return EXIT_OK
    print(city.summary_text())
    print(field_summary(city.field, title="risk field"))
    return EXIT_OK
