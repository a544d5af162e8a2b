"""Shared pieces of the command line: the map options and the one map-loading helper
every command uses, ``LAT,LON`` parsing, option types, progress bars, exit codes.

Coordinates on the command line are ``LAT,LON`` (as map apps show them);
every Python API takes (lon, lat).
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

import skyroute
from skyroute._errors import InvalidInputError, MissingDependencyError, SkyrouteError

__all__ = [
    "EXIT_ERROR",
    "EXIT_INPUT",
    "EXIT_NO_ROUTE",
    "EXIT_OK",
    "Progress",
    "add_map_options",
    "check_not_in_building",
    "count_arg",
    "field_summary",
    "is_saved_build",
    "load_map",
    "load_map_with_airspace",
    "missing_extra",
    "nonnegative_arg",
    "on_map",
    "parse_latlon",
    "positive_arg",
    "read_cli_zones",
    "to_local_checked",
]

log = logging.getLogger("skyroute")

EXIT_OK, EXIT_ERROR, EXIT_INPUT, EXIT_NO_ROUTE = 0, 1, 2, 3

DEFAULT_MIN_CELL_M = 3.0
"""Default ``--min-cell`` [m] of every command that decomposes a building map."""


class Progress:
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


def nonnegative_arg(name: str) -> Callable[[str], float]:
    """An argparse ``type`` accepting finite numbers >= 0; errors name the option."""

    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from exc
        if not (math.isfinite(v) and v >= 0):
            raise argparse.ArgumentTypeError(f"{name} must be >= 0, got {text!r}")
        return v

    return conv


def count_arg(text: str) -> int:
    try:
        v = int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from exc
    if not 1 <= v <= 50:
        raise argparse.ArgumentTypeError(f"must be between 1 and 50, got {text!r}")
    return v


def add_map_options(p: argparse.ArgumentParser, *, altitude_required: bool) -> None:
    p.add_argument(
        "--altitude",
        type=positive_arg("--altitude"),
        required=altitude_required,
        help="flight altitude above ground [m]; buildings reaching it are obstacles",
    )
    p.add_argument("--band", type=float, default=None, help="height of the flight band above --altitude [m]")
    p.add_argument("--center", help="clip the map to a circle around LAT,LON (with --radius)")
    p.add_argument(
        "--radius",
        type=positive_arg("--radius"),
        help="clip radius [m] (around --center, else the map centre)",
    )
    p.add_argument("--restrictions", help="GeoJSON (lon, lat) of no-fly polygons")
    p.add_argument(
        "--repulsion", type=positive_arg("--repulsion"), default=20.0, help="repulsion a of A = a I [m^2]"
    )
    p.add_argument(
        "--min-cell",
        type=positive_arg("--min-cell"),
        default=DEFAULT_MIN_CELL_M,
        help="smallest cell side [m]",
    )
    p.add_argument("--bound", choices=("exact", "paper"), default="exact", help="cell risk bound")
    add_zone_options(p)


def add_zone_options(p: argparse.ArgumentParser) -> None:
    """``--zones FILE`` (repeatable), ``--at``, ``--authorisation ID`` and the ground elevations."""
    p.add_argument(
        "--zones", action="append", default=[], metavar="FILE",
        help="zone file (GeoJSON no-fly areas, ED-269 or ED-318); repeatable",
    )  # fmt: skip
    p.add_argument(
        "--at", help="planned time for --zones, ISO 8601, e.g. 2026-12-20T10:00Z (default: now, UTC)"
    )
    p.add_argument(
        "--authorisation", action="append", default=[], metavar="ID",
        help="identifier of a REQ_AUTHORISATION zone the operator may enter; repeatable",
    )  # fmt: skip
    p.add_argument(
        "--ground-amsl", type=float, default=None, help="ground elevation above mean sea level [m]"
    )
    p.add_argument(
        "--ground-wgs84", type=float, default=None, help="ground height above the WGS84 ellipsoid [m]"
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
    from skyroute.decomposition import build_file
    from skyroute.map import load_city

    path = str(args.map)
    if is_saved_build(path):
        given = [
            flag
            for flag, name in (("--altitude", "altitude"), ("--center", "center"),
                               ("--radius", "radius"), ("--min-cell", "min_cell"))
            if getattr(args, name, None) is not None
        ]  # fmt: skip
        if given:
            log.warning("%s is a saved build; ignoring %s", path, ", ".join(given))
        if getattr(args, "zones", None):
            raise InvalidInputError(
                f"{path} is a saved build; --zones needs the building map (zones change the build)"
            )
        b = build_file.load_build(path)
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
        repulsion=getattr(args, "repulsion", None) or 20.0,
        restrictions=getattr(args, "restrictions", None),
    )
    log.info("loaded %s in %.2f s", path, time.perf_counter() - t0)
    zones = read_cli_zones(args)
    min_cell = getattr(args, "min_cell", None) or DEFAULT_MIN_CELL_M
    if zones:
        import dataclasses

        from skyroute.airspace import LiveAirspace

        at = getattr(args, "at", None)
        live = LiveAirspace(
            city, zones=zones, at=at, authorisations=getattr(args, "authorisation", None) or (),
            ground_amsl_m=getattr(args, "ground_amsl", None),
            ground_wgs84_m=getattr(args, "ground_wgs84", None),
            min_cell_m=min_cell, bound=getattr(args, "bound", "exact"),
            repulsion=getattr(args, "repulsion", None) or 20.0,
        )  # fmt: skip
        log.info(
            "zones: %d read, %d apply at %s: %s", len(zones), len(live.active), live.at.isoformat(),
            ", ".join(live.active) or "none",
        )  # fmt: skip
        return dataclasses.replace(city, field=live.field), live.decomposition, live
    if not decompose:
        return city, None, None
    levels = progress.levels("decomposing") if progress is not None else None
    dec = skyroute.decompose(
        city.field, min_cell_m=min_cell, bound=getattr(args, "bound", "exact"), progress=levels
    )
    return city, dec, None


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
    field = city.field
    if float(field.risk(xy)) >= 1.0:
        u = field[int(field.nearest_unit(xy))]
        name = u.properties.get("name") or u.properties.get("osm_id") or "a building"
        raise InvalidInputError(f"{what} {text} is inside a building ({name}); pick a point in open air")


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
