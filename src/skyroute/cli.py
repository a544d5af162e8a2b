"""The ``skyroute`` command line.

Coordinates on the command line are ``LAT,LON`` (as map apps show them);
every Python API takes (lon, lat). Exit codes: 0 ok, 2 invalid input or usage,
3 no route, 1 anything else. Errors are one line; ``--debug`` adds a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import math
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

import skyroute
from skyroute._errors import (
    InvalidInputError,
    MapDataError,
    MissingDependencyError,
    NoRouteError,
    SkyrouteError,
)

__all__ = ["main", "parse_latlon", "positive_arg"]

log = logging.getLogger("skyroute")

EXIT_OK, EXIT_ERROR, EXIT_INPUT, EXIT_NO_ROUTE = 0, 1, 2, 3

# subcommands implemented in their own modules: name -> module with add_parser(sub) and run(args)
_PLUGINS = {
    "bench": ("skyroute.bench.command", "viz", "skyroute bench"),
    "render": ("skyroute.viz.command", "viz", "skyroute render"),
    "view": ("skyroute.viz.command", "viz", "skyroute view"),
}


class _Progress:
    """tqdm progress bars for long steps, silent with --quiet or when stderr is not a terminal."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet

    def levels(self, desc: str) -> Callable[[int, int], None] | None:
        if self.quiet:
            return None
        from tqdm import tqdm

        bar: dict[str, Any] = {}

        def update(done: int, total: int) -> None:
            if "bar" not in bar:
                bar["bar"] = tqdm(total=total, desc=desc, unit="level", leave=False, delay=1.0)
            b = bar["bar"]
            b.total = total
            b.update(done - b.n)
            if done >= total:
                b.close()

        return update

    def iterate(self, items: Sequence[Any], desc: str) -> Any:
        if self.quiet:
            return items
        from tqdm import tqdm

        return tqdm(items, desc=desc, leave=False, delay=1.0)


# -- argument parsing helpers ---------------------------------------------------


def parse_latlon(text: str, *, what: str) -> tuple[float, float]:
    """``"LAT,LON"`` -> (lon, lat), validated, with a hint when the two look swapped."""
    parts = [p.strip() for p in str(text).replace(";", ",").split(",")]
    if len(parts) != 2:
        raise InvalidInputError(f"{what} must be LAT,LON (two numbers separated by a comma), got {text!r}")
    try:
        lat, lon = float(parts[0]), float(parts[1])
    except ValueError as exc:
        raise InvalidInputError(f"{what} must be LAT,LON in degrees, got {text!r}") from exc
    if not (math.isfinite(lat) and math.isfinite(lon)):
        raise InvalidInputError(f"{what} must be finite, got {text!r}")
    if not -90.0 <= lat <= 90.0:
        hint = " (did you swap latitude and longitude? the order is LAT,LON)" if -90 <= lon <= 90 else ""
        raise InvalidInputError(f"{what}: latitude {lat!r} is outside [-90, 90]{hint}")
    if not -180.0 <= lon <= 180.0:
        raise InvalidInputError(f"{what}: longitude {lon!r} is outside [-180, 180]")
    return lon, lat


def positive_arg(name: str) -> Callable[[str], float]:
    """An argparse ``type`` accepting finite numbers > 0; errors name the option."""

    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from exc
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"{name} must be > 0, got {text!r}")
        return v

    return conv


def _count(text: str) -> int:
    try:
        v = int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from exc
    if not 1 <= v <= 50:
        raise argparse.ArgumentTypeError(f"must be between 1 and 50, got {text!r}")
    return v


def _add_map_options(p: argparse.ArgumentParser, *, altitude_required: bool) -> None:
    p.add_argument(
        "--altitude",
        type=positive_arg("--altitude"),
        required=altitude_required,
        help="flight altitude above ground [m]; buildings reaching it are obstacles",
    )
    p.add_argument("--band", type=float, default=None, help="height of the flight band above --altitude [m]")
    p.add_argument("--center", help="clip the map to a circle around LAT,LON (with --radius)")
    p.add_argument("--radius", type=positive_arg("--radius"), help="clip radius [m]")
    p.add_argument("--restrictions", help="GeoJSON (lon, lat) of no-fly polygons")
    p.add_argument(
        "--repulsion", type=positive_arg("--repulsion"), default=20.0, help="repulsion a of A = a I [m^2]"
    )
    p.add_argument("--min-cell", type=positive_arg("--min-cell"), default=3.0, help="smallest cell side [m]")
    p.add_argument("--bound", choices=("exact", "paper"), default="exact", help="cell risk bound")


def _build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="skyroute",
        description="Risk-aware drone route planning over city maps (Larp Path Planner method).",
    )
    ap.add_argument("--version", action="version", version=f"skyroute {skyroute.__version__}")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--quiet", "-q", action="store_true", help="no progress bars or tables")
    common.add_argument("--debug", action="store_true", help="show tracebacks and debug logs")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("demo", parents=[common], help="plan deliveries on the embedded Helsinki map")
    p.add_argument("-o", "--output", default="skyroute-demo", help="output folder (default ./skyroute-demo)")
    p.add_argument("--deliveries", type=_count, default=6, help="number of deliveries to plan (1-50)")
    p.add_argument("--seed", type=int, default=0)

    p = sub.add_parser("info", parents=[common], help="summarise a map, a field or a saved build")
    p.add_argument("map", metavar="FILE")
    p.add_argument("--altitude", type=positive_arg("--altitude"), default=None, help="for building maps [m]")
    p.add_argument("--center")
    p.add_argument("--radius", type=positive_arg("--radius"))

    p = sub.add_parser("plan", parents=[common], help="plan a route on a map or a saved build")
    p.add_argument("map", metavar="MAP", help="building map (GeoJSON, .osm, .osm.bz2, .osm.pbf, Overpass), "
                   "RGeoJSON field, or a file saved by `skyroute build`")  # fmt: skip
    _add_map_options(p, altitude_required=False)
    p.add_argument("--from", dest="start", required=True, metavar="LAT,LON")
    p.add_argument("--to", dest="goal", required=True, metavar="LAT,LON")
    p.add_argument("--via", action="append", default=[], metavar="LAT,LON")
    p.add_argument(
        "--snap", type=float, default=None, help="move endpoints in obstacle cells up to this far [m]"
    )
    p.add_argument("--no-smooth", action="store_true", help="keep the raw cell-path waypoints")
    p.add_argument("-o", "--output", help="write the route here")
    p.add_argument("--format", choices=("geojson", "plan", "kml", "gpx"), help="default: from -o's extension")

    p = sub.add_parser("build", parents=[common], help="decompose a map once and save it for later plans")
    p.add_argument("map", metavar="MAP")
    _add_map_options(p, altitude_required=True)
    p.add_argument("-o", "--output", required=True, help="output file (.skyroute)")

    p = sub.add_parser(
        "fetch", parents=[common], help="download OpenStreetMap buildings (needs skyroute[fetch])"
    )
    p.add_argument("--point", required=True, metavar="LAT,LON")
    p.add_argument("--radius", type=positive_arg("--radius"), required=True, help="[m]")
    p.add_argument("-o", "--output", required=True)

    for name, (module, extra, purpose) in _PLUGINS.items():
        try:
            mod = importlib.import_module(module)
        except ImportError as exc:  # an optional extra is missing: say which one when used
            missing = getattr(exc, "package", None) or getattr(exc, "name", None) or "matplotlib"
            p = sub.add_parser(name, parents=[common], help=f"(needs skyroute[{extra}])")
            p.add_argument("rest", nargs=argparse.REMAINDER)
            p.set_defaults(run=_missing_extra(str(missing), extra, purpose))
            continue
        mod.add_parser(sub, name, common)
    return ap


def _missing_extra(package: str, extra: str, purpose: str) -> Callable[[argparse.Namespace, _Progress], int]:
    def run(args: argparse.Namespace, progress: _Progress) -> int:
        raise MissingDependencyError(package, extra, purpose)

    return run


# -- map loading ----------------------------------------------------------------


def _is_saved_build(path: str) -> bool:
    try:
        with open(path, "rb") as fh:
            return fh.read(4) == b"PK\x03\x04"
    except OSError:
        return False


def _load_map(args: argparse.Namespace, progress: _Progress) -> tuple[Any, Any, Any]:
    """(city_or_field, decomposition, bundle) for a map argument."""
    from skyroute import bundle

    if _is_saved_build(args.map):
        b = bundle.load_bundle(args.map)
        return b, b.decomposition, b
    from skyroute.city import load_city

    if args.altitude is None:
        raise InvalidInputError(f"{args.map}: --altitude is required for a building map")
    center = parse_latlon(args.center, what="--center") if args.center else None
    if (center is None) != (getattr(args, "radius", None) is None):
        raise InvalidInputError("--center and --radius go together (a clip circle)")
    t0 = time.perf_counter()
    city = load_city(
        args.map,
        altitude_m=args.altitude,
        band_m=args.band,
        center=center,
        radius_m=args.radius,
        repulsion=args.repulsion,
        restrictions=args.restrictions,
    )
    log.info("loaded %s in %.2f s", args.map, time.perf_counter() - t0)
    dec = skyroute.decompose(
        city.field, min_cell_m=args.min_cell, bound=args.bound, progress=progress.levels("decomposing")
    )
    return city, dec, None


def _to_local_checked(city: Any, lonlat: tuple[float, float], what: str) -> np.ndarray:
    """Project a (lon, lat) point and check it is on the map; hint at swapped coordinates."""
    xy = np.asarray(city.to_local(np.array(lonlat)), dtype=float)
    if _on_map(city, xy):
        return xy
    lon, lat = lonlat
    hint = ""
    if -90 <= lon <= 90:
        try:
            swapped = np.asarray(city.to_local(np.array([lat, lon])), dtype=float)
            if _on_map(city, swapped):
                hint = f"; did you swap latitude and longitude? ({lon},{lat}) is on the map"
        except SkyrouteError:
            pass
    raise InvalidInputError(f"{what} {lat},{lon} (LAT,LON) is outside the map area{hint}")


def _on_map(city: Any, xy: np.ndarray) -> bool:
    xmin, ymin, xmax, ymax = city.extent
    if not (xmin <= xy[0] <= xmax and ymin <= xy[1] <= ymax):
        return False
    r = getattr(city, "radius_m", None)
    return r is None or bool(np.hypot(*xy) <= r * (1 + 1e-9) + 1e-6)


def _check_not_in_building(city: Any, xy: np.ndarray, what: str, text: str) -> None:
    field = city.field
    if float(field.risk(xy)) >= 1.0:
        u = field[int(field.nearest_unit(xy))]
        name = u.properties.get("name") or u.properties.get("osm_id") or "a building"
        raise InvalidInputError(f"{what} {text} is inside a building ({name}); pick a point in open air")


# -- commands -------------------------------------------------------------------


def _route_properties(route: Any, metrics: Any, args_like: dict[str, Any]) -> dict[str, Any]:
    return {
        "length_m": round(metrics.length_m, 3),
        "peak_risk": round(metrics.peak_risk, 6),
        "cumulative_risk": round(metrics.cumulative_risk, 4),
        "min_clearance_m": round(metrics.min_clearance_m, 3),
        "planning_time_s": round(route.time_s, 6),
        "planner": f"skyroute {skyroute.__version__}",
        **args_like,
    }


def cmd_plan(args: argparse.Namespace, progress: _Progress) -> int:
    from skyroute.io.route_export import write_route

    city, dec, _ = _load_map(args, progress)
    pts_ll = [parse_latlon(args.start, what="--from")]
    pts_ll += [parse_latlon(v, what="--via") for v in args.via]
    pts_ll.append(parse_latlon(args.goal, what="--to"))
    names = ["--from"] + ["--via"] * len(args.via) + ["--to"]
    texts = [args.start, *args.via, args.goal]
    pts = [_to_local_checked(city, ll, n) for ll, n in zip(pts_ll, names, strict=True)]
    if args.snap is None:
        for xy, n, t in zip(pts, names, texts, strict=True):
            _check_not_in_building(city, xy, n, t)
    planner = skyroute.Planner(dec)
    route = planner.plan_via(pts, smooth=not args.no_smooth, snap_m=args.snap)
    metrics = skyroute.evaluate_route(route.waypoints, city.field)
    altitude = float(getattr(city, "altitude_m", None) or args.altitude)
    props = _route_properties(
        route, metrics,
        {"altitude_m": altitude, "bound": dec.bound, "min_cell_m": dec.min_cell_m},
    )  # fmt: skip
    if not args.quiet:
        print(
            f"route: {len(route.waypoints)} waypoints, {metrics.length_m:.1f} m, peak risk "
            f"{metrics.peak_risk:.3f}, cumulative risk {metrics.cumulative_risk:.2f}, "
            f"{route.time_s * 1e3:.1f} ms"
        )
    if args.output:
        lonlat = np.asarray(city.to_lonlat(route.waypoints))
        write_route(args.output, lonlat, format=args.format, altitude_m=altitude, properties=props)
        if not args.quiet:
            print(f"wrote {args.output}")
    return EXIT_OK


def cmd_build(args: argparse.Namespace, progress: _Progress) -> int:
    from skyroute import bundle

    if _is_saved_build(args.map):
        raise InvalidInputError(f"{args.map} is already a saved build; give a map file")
    city, dec, _ = _load_map(args, progress)
    bundle.save_bundle(args.output, city, dec)
    if not args.quiet:
        st = dec.stats()
        print(
            f"saved {args.output}: {st['leaves']} leaves "
            f"(bound {dec.bound}, min cell {st['min_leaf_m']:.2f} m)"
        )
    return EXIT_OK


def cmd_info(args: argparse.Namespace, progress: _Progress) -> int:
    from skyroute import bundle
    from skyroute.io.buildings import sniff_format

    if _is_saved_build(args.map):
        b = bundle.load_bundle(args.map)
        print(b.summary_text())
        return EXIT_OK
    fmt = sniff_format(args.map)
    if fmt == "rgeojson" and args.altitude is None:
        from skyroute.io.rgeojson import read_rgeojson

        print(field_summary(read_rgeojson(args.map), title=args.map))
        return EXIT_OK
    if args.altitude is None:
        raise InvalidInputError(f"{args.map}: a building map needs --altitude to tell which buildings block")
    from skyroute.city import load_city

    center = parse_latlon(args.center, what="--center") if args.center else None
    city = load_city(args.map, altitude_m=args.altitude, center=center, radius_m=args.radius)
    print(city.summary_text())
    print(field_summary(city.field, title="risk field"))
    return EXIT_OK


def field_summary(field: skyroute.RiskField, *, title: str) -> str:
    """Unit counts by type, extent and repulsion matrices of a field, as text."""
    lines = [f"{title}: {len(field)} units"]
    for kind, n in sorted(field.kind_counts().items()):
        lines.append(f"  {kind:<20} {n}")
    xmin, ymin, xmax, ymax = field.bounds
    lines.append(f"  bounds [m]: x {xmin:.2f} .. {xmax:.2f}, y {ymin:.2f} .. {ymax:.2f}")
    if field.extent is not None:
        e = field.extent
        lines.append(f"  extent [m]: x {e[0]:.2f} .. {e[2]:.2f}, y {e[1]:.2f} .. {e[3]:.2f}")
    lines.append("  repulsion matrices A [m^2]:")
    for (a, b), (_, c), n in field.repulsion_matrices():
        lines.append(f"    [[{a:g}, {b:g}], [{b:g}, {c:g}]]  x {n}")
    return "\n".join(lines)


def cmd_fetch(args: argparse.Namespace, progress: _Progress) -> int:
    from skyroute.io.fetch import fetch_buildings

    lon, lat = parse_latlon(args.point, what="--point")
    fetch_buildings((lon, lat), args.radius, args.output)
    if not args.quiet:
        print(f"wrote {args.output}")
    return EXIT_OK


def cmd_demo(args: argparse.Namespace, progress: _Progress) -> int:
    from skyroute.demo import run_demo

    run_demo(Path(args.output), deliveries=args.deliveries, seed=args.seed, quiet=args.quiet,
             progress=progress, echo=print)  # fmt: skip
    return EXIT_OK


_COMMANDS: dict[str, Callable[[argparse.Namespace, _Progress], int]] = {
    "plan": cmd_plan,
    "build": cmd_build,
    "info": cmd_info,
    "fetch": cmd_fetch,
    "demo": cmd_demo,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``skyroute`` console script; returns the exit code."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    if not args.command:
        parser.print_help()
        return EXIT_INPUT
    debug = bool(getattr(args, "debug", False))
    logging.basicConfig(
        level=logging.DEBUG if debug else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    progress = _Progress(bool(getattr(args, "quiet", False)))
    handler = _COMMANDS.get(args.command) or getattr(args, "run", None)
    if handler is None:  # pragma: no cover - argparse guarantees a known command
        parser.error(f"unknown command {args.command!r}")
    try:
        return int(handler(args, progress))
    except NoRouteError as exc:
        return _fail(exc, EXIT_NO_ROUTE, debug)
    except (InvalidInputError, MapDataError) as exc:
        return _fail(exc, EXIT_INPUT, debug)
    except MissingDependencyError as exc:
        return _fail(exc, EXIT_INPUT, debug)
    except SkyrouteError as exc:
        return _fail(exc, EXIT_ERROR, debug)
    except KeyboardInterrupt:
        print("skyroute: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        return _fail(exc, EXIT_ERROR, debug)


def _fail(exc: BaseException, code: int, debug: bool) -> int:
    if debug:
        import traceback

        traceback.print_exception(exc)
    msg = str(exc).strip() or type(exc).__name__
    print(f"skyroute: error: {msg}", file=sys.stderr)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
