"""``skyroute plan --levels``: a 3D route over a stack of flight levels (issue 24).

The route takes off at ``--from``, cruises at one or more of the levels and lands at ``--to``; it
is verified exactly in 3D (:func:`~skyroute.route.verify3d.verify_route_3d`, exit 4 and nothing
written on a violation) and written with an altitude per waypoint
(:mod:`skyroute.export.route3d`).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

import skyroute
from skyroute._errors import InvalidInputError, NoRouteError
from skyroute.cli.common import (
    EXIT_OK,
    Progress,
    _option,
    is_saved_build,
    nonnegative_arg,
    parse_latlon,
    read_cli_zones,
    with_origin,
)
from skyroute.graph.vertical import DEFAULT_VERTICAL_COST, VerticalCost
from skyroute.map.level import DEFAULT_LEVELS_M, FlightLevels, parse_levels

__all__ = ["add_level_options", "cmd_build_levels", "cmd_plan_levels", "vertical_cost"]


def add_level_options(p: argparse.ArgumentParser, *, planning: bool = True) -> None:
    """``--levels`` and, for ``planning``, ``--climb-cost`` and ``--descent-cost`` (plan, build)."""
    default = ",".join(f"{z:g}" for z in DEFAULT_LEVELS_M)
    if not planning:
        p.add_argument(
            "--levels", default=None, metavar="M,M,...",
            help="build every flight level of this stack [m above ground], e.g. 30,60,90, instead of "
                 f"one --altitude ('default' is {default}); plan on it with skyroute plan (3D routes)",
        )  # fmt: skip
        return
    p.add_argument(
        "--levels", default=None, metavar="M,M,...",
        help="plan in 3D over these flight levels [m above ground], e.g. 30,60,90 (instead of "
             f"--altitude; the route may change level; 'default' is {default}); it takes off at the "
             "start and lands at the goal",
    )  # fmt: skip
    p.add_argument(
        "--climb-cost", type=nonnegative_arg("--climb-cost"), default=None, metavar="C",
        help="with --levels: metres of level flight one metre climbed costs (default "
             f"{DEFAULT_VERTICAL_COST.climb_cost:.2f}, from a multirotor energy model, docs/levels.md)",
    )  # fmt: skip
    p.add_argument(
        "--descent-cost", type=nonnegative_arg("--descent-cost"), default=None, metavar="C",
        help="with --levels: the same per metre descended "
             f"(default {DEFAULT_VERTICAL_COST.descent_cost:.2f})",
    )  # fmt: skip


def vertical_cost(args: argparse.Namespace) -> VerticalCost:
    """The climb and descent costs of ``--climb-cost`` / ``--descent-cost`` (defaults: the energy model)."""
    climb, descent = getattr(args, "climb_cost", None), getattr(args, "descent_cost", None)
    if climb is None and descent is None:
        return DEFAULT_VERTICAL_COST
    return VerticalCost(
        climb_cost=DEFAULT_VERTICAL_COST.climb_cost if climb is None else climb,
        descent_cost=DEFAULT_VERTICAL_COST.descent_cost if descent is None else descent,
    )


def _stack(args: argparse.Namespace) -> FlightLevels:
    text = str(args.levels).strip()
    return FlightLevels() if text == "default" else parse_levels(text)


def _refuse_unsupported(args: argparse.Namespace, *, from_altitude: bool) -> None:
    given = []
    if not from_altitude and getattr(args, "altitude", None) is not None:
        raise InvalidInputError("give --altitude (one level) or --levels (a stack), not both")
    for name, flag in (("band", "--band"), ("snap", "--snap")):
        if getattr(args, name, None) is not None:
            given.append(flag)
    if getattr(args, "via", None) or getattr(args, "via_xy", None):
        given.append("--via")
    if getattr(args, "cost", "objective") != "objective":
        given.append(f"--cost {args.cost}")
    if getattr(args, "suboptimality", 0.0):
        given.append("--suboptimality")
    if given:
        what = "plans around --zones where nothing reaches --altitude" if from_altitude else "--levels plans"
        raise InvalidInputError(f"{what} do not take {', '.join(given)} (yet); drop it")


def cmd_plan_levels(
    args: argparse.Namespace, progress: Progress | None, *, levels: FlightLevels | None = None
) -> int:
    """Plan, verify and write a 3D route (``skyroute plan --levels``; ``levels`` overrides the option)."""
    from skyroute.cli.plan import _points, _refuse_repeated_points
    from skyroute.decomposition.level_build import is_level_build, load_level_build
    from skyroute.export.route3d import route3d_document, write_route_3d
    from skyroute.map.geozone import Ground
    from skyroute.route.level_planner import LevelPlanner
    from skyroute.route.verify3d import evaluate_route_3d, verify_route_3d

    _refuse_unsupported(args, from_altitude=levels is not None)
    path = str(args.map)
    ground = Ground(amsl_m=getattr(args, "ground_amsl", None), wgs84_m=getattr(args, "ground_wgs84", None))
    build = None
    if is_saved_build(path) and is_level_build(path):
        build = _open_level_build(args, path, load_level_build)
        air, zones, stack, city = build.airspace, [], build.airspace.levels, build.airspace.city
    elif is_saved_build(path):
        raise InvalidInputError(
            f"{path} is a saved build of one altitude; --levels needs the map file, or a build made "
            "with skyroute build --levels"
        )
    else:
        stack = levels if levels is not None else _stack(args)
        air, zones = _level_airspace(args, path, stack, ground)
        city = air.city
    names, texts, pts = _points(city, args)
    _refuse_repeated_points(names, texts, pts)
    if args.output is not None and city.projection is None:
        raise InvalidInputError(
            f"{path} has no geographic reference (RGeoJSON, local metres): give --origin LAT,LON "
            "(where x = y = 0 lies) to write the route as a lon/lat file"
        )
    out = sys.stderr if args.output == "-" else sys.stdout
    quiet = bool(getattr(args, "quiet", False))
    if not quiet:
        print(air.summary_text(), file=out)
    update = progress.levels("decomposing levels") if progress is not None else None
    planner = LevelPlanner(
        air, min_cell_m=build.min_cell_m if build is not None else _option(args, "min_cell"),
        bound=_option(args, "bound"), risk_weight=args.risk_weight, vertical=vertical_cost(args),
        max_memory_bytes=_option(args, "max_memory"), progress=update,
        decompositions=None if build is None else build.decompositions,
    )  # fmt: skip
    smooth = not args.no_smooth
    refine = smooth and not args.no_refine
    try:
        route = planner.plan(pts[0], pts[-1], smooth=smooth, refine=refine)
    except NoRouteError as exc:
        raise NoRouteError(f"no route {names[0]} {texts[0]} -> {names[-1]} {texts[-1]}: {exc}") from exc
    except InvalidInputError as exc:
        label = {"start": f"{names[0]} {texts[0]}", "goal": f"{names[-1]} {texts[-1]}"}
        msg = str(exc)
        for key, text in label.items():
            if msg.startswith(key + " ("):
                msg = text + msg[msg.index(")") + 1 :]
        raise InvalidInputError(msg) from exc
    # what is written is what is verified: rounded to 1e-8 degrees and projected back
    w = np.asarray(route.waypoints)
    lonlat = None
    if city.projection is not None:
        lonlat = np.round(np.asarray(city.to_lonlat(w[:, :2]), dtype=float), 8)
        w = np.column_stack([np.asarray(city.to_local(lonlat), dtype=float), w[:, 2]])
    report = verify_route_3d(w, air)
    to_lonlat = city.to_lonlat if city.projection is not None else None
    report.raise_for_violations(what="route", to_lonlat=to_lonlat)
    import dataclasses

    checked = dataclasses.replace(route, waypoints=w)
    metrics = evaluate_route_3d(checked, air)
    vc = planner.vertical
    props: dict[str, Any] = {
        **metrics.properties(),
        "planning_time_s": round(route.time_s, 6),
        "planner": f"skyroute {skyroute.__version__}",
        "flight_levels_m": list(stack.altitudes_m),
        "bound": planner.decompositions[0].bound,
        "min_cell_m": float(planner.decompositions[0].min_cell_m),
        "cost": "objective",
        "risk_weight": args.risk_weight,
        "climb_cost": round(vc.climb_cost, 6),
        "descent_cost": round(vc.descent_cost, 6),
        "refined": refine,
        "clearance_m": report.clearance_m,
        "search_cost": round(route.cost, 3),
    }
    if zones:
        props["zones_at"] = None if air.at is None else air.at.isoformat()
        props["zones_applied"] = sorted({z for zs in air.zones_applied for z in zs})
    if not quiet:
        levels_flown = "/".join(f"{z:g}" for z in route.levels_m)
        print(
            f"route: {len(w)} waypoints, {metrics.length_m:.1f} m at {levels_flown} m, climb "
            f"{metrics.climb_m:.0f} m, descent {metrics.descent_m:.0f} m, J {metrics.objective:.1f}, "
            f"peak risk {metrics.peak_risk:.3f}, {route.time_s * 1e3:.1f} ms; verified 3D clearance "
            f"{report.min_clearance_m:.2f} m (required {report.clearance_m:g} m)",
            file=out,
        )
    if args.output:
        assert lonlat is not None
        from skyroute.export import MissionOptions

        mission = MissionOptions(firmware=args.firmware)
        amsl = getattr(args, "home_elevation", None)
        g_out = Ground(amsl_m=amsl if amsl is not None else ground.amsl_m, wgs84_m=ground.wgs84_m)
        if args.output == "-":
            text = route3d_document(args.format or "geojson", lonlat, w[:, 2], properties=props,
                                    mission=mission, ground=g_out)  # fmt: skip
            sys.stdout.write(text)
        else:
            write_route_3d(args.output, lonlat, w[:, 2], format=args.format, properties=props,
                           mission=mission, ground=g_out)  # fmt: skip
            if not quiet:
                print(f"wrote {args.output}")
    return EXIT_OK


def _level_airspace(
    args: argparse.Namespace, path: str, stack: FlightLevels, ground: Any
) -> tuple[Any, list[Any]]:
    """The map file's airspace at every level of ``stack`` (``--zones`` applied), and the zones."""
    from skyroute.map.level_airspace import level_airspace, load_city_levels

    clearance = float(_option(args, "clearance"))
    stack.check_clearance(clearance)
    center = parse_latlon(args.center, what="--center") if getattr(args, "center", None) else None
    if center is not None and getattr(args, "radius", None) is None:
        raise InvalidInputError("--center needs --radius (the clip circle's radius [m])")
    city = load_city_levels(
        path, levels=stack, clearance_m=clearance, center=center, radius_m=getattr(args, "radius", None),
        repulsion=_option(args, "repulsion"), restrictions=getattr(args, "restrictions", None),
        unknown_height=_option(args, "unknown_height"),
    )  # fmt: skip
    if getattr(args, "origin", None) is not None:
        city = with_origin(city, args.origin, path=path)
    zones = read_cli_zones(args)
    air = level_airspace(
        city, stack, zones=zones, at=getattr(args, "at", None), ground=ground,
        authorisations=getattr(args, "authorisation", None) or (), repulsion=_option(args, "repulsion"),
    )  # fmt: skip
    return air, zones


_BUILD_FIXED = (
    ("altitude", "--altitude"), ("band", "--band"), ("center", "--center"), ("radius", "--radius"),
    ("restrictions", "--restrictions"), ("repulsion", "--repulsion"), ("min_cell", "--min-cell"),
    ("bound", "--bound"), ("unknown_height", "--unknown-height"), ("clearance", "--clearance"),
    ("origin", "--origin"),
)  # fmt: skip


def _open_level_build(args: argparse.Namespace, path: str, load: Any) -> Any:
    """A level build for planning; the options it fixes are refused (as for a one-level build)."""
    given = [flag for name, flag in _BUILD_FIXED if getattr(args, name, None) is not None]
    if getattr(args, "levels", None) is not None:
        given.append("--levels")
    if getattr(args, "zones", None):
        given.append("--zones")
    if given:
        raise InvalidInputError(
            f"{path} is a saved level build: its map, levels, zones and decompositions are fixed when it "
            f"is built, so {', '.join(given)} cannot be applied; drop them, or plan on the map file"
        )
    return load(path)


def cmd_build_levels(args: argparse.Namespace, progress: Progress | None) -> int:
    """``skyroute build --levels``: decompose every level once and save them (a level build)."""
    import time

    from skyroute.decomposition.level_build import save_level_build
    from skyroute.map.geozone import Ground
    from skyroute.route.level_planner import LevelPlanner

    if getattr(args, "altitude", None) is not None:
        raise InvalidInputError("give --altitude (one level) or --levels (a stack), not both")
    if getattr(args, "band", None) is not None:
        raise InvalidInputError("--levels builds do not take --band; every level is one altitude")
    path = str(args.map)
    if is_saved_build(path):
        raise InvalidInputError(f"{path} is already a saved build; give a map file")
    t0 = time.perf_counter()
    stack = _stack(args)
    ground = Ground(amsl_m=getattr(args, "ground_amsl", None), wgs84_m=getattr(args, "ground_wgs84", None))
    air, _ = _level_airspace(args, path, stack, ground)
    update = progress.levels("decomposing levels") if progress is not None else None
    planner = LevelPlanner(
        air, min_cell_m=_option(args, "min_cell"), bound=_option(args, "bound"),
        max_memory_bytes=_option(args, "max_memory"), progress=update,
    )  # fmt: skip
    save_level_build(args.output, air, planner.decompositions)
    if not getattr(args, "quiet", False):
        leaves = sum(len(d) for d in planner.decompositions)
        print(air.summary_text())
        print(
            f"saved {args.output}: levels {stack.text()} m, {leaves} leaves, {planner.graph.transitions} "
            f"transitions; {time.perf_counter() - t0:.2f} s"
        )
    return EXIT_OK
