"""``skyroute plan`` and the parsers of ``plan``, ``build`` and ``info``: one map, its routes.

The commands ``build`` and ``info`` run in :mod:`skyroute.cli.build`.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from typing import Any

import numpy as np
from numpy.typing import NDArray

import skyroute
from skyroute._errors import InvalidInputError, NoRouteError, OpenSkyError, UnsafeRouteError
from skyroute.cli import levels as level_cli
from skyroute.cli import timed
from skyroute.cli.build import cmd_build, cmd_info
from skyroute.cli.common import (
    EXIT_OK,
    Progress,
    add_map_options,
    check_not_in_building,
    check_output_path,
    describe_heights,
    finite_arg,
    is_saved_build,
    landmarks_arg,
    load_map_with_airspace,
    nonnegative_arg,
    on_map,
    parse_latlon,
    positive_arg,
    refuse_points_in_zones,
    to_local_checked,
    verify_or_refuse,
)
from skyroute.graph.cost import COST_NAMES, DEFAULT_RISK_WEIGHT
from skyroute.map.load import DEFAULT_CLEARANCE_M
from skyroute.route.checked import CheckedRoute, checked_route

__all__ = ["add_parsers", "cmd_build", "cmd_info", "cmd_plan", "route_properties"]  # build, info: cli.build


def add_parsers(sub: Any, common: argparse.ArgumentParser) -> None:
    """Register ``info``, ``plan`` and ``build`` on the CLI's subparsers."""
    p = sub.add_parser("info", parents=[common], help="summarise a map, a field or a saved build")
    p.add_argument("map", metavar="FILE")
    p.add_argument(
        "--altitude",
        type=positive_arg("--altitude"),
        default=None,
        help="flight altitude [m]: show which buildings block and the risk field "
        "(default: summarise the file's buildings and heights)",
    )
    p.add_argument("--center", metavar="LAT,LON", help="clip to a circle around LAT,LON (with --altitude)")
    p.add_argument("--radius", type=positive_arg("--radius"), help="clip radius [m] (with --altitude)")

    p.set_defaults(run=cmd_info)

    p = sub.add_parser("plan", parents=[common], help="plan a route on a map or a saved build")
    p.add_argument(
        "map",
        metavar="MAP",
        help="building map (GeoJSON, .osm, .osm.bz2, .osm.pbf, Overpass), "
        "RGeoJSON field, or a file saved by `skyroute build`",
    )
    add_map_options(p, altitude_required=False)
    p.add_argument(
        "--from", dest="start", metavar="LAT,LON", help="start (a minus sign is fine: --from -16.8,179.99)"
    )
    p.add_argument("--to", dest="goal", metavar="LAT,LON", help="goal")
    p.add_argument(
        "--via", action="append", default=[], metavar="LAT,LON", help="waypoint to pass (repeatable)"
    )
    p.add_argument(
        "--from-xy", dest="start_xy", metavar="X,Y", help="start in the map's local metres (RGeoJSON)"
    )
    p.add_argument("--to-xy", dest="goal_xy", metavar="X,Y", help="goal in the map's local metres (RGeoJSON)")
    p.add_argument("--via-xy", action="append", default=[], metavar="X,Y", help="waypoint in local metres")
    p.add_argument(
        "--origin",
        metavar="LAT,LON",
        help="for RGeoJSON maps (local metres, no geographic reference): where the local origin (0, 0) "
        "is, so LAT,LON points work and routes can be written",
    )
    p.add_argument(
        "--snap",
        type=nonnegative_arg("--snap"),
        default=None,
        metavar="M",
        help="move points inside an obstacle cell to the nearest free cell up to M metres away "
        "(every move is reported; default: refuse such points)",
    )
    p.add_argument("--no-smooth", action="store_true", help="keep the raw cell-path waypoints")
    p.add_argument(
        "--risk-weight",
        type=nonnegative_arg("--risk-weight"),
        default=DEFAULT_RISK_WEIGHT,
        help="w of the objective J = integral of (1 + w r) ds: metres of detour per "
        f"risk x metre avoided (default {DEFAULT_RISK_WEIGHT:g})",
    )
    p.add_argument(
        "--cost",
        choices=COST_NAMES,
        default="objective",
        help="objective (default) or the paper's zone-scaled cost",
    )
    p.add_argument(
        "--no-refine", action="store_true", help="do not refine the smoothed route against the risk field"
    )
    p.add_argument(
        "--suboptimality",
        type=nonnegative_arg("--suboptimality"),
        default=0.0,
        help="weighted A* for long routes on metro-size maps: the cell path costs at most "
        "(1 + E) x the optimum and is found much faster (default 0: optimal)",
    )
    p.add_argument("-o", "--output", help="write the route here ('-' for standard output)")
    p.add_argument(
        "--format",
        choices=("geojson", "plan", "kml", "gpx", "intent"),
        help="output format (default: from -o's extension; geojson for '-'); intent: the "
        "flight's own F3548 OperationalIntentDetails JSON (needs --ground-wgs84)",
    )
    p.add_argument(
        "--firmware",
        choices=("px4", "ardupilot"),
        default="px4",
        help="autopilot of a .plan mission (default: px4)",
    )
    p.add_argument(
        "--home-elevation",
        type=finite_arg("--home-elevation"),
        default=None,
        metavar="M",
        help="elevation of the take-off point above mean sea level [m]: GPX <ele> is then written "
        "(M + altitude, above sea level as GPX means it); GeoJSON z needs --ground-wgs84 (height "
        "above the WGS84 ellipsoid). Without them, files carry the altitude above take-off only "
        "(GeoJSON properties, GPX extensions; .plan and KML are relative to home/ground anyway)",
    )
    level_cli.add_level_options(p, profile=True)
    timed.add_schedule_options(p)
    p.set_defaults(run=cmd_plan)

    p = sub.add_parser("build", parents=[common], help="decompose a map once and save it for later plans")
    p.add_argument("map", metavar="MAP")
    add_map_options(p, altitude_required=False)  # --altitude, or --levels
    level_cli.add_level_options(p, planning=False)
    p.add_argument("-o", "--output", required=True, help="output file (.skyroute)")
    p.add_argument(
        "--landmarks",
        type=landmarks_arg,
        default=0,
        metavar="K",
        help="also compute K ALT landmarks (1-64; default 0: none) and store them in the build: exact "
        "queries on it (plan, batch, serve) are then much faster on long routes; 2 B per leaf "
        "and landmark. They serve the objective cost at one risk weight (--risk-weight)",
    )
    p.add_argument(
        "--risk-weight",
        type=nonnegative_arg("--risk-weight"),
        default=None,
        metavar="W",
        help="the risk weight the landmarks are for (with --landmarks; default "
        f"{DEFAULT_RISK_WEIGHT:g}, as `skyroute plan`): plans at another weight do without them",
    )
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


def _tail_properties(
    c: CheckedRoute,
    names: list[str],
    city: Any,
    args: argparse.Namespace,
    dec: Any,
    *,
    altitude: float,
    live: Any,
) -> dict[str, Any]:
    """The properties ``skyroute plan`` writes after the metrics (see :func:`route_properties`)."""
    route, metrics = c.route, c.metrics
    assert route is not None
    snaps = [
        {
            "point": names[sn.point],
            "from_lonlat": None if city.projection is None else _lonlat_list(city, sn.from_xy),
            "from_xy": [round(v, 3) for v in sn.from_xy],
            "to_xy": [round(v, 3) for v in sn.to_xy],
            "distance_m": round(sn.distance_m, 3),
        }
        for sn in route.snaps
    ]
    return {
        **{
            f"length_above_{b:g}_m": round(v, 3)
            for b, v in zip(metrics.zone_bounds, metrics.length_above_m, strict=True)
        },
        "planning_time_s": round(route.time_s, 6),
        "planner": f"skyroute {skyroute.__version__}",
        "altitude_m": altitude,
        "bound": dec.bound,
        "min_cell_m": dec.min_cell_m,
        "cost": args.cost,
        "risk_weight": args.risk_weight,
        "refined": route.refined,
        "clearance_m": c.report.clearance_m,
        "snaps": snaps,
        **({} if live is None else {"zones_at": live.at.isoformat(), "zones_applied": list(live.active)}),
    }


def _cli_point_error(exc: InvalidInputError) -> InvalidInputError:
    """A planner's point error in the CLI's words (``--snap`` for the planner's ``snap_m``)."""
    if exc.point is None or exc.reason not in ("obstacle", "no_free_cell") or exc.xy is None:
        return exc
    x, y = exc.xy
    # the planner names the point by its leg: only the first point is ever a leg's start (every
    # other point is checked first as the previous leg's goal)
    name = "start" if exc.point_index == 0 else "goal"
    if exc.reason == "obstacle":
        text = (
            f"{name} ({x!r}, {y!r}) lies in an obstacle cell (zone 0); move it out of the building, "
            "or give --snap (a distance [m]) to move it to the nearest free cell"
        )
    else:
        text = (
            f"{name} ({x!r}, {y!r}) lies in an obstacle cell and no free cell is within "
            f"--snap {exc.snap_m:g} m"
        )
    return InvalidInputError(
        text, point=exc.point, point_index=exc.point_index, reason=exc.reason, xy=exc.xy, snap_m=exc.snap_m
    )


def parse_xy(text: str, *, what: str) -> NDArray[np.float64]:
    """``"X,Y"`` (local metres) -> a (2,) array, finite."""
    parts = [q.strip() for q in str(text).split(",")]
    try:
        x, y = (float(q) for q in parts)
    except ValueError as exc:
        raise InvalidInputError(f"{what} must be X,Y in metres (two numbers), got {text!r}") from exc
    if not (math.isfinite(x) and math.isfinite(y)):
        raise InvalidInputError(f"{what} must be finite, got {text!r}")
    return np.array([x, y])


def _points(city: Any, args: argparse.Namespace) -> tuple[list[str], list[str], list[NDArray[np.float64]]]:
    """(option names, texts, local points) of the start, vias and goal, checked on the map."""
    if (args.start is None) == (args.start_xy is None):
        raise InvalidInputError("give the start with exactly one of --from LAT,LON and --from-xy X,Y")
    if (args.goal is None) == (args.goal_xy is None):
        raise InvalidInputError("give the goal with exactly one of --to LAT,LON and --to-xy X,Y")
    if args.via and args.via_xy:
        raise InvalidInputError("give the waypoints with --via or with --via-xy, not both")
    geo = getattr(city, "projection", None) is not None
    spec = [("--from", args.start, "--from-xy", args.start_xy)]
    spec += [("--via", v, "--via-xy", None) for v in args.via]
    spec += [("--via", None, "--via-xy", v) for v in args.via_xy]
    spec.append(("--to", args.goal, "--to-xy", args.goal_xy))
    names, texts, pts = [], [], []
    for ll_name, ll_text, xy_name, xy_text in spec:
        if ll_text is not None:
            if not geo:
                raise InvalidInputError(
                    f"{ll_name} {ll_text}: {args.map} is in local metres with no geographic reference "
                    f"(RGeoJSON); give {xy_name} X,Y, or --origin LAT,LON for its (0, 0)"
                )
            names.append(ll_name)
            texts.append(ll_text)
            pts.append(to_local_checked(city, parse_latlon(ll_text, what=ll_name), ll_name))
        else:
            xy = parse_xy(xy_text, what=xy_name)
            if not on_map(city, xy):
                x0, y0, x1, y1 = city.extent
                raise InvalidInputError(
                    f"{xy_name} {xy_text} is outside the map area (x {x0:.1f} to {x1:.1f}, "
                    f"y {y0:.1f} to {y1:.1f} m)"
                )
            names.append(xy_name)
            texts.append(xy_text)
            pts.append(xy)
    return names, texts, pts


def _checked_points(
    city: Any, args: argparse.Namespace
) -> tuple[list[str], list[str], list[NDArray[np.float64]]]:
    """:func:`_points`, repeated points refused (what a 3D plan reads its points with)."""
    names, texts, pts = _points(city, args)
    _refuse_repeated_points(names, texts, pts)
    return names, texts, pts


def _lonlat_list(city: Any, xy: Any) -> list[float]:
    lon, lat = (float(v) for v in np.asarray(city.to_lonlat(np.asarray(xy, dtype=float))).reshape(-1)[:2])
    return [round(lon, 8), round(lat, 8)]


def _latlon_text(city: Any, xy: Any) -> str:
    if getattr(city, "projection", None) is None:
        return f"x={float(xy[0]):.2f}, y={float(xy[1]):.2f} m"
    lon, lat = (float(v) for v in np.asarray(city.to_lonlat(np.asarray(xy, dtype=float))).reshape(-1)[:2])
    return f"{lat:.6f},{lon:.6f}"


def _write_stdout(
    fmt: str | None, lonlat: Any, *, altitude: float, props: dict[str, Any], firmware: str, ground: Any
) -> None:
    import json

    from skyroute import export as rx

    fmt = fmt or "geojson"
    if fmt == "geojson":
        doc = rx.route_geojson(lonlat, altitude_m=altitude, properties=props, ground=ground)
        text = json.dumps(doc, indent=1)
    elif fmt == "plan":
        text = json.dumps(rx.route_plan(lonlat, altitude_m=altitude, firmware=firmware), indent=1)  # type: ignore[arg-type]
    elif fmt == "kml":
        text = rx.route_kml(lonlat, altitude_m=altitude, properties=props)
    else:
        text = rx.route_gpx(lonlat, altitude_m=altitude, properties=props, ground=ground)
    sys.stdout.write(text if text.endswith("\n") else text + "\n")


def _explain_no_route(
    city: Any, pts: list[NDArray[np.float64]], names: list[str], texts: list[str], *, snapped: bool
) -> NoRouteError:
    """The planner found no route: say which point is shut in, and by what (exact geometry)."""
    from skyroute.route.enclosure import find_enclosure

    found = find_enclosure(np.array(pts), city)
    legs = " -> ".join(f"{n} {t}" for n, t in zip(names, texts, strict=True))
    if found is None:
        moved = "; or a point --snap moved lies in a yard enclosed by buildings" if snapped else ""
        return NoRouteError(
            f"no route {legs}: the free space joins the points, but only through gaps narrower than the "
            f"decomposition's cells; give a smaller --min-cell (or a smaller --clearance){moved}"
        )
    labelled = [f"{n} {t}" for n, t in zip(names, texts, strict=True)]
    return NoRouteError(f"no route: {labelled[found.point]} {found.describe(labelled)}")


def cmd_plan(args: argparse.Namespace, progress: Progress) -> int:
    if args.output is None and args.format is not None:
        raise InvalidInputError(f"--format {args.format} needs -o FILE (or -o - for standard output)")
    if args.output is not None:
        check_output_path(args.output, inputs=[args.map, args.restrictions])
        _check_output_format(args.output, args.format)
    within_s = timed.check_intent_options(args)
    schedule = timed.schedule_from_args(args)
    if args.intents and is_saved_build(args.map):
        raise InvalidInputError(f"{args.map} is a saved build; --intents needs the building map")
    if level_cli.plans_levels(args):  # 3D routes over flight levels (issue 24)
        return level_cli.cmd_plan_levels(
            args, progress, points=_checked_points, schedule=schedule, depart_within_s=within_s
        )
    try:
        city, dec, live = load_map_with_airspace(args, progress, decompose=not args.intents)
    except OpenSkyError as exc:
        return _plan_open_sky(args, exc, schedule)
    index = None
    if args.intents:
        index = timed.intent_index(args, city)  # malformed intents: exit 2 before any planning
        live = timed.intent_airspace(args, city, live, schedule)
        dec = live.decomposition
    names, texts, pts = _points(city, args)
    _refuse_repeated_points(names, texts, pts)
    if args.output is not None and getattr(city, "projection", None) is None:
        raise InvalidInputError(
            f"{args.map} has no geographic reference (RGeoJSON, local metres): give --origin LAT,LON "
            "(where x = y = 0 lies) to write the route as a lon/lat file"
        )
    if live is not None:
        refuse_points_in_zones(live, pts, names, texts)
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
        print(heights, file=sys.stderr if args.output == "-" else sys.stdout)
    refine = not args.no_refine and not args.no_smooth and args.cost == "objective"
    georeferenced = getattr(city, "projection", None) is not None
    altitude = float(getattr(city, "altitude_m", None) or args.altitude)

    def tail(c: CheckedRoute) -> dict[str, Any]:
        return _tail_properties(c, names, city, args, dec, altitude=altitude, live=live)

    try:
        if index is not None:  # planned around others' intents, then the same checked step as every route
            checked = timed.deconflicted_checked(
                args,
                city,
                live,
                index,
                pts,
                names,
                schedule,
                altitude_m=altitude,
                depart_within_s=within_s,
                tail=tail,
                verify=lambda way: verify_or_refuse(way, city),
            )
        else:
            planner = skyroute.Planner(
                dec,
                cost=args.cost,
                risk_weight=args.risk_weight,
                field=city.field,
                refine=refine,
                landmarks=_build_landmarks(city, dec, risk_weight=args.risk_weight, cost=args.cost),
            )
            checked = checked_route(
                planner,
                pts,
                against=city,
                names=names,
                smooth=not args.no_smooth,
                snap_m=args.snap,
                suboptimality=args.suboptimality,
                zones=live,
                verify=lambda way: verify_or_refuse(way, city),
                tail=tail,
                schedule=schedule,
                altitude_m=altitude,
            )
    except InvalidInputError as exc:
        raise _cli_point_error(exc) from exc
    except NoRouteError as exc:
        if exc.leg is None:  # the zone check refused the route
            raise
        raise _explain_no_route(city, pts, names, texts, snapped=args.snap is not None) from exc
    route, report, metrics, waypoints = checked.route, checked.report, checked.metrics, checked.waypoints_m
    assert route is not None
    lonlat = checked.waypoints_lonlat if georeferenced else None
    for sn in route.snaps:
        print(
            f"snapped {names[sn.point]} {texts[sn.point]} by {sn.distance_m:.2f} m out of an obstacle cell, "
            f"to {_latlon_text(city, sn.to_xy)}",
            file=sys.stderr,
        )
    if live is not None and not args.quiet:
        check = checked.zone_check
        print(
            f"zones at {live.at.isoformat()}: {len(live.active)} apply"
            + (f" ({', '.join(live.active)})" if live.active else "")
            + "".join(f"; crosses conditional zone {a.zone!r}" for a in check.advisories),
            file=sys.stderr if args.output == "-" else sys.stdout,
        )
    props = dict(checked.properties)
    altitude = float(props["altitude_m"])
    if getattr(city, "summary", None) is not None and callable(city.summary):
        s = city.summary()
        if s.get("unknown_heights"):
            props["unknown_heights"] = int(s["unknown_heights"])
            props["unknown_height"] = s.get("unknown_height")
    # a saved build keeps its field's geometry, the footprints already grown by the map's clearance:
    # the clearance is verified and measured to those grown obstacles (say so)
    saved = getattr(city, "summary", None)
    grown_m = float(saved.get("clearance_m") or 0.0) if isinstance(saved, dict) else 0.0
    to_what = "obstacle"
    if grown_m > 0 and report.clearance_m == 0:
        props["obstacles_grown_m"] = grown_m
        to_what = f"obstacle grown by the build's {grown_m:g} m clearance"
    if not args.quiet:
        print(
            f"route: {len(waypoints)} waypoints, {metrics.length_m:.1f} m, peak risk "
            f"{metrics.peak_risk:.3f}, cumulative risk {metrics.cumulative_risk:.2f}, "
            f"{route.time_s * 1e3:.1f} ms; verified clearance {report.min_clearance_m:.2f} m to the nearest "
            f"{to_what} (required {report.clearance_m:g} m)",
            file=sys.stderr if args.output == "-" else sys.stdout,
        )
    if args.output:
        if lonlat is None:
            raise InvalidInputError(
                f"{args.map} has no geographic reference (RGeoJSON, local metres): routes on it "
                "cannot be written as lon/lat files"
            )
        if args.format == "intent":
            timed.write_intent(args, checked.timed, city.projection)
        else:
            _emit(args, lonlat, altitude=altitude, props=props)
    return EXIT_OK


def _ground(args: argparse.Namespace) -> Any:
    """The take-off ground's elevations: ``--home-elevation`` (or ``--ground-amsl``), ``--ground-wgs84``."""
    from skyroute.airspace import Ground

    home, amsl = getattr(args, "home_elevation", None), getattr(args, "ground_amsl", None)
    if home is not None and amsl is not None and home != amsl:
        raise InvalidInputError(
            f"--home-elevation {home:g} and --ground-amsl {amsl:g} disagree; both are the take-off "
            "ground's elevation above mean sea level: give one"
        )
    return Ground(amsl_m=home if home is not None else amsl, wgs84_m=getattr(args, "ground_wgs84", None))


def _check_output_format(output: str, fmt: str | None) -> None:
    """Refuse, before any planning, an ``-o`` whose extension names no format when ``--format`` is absent."""
    from pathlib import Path

    from skyroute.export import EXTENSIONS

    if fmt is not None or output == "-" or Path(output).suffix.lower() in EXTENSIONS:
        return
    raise InvalidInputError(
        f"-o {output}: cannot tell the route format from the extension {Path(output).suffix!r}; name the "
        f"file {', '.join(EXTENSIONS)}, or give --format geojson|plan|kml|gpx"
    )


def _emit(
    args: argparse.Namespace, lonlat: NDArray[np.float64], *, altitude: float, props: dict[str, Any]
) -> None:
    """Write the verified route to ``-o`` (atomically) or to standard output (``-o -``)."""
    from skyroute.export import MissionOptions, write_route

    ground = _ground(args)
    if args.output == "-":
        _write_stdout(
            args.format, lonlat, altitude=altitude, props=props, firmware=args.firmware, ground=ground
        )
        return
    write_route(
        args.output,
        lonlat,
        format=args.format,
        altitude_m=altitude,
        properties=props,
        mission=MissionOptions(firmware=args.firmware),
        ground=ground,
    )
    if not args.quiet:
        print(f"wrote {args.output}")


def _build_landmarks(city: Any, dec: Any, *, risk_weight: float, cost: str) -> Any:
    """A saved build's landmarks for a planner on its decomposition at ``risk_weight`` and ``cost``, or None.

    See :meth:`~skyroute.build.SavedBuild.landmarks_for` (it logs why it gives none).
    """
    from skyroute.build import SavedBuild

    if not isinstance(city, SavedBuild) or dec is not city.decomposition:
        return None
    return city.landmarks_for(risk_weight, cost=cost)


def _refuse_repeated_points(names: list[str], texts: list[str], pts: list[NDArray[np.float64]]) -> None:
    for i in range(1, len(pts)):
        if np.array_equal(pts[i], pts[i - 1]):
            raise InvalidInputError(
                f"{names[i - 1]} and {names[i]} are the same point ({texts[i]}); a route needs two "
                "different points"
            )


@dataclasses.dataclass(frozen=True)
class _OpenSky:
    """The area of a map where nothing blocks at the altitude (from :class:`~skyroute.OpenSkyError`)."""

    projection: Any
    extent: tuple[float, float, float, float]
    radius_m: float | None

    def to_local(self, lonlat: Any) -> NDArray[np.float64]:
        return np.asarray(self.projection.to_local(lonlat), dtype=float)

    def to_lonlat(self, xy: Any) -> NDArray[np.float64]:
        return np.asarray(self.projection.to_lonlat(xy), dtype=float)


def _plan_open_sky(args: argparse.Namespace, exc: OpenSkyError, schedule: Any) -> int:
    """No building reaches the altitude: the straight route through the points, checked and written.

    The map's area (its clip circle or its extent) is convex, so a straight leg between two
    points inside it stays inside it; nothing inside it blocks at the altitude (load_city
    found no building reaching it, unknown heights included under the active policy).
    """
    from skyroute.route.checked import schedule_properties
    from skyroute.route.schedule import TimedRoute

    a = exc.area
    if getattr(args, "zones", None) or getattr(args, "intents", None):
        # around the zones or others' intents alone: the one-level stack of issue 24
        within = timed.check_intent_options(args)
        return level_cli.plan_open_sky_zones(
            args, a["altitude_m"], points=_checked_points, schedule=schedule, depart_within_s=within
        )
    sky = _OpenSky(a["projection"], tuple(a["extent"]), a["radius_m"])  # type: ignore[arg-type]
    names, texts, pts = _points(sky, args)
    _refuse_repeated_points(names, texts, pts)
    lonlat = np.round(sky.to_lonlat(np.array(pts)), 8)
    waypoints = sky.to_local(lonlat)
    outside = [i for i, xy in enumerate(waypoints) if not on_map(sky, xy)]
    if outside:  # rounding moved a point on the area's edge out of it
        raise UnsafeRouteError(
            f"route refused: {names[outside[0]]} {texts[outside[0]]} lies on the map's edge"
        )
    length = float(np.hypot(*np.diff(waypoints, axis=0).T).sum())
    tallest = (
        f"the tallest of its {a['buildings']} buildings is {a['tallest_m']:g} m ({a['tallest_id']})"
        if a.get("tallest_m") is not None
        else f"none of its {a['buildings']} buildings has a known height"
    )
    altitude = float(a["altitude_m"])  # type: ignore[arg-type]
    out = sys.stderr if args.output == "-" else sys.stdout
    if not args.quiet:
        print(
            f"open sky: no building in {args.map} reaches {altitude:g} m ({tallest}); "
            "the straight route is clear",
            file=out,
        )
        print(f"route: {len(waypoints)} waypoints, {length:.1f} m, straight (open sky)", file=out)
    props = {
        "length_m": round(length, 3), "peak_risk": 0.0, "cumulative_risk": 0.0, "open_sky": True,
        "planner": f"skyroute {skyroute.__version__}", "altitude_m": altitude,
        "clearance_m": float(getattr(args, "clearance", None) or DEFAULT_CLEARANCE_M),
        "tallest_building_m": a.get("tallest_m"), "snaps": [],
    }  # fmt: skip
    flight = TimedRoute.of(waypoints, schedule, altitude_m=altitude)
    props.update(schedule_properties(flight))
    if args.output and args.format == "intent":
        timed.write_intent(args, flight, sky.projection)
    elif args.output:
        _emit(args, lonlat, altitude=altitude, props=props)
    return EXIT_OK
