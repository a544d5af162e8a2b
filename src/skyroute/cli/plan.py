"""``skyroute plan``, ``skyroute build`` and ``skyroute info``: one map, its build, its routes."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import numpy as np

import skyroute
from skyroute._errors import InvalidInputError, NoRouteError
from skyroute.cli.common import (
    EXIT_OK,
    Progress,
    add_map_options,
    check_not_in_building,
    field_summary,
    is_saved_build,
    load_map,
    load_map_with_airspace,
    nonnegative_arg,
    parse_latlon,
    positive_arg,
    to_local_checked,
    verify_or_refuse,
)
from skyroute.graph.cost import COST_NAMES, DEFAULT_RISK_WEIGHT

__all__ = ["add_parsers", "cmd_build", "cmd_info", "cmd_plan", "route_properties"]


def add_parsers(sub: Any, common: argparse.ArgumentParser) -> None:
    """Register ``info``, ``plan`` and ``build`` on the CLI's subparsers."""
    p = sub.add_parser("info", parents=[common], help="summarise a map, a field or a saved build")
    p.add_argument("map", metavar="FILE")
    p.add_argument("--altitude", type=positive_arg("--altitude"), default=None, help="for building maps [m]")
    p.add_argument("--center")
    p.add_argument("--radius", type=positive_arg("--radius"))

    p.set_defaults(run=cmd_info)

    p = sub.add_parser("plan", parents=[common], help="plan a route on a map or a saved build")
    p.add_argument("map", metavar="MAP", help="building map (GeoJSON, .osm, .osm.bz2, .osm.pbf, Overpass), "
                   "RGeoJSON field, or a file saved by `skyroute build`")  # fmt: skip
    add_map_options(p, altitude_required=False)
    p.add_argument("--from", dest="start", required=True, metavar="LAT,LON")
    p.add_argument("--to", dest="goal", required=True, metavar="LAT,LON")
    p.add_argument("--via", action="append", default=[], metavar="LAT,LON")
    p.add_argument(
        "--snap", type=float, default=None, help="move endpoints in obstacle cells up to this far [m]"
    )
    p.add_argument("--no-smooth", action="store_true", help="keep the raw cell-path waypoints")
    p.add_argument("--risk-weight", type=nonnegative_arg("--risk-weight"), default=DEFAULT_RISK_WEIGHT,
                   help="w of the objective J = integral of (1 + w r) ds: metres of detour per "
                   f"risk x metre avoided (default {DEFAULT_RISK_WEIGHT:g})")  # fmt: skip
    p.add_argument("--cost", choices=COST_NAMES, default="objective",
                   help="objective (default) or the paper's zone-scaled cost")  # fmt: skip
    p.add_argument("--no-refine", action="store_true",
                   help="do not refine the smoothed route against the risk field")  # fmt: skip
    p.add_argument("-o", "--output", help="write the route here")
    p.add_argument("--format", choices=("geojson", "plan", "kml", "gpx"), help="default: from -o's extension")

    p.set_defaults(run=cmd_plan)

    p = sub.add_parser("build", parents=[common], help="decompose a map once and save it for later plans")
    p.add_argument("map", metavar="MAP")
    add_map_options(p, altitude_required=True)
    p.add_argument("-o", "--output", required=True, help="output file (.skyroute)")
    p.set_defaults(run=cmd_build)


def route_properties(route: Any, metrics: Any, args_like: dict[str, Any]) -> dict[str, Any]:
    return {
        "length_m": round(metrics.length_m, 3),
        "peak_risk": round(metrics.peak_risk, 6),
        "cumulative_risk": round(metrics.cumulative_risk, 4),
        "min_clearance_m": round(metrics.min_clearance_m, 3),
        **{
            f"length_above_{b:g}_m": round(v, 3)
            for b, v in zip(metrics.zone_bounds, metrics.length_above_m, strict=True)
        },
        "planning_time_s": round(route.time_s, 6),
        "planner": f"skyroute {skyroute.__version__}",
        **args_like,
    }


def cmd_plan(args: argparse.Namespace, progress: Progress) -> int:
    from skyroute.export import write_route

    city, dec, live = load_map_with_airspace(args, progress)
    pts_ll = [parse_latlon(args.start, what="--from")]
    pts_ll += [parse_latlon(v, what="--via") for v in args.via]
    pts_ll.append(parse_latlon(args.goal, what="--to"))
    names = ["--from"] + ["--via"] * len(args.via) + ["--to"]
    texts = [args.start, *args.via, args.goal]
    pts = [to_local_checked(city, ll, n) for ll, n in zip(pts_ll, names, strict=True)]
    if live is not None:
        for xy, n, t in zip(pts, names, texts, strict=True):
            inside = live.check_route([xy])
            if not inside.clear:
                z = inside.violations[0]
                raise InvalidInputError(
                    f"{n} {t} is inside zone {z.zone!r} ({z.restriction}) at {live.at.isoformat()}"
                )
    if args.snap is None:
        for xy, n, t in zip(pts, names, texts, strict=True):
            check_not_in_building(city, xy, n, t)
    refine = not args.no_refine and not args.no_smooth and args.cost == "objective"
    planner = skyroute.Planner(
        dec, cost=args.cost, risk_weight=args.risk_weight, field=city.field, refine=refine
    )
    route = planner.plan_via(pts, smooth=not args.no_smooth, snap_m=args.snap)
    if (
        live is not None
    ):  # the exact zone check; the planner never enters a zone-0 cell, so this is a safety net
        check = live.check_route(route)
        if not check.clear:
            raise NoRouteError(f"the planned route fails the zone check, refusing it: {check.summary()}")
        if not args.quiet:
            print(
                f"zones at {live.at.isoformat()}: {len(live.active)} apply"
                + (f" ({', '.join(live.active)})" if live.active else "")
                + "".join(f"; crosses conditional zone {a.zone!r}" for a in check.advisories)
            )
    # the exact safety check against the map's footprints and restrictions: exit 4, nothing written
    verify_or_refuse(route.waypoints, city)
    metrics = skyroute.evaluate_route(route.waypoints, city.field)
    altitude = float(getattr(city, "altitude_m", None) or args.altitude)
    props = route_properties(
        route, metrics,
        {"altitude_m": altitude, "bound": dec.bound, "min_cell_m": dec.min_cell_m,
         "cost": args.cost, "risk_weight": args.risk_weight, "refined": route.refined,
         **({} if live is None else {"zones_at": live.at.isoformat(), "zones_applied": list(live.active)})},
    )  # fmt: skip
    if not args.quiet:
        print(
            f"route: {len(route.waypoints)} waypoints, {metrics.length_m:.1f} m, peak risk "
            f"{metrics.peak_risk:.3f}, cumulative risk {metrics.cumulative_risk:.2f}, "
            f"clearance {metrics.min_clearance_m:.1f} m, {route.time_s * 1e3:.1f} ms"
        )
    if args.output:
        lonlat = np.asarray(city.to_lonlat(route.waypoints))
        write_route(args.output, lonlat, format=args.format, altitude_m=altitude, properties=props)
        if not args.quiet:
            print(f"wrote {args.output}")
    return EXIT_OK


def peak_rss_bytes() -> int:
    """Peak resident memory of this process so far [bytes] (0 where the platform does not say)."""
    try:
        import resource
    except ImportError:  # Windows
        return 0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(rss if sys.platform == "darwin" else rss * 1024)


def cmd_build(args: argparse.Namespace, progress: Progress) -> int:
    from skyroute.decomposition import build_file

    if is_saved_build(args.map):
        raise InvalidInputError(f"{args.map} is already a saved build; give a map file")
    t0 = time.perf_counter()
    city, dec = load_map(args, progress)
    t1 = time.perf_counter()
    build_file.save_build(args.output, city, dec)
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
        print(
            f"  time: map + decomposition {t1 - t0:.2f} s (decomposition {dec.build_s:.2f} s), "
            f"write {t2 - t1:.2f} s; peak memory {peak_rss_bytes() / 2**30:.2f} GiB"
        )
    return EXIT_OK


def cmd_info(args: argparse.Namespace, progress: Progress) -> int:
    from skyroute.decomposition import build_file
    from skyroute.map.format import sniff_format

    if is_saved_build(args.map):
        b = build_file.load_build(args.map)
        print(b.summary_text())
        return EXIT_OK
    fmt = sniff_format(args.map)
    if fmt == "rgeojson" and args.altitude is None:
        from skyroute.field.rgeojson import read_rgeojson

        print(field_summary(read_rgeojson(args.map), title=args.map))
        return EXIT_OK
    if args.altitude is None:
        raise InvalidInputError(f"{args.map}: a building map needs --altitude to tell which buildings block")
    from skyroute.map import load_city

    center = parse_latlon(args.center, what="--center") if args.center else None
    city = load_city(args.map, altitude_m=args.altitude, center=center, radius_m=args.radius)
    print(city.summary_text())
    print(field_summary(city.field, title="risk field"))
    return EXIT_OK
