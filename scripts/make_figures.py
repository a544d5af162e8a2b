"""Regenerate the README and docs figures (docs/figures/*.png).

Usage (from the repository root, with the ``viz`` extra installed)::

    python scripts/make_figures.py            # writes docs/figures/*.png
    python scripts/make_figures.py -o OUTDIR  # elsewhere

Figures:

- ``helsinki_routes.png``: seeded deliveries over the embedded Helsinki map (always present).
- ``helsinki_decomposition.png``: its multi-scale decomposition, leaves per zone.
- ``boston_decomposition.png``, ``boston_routes.png``, ``boston_field.png``: Boston Seaport
  (40 m, 500 m radius, the paper's area) from ``../shared/data/cities`` (or
  ``$SKYROUTE_SHARED_DATA``); skipped with a note when absent. ``boston_field.png`` shows the
  centre 500 m with the distance colour scale (halos visible at map scale).
- ``paper_column.png``: the Boston deliveries as a single-column (89 mm) paper figure, the
  ``skyroute render --paper`` preset (Helsinki when Boston is absent).
- ``paper_figure.png``: a full-width (183 mm) paper-style figure like the paper's Fig. 2: buildings,
  risk field and decomposition of Boston (Helsinki when Boston is absent).

Everything is seeded: re-running gives the same pictures.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

import skyroute
from skyroute.demo import delivery_points
from skyroute.map import DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M, default_map_path, load_city
from skyroute.viz import (
    fit_map_height,
    map_figure,
    map_title,
    paper_style,
    plot_decomposition,
    plot_field,
    plot_routes,
    save_figure,
)

ROOT = Path(__file__).resolve().parents[1]
BOSTON = {
    "file": "boston_seaport.geojson",
    "center": (-71.05727, 42.35624),
    "altitude_m": 40.0,
    "radius_m": 500.0,
}


def shared_cities() -> Path:
    env = os.environ.get("SKYROUTE_SHARED_DATA")
    return Path(env) if env else ROOT.parent / "shared" / "data" / "cities"


def deliveries(city, dec, n: int, seed: int) -> tuple[list[np.ndarray], list[str]]:
    planner = skyroute.Planner(dec)
    depot, customers = delivery_points(city, n, seed=seed)
    routes = [planner.plan(depot, c).waypoints for c in customers]
    return routes, [f"delivery {i + 1}" for i in range(len(routes))]


def cells_figure(city, dec) -> object:
    """The decomposition alone (zone key beside it), titled with the map, altitude and leaf count."""
    return map_figure(
        city,
        decomposition=dec,
        layers=["cells"],
        size_in=(8.0, 6.2),
        title=map_title(city, detail=f"{len(dec):,} leaves"),
    )


def paper_figure(city, dec, path: Path) -> None:
    """(a) buildings by height class, (b) risk field (distance scale), (c) cells: 183 mm wide, 8 pt."""
    with paper_style(columns=2, height_in=3.6):
        from matplotlib.figure import Figure

        fig = Figure()
        a, b, c = fig.subplots(1, 3)
        name = map_title(city).replace(", flight altitude", " at")
        plot_routes(city, [], ax=a, lonlat_ticks=False, key_side="bottom", legend="key", title=f"(a) {name}")
        plot_field(city, ax=b, resolution=600, key_side="bottom")
        b.set_title("(b) risk field")
        plot_decomposition(dec, ax=c, edge_width=0.08, key_side="bottom", legend="colorbar")
        c.set_title(f"(c) cells, {len(dec):,} leaves")
        for ax in (b, c):
            ax.set_ylabel("")
        fit_map_height(fig, b)
        save_figure(fig, path, dpi=300)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default=str(ROOT / "docs" / "figures"), help="output folder")
    args = ap.parse_args()
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    # Helsinki, the embedded map
    # the planner's default unknown-height policy: a building with no usable height is an obstacle
    hel = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=DEFAULT_MAP_RADIUS_M)
    hel_dec = skyroute.decompose(hel.field, min_cell_m=2.0)
    routes, labels = deliveries(hel, hel_dec, 6, seed=0)
    save_figure(
        map_figure(hel, routes, labels=labels, decomposition=hel_dec, size_in=(8.0, 6.2)),
        out / "helsinki_routes.png",
        dpi=150,
    )
    save_figure(cells_figure(hel, hel_dec), out / "helsinki_decomposition.png", dpi=150)
    print(f"helsinki: {len(hel_dec):,} leaves")

    # Boston Seaport, the paper's area, when the shared data are present
    paper_city, paper_dec, paper_routes = hel, hel_dec, (routes, labels)
    path = shared_cities() / BOSTON["file"]
    if path.exists():
        bos = load_city(
            path,
            altitude_m=BOSTON["altitude_m"],
            center=BOSTON["center"],
            radius_m=BOSTON["radius_m"],
        )
        bos_dec = skyroute.decompose(bos.field, min_cell_m=2.0)
        save_figure(cells_figure(bos, bos_dec), out / "boston_decomposition.png", dpi=150)
        routes, labels = deliveries(bos, bos_dec, 6, seed=1)
        save_figure(
            map_figure(bos, routes, labels=labels, size_in=(8.0, 6.2)), out / "boston_routes.png", dpi=150
        )
        centre = (-250.0, -250.0, 250.0, 250.0)
        title = map_title(bos, detail="risk field, centre 500 m")
        fig = map_figure(
            bos,
            routes,
            labels=labels,
            layers=["field", "routes"],
            extent=centre,
            size_in=(8.0, 6.2),
            title=title,
        )
        save_figure(fig, out / "boston_field.png", dpi=150)
        paper_city, paper_dec, paper_routes = bos, bos_dec, (routes, labels)
        print(f"boston: {len(bos_dec):,} leaves")
    else:
        print(f"boston: skipped ({path} is absent)")

    fig = map_figure(paper_city, paper_routes[0], labels=paper_routes[1], paper="single")
    save_figure(fig, out / "paper_column.png", dpi=300)
    paper_figure(paper_city, paper_dec, out / "paper_figure.png")
    print(f"wrote {out}/*.png in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
