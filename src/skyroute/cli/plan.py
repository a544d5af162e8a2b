"""``skyroute plan``, ``skyroute build`` and ``skyroute info``: one map, its build, its routes."""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

import skyroute
from skyroute._errors import InvalidInputError
from skyroute.cli.common import (
    EXIT_OK,
    Progress,
    add_map_options,
    check_not_in_building,
    check_output_path,
    describe_heights,
    field_summary,
    is_saved_build,
    load_map,
    nonnegative_arg,
    parse_latlon,
    positive_arg,
    to_local_checked,
    verify_or_refuse,
)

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
        "--snap", type=nonnegative_arg("--snap"), default=None, metavar="M",
        help="move points inside an obstacle cell to the nearest free cell up to M metres away "
             "(every move is reported; default: refuse such points)",
    )  # fmt: skip
    p.add_argument("--no-smooth", action="store_true", help="keep the raw cell-path waypoints")
    p.add_argument("-o", "--output", help="write the route here ('-' for standard output)")
    p.add_argument("--format", choices=("geojson", "plan", "kml", "gpx"),
                   help="output format (default: from -o's extension; geojson for '-')")  # fmt: skip
    p.add_argument("--firmware", choices=("px4", "ardupilot"), default="px4",
                   help="autopilot of a .plan mission (default: px4)")  # fmt: skip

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
        "planning_time_s": round(route.time_s, 6),
        "planner": f"skyroute {skyroute.__version__}",
        **args_like,
    }


def _latlon_text(city: Any, xy: Any) -> str:
    if getattr(city, "projection", None) is None:
        return f"x={float(xy[0]):.2f}, y={float(xy[1]):.2f} m"
    lon, lat = (float(v) for v in np.asarray(city.to_lonlat(np.asarray(xy, dtype=float))).reshape(-1)[:2])
    return f"{lat:.6f},{lon:.6f}"


def _write_stdout(
    fmt: str | None, lonlat: Any, *, altitude: float, props: dict[str, Any], firmware: str
) -> None:
    import json

    from skyroute.export import route_export as rx

    fmt = fmt or "geojson"
    if fmt == "geojson":
        text = json.dumps(rx.route_geojson(lonlat, altitude_m=altitude, properties=props), indent=1)
    elif fmt == "plan":
        text = json.dumps(rx.route_plan(lonlat, altitude_m=altitude, firmware=firmware), indent=1)  # type: ignore[arg-type]
    elif fmt == "kml":
        text = rx.route_kml(lonlat, altitude_m=altitude, properties=props)
    else:
        text = rx.route_gpx(lonlat, altitude_m=altitude, properties=props)
    sys.stdout.write(text if text.endswith("\n") else text + "\n")


def cmd_plan(args: argparse.Namespace, progress: Progress) -> int:
    from skyroute.export import write_route

    if args.output is None and args.format is not None:
        raise InvalidInputError(f"--format {args.format} needs -o FILE (or -o - for standard output)")
    if args.output is not None:
        check_output_path(args.output, inputs=[args.map, args.restrictions])
    city, dec = load_map(args, progress)
    pts_ll = [parse_latlon(args.start, what="--from")]
    pts_ll += [parse_latlon(v, what="--via") for v in args.via]
    pts_ll.append(parse_latlon(args.goal, what="--to"))
    names = ["--from"] + ["--via"] * len(args.via) + ["--to"]
    texts = [args.start, *args.via, args.goal]
    for i in range(1, len(pts_ll)):
        if pts_ll[i] == pts_ll[i - 1]:
            raise InvalidInputError(
                f"{names[i - 1]} and {names[i]} are the same point ({texts[i]}); a route needs two "
                "different points"
            )
    pts = [to_local_checked(city, ll, n) for ll, n in zip(pts_ll, names, strict=True)]
    if args.snap is None:
        for xy, n, t in zip(pts, names, texts, strict=True):
            check_not_in_building(city, xy, n, t)
            leaf = int(dec.locate(xy))
            if leaf >= 0 and dec.zones[leaf] == 0:
                size = float(dec.sizes[leaf])
                raise InvalidInputError(
                    f"{n} {t} is in open air but its cell ({size:.2f} m) touches an obstacle; give "
                    f"--snap M (e.g. --snap {max(1, round(size))}) to move it to the nearest free cell, "
                    "or a smaller --min-cell"
                )
    heights = describe_heights(city)
    if heights and not args.quiet:
        print(heights)
    planner = skyroute.Planner(dec)
    try:
        route = planner.plan_via(pts, smooth=not args.no_smooth, snap_m=args.snap)
    except InvalidInputError as exc:
        raise InvalidInputError(str(exc).replace("snap_m = ", "--snap ").replace("snap_m", "--snap")) from exc
    snaps = [
        {
            "point": names[sn.point],
            "from_lonlat": None if city.projection is None else [round(v, 7) for v in pts_ll[sn.point]],
            "from_xy": [round(v, 3) for v in sn.from_xy],
            "to_xy": [round(v, 3) for v in sn.to_xy],
            "distance_m": round(sn.distance_m, 3),
        }
        for sn in route.snaps
    ]
    for sn, info in zip(route.snaps, snaps, strict=True):
        print(
            f"snapped {info['point']} {texts[sn.point]} by {sn.distance_m:.2f} m out of an obstacle cell, "
            f"to {_latlon_text(city, sn.to_xy)}",
            file=sys.stderr,
        )
    report = verify_or_refuse(route.waypoints, city)
    metrics = skyroute.evaluate_route(route.waypoints, city.field)
    altitude = float(getattr(city, "altitude_m", None) or args.altitude)
    props = route_properties(
        route, metrics,
        {"altitude_m": altitude, "bound": dec.bound, "min_cell_m": dec.min_cell_m,
         "clearance_m": report.clearance_m, "verified_clearance_m": round(report.min_clearance_m, 3),
         "snaps": snaps},
    )  # fmt: skip
    if getattr(city, "summary", None) is not None and callable(city.summary):
        s = city.summary()
        if s.get("unknown_heights"):
            props["unknown_heights"] = int(s["unknown_heights"])
            props["unknown_height"] = s.get("unknown_height")
    if not args.quiet:
        print(
            f"route: {len(route.waypoints)} waypoints, {metrics.length_m:.1f} m, peak risk "
            f"{metrics.peak_risk:.3f}, cumulative risk {metrics.cumulative_risk:.2f}, "
            f"{route.time_s * 1e3:.1f} ms; verified: {report.min_clearance_m:.2f} m from the nearest "
            f"obstacle (required {report.clearance_m:g} m)",
            file=sys.stderr if args.output == "-" else sys.stdout,
        )
    if args.output:
        lonlat = np.asarray(city.to_lonlat(route.waypoints))
        if args.output == "-":
            _write_stdout(args.format, lonlat, altitude=altitude, props=props, firmware=args.firmware)
            return EXIT_OK
        write_route(args.output, lonlat, format=args.format, altitude_m=altitude, properties=props,
                    firmware=args.firmware)  # fmt: skip
        if not args.quiet:
            print(f"wrote {args.output}")
    return EXIT_OK


def cmd_build(args: argparse.Namespace, progress: Progress) -> int:
    from skyroute.decomposition import build_file

    if is_saved_build(args.map):
        raise InvalidInputError(f"{args.map} is already a saved build; give a map file")
    check_output_path(args.output, inputs=[args.map, getattr(args, "restrictions", None)])
    if args.output == "-":
        raise InvalidInputError("-o -: a saved build is a binary file; give a file name")
    city, dec = load_map(args, progress)
    heights = describe_heights(city)
    if heights and not args.quiet:
        print(heights)
    build_file.save_build(args.output, city, dec)
    if not args.quiet:
        st = dec.stats()
        print(
            f"saved {args.output}: {st['leaves']} leaves "
            f"(bound {dec.bound}, min cell {st['min_leaf_m']:.2f} m)"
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
