"""The ``skyroute render`` and ``skyroute view`` subcommands (loaded by :mod:`skyroute.cli`).

``render MAP -o FIG.(png|svg|pdf)`` draws a static figure; ``view MAP -o
map.html`` writes the offline interactive map. MAP is a building map (needs
``--altitude``) or a saved build from ``skyroute build``; ``--routes`` takes a
GeoJSON FeatureCollection of LineStrings in (lon, lat[, alt]) as written by
``skyroute plan`` / ``skyroute demo``.
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from skyroute._errors import InvalidInputError, MissingDependencyError
from skyroute.cli.common import DEFAULT_MIN_CELL_M, load_map, positive_arg

__all__ = ["LAYERS", "add_parser", "load_routes", "parse_bbox"]

log = logging.getLogger(__name__)

LAYERS = ("field", "cells", "buildings", "routes")


def add_parser(sub: Any, name: str, common: argparse.ArgumentParser) -> None:
    """Register subcommand ``name`` ("render" or "view") on the CLI's subparsers."""
    if name == "render":
        p = sub.add_parser(name, parents=[common], help="draw a map, its cells and routes to PNG/SVG/PDF")
    elif name == "view":
        p = sub.add_parser(name, parents=[common], help="write an offline interactive HTML map")
    else:
        raise ValueError(f"unknown viz command {name!r}")
    p.add_argument(
        "map",
        metavar="MAP",
        nargs="?",
        default=None,
        help="building map file or a saved build (skyroute build); default: the embedded Helsinki map "
        "at its default altitude and radius, as skyroute serve shows it",
    )
    p.add_argument(
        "--altitude",
        type=positive_arg("--altitude"),
        help="flight altitude [m] (building maps; the embedded map's default when it is the map)",
    )
    p.add_argument(
        "--center", metavar="LAT,LON", help="clip the map to a circle around LAT,LON (with --radius)"
    )
    p.add_argument("--radius", type=positive_arg("--radius"), help="clip radius [m]")
    p.add_argument("--routes", metavar="FILE", help="GeoJSON routes (lon, lat), e.g. from skyroute plan")
    p.add_argument(
        "--min-cell",
        type=positive_arg("--min-cell"),
        default=None,
        help=f"smallest cell side [m] (building maps; default {DEFAULT_MIN_CELL_M:g})",
    )
    p.add_argument("--bound", choices=("exact", "paper"), default="exact", help="cell risk bound")
    p.add_argument("-o", "--output", required=True, help="output file")
    if name == "render":
        p.add_argument(
            "--layers",
            default="cells,buildings,routes",
            help="comma-separated, drawn bottom to top: field,cells,buildings,routes "
            "(default cells,buildings,routes; cells over field are outlines)",
        )
        p.add_argument("--bbox", help="area drawn: xmin,ymin,xmax,ymax [m] or LAT,LON,LAT,LON (two corners)")
        p.add_argument(
            "--dpi",
            type=positive_arg("--dpi"),
            default=None,
            help="resolution of a PNG and of the cell/field layers in SVG/PDF (default 200; 300 --paper)",
        )
        p.add_argument(
            "--paper",
            nargs="?",
            const="single",
            choices=("single", "double"),
            help="paper figure: single column (89 mm, the default of a bare --paper) or double "
            "column (183 mm) wide, 8 pt fonts (>= 6 pt), keys below the map, embedded fonts",
        )
        p.add_argument("--title", help="figure title (default: map name and flight altitude)")
        p.set_defaults(run=run_render)
    else:
        p.add_argument("--cells", action="store_true", help="add the cells layer (coloured by zone)")
        p.add_argument(
            "--max-cells",
            type=int,
            default=None,
            help="leave the cells layer out above this many leaves (default 300000)",
        )
        p.set_defaults(run=run_view)


# -- inputs -------------------------------------------------------------------------------------
def load_routes(path: str | Path, city: Any) -> list[dict[str, Any]]:
    """Routes of a GeoJSON file (:func:`skyroute.export.read_routes`) placed on ``city`` in local metres.

    Returns a list of ``{"name", "waypoints" (K, 2) [m], "properties"}``.

    Raises
    ------
    InvalidInputError
        For every problem :func:`~skyroute.export.read_routes` reports, or a map
        without a geographic reference.
    """
    from skyroute.export import read_routes

    if getattr(city, "projection", None) is None:
        raise InvalidInputError(
            f"{path}: the map has no geographic reference, so lon/lat routes cannot be placed"
        )
    return [
        {
            "name": r["name"],
            "waypoints": np.asarray(city.to_local(r["waypoints_lonlat"])),
            "properties": r["properties"],
        }
        for r in read_routes(path)
    ]


def parse_bbox(text: str, city: Any) -> tuple[float, float, float, float]:
    """``xmin,ymin,xmax,ymax`` [m] or ``LAT,LON,LAT,LON`` (two corners) -> local extent [m].

    Four numbers are read as two LAT,LON corners when the map has a geographic
    reference, all four are valid degrees, and the box they make overlaps the
    map; otherwise as metres in the map's local frame.
    """
    parts = [s.strip() for s in str(text).split(",")]
    try:
        v = [float(s) for s in parts]
    except ValueError as exc:
        raise InvalidInputError(f"--bbox must be 4 numbers separated by commas, got {text!r}") from exc
    if len(v) != 4 or not all(map(math.isfinite, v)):
        raise InvalidInputError(
            f"--bbox must be 4 finite numbers (xmin,ymin,xmax,ymax or LAT,LON,LAT,LON), got {text!r}"
        )
    ext = tuple(float(e) for e in city.extent)
    if (
        getattr(city, "projection", None) is not None
        and all(-90 <= v[k] <= 90 for k in (0, 2))
        and all(-180 <= v[k] <= 180 for k in (1, 3))
    ):
        xy = np.asarray(city.to_local(np.array([[v[1], v[0]], [v[3], v[2]]])))
        x0, x1 = sorted(xy[:, 0])
        y0, y1 = sorted(xy[:, 1])
        if x0 < ext[2] and x1 > ext[0] and y0 < ext[3] and y1 > ext[1] and x1 > x0 and y1 > y0:
            return (float(x0), float(y0), float(x1), float(y1))
    x0, y0, x1, y1 = v
    if not (x0 < x1 and y0 < y1):
        raise InvalidInputError(f"--bbox in metres needs xmin < xmax and ymin < ymax, got {text!r}")
    if x1 <= ext[0] or x0 >= ext[2] or y1 <= ext[1] or y0 >= ext[3]:
        raise InvalidInputError(
            f"--bbox {text!r} does not overlap the map (extent x {ext[0]:.0f}..{ext[2]:.0f} m, "
            f"y {ext[1]:.0f}..{ext[3]:.0f} m; or give LAT,LON,LAT,LON)"
        )
    return (x0, y0, x1, y1)


def _parse_layers(text: str, have_routes: bool) -> list[str]:
    layers = [s.strip() for s in str(text).split(",") if s.strip()]
    bad = [s for s in layers if s not in LAYERS]
    if bad or not layers:
        raise InvalidInputError(f"--layers: unknown layer(s) {bad!r}; choose from {','.join(LAYERS)}")
    if "routes" in layers and not have_routes:
        if text != "cells,buildings,routes":  # the default asks for routes only if given
            raise InvalidInputError("--layers routes needs --routes FILE")
        layers.remove("routes")
    return layers


def embedded_defaults(args: argparse.Namespace) -> None:
    """No MAP, or the embedded map itself: its default altitude and radius, as ``skyroute serve``."""
    from skyroute.map import DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M, default_map_path

    if args.map is None:
        args.map = str(default_map_path())
    try:
        embedded = Path(args.map).resolve() == default_map_path().resolve()
    except OSError:
        embedded = False
    if not embedded:
        return
    if args.altitude is None:
        args.altitude = DEFAULT_MAP_ALTITUDE_M
    if args.radius is None and args.center is None:
        args.radius = DEFAULT_MAP_RADIUS_M


def _viz_module(name: str, purpose: str) -> Any:
    """Import ``skyroute.viz.<name>``, naming the ``viz`` extra when matplotlib is missing."""
    import importlib

    try:
        return importlib.import_module(f"skyroute.viz.{name}")
    except ImportError as exc:
        missing = getattr(exc, "name", None) or "matplotlib"
        if missing.startswith("skyroute"):
            missing = "matplotlib"
        raise MissingDependencyError(missing, "viz", purpose) from exc


# -- commands -------------------------------------------------------------------------------
def run_render(args: argparse.Namespace, progress: Any) -> int:
    """``skyroute render``: a static figure of the chosen layers."""
    figures = _viz_module("figures", "skyroute render")

    out = Path(args.output)
    if out.suffix.lower() not in figures.FIGURE_FORMATS:
        raise InvalidInputError(f"-o {out}: the figure must be .png, .svg or .pdf")
    layers = _parse_layers(args.layers, args.routes is not None)
    t0 = time.perf_counter()
    embedded_defaults(args)
    city, dec = load_map(args, progress, decompose="cells" in layers)
    routes = load_routes(args.routes, city) if args.routes else []
    extent = parse_bbox(args.bbox, city) if args.bbox else None
    t1 = time.perf_counter()
    fig = figures.map_figure(
        city,
        [r["waypoints"] for r in routes],
        labels=[r["name"] for r in routes],
        decomposition=dec,
        layers=[v for v in layers if v != "cells" or dec is not None],
        extent=extent,
        paper=args.paper,
        title=args.title,
    )
    dpi = args.dpi if args.dpi is not None else (300.0 if args.paper else 200.0)
    figures.save_figure(fig, out, dpi=dpi)
    t2 = time.perf_counter()
    log.info("render: loaded in %.2f s, drew and saved in %.2f s", t1 - t0, t2 - t1)
    if not args.quiet:
        n = f", {len(dec):,} leaves" if dec is not None else ""
        print(f"wrote {out} ({','.join(layers)}{n}) in {t2 - t0:.1f} s")
    return 0


def run_view(args: argparse.Namespace, progress: Any) -> int:
    """``skyroute view``: the offline interactive HTML map."""
    html = _viz_module("html", "skyroute view")

    out = Path(args.output)
    if out.suffix.lower() not in (".html", ".htm"):
        raise InvalidInputError(f"-o {out}: the map must be an .html file")
    if args.max_cells is not None and args.max_cells < 0:
        raise InvalidInputError(f"--max-cells must be >= 0, got {args.max_cells!r}")
    t0 = time.perf_counter()
    embedded_defaults(args)
    city, dec = load_map(args, progress, decompose=args.cells)
    routes = load_routes(args.routes, city) if args.routes else None
    max_cells = html.DEFAULT_MAX_CELLS if args.max_cells is None else args.max_cells
    html.write_html_map(
        city, out, routes=routes, decomposition=dec if args.cells else None, max_cells=max_cells
    )
    if not args.quiet:
        size = out.stat().st_size / 1e3
        note = ""
        if args.cells and dec is not None and len(dec) > max_cells:
            note = f"; cells layer left out: {len(dec):,} cells, more than --max-cells {max_cells:,}"
        print(f"wrote {out} ({size:.0f} kB{note}) in {time.perf_counter() - t0:.1f} s")
    return 0
