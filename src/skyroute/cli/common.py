"""Shared pieces of the command line: the map options and the one map-loading helper
every command uses, progress bars, exit codes; ``LAT,LON`` parsing and the option types
live in :mod:`skyroute.cli.arguments` (re-exported here).

Coordinates on the command line are ``LAT,LON`` (as map apps show them);
every Python API takes (lon, lat).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

import skyroute
from skyroute._errors import InvalidInputError, MissingDependencyError, SkyrouteError
from skyroute.cli.arguments import (
    COORDINATE_OPTIONS,
    check_output_path,
    count_arg,
    finite_arg,
    join_negative_coordinates,
    landmarks_arg,
    nonnegative_arg,
    parse_latlon,
    positive_arg,
    size_arg,
)
from skyroute.decomposition.quadtree import DEFAULT_MAX_MEMORY_BYTES
from skyroute.map.height import DEFAULT_UNKNOWN_HEIGHT, parse_unknown_height
from skyroute.map.load import DEFAULT_CLEARANCE_M

__all__ = [
    "COORDINATE_OPTIONS",
    "EXIT_ERROR",
    "EXIT_INPUT",
    "EXIT_NO_ROUTE",
    "EXIT_OK",
    "EXIT_UNSAFE",
    "MAP_OPTION_DEFAULTS",
    "Progress",
    "add_map_options",
    "check_not_in_building",
    "check_output_path",
    "count_arg",
    "describe_heights",
    "fence_clip_circle",
    "field_summary",
    "finite_arg",
    "is_saved_build",
    "join_negative_coordinates",
    "landmarks_arg",
    "load_map",
    "load_map_with_airspace",
    "missing_extra",
    "nonnegative_arg",
    "on_map",
    "parse_latlon",
    "positive_arg",
    "read_cli_zones",
    "refuse_points_in_zones",
    "size_arg",
    "to_local_checked",
    "verify_or_refuse",
    "with_origin",
]

log = logging.getLogger("skyroute")

EXIT_OK, EXIT_ERROR, EXIT_INPUT, EXIT_NO_ROUTE, EXIT_UNSAFE = 0, 1, 2, 3, 4

DEFAULT_MIN_CELL_M = 3.0
"""Default ``--min-cell`` [m] of every command that decomposes a building map."""


class Progress:
    """tqdm progress bars for long steps, silent with --quiet or when stderr is not a terminal
    (tqdm's ``disable=None``: logs and pipes get no bar lines)."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet

    def levels(self, desc: str) -> Callable[[int, int], None] | None:
        if self.quiet:
            return None
        from tqdm import tqdm

        bar: dict[str, Any] = {}

        def update(done: int, total: int) -> None:
            if "bar" not in bar:
                bar["bar"] = tqdm(total=total, desc=desc, unit="step", leave=False, delay=1.0, disable=None)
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

        return tqdm(items, desc=desc, leave=False, delay=1.0, disable=None)


MAP_OPTION_DEFAULTS: dict[str, Any] = {
    "band": None,
    "center": None,
    "radius": None,
    "restrictions": None,
    "repulsion": 20.0,
    "min_cell": DEFAULT_MIN_CELL_M,
    "bound": "exact",
    "unknown_height": DEFAULT_UNKNOWN_HEIGHT,
    "clearance": DEFAULT_CLEARANCE_M,
    "max_memory": DEFAULT_MAX_MEMORY_BYTES,
}
"""Effective defaults of the map options. The parser leaves them None so that a
saved build can refuse options given with it; :func:`load_map` fills them in."""


def unknown_height_arg(text: str) -> str:
    """An argparse ``type`` for ``--unknown-height obstacle|assume:M``."""
    try:
        parse_unknown_height(text)
    except InvalidInputError as exc:
        raise argparse.ArgumentTypeError(
            f"--unknown-height must be 'obstacle' or 'assume:M' (M a height in metres), got {text!r}"
        ) from exc
    if text in ("default", "ignore"):
        raise argparse.ArgumentTypeError(
            f"--unknown-height must be 'obstacle' or 'assume:M' (M a height in metres), got {text!r}"
        )
    return text


def add_map_options(p: argparse.ArgumentParser, *, altitude_required: bool) -> None:
    """The options that turn a map file into a decomposition (shared by plan, build, serve, batch)."""
    d = MAP_OPTION_DEFAULTS
    p.add_argument(
        "--altitude",
        type=positive_arg("--altitude"),
        required=altitude_required,
        help="flight altitude above ground [m]; buildings reaching it are obstacles",
    )
    p.add_argument(
        "--band",
        type=nonnegative_arg("--band"),
        default=None,
        help="height of the flight band above --altitude [m] (default: 0)",
    )
    p.add_argument(
        "--center", metavar="LAT,LON", help="clip the map to a circle around LAT,LON (with --radius)"
    )
    p.add_argument("--radius", type=positive_arg("--radius"), help="clip radius [m] (default: the whole map)")
    p.add_argument("--restrictions", metavar="GEOJSON", help="GeoJSON (lon, lat) of no-fly polygons")
    p.add_argument(
        "--repulsion",
        type=positive_arg("--repulsion"),
        default=None,
        help=f"repulsion a of A = a I [m^2] (default: {d['repulsion']:g})",
    )
    p.add_argument(
        "--min-cell",
        type=positive_arg("--min-cell"),
        default=None,
        metavar="M",
        help="upper bound on the finest cell side [m]: cells are the map's square halved until they "
        f"are at most M wide, so the finest may be smaller (default: {d['min_cell']:g})",
    )
    p.add_argument(
        "--bound", choices=("exact", "paper"), default=None, help=f"cell risk bound (default: {d['bound']})"
    )
    p.add_argument(
        "--unknown-height",
        type=unknown_height_arg,
        default=None,
        metavar="obstacle|assume:M",
        help="buildings with no usable height (missing, not a number, negative, NaN, above 1000 m): "
        "'obstacle' blocks at every altitude, 'assume:M' takes them as M metres tall "
        f"(default: {d['unknown_height']})",
    )
    p.add_argument(
        "--clearance",
        type=nonnegative_arg("--clearance"),
        default=None,
        metavar="M",
        help="keep routes at least M metres from every blocking footprint and no-fly zone "
        f"(obstacles are grown by M before planning; default: {d['clearance']:g})",
    )
    p.add_argument(
        "--max-memory",
        type=size_arg("--max-memory"),
        default=None,
        metavar="SIZE",
        help="refuse decompositions needing more memory than SIZE, e.g. 8G or 500M "
        f"(default: {d['max_memory'] // 2**30}G)",
    )
    add_zone_options(p)


def add_zone_options(p: argparse.ArgumentParser) -> None:
    """``--zones FILE`` (repeatable), ``--at``, ``--authorisation ID`` and the ground elevations."""
    p.add_argument(
        "--zones",
        action="append",
        default=[],
        metavar="FILE",
        help="zone file (GeoJSON no-fly areas, ED-269 or ED-318); repeatable",
    )
    p.add_argument(
        "--at", help="planned time for --zones, ISO 8601, e.g. 2026-12-20T10:00Z (default: now, UTC)"
    )
    p.add_argument(
        "--authorisation",
        action="append",
        default=[],
        metavar="ID",
        help="identifier of a REQ_AUTHORISATION zone the operator may enter; repeatable",
    )
    p.add_argument(
        "--ground-amsl",
        type=finite_arg("--ground-amsl"),
        default=None,
        metavar="M",
        help="ground elevation above mean sea level [m], for zones given above MSL and plan's GPX <ele>",
    )
    p.add_argument(
        "--ground-wgs84",
        type=finite_arg("--ground-wgs84"),
        default=None,
        metavar="M",
        help="ground height above the WGS84 ellipsoid [m], for zones given above it and plan's GeoJSON z",
    )


def read_cli_zones(args: argparse.Namespace) -> list[Any]:
    """The zones of every ``--zones`` file; all files' problems are reported together."""
    from skyroute.map.geozone_file import read_zones

    zones: list[Any] = []
    problems: list[str] = []
    for path in getattr(args, "zones", None) or []:
        try:
            zones.extend(read_zones(path))
        except InvalidInputError as exc:
            problems.extend(exc.problems or [str(exc)])
            if exc.problems:
                problems[-len(exc.problems) :] = [f"{path}: {p}" for p in exc.problems]
    if problems:
        raise InvalidInputError(f"{len(problems)} problem(s) in the --zones files", problems=problems)
    seen: dict[str, int] = {}
    for z in zones:
        seen[z.identifier] = seen.get(z.identifier, 0) + 1
    dup = sorted(i for i, n in seen.items() if n > 1)
    if dup:
        raise InvalidInputError(f"zone identifiers appear in more than one --zones file: {', '.join(dup)}")
    return zones


def missing_extra(package: str, extra: str, purpose: str) -> Callable[[argparse.Namespace, Progress], int]:
    def run(args: argparse.Namespace, progress: Progress) -> int:
        raise MissingDependencyError(package, extra, purpose)

    return run


def is_saved_build(path: str) -> bool:
    try:
        with open(path, "rb") as fh:
            return fh.read(4) == b"PK\x03\x04"
    except OSError:
        return False


_BUILD_REFUSES = {
    "altitude": "--altitude", "band": "--band", "center": "--center", "radius": "--radius",
    "restrictions": "--restrictions", "repulsion": "--repulsion", "min_cell": "--min-cell",
    "bound": "--bound", "unknown_height": "--unknown-height", "clearance": "--clearance",
    "max_memory": "--max-memory",
}  # fmt: skip


def _option(args: argparse.Namespace, name: str) -> Any:
    value = getattr(args, name, None)
    return MAP_OPTION_DEFAULTS.get(name) if value is None else value


def load_map(
    args: argparse.Namespace, progress: Progress | None, *, decompose: bool = True
) -> tuple[Any, Any]:
    """(map, decomposition) for the MAP argument of any command: the one map-loading helper.

    A saved build (``skyroute build``) is opened as it is; a building map needs
    ``--altitude`` and is loaded with the map options the command has (those it
    lacks take their defaults) and, with ``decompose``, decomposed (else the
    decomposition is None). With ``--zones``, the zones that apply at ``--at`` are
    units of the map's field (and of the decomposition); see
    :func:`load_map_with_airspace` for the :class:`~skyroute.airspace.LiveAirspace`.
    """
    city, dec, _ = load_map_with_airspace(args, progress, decompose=decompose)
    return city, dec


def load_map_with_airspace(
    args: argparse.Namespace, progress: Progress | None, *, decompose: bool = True
) -> tuple[Any, Any, Any]:
    """(map, decomposition, LiveAirspace or None): :func:`load_map` plus the zones' airspace."""
    from skyroute import build
    from skyroute.map import load_city

    path = str(args.map)
    if is_saved_build(path):
        given = [flag for name, flag in _BUILD_REFUSES.items() if getattr(args, name, None) is not None]
        if given:
            raise InvalidInputError(
                f"{path} is a saved build: its map, altitude and decomposition are fixed when it is "
                f"built, so {', '.join(given)} cannot be applied; drop "
                f"{'it' if len(given) == 1 else 'them'}, or plan on the map file itself"
            )
        if getattr(args, "zones", None):
            raise InvalidInputError(
                f"{path} is a saved build; --zones needs the building map (zones change the build)"
            )
        if getattr(args, "origin", None) is not None:
            raise InvalidInputError(
                f"--origin is for RGeoJSON map files without a geographic reference; {path} is a saved build"
            )
        b = build.load_build(path)
        return b, b.decomposition, None
    if args.altitude is None:
        raise InvalidInputError(f"{path}: --altitude is required for a building map")
    center = parse_latlon(args.center, what="--center") if getattr(args, "center", None) else None
    if center is not None and getattr(args, "radius", None) is None:
        raise InvalidInputError("--center needs --radius (the clip circle's radius [m])")
    t0 = time.perf_counter()
    city = load_city(
        path,
        altitude_m=args.altitude,
        band_m=getattr(args, "band", None),
        center=center,
        radius_m=getattr(args, "radius", None),
        repulsion=_option(args, "repulsion"),
        restrictions=getattr(args, "restrictions", None),
        unknown_height=_option(args, "unknown_height"),
        clearance_m=_option(args, "clearance"),
    )
    log.info("loaded %s in %.2f s", path, time.perf_counter() - t0)
    if getattr(args, "origin", None) is not None:
        city = with_origin(city, args.origin, path=path)
    city = fence_clip_circle(city)
    zones = read_cli_zones(args)
    if zones:
        import dataclasses

        from skyroute.airspace import LiveAirspace

        at = getattr(args, "at", None)
        live = LiveAirspace(
            city,
            zones=zones,
            at=at,
            authorisations=getattr(args, "authorisation", None) or (),
            ground_amsl_m=getattr(args, "ground_amsl", None),
            ground_wgs84_m=getattr(args, "ground_wgs84", None),
            min_cell_m=_option(args, "min_cell"),
            bound=_option(args, "bound"),
            repulsion=_option(args, "repulsion"),
        )
        log.info(
            "zones: %d read, %d apply at %s: %s",
            len(zones),
            len(live.active),
            live.at.isoformat(),
            ", ".join(live.active) or "none",
        )
        return dataclasses.replace(city, field=live.field), live.decomposition, live
    if not decompose:
        return city, None, None
    levels = progress.levels("decomposing") if progress is not None else None
    dec = skyroute.decompose(
        city.field,
        min_cell_m=_option(args, "min_cell"),
        bound=_option(args, "bound"),
        progress=levels,
        max_memory_bytes=_option(args, "max_memory"),
    )
    return city, dec, None


def with_origin(city: Any, origin: str, *, path: str) -> Any:
    """A map in local metres without a geographic reference, placed with ``--origin LAT,LON``.

    The local (0, 0) of an RGeoJSON map is put at ``origin``; the map then has the
    same local projection as a geographic map centred there, so ``LAT,LON`` points
    work and routes can be written as (lon, lat) files.
    """
    from skyroute.map import CityMap
    from skyroute.map.projection import LocalProjection

    if not isinstance(city, CityMap) or city.projection is not None:
        raise InvalidInputError(
            f"--origin is for RGeoJSON maps without a geographic reference; {path} has one"
        )
    lon, lat = parse_latlon(origin, what="--origin")
    return dataclasses.replace(city, projection=LocalProjection.from_center(lon, lat), center=(lon, lat))


def fence_clip_circle(city: Any) -> Any:
    """The map with the area outside its clip circle added to the field as a no-fly unit.

    A map clipped to ``--radius`` knows nothing beyond its circle (buildings there
    were dropped), but its field's extent is the circle's bounding square: without
    a fence the planner may cut through the square's corners, and
    :func:`~skyroute.route.verify.verify_route` then refuses the route
    (``outside_map``). The fence (:func:`skyroute.map.load.clip_fence`) makes the
    planner stay inside; the exact footprints and restrictions that the verification
    checks are unchanged. ``load_city`` fences clipped maps itself, so this only adds
    a fence to a map whose field has none (idempotent).
    """
    from skyroute.map import CityMap
    from skyroute.map.load import clip_fence

    if not isinstance(city, CityMap) or city.radius_m is None or city.projection is None:
        return city
    if any(u.properties.get("fence") for u in city.field.units):  # load_city fences clipped maps
        return city
    fence = clip_fence(city.extent, city.radius_m, city.field.units[0].repulsion)
    field = city.field.replace(units=[*city.field.units, fence])
    return dataclasses.replace(city, field=field)


def describe_heights(city: Any) -> str | None:
    """One line on the buildings without a usable height and what was assumed, or None."""
    summary = getattr(city, "summary", None)
    if not callable(summary):
        return None
    s = summary()
    n = int(s.get("unknown_heights") or 0)
    if not n or s.get("format") == "rgeojson":
        return None
    policy = s.get("unknown_height") or ""
    what = (
        "treated as obstacles at every altitude (--unknown-height obstacle)"
        if policy == "obstacle"
        else f"assumed {s.get('default_height_m'):g} m tall (--unknown-height {policy})"
        if policy.startswith("assume")
        else "ignored"
    )
    return f"heights: {n} of {s['buildings']} buildings have no usable height tag; {what}"


def verify_or_refuse(waypoints_xy: Any, city: Any, *, what: str = "route", restrictions: Any = None) -> Any:
    """Verify a route exactly against the map (see :func:`skyroute.route.verify.verify_route`).

    Returns the :class:`~skyroute.route.verify.RouteVerification` of a safe
    route; raises :class:`~skyroute.UnsafeRouteError` (listing each violation
    at LAT,LON when the map has a geographic reference) for any other, so the
    caller writes nothing.
    """
    from skyroute.route.verify import verify_route

    report = verify_route(waypoints_xy, city, restrictions=restrictions)
    to_lonlat = city.to_lonlat if getattr(city, "projection", None) is not None else None
    report.raise_for_violations(what=what, to_lonlat=to_lonlat)
    return report


def to_local_checked(city: Any, lonlat: tuple[float, float], what: str) -> np.ndarray:
    """Project a (lon, lat) point and check it is on the map; hint at swapped coordinates."""
    xy = np.asarray(city.to_local(np.array(lonlat)), dtype=float)
    if on_map(city, xy):
        return xy
    lon, lat = lonlat
    hint = ""
    if -90 <= lon <= 90:
        try:
            swapped = np.asarray(city.to_local(np.array([lat, lon])), dtype=float)
            if on_map(city, swapped):
                hint = f"; did you swap latitude and longitude? ({lon},{lat}) is on the map"
        except SkyrouteError:
            pass
    raise InvalidInputError(f"{what} {lat},{lon} (LAT,LON) is outside the map area{hint}")


def on_map(city: Any, xy: np.ndarray) -> bool:
    xmin, ymin, xmax, ymax = city.extent
    if not (xmin <= xy[0] <= xmax and ymin <= xy[1] <= ymax):
        return False
    r = getattr(city, "radius_m", None)
    return r is None or bool(np.hypot(*xy) <= r * (1 + 1e-9) + 1e-6)


def check_not_in_building(city: Any, xy: np.ndarray, what: str, text: str) -> None:
    """Refuse a point inside an obstacle (or its clearance margin), naming the obstacle."""
    from skyroute.route.verify import verify_route

    report = verify_route(np.asarray(xy, dtype=float).reshape(1, 2), city, clearance_m=None, check_area=False)
    if report.ok:
        return
    v = report.violations[0]
    margin = getattr(city, "clearance_m", 0.0) or 0.0
    if v.distance_m > 0:
        where = f"within the {margin:g} m clearance (--clearance) of {v.label}"
    else:
        where = f"inside {v.label}"
    raise InvalidInputError(
        f"{what} {text} is {where}; pick a point in open air, or give --snap M to move it to the "
        "nearest free cell"
    )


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


def refuse_points_in_zones(live: Any, pts: Any, names: Any, texts: Any) -> None:
    """Refuse a plan's point inside a zone of the live airspace (one error naming the point and the zone)."""
    for i, (xy, n, t) in enumerate(zip(pts, names, texts, strict=True)):
        inside = live.check_route([xy])
        if not inside.clear:
            z = inside.violations[0]
            raise InvalidInputError(
                f"{n} {t} is inside zone {z.zone!r} ({z.restriction}) at {live.at.isoformat()}",
                point=n,
                point_index=i,
                reason="zone",
                xy=(float(xy[0]), float(xy[1])),
                obstacle=z.zone,
            )
