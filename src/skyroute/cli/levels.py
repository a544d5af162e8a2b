"""``skyroute plan --levels``: a 3D route over a stack of flight levels (issue 24).

The route takes off at ``--from``, cruises at one or more of the levels and lands at ``--to``; it
is verified exactly in 3D (:func:`~skyroute.route.verify3d.verify_route_3d`, exit 4 and nothing
written on a violation) and written with an altitude per waypoint
(:mod:`skyroute.export.route3d`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

import skyroute
from skyroute._errors import InvalidInputError, NoRouteError, UnsafeRouteError
from skyroute.cli.common import (
    EXIT_OK,
    Progress,
    _option,
    check_output_path,
    is_saved_build,
    nonnegative_arg,
    parse_latlon,
    read_cli_zones,
    with_origin,
)
from skyroute.graph.cost import DEFAULT_RISK_WEIGHT
from skyroute.graph.vertical import DEFAULT_VERTICAL_COST, VerticalCost
from skyroute.map.level import DEFAULT_LEVELS_M, FlightLevels, parse_levels

__all__ = [
    "BATCH_STATUS_COLUMNS",
    "add_level_options",
    "cmd_build_levels",
    "cmd_plan_levels",
    "plan_open_sky_zones",
    "plans_levels",
    "run_batch_levels",
    "vertical_cost",
]


def add_level_options(p: argparse.ArgumentParser, *, planning: bool = True, profile: bool = False) -> None:
    """``--levels``; for ``planning`` ``--climb-cost`` and ``--descent-cost``; ``--profile`` (plan)."""
    default = ",".join(f"{z:g}" for z in DEFAULT_LEVELS_M)
    if not planning:
        p.add_argument(
            "--levels",
            default=None,
            metavar="M,M,...",
            help="build every flight level of this stack [m above ground], e.g. 30,60,90, instead of "
            f"one --altitude ('default' is {default}); plan on it with skyroute plan (3D routes)",
        )
        return
    p.add_argument(
        "--levels",
        default=None,
        metavar="M,M,...",
        help="plan in 3D over these flight levels [m above ground], e.g. 30,60,90 (instead of "
        f"--altitude; the route may change level; 'default' is {default}); it takes off at the "
        "start and lands at the goal",
    )
    p.add_argument(
        "--climb-cost",
        type=nonnegative_arg("--climb-cost"),
        default=None,
        metavar="C",
        help="with --levels: metres of level flight one metre climbed costs (default "
        f"{DEFAULT_VERTICAL_COST.climb_cost:.2f}, from a multirotor energy model, docs/levels.md)",
    )
    p.add_argument(
        "--descent-cost",
        type=nonnegative_arg("--descent-cost"),
        default=None,
        metavar="C",
        help="with --levels: the same per metre descended "
        f"(default {DEFAULT_VERTICAL_COST.descent_cost:.2f})",
    )
    if not profile:
        return
    p.add_argument(
        "--profile",
        default=None,
        metavar="FIG",
        help="with --levels: also draw the route's altitude profile (altitude against distance, the "
        "buildings under it) to FIG (.png, .svg or .pdf; needs skyroute[viz])",
    )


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


def plans_levels(args: argparse.Namespace) -> bool:
    """Whether ``skyroute plan`` plans a 3D route: ``--levels`` given, or MAP is a level build."""
    from skyroute.decomposition.level_build import is_level_build

    path = str(args.map)
    levels = getattr(args, "levels", None) is not None or (is_saved_build(path) and is_level_build(path))
    if not levels and getattr(args, "profile", None) is not None:
        raise InvalidInputError("--profile draws a 3D route's altitude profile: plan with --levels")
    return levels


_PROFILE_FORMATS = ("png", "svg", "pdf")


def _check_profile(args: argparse.Namespace) -> str | None:
    """``--profile``'s format (from its extension), its path checked; None without it."""
    from pathlib import Path

    path = getattr(args, "profile", None)
    if path is None:
        return None
    fmt = Path(path).suffix.lower().lstrip(".")
    if fmt not in _PROFILE_FORMATS:
        raise InvalidInputError(f"--profile {path}: give a .png, .svg or .pdf file name")
    check_output_path(path, inputs=[str(args.map), getattr(args, "output", None)], what="--profile")
    import skyroute.viz  # noqa: F401  (MissingDependencyError naming the viz extra, before planning)

    return fmt


def _write_profile(path: str, fmt: str, route: Any, airspace: Any, title: str) -> None:
    """The altitude profile figure of ``route``, written atomically."""
    from skyroute.common.atomic import atomic_write
    from skyroute.viz.profile import profile_figure

    fig = profile_figure(route, airspace, title=title)
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format=fmt, dpi=150)


PointsOf = Callable[[Any, argparse.Namespace], tuple[list[str], list[str], list[Any]]]
"""``(map, args) -> (option names, texts, local points)`` of a plan's points, checked on the map."""


def cmd_plan_levels(
    args: argparse.Namespace,
    progress: Progress | None,
    *,
    points: PointsOf,
    levels: FlightLevels | None = None,
    schedule: Any = None,
    depart_within_s: float = 0.0,
) -> int:
    """Plan, verify and write a 3D route (``skyroute plan --levels``; ``levels`` overrides the option).

    ``points`` reads the start and goal of ``args`` on the map (``skyroute plan``'s own reader).
    Given a :class:`~skyroute.route.schedule.Schedule` the route is timed (every output carries
    the times); with ``--intents`` it is deconflicted
    (:func:`~skyroute.airspace.level_deconflict.deconflict_levels`: level change, detour, later
    departure within ``depart_within_s`` [s]) and ``--format intent`` writes its own intent.
    """
    from skyroute.cli import timed
    from skyroute.decomposition.level_build import is_level_build, load_level_build
    from skyroute.export.route3d import route3d_document, write_route_3d
    from skyroute.map.geozone import Ground
    from skyroute.route.level_planner import LevelPlanner

    _refuse_unsupported(args, from_altitude=levels is not None)
    profile = _check_profile(args)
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
    names, texts, pts = points(city, args)
    index = None
    if getattr(args, "intents", None):  # malformed intents: exit 2 before any decomposition
        if city.projection is None:
            raise InvalidInputError(f"--intents needs a map with a geographic reference: {path}")
        index = timed.intent_index(args, city)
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
        air,
        min_cell_m=build.min_cell_m if build is not None else _option(args, "min_cell"),
        bound=_option(args, "bound"),
        risk_weight=args.risk_weight,
        vertical=vertical_cost(args),
        max_memory_bytes=_option(args, "max_memory"),
        progress=update,
        decompositions=None if build is None else build.decompositions,
    )
    smooth = not args.no_smooth
    refine = smooth and not args.no_refine
    vc = planner.vertical
    tail: dict[str, Any] = {
        "planner": f"skyroute {skyroute.__version__}",
        "flight_levels_m": list(stack.altitudes_m),
        "bound": planner.decompositions[0].bound,
        "min_cell_m": float(planner.decompositions[0].min_cell_m),
        "cost": "objective",
        "risk_weight": args.risk_weight,
        "climb_cost": round(vc.climb_cost, 6),
        "descent_cost": round(vc.descent_cost, 6),
        "refined": refine,
        "clearance_m": air.clearance_m,
    }
    try:  # the one checked-route step: plan -> round -> verify in 3D -> metrics -> properties
        checked = timed.checked_level_flight(
            args,
            planner,
            index,
            pts,
            [names[0], names[-1]],
            schedule,
            smooth=smooth,
            refine=refine,
            tail=tail,
            depart_within_s=depart_within_s,
        )
    except NoRouteError as exc:
        if getattr(exc, "conflicts", None) is not None:  # a ConflictError: its one line names the intents
            raise
        raise NoRouteError(f"no route {names[0]} {texts[0]} -> {names[-1]} {texts[-1]}: {exc}") from exc
    except InvalidInputError as exc:
        if exc.point_index is None or exc.detail is None:
            raise
        i = 0 if exc.point_index == 0 else len(names) - 1
        raise InvalidInputError(f"{names[i]} {texts[i]}: {exc.detail}") from exc
    route, report, metrics = checked.route, checked.report, checked.metrics
    w, lonlat = checked.waypoints_m, checked.waypoints_lonlat
    props: dict[str, Any] = {**checked.properties, "planning_time_s": round(route.time_s, 6)}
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
    if args.output and args.format == "intent":
        timed.write_intent(args, checked.timed, city.projection)
    elif args.output:
        assert lonlat is not None
        from skyroute.export import MissionOptions

        mission = MissionOptions(firmware=args.firmware)
        amsl = getattr(args, "home_elevation", None)
        g_out = Ground(amsl_m=amsl if amsl is not None else ground.amsl_m, wgs84_m=ground.wgs84_m)
        if args.output == "-":
            text = route3d_document(
                args.format or "geojson", lonlat, w[:, 2], properties=props, mission=mission, ground=g_out
            )
            sys.stdout.write(text)
        else:
            write_route_3d(
                args.output,
                lonlat,
                w[:, 2],
                format=args.format,
                properties=props,
                mission=mission,
                ground=g_out,
            )
            if not quiet:
                print(f"wrote {args.output}")
    if profile is not None:
        title = f"{names[0]} {texts[0]} -> {names[-1]} {texts[-1]}"
        _write_profile(args.profile, profile, route, air, title)
        if not quiet:
            print(f"wrote {args.profile}", file=out)
    return EXIT_OK


def plan_open_sky_zones(
    args: argparse.Namespace,
    altitude_m: Any,
    *,
    points: PointsOf,
    schedule: Any = None,
    depart_within_s: float = 0.0,
) -> int:
    """``skyroute plan --altitude M --zones Z`` (or ``--intents``) on a map where no building reaches
    M: a stack of one.

    The zones (and others' intents) alone are the obstacles (issue 24: a level where nothing
    blocks is still a level); timed by ``schedule``, deconflicted within ``depart_within_s`` [s].
    """
    return cmd_plan_levels(
        args,
        None,
        points=points,
        levels=FlightLevels.single(float(altitude_m)),
        schedule=schedule,
        depart_within_s=depart_within_s,
    )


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
        path,
        levels=stack,
        clearance_m=clearance,
        center=center,
        radius_m=getattr(args, "radius", None),
        repulsion=_option(args, "repulsion"),
        restrictions=getattr(args, "restrictions", None),
        unknown_height=_option(args, "unknown_height"),
    )
    if getattr(args, "origin", None) is not None:
        city = with_origin(city, args.origin, path=path)
    zones = read_cli_zones(args)
    air = level_airspace(
        city,
        stack,
        zones=zones,
        at=getattr(args, "at", None),
        ground=ground,
        authorisations=getattr(args, "authorisation", None) or (),
        repulsion=_option(args, "repulsion"),
    )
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
    if getattr(args, "landmarks", 0) or getattr(args, "risk_weight", None) is not None:
        raise InvalidInputError("--levels builds do not take --landmarks or --risk-weight (yet)")
    path = str(args.map)
    if is_saved_build(path):
        raise InvalidInputError(f"{path} is already a saved build; give a map file")
    check_output_path(args.output, inputs=[path, getattr(args, "restrictions", None)])
    t0 = time.perf_counter()
    stack = _stack(args)
    ground = Ground(amsl_m=getattr(args, "ground_amsl", None), wgs84_m=getattr(args, "ground_wgs84", None))
    air, _ = _level_airspace(args, path, stack, ground)
    update = progress.levels("decomposing levels") if progress is not None else None
    planner = LevelPlanner(
        air,
        min_cell_m=_option(args, "min_cell"),
        bound=_option(args, "bound"),
        max_memory_bytes=_option(args, "max_memory"),
        progress=update,
    )
    save_level_build(args.output, air, planner.decompositions)
    if not getattr(args, "quiet", False):
        leaves = sum(len(d) for d in planner.decompositions)
        print(air.summary_text())
        print(
            f"saved {args.output}: levels {stack.text()} m, {leaves} leaves, {planner.graph.transitions} "
            f"transitions; {time.perf_counter() - t0:.2f} s"
        )
    return EXIT_OK


BATCH_STATUS_COLUMNS = (
    "index", "id", "status", "error", "levels_m", "length_m", "climb_m", "descent_m", "objective",
    "peak_risk", "cumulative_risk", "min_clearance_m", "waypoints", "time_s",
)  # fmt: skip
"""Columns of the status CSV of ``skyroute batch --levels``."""


def _row_levels(request: Any, default: FlightLevels | None) -> FlightLevels:
    """A request's stack: its ``levels`` column or property (``30;60;90`` or a list), else ``default``."""
    raw = request.properties.get("levels")
    if raw is None or raw == "":
        if default is None:
            raise InvalidInputError("no levels: give --levels, or a levels column (e.g. 30;60;90)")
        return default
    if isinstance(raw, list | tuple):
        return FlightLevels(tuple(raw))
    return parse_levels(str(raw).replace(";", ","))


def run_batch_levels(args: argparse.Namespace, progress: Progress | None) -> int:
    """``skyroute batch --levels`` (or on a level build): 3D routes, in this process, written at the end.

    Every request is planned over its own stack (a ``levels`` column, ``30;60;90``) or
    ``--levels``; each route is verified in 3D; the routes are written as a GeoJSON
    FeatureCollection (``properties.altitudes_m`` and ``times`` per waypoint; with ``--ground-wgs84``
    also each coordinate's z above the WGS84 ellipsoid, as ``skyroute plan``) and one status row per
    request to ``OUT``'s ``.status.csv``. Each route is timed (a ``depart`` column, else
    ``--depart``); with ``--intents`` the requests are deconflicted in order against the intents and
    the batch's earlier flights (:class:`~skyroute.batch.level_fleet.LevelFleet`). Not resumable
    (yet): a re-run plans everything again.
    """
    import csv
    import io
    import json
    import time
    from pathlib import Path

    from skyroute.batch import read_requests
    from skyroute.batch.writer import status_path_for
    from skyroute.common.atomic import atomic_write_text
    from skyroute.decomposition.level_build import is_level_build, load_level_build
    from skyroute.export.route3d import route3d_geojson
    from skyroute.map.geozone import Ground
    from skyroute.route.checked import checked_level_route
    from skyroute.route.level_planner import LevelPlannerCache

    if getattr(args, "engine", "local") != "local":
        raise InvalidInputError("batch --levels runs in this process: drop --engine ray")
    if (getattr(args, "workers", None) or 1) > 1 or getattr(args, "chunk_size", None) is not None:
        raise InvalidInputError("batch --levels runs in this process (yet): drop --workers and --chunk-size")
    if getattr(args, "snap", None) is not None or getattr(args, "suboptimality", 0.0):
        raise InvalidInputError("batch --levels does not take --snap or --suboptimality (yet)")
    requests = read_requests(args.requests)
    path = str(args.map)
    schedule, fleet_args = _batch_schedule(args)  # malformed intents: exit 2 before any loading
    default = _stack(args) if getattr(args, "levels", None) is not None else None
    build = None
    if is_saved_build(path) and is_level_build(path):
        build = _open_level_build(args, path, load_level_build)
        city = build.airspace.city
        if default is not None and default != build.airspace.levels:
            raise InvalidInputError(
                f"{path} is a level build of {build.airspace.levels.text()} m: drop --levels"
            )
        default = build.airspace.levels
        cache = None
    else:
        probe = default or FlightLevels()
        air, zones = _level_airspace(
            args,
            path,
            probe,
            Ground(amsl_m=getattr(args, "ground_amsl", None), wgs84_m=getattr(args, "ground_wgs84", None)),
        )
        city = air.city
        cache = LevelPlannerCache(
            city,
            min_cell_m=_option(args, "min_cell"),
            bound=_option(args, "bound"),
            zones=zones,
            at=air.at,
            authorisations=getattr(args, "authorisation", None) or (),
        )
    if city.projection is None:
        raise InvalidInputError(f"{path} has no geographic reference: batch requests are (lon, lat)")
    out_ground = Ground(wgs84_m=getattr(args, "ground_wgs84", None))  # GeoJSON z above the ellipsoid
    fleet = None
    if fleet_args is not None:  # deconflicted in request order against the intents and each other
        from skyroute.batch.level_fleet import LevelFleet

        if build is not None:
            raise InvalidInputError(f"{path} is a saved level build; --intents needs the map file")
        fleet = LevelFleet(projection=city.projection, schedule=schedule, **fleet_args)
    features, rows = [], []
    bar = None
    if progress is not None and not getattr(args, "quiet", False):
        from tqdm import tqdm

        bar = tqdm(total=len(requests), desc="planning", unit="route", dynamic_ncols=True)
    for i, req in enumerate(requests):
        t0 = time.perf_counter()
        row: dict[str, Any] = {"index": i, "id": req.id, "status": "ok", "error": ""}
        try:
            if req.error is not None:
                raise InvalidInputError(req.error)
            if len(req.points) != 2:
                raise InvalidInputError("levels routes go from one point to another (no vias yet)")
            stack = _row_levels(req, default)
            weight = getattr(args, "risk_weight", None) if req.risk_weight is None else req.risk_weight
            weight = DEFAULT_RISK_WEIGHT if weight is None else float(weight)
            if build is not None:
                if stack != build.airspace.levels:
                    raise InvalidInputError(
                        f"levels {stack.text()} m: the level build is for {build.airspace.levels.text()} m "
                        "(plan other levels on the map file)"
                    )
                planner = _build_planner(build, weight, args)
            else:
                assert cache is not None
                planner = cache.planner(stack, risk_weight=weight, vertical=vertical_cost(args))
            a, b = (np.asarray(city.to_local(np.array(p)), dtype=float) for p in req.points)
            if fleet is not None:
                checked = fleet.plan(req, planner, a, b, smooth=not args.no_smooth)
            else:
                from skyroute.batch.fleet import request_schedule

                sched, _ = request_schedule(req, schedule, getattr(args, "priority", 0))
                checked = checked_level_route(planner, a, b, smooth=not args.no_smooth, schedule=sched)
            m, w, lonlat = checked.metrics, checked.waypoints_m, checked.waypoints_lonlat
            props = {"id": req.id, **req.properties, **checked.properties}
            props.pop("levels", None)
            props["flight_levels_m"] = list(stack.altitudes_m)
            feat = route3d_geojson(lonlat, w[:, 2], properties=props, name=req.id, ground=out_ground)
            features.append(feat)
            row.update({k: v for k, v in checked.properties.items() if k in BATCH_STATUS_COLUMNS})
            row["levels_m"] = "/".join(f"{z:g}" for z in m.levels_m)
            row["waypoints"] = len(w)
        except UnsafeRouteError as exc:
            row.update(status="unsafe", error=str(exc).splitlines()[0])
        except NoRouteError as exc:
            row.update(status="no_route", error=str(exc))
        except InvalidInputError as exc:
            row.update(status="invalid", error=str(exc).splitlines()[0])
        row["time_s"] = round(time.perf_counter() - t0, 6)
        rows.append(row)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    doc = {"type": "FeatureCollection", "features": features}
    atomic_write_text(args.output, json.dumps(doc, indent=1, allow_nan=False) + "\n")
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=BATCH_STATUS_COLUMNS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    status = status_path_for(args.output)
    atomic_write_text(status, buf.getvalue())
    if not getattr(args, "quiet", False):
        counts: dict[str, int] = {}
        for r in rows:
            counts[r["status"]] = counts.get(r["status"], 0) + 1
        by = ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
        print(f"planned {len(rows)} requests over flight levels: {by}")
        print(f"wrote {Path(args.output)} ({len(features)} routes) and {status}")
    return EXIT_OK


def _batch_schedule(args: argparse.Namespace) -> tuple[Any, dict[str, Any] | None]:
    """The batch's default schedule, and with ``--intents`` the options of
    :class:`~skyroute.batch.level_fleet.LevelFleet` (the intents read and checked here: malformed
    ones are one error naming the intent and the field)."""
    from skyroute.cli import timed

    if not hasattr(args, "depart"):  # a caller without the time options
        from skyroute.route.schedule import Schedule

        return Schedule.now(), None
    schedule = timed.schedule_from_args(args)
    within = 0.0
    if getattr(args, "depart_within", None) is not None:
        if not args.intents:
            raise InvalidInputError(
                "--depart-within is how much later flights may leave to avoid --intents: give --intents FILE"
            )
        from skyroute.route.schedule import parse_duration

        within = parse_duration(args.depart_within, what="--depart-within")
    if not getattr(args, "intents", None):
        return schedule, None
    from skyroute.airspace.intent import read_intents

    intents = read_intents(args.intents, name=f"--intents {args.intents}")
    return schedule, {
        "intents": intents,
        "priority": args.priority,
        "depart_within_s": within,
        "buffers": timed.buffers_from_args(args),
        "ground_wgs84_m": getattr(args, "ground_wgs84", None),
    }


def _build_planner(build: Any, risk_weight: float, args: argparse.Namespace) -> Any:
    """The level build's planner at ``risk_weight`` (built once per weight)."""
    from skyroute.route.level_planner import LevelPlanner

    cache = build.__dict__.setdefault("_planners", {})
    key = (float(risk_weight), vertical_cost(args))
    if key not in cache:
        cache[key] = LevelPlanner(
            build.airspace,
            min_cell_m=build.min_cell_m,
            risk_weight=risk_weight,
            vertical=key[1],
            decompositions=build.decompositions,
        )
    return cache[key]
