"""Regenerate the README and docs figures (docs/figures/*.png).

Usage (from the repository root, with the ``viz`` extra installed)::

    python scripts/make_figures.py            # writes docs/figures/*.png
    python scripts/make_figures.py -o OUTDIR  # elsewhere

Figures:

- ``helsinki_routes.png``: seeded deliveries over the embedded Helsinki map (always present).
- ``helsinki_decomposition.png``: its multi-scale decomposition, leaves per zone.
- ``boston_decomposition.png``, ``boston_routes.png``, ``boston_field.png``: Boston Seaport
  (40 m, 500 m radius, the paper's area) from ``../shared/data/cities`` (or
  ``$SKYROUTE_SHARED_DATA``); skipped with a note when absent.
- ``paper_figure.png``: a full-width (182 mm) paper-style figure like the paper's Fig. 2: buildings,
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
    paper_style,
    plot_decomposition,
    plot_field,
    plot_routes,
    save_figure,
    save_route_figure,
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default=str(ROOT / "docs" / "figures"), help="output folder")
    args = ap.parse_args()
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    # Helsinki, the embedded map
    hel = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=DEFAULT_MAP_RADIUS_M)
    hel_dec = skyroute.decompose(hel.field, min_cell_m=2.0)
    routes, labels = deliveries(hel, hel_dec, 6, seed=0)
    save_route_figure(hel, routes, out / "helsinki_routes.png", decomposition=hel_dec, labels=labels)
    ax = plot_decomposition(hel_dec)
    ax.set_title(f"Helsinki at {DEFAULT_MAP_ALTITUDE_M:g} m: {len(hel_dec):,} leaves")
    save_figure(ax.figure, out / "helsinki_decomposition.png", dpi=150)
    print(f"helsinki: {len(hel_dec):,} leaves")

    # Boston Seaport, the paper's area, when the shared data are present
    paper_city, paper_dec, paper_name = hel, hel_dec, f"Helsinki ({DEFAULT_MAP_ALTITUDE_M:g} m AGL)"
    path = shared_cities() / BOSTON["file"]
    if path.exists():
        bos = load_city(
            path, altitude_m=BOSTON["altitude_m"], center=BOSTON["center"], radius_m=BOSTON["radius_m"]
        )
        bos_dec = skyroute.decompose(bos.field, min_cell_m=2.0)
        ax = plot_decomposition(bos_dec)
        ax.set_title(f"Boston Seaport at {BOSTON['altitude_m']:g} m: {len(bos_dec):,} leaves")
        save_figure(ax.figure, out / "boston_decomposition.png", dpi=150)
        routes, labels = deliveries(bos, bos_dec, 6, seed=1)
        ax = plot_routes(bos, routes, labels=labels)
        ax.set_title(f"Boston Seaport at {BOSTON['altitude_m']:g} m: 6 deliveries")
        save_figure(ax.figure, out / "boston_routes.png", dpi=150)
        ax = plot_field(bos, extent=(-250.0, -250.0, 250.0, 250.0), resolution=800)
        plot_routes(bos, routes, ax=ax, buildings=False, legend=False, extent=(-250.0, -250.0, 250.0, 250.0))
        ax.set_title("Boston Seaport: risk field (centre 500 m)")
        save_figure(ax.figure, out / "boston_field.png", dpi=150)
        paper_city, paper_dec, paper_name = bos, bos_dec, f"Boston, MA ({BOSTON['altitude_m']:g} m AGL)"
        print(f"boston: {len(bos_dec):,} leaves")
    else:
        print(f"boston: skipped ({path} is absent)")

    # paper-style figure: buildings | risk field | decomposition, 182 mm wide, 8 pt
    with paper_style(columns=2, height_in=2.45):
        from matplotlib.figure import Figure

        fig = Figure()
        a, b, c = fig.subplots(1, 3)
        plot_routes(paper_city, [], ax=a, colorbar=False, lonlat_ticks=False)
        a.set_title(f"(a) {paper_name}")
        plot_field(paper_city, ax=b, resolution=600)
        b.set_title("(b) risk field")
        plot_decomposition(paper_dec, ax=c, edge_width=0.08, legend=False)
        c.set_title(f"(c) cells, {len(paper_dec):,} leaves")
        for ax in (b, c):
            ax.set_ylabel("")
        save_figure(fig, out / "paper_figure.png", dpi=300)
    print(f"wrote {out}/*.png in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
