"""``skyroute plan``'s time and shared-airspace options: schedule, others' intents, own intent out.

``--depart``, ``--speed``, ``--climb-rate``, ``--descent-rate`` make the schedule every output
carries (:func:`skyroute.route.checked.schedule_properties`); ``--intents FILE`` (others' ASTM
F3548 operational intents), ``--priority`` and ``--depart-within`` deconflict the route
(:func:`skyroute.airspace.deconflict.deconflict`); ``--format intent`` writes the flight's own
``OperationalIntentDetails`` (:mod:`skyroute.export.intent`) with the ``--buffer-*`` buffers.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from skyroute._errors import InvalidInputError
from skyroute.cli.common import nonnegative_arg, positive_arg

__all__ = [
    "add_schedule_options",
    "buffers_from_args",
    "check_intent_options",
    "checked_level_flight",
    "deconflicted_checked",
    "deconflicted_route",
    "intent_airspace",
    "intent_index",
    "schedule_from_args",
    "schedule_tail",
    "verify_deconflicted",
    "write_intent",
]


def _int_arg(name: str) -> Any:
    def conv(text: str) -> int:
        try:
            return int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None

    return conv


def add_schedule_options(p: argparse.ArgumentParser) -> None:
    """The schedule, intents, priority, departure window and buffer options of ``skyroute plan``."""
    from skyroute.airspace.conflict import Buffers
    from skyroute.route.schedule import DEFAULT_CLIMB_M_S, DEFAULT_DESCENT_M_S, DEFAULT_SPEED_M_S

    b = Buffers()
    g = p.add_argument_group("time and shared airspace (ASTM F3548 operational intents)")
    g.add_argument(
        "--depart",
        metavar="RFC3339",
        help="departure (take-off) time, e.g. 2026-12-22T10:00:00Z (default: now, UTC)",
    )
    g.add_argument(
        "--speed",
        type=positive_arg("--speed"),
        default=DEFAULT_SPEED_M_S,
        metavar="M/S",
        help=f"horizontal cruise speed [m/s] (default {DEFAULT_SPEED_M_S:g})",
    )
    g.add_argument(
        "--climb-rate",
        type=positive_arg("--climb-rate"),
        default=DEFAULT_CLIMB_M_S,
        metavar="M/S",
        help=f"climb rate [m/s] (default {DEFAULT_CLIMB_M_S:g}, PX4 MPC_Z_VEL_MAX_UP)",
    )
    g.add_argument(
        "--descent-rate",
        type=positive_arg("--descent-rate"),
        default=DEFAULT_DESCENT_M_S,
        metavar="M/S",
        help=f"descent rate [m/s] (default {DEFAULT_DESCENT_M_S:g}, PX4 MPC_Z_VEL_MAX_DN)",
    )
    g.add_argument(
        "--intents",
        metavar="FILE",
        help="others' operational intents: a JSON array of F3548 OperationalIntent objects; "
        "the route is deconflicted against those of equal or higher priority (exit 2 when "
        "no way out exists)",
    )
    g.add_argument(
        "--priority",
        type=_int_arg("--priority"),
        default=0,
        metavar="N",
        help="this flight's priority (default 0): intents of priority >= N are avoided",
    )
    g.add_argument(
        "--depart-within",
        default=None,
        metavar="DURATION",
        help="how much later than --depart the flight may leave to avoid intents, e.g. 30m, "
        "90s, 1h (default 0: not at all)",
    )
    g.add_argument(
        "--buffer-lateral",
        type=positive_arg("--buffer-lateral"),
        default=b.lateral_m,
        metavar="M",
        help=f"own volumes' lateral (navigation) buffer [m] (default {b.lateral_m:g})",
    )
    g.add_argument(
        "--buffer-vertical",
        type=nonnegative_arg("--buffer-vertical"),
        default=b.vertical_m,
        metavar="M",
        help=f"own volumes' vertical buffer [m] (default {b.vertical_m:g})",
    )
    g.add_argument(
        "--buffer-time",
        type=nonnegative_arg("--buffer-time"),
        default=b.time_s,
        metavar="S",
        help=f"own volumes' time buffer before and after each leg [s] (default {b.time_s:g})",
    )


def schedule_from_args(args: argparse.Namespace) -> Any:
    """The :class:`~skyroute.route.schedule.Schedule` of ``--depart`` (default: now) and the speeds."""
    from skyroute.route.schedule import Schedule

    speeds = {"speed_m_s": args.speed, "climb_m_s": args.climb_rate, "descent_m_s": args.descent_rate}
    if args.depart is None:
        return Schedule.now(**speeds)
    try:
        return Schedule(args.depart, **speeds)
    except InvalidInputError as exc:
        raise InvalidInputError(f"--depart {args.depart}: {exc}") from exc


def buffers_from_args(args: argparse.Namespace) -> Any:
    """The own volumes' :class:`~skyroute.airspace.conflict.Buffers` of the ``--buffer-*`` options."""
    from skyroute.airspace.conflict import Buffers

    return Buffers(lateral_m=args.buffer_lateral, vertical_m=args.buffer_vertical, time_s=args.buffer_time)


def check_intent_options(args: argparse.Namespace) -> float:
    """Refuse option combinations before any loading; returns ``--depart-within`` in seconds."""
    from skyroute.route.schedule import parse_duration

    within = 0.0 if args.depart_within is None else parse_duration(args.depart_within, what="--depart-within")
    if args.depart_within is not None and not args.intents:
        raise InvalidInputError(
            "--depart-within is how much later the flight may leave to avoid --intents: give --intents FILE"
        )
    if args.intents and (args.via or args.via_xy):
        raise InvalidInputError("--intents deconflicts a route from --from to --to: drop --via/--via-xy")
    if args.format == "intent" and getattr(args, "ground_wgs84", None) is None:
        raise InvalidInputError(
            "--format intent needs --ground-wgs84 M (the ground's height above the WGS84 ellipsoid): "
            "F3548 altitudes are W84"
        )
    return within


def intent_index(args: argparse.Namespace, city: Any) -> Any:
    """The 4D index of ``--intents`` on ``city``'s projection (altitudes through ``--ground-wgs84``)."""
    from skyroute.airspace.conflict import IntentIndex
    from skyroute.airspace.intent import read_intents

    intents = read_intents(args.intents, name=f"--intents {args.intents}")
    return IntentIndex(intents, city.projection, ground_wgs84_m=getattr(args, "ground_wgs84", None))


def deconflicted_route(
    args: argparse.Namespace,
    live: Any,
    index: Any,
    pts: list[Any],
    schedule: Any,
    *,
    altitude_m: float,
    depart_within_s: float,
    quiet: bool,
) -> Any:
    """Deconflict (:func:`~skyroute.airspace.deconflict.deconflict`) the first point to the last."""
    from skyroute.airspace.deconflict import deconflict

    out = sys.stderr if args.output == "-" else sys.stdout
    say = None if quiet else (lambda msg: print(msg, file=out))
    return deconflict(
        live,
        pts[0],
        pts[-1],
        index,
        schedule,
        altitude_m=altitude_m,
        priority=args.priority,
        depart_within_s=depart_within_s,
        buffers=buffers_from_args(args),
        risk_weight=args.risk_weight,
        plan_options={"smooth": not args.no_smooth, "snap_m": args.snap, "suboptimality": args.suboptimality},
        progress=say,
    )


def deconflicted_checked(
    args: argparse.Namespace,
    city: Any,
    live: Any,
    index: Any,
    pts: list[Any],
    names: list[str],
    schedule: Any,
    *,
    altitude_m: float,
    depart_within_s: float,
    tail: Any,
    verify: Any,
) -> Any:
    """Deconflict, then the checked-route step (as every route), then the written route's own check.

    Returns the :class:`~skyroute.route.checked.CheckedRoute`; its properties end with
    ``deconfliction`` (:func:`schedule_tail`).
    """
    from skyroute.route.checked import check_waypoints

    found = deconflicted_route(
        args,
        live,
        index,
        pts,
        schedule,
        altitude_m=altitude_m,
        depart_within_s=depart_within_s,
        quiet=args.quiet,
    )
    checked = check_waypoints(
        found.route.waypoints,
        city,
        route=found.route,
        names=names,
        zones=live,
        verify=verify,
        tail=lambda c: {**tail(c), **schedule_tail(found, index, args)},
        schedule=found.timed.schedule,
        altitude_m=altitude_m,
    )
    verify_deconflicted(checked, index, args)
    return checked


def verify_deconflicted(checked: Any, index: Any, args: argparse.Namespace) -> None:
    """The checked (rounded, written) route's own volumes meet no intent of priority >= ``--priority``."""
    from skyroute.airspace.conflict import own_volumes
    from skyroute.airspace.deconflict import ConflictError

    left = index.conflicts(own_volumes(checked.timed, buffers_from_args(args)), priority=args.priority)
    if left:
        raise ConflictError(f"the written route meets {left[0].describe()}; refusing it", conflicts=left)


def schedule_tail(d: Any, index: Any, args: argparse.Namespace) -> dict[str, Any]:
    """The deconfliction outcome every output of a ``--intents`` plan carries."""
    from skyroute.airspace.flight import deconfliction_properties

    return deconfliction_properties(d, priority=args.priority, intents=len(index.intents))


def write_intent(args: argparse.Namespace, timed: Any, projection: Any) -> None:
    """Write the flight's own ``OperationalIntentDetails`` JSON to ``-o`` (atomically) or stdout."""
    from skyroute.airspace.conflict import own_volumes
    from skyroute.common.atomic import atomic_write_text
    from skyroute.export.intent import intent_details, intent_json

    details = intent_details(
        own_volumes(timed, buffers_from_args(args)),
        projection,
        ground_wgs84_m=args.ground_wgs84,
        priority=args.priority,
    )
    text = intent_json(details)
    if args.output == "-":
        sys.stdout.write(text)
        return
    atomic_write_text(args.output, text)
    if not args.quiet:
        print(f"wrote {args.output}")


def intent_airspace(args: argparse.Namespace, city: Any, live: Any, schedule: Any) -> Any:
    """The live airspace ``--intents`` plans on: ``--zones``' one, or the bare map's."""
    from skyroute.airspace import LiveAirspace
    from skyroute.cli.common import MAP_OPTION_DEFAULTS

    if live is not None:
        return live
    if getattr(city, "projection", None) is None or not hasattr(city, "band_m"):
        raise InvalidInputError(
            f"--intents needs a building map with a geographic reference (not a saved build or an "
            f"RGeoJSON field): {args.map}"
        )
    d = MAP_OPTION_DEFAULTS
    return LiveAirspace(
        city,
        at=schedule.depart,
        ground_wgs84_m=getattr(args, "ground_wgs84", None),
        ground_amsl_m=getattr(args, "ground_amsl", None),
        min_cell_m=args.min_cell or d["min_cell"],
        bound=args.bound or d["bound"],
        repulsion=args.repulsion or d["repulsion"],
    )


def checked_level_flight(
    args: argparse.Namespace,
    planner: Any,
    index: Any,
    pts: list[Any],
    names: list[str],
    schedule: Any,
    *,
    smooth: bool,
    refine: bool,
    tail: dict[str, Any],
    depart_within_s: float,
) -> Any:
    """A 3D route through the one checked-route step, timed; with ``index``, deconflicted first.

    Without intents: :func:`~skyroute.route.checked.checked_level_route`. With them:
    :func:`~skyroute.airspace.level_deconflict.deconflict_levels`, then
    :func:`~skyroute.route.checked.check_level_route` against the airspace without intents, then
    the written route's own volumes checked against the intents once more.
    """
    from skyroute.route.checked import check_level_route, checked_level_route

    if index is None:
        return checked_level_route(
            planner,
            pts[0],
            pts[-1],
            names=names,
            smooth=smooth,
            refine=refine,
            what="route",
            tail=tail,
            schedule=schedule,
        )
    from skyroute.airspace.level_deconflict import deconflict_levels

    out = sys.stderr if args.output == "-" else sys.stdout
    say = None if args.quiet else (lambda msg: print(msg, file=out))
    try:
        found = deconflict_levels(
            planner,
            pts[0],
            pts[-1],
            index,
            schedule,
            priority=args.priority,
            depart_within_s=depart_within_s,
            buffers=buffers_from_args(args),
            smooth=smooth,
            refine=refine,
            progress=say,
        )
    except InvalidInputError as exc:
        if exc.point_index is not None:
            exc.point = names[exc.point_index]
        raise
    extra = schedule_tail(found, index, args)
    checked = check_level_route(
        found.route,
        planner.airspace,
        names=names,
        what="route",
        tail={**tail, **extra},
        schedule=found.timed.schedule,
    )
    verify_deconflicted(checked, index, args)
    return checked
