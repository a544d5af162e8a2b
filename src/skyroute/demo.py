"""The main job on the embedded default map: a handful of drone deliveries over central Helsinki.

Used by ``skyroute demo``. Everything runs offline from the map bundled in the
package (© OpenStreetMap contributors, ODbL 1.0; see ``skyroute/map/data/NOTICE.md``).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import skyroute
from skyroute._errors import InvalidInputError, MapDataError, MissingDependencyError
from skyroute.kernel_cache import KernelCompile, background_wait_s, compile_listener
from skyroute.map import DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M, CityMap, default_map_path, load_city
from skyroute.map.height import DEFAULT_UNKNOWN_HEIGHT
from skyroute.map.load import DEFAULT_CLEARANCE_M
from skyroute.route.checked import checked_route

__all__ = ["DEMO_MIN_CELL_M", "Delivery", "delivery_points", "run_demo"]

log = logging.getLogger(__name__)

DEMO_MIN_CELL_M = 2.0
"""Smallest cell [m] of the demo's decomposition."""


@dataclass(frozen=True)
class Delivery:
    """One planned delivery of the demo (local metres and its metrics).

    ``verified_clearance_m`` is the exact distance [m] from the route to the
    nearest blocking footprint as read (:func:`~skyroute.route.verify.verify_route`).
    """

    name: str
    route: skyroute.Route
    metrics: skyroute.RouteMetrics
    collides: bool
    verified_clearance_m: float = float("inf")


def delivery_points(
    city: CityMap, n: int, *, seed: int, min_separation_m: float = 250.0
) -> tuple[np.ndarray, list[np.ndarray]]:
    """A depot near the map centre and ``n`` seeded customer points in free air [m]."""
    rng = np.random.default_rng(seed)
    r = city.radius_m or 0.5 * min(city.extent[2] - city.extent[0], city.extent[3] - city.extent[1])
    field = city.field
    # depot: the free point closest to the centre
    ring = rng.uniform(-0.15 * r, 0.15 * r, (4000, 2))
    ok = np.asarray(field.risk(ring)) <= 0.2
    cand = ring[ok]
    depot = cand[np.argmin(np.hypot(*cand.T))]
    customers: list[np.ndarray] = []
    for _ in range(200):
        if len(customers) >= n:
            break
        ang = rng.uniform(0, 2 * np.pi, 2000)
        rad = r * 0.92 * np.sqrt(rng.uniform(0.1, 1.0, 2000))
        pts = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])
        pts = pts[(np.asarray(field.risk(pts)) <= 0.2) & (np.hypot(*(pts - depot).T) >= min_separation_m)]
        for p in pts:
            if len(customers) < n and all(np.hypot(*(p - c)) >= 100.0 for c in customers):
                customers.append(p)
    if len(customers) < n:
        raise MapDataError(f"found only {len(customers)} of {n} delivery points in free air on the map")
    return depot, customers


def run_demo(
    out_dir: Path,
    *,
    deliveries: int = 6,
    seed: int = 0,
    quiet: bool = False,
    progress: Any = None,
    echo: Callable[[str], None] | None = None,
) -> list[Delivery]:
    """Plan deliveries on the embedded map and write routes and a figure into ``out_dir``.

    Writes ``routes.geojson`` (all routes, lon/lat), ``delivery-<i>.plan``
    (QGroundControl missions) and ``deliveries.png`` (needs the ``viz`` extra).
    ``echo`` receives the human-readable table (the CLI passes ``print``; by
    default the lines go to the log at INFO level).
    """
    if echo is None:
        echo = log.info
    compiling = _CompileClock()
    with compile_listener(compiling):
        return _run_demo(out_dir, deliveries, seed, quiet, progress, echo, compiling)


class _CompileClock:
    """Seconds [s] spent compiling kernels: numba's outermost compilations (nested ones are inside
    them) plus the waits for a background compile (:func:`skyroute.kernel_cache.background_wait_s`)."""

    def __init__(self) -> None:
        self.depth = 0
        self.compiled_s = 0.0
        self.kernels = 0
        self._waited0 = background_wait_s()

    def __call__(self, e: KernelCompile) -> None:
        self.depth += 1 if e.started else -1
        if e.started:
            self.kernels += 1
        elif self.depth == 0:
            self.compiled_s += e.seconds

    @property
    def seconds(self) -> float:
        return self.compiled_s + background_wait_s() - self._waited0


def _run_demo(
    out_dir: Path,
    deliveries: int,
    seed: int,
    quiet: bool,
    progress: Any,
    echo: Callable[[str], None],
    compiling: _CompileClock,
) -> list[Delivery]:
    from skyroute.export import write_route, write_routes

    t0 = time.perf_counter()
    if out_dir.exists() and not out_dir.is_dir():
        raise InvalidInputError(
            f"demo output {str(out_dir)!r} exists and is not a folder; give a folder (-o)"
        )
    city = load_city(
        default_map_path(),
        altitude_m=DEFAULT_MAP_ALTITUDE_M,
        radius_m=DEFAULT_MAP_RADIUS_M,
        unknown_height=DEFAULT_UNKNOWN_HEIGHT,
        clearance_m=DEFAULT_CLEARANCE_M,
    )
    levels = progress.levels("decomposing") if progress is not None else None
    dec = skyroute.decompose(city.field, min_cell_m=DEMO_MIN_CELL_M, progress=levels)
    planner = skyroute.Planner(dec, field=city.field)  # routes refined against the field
    t_build = time.perf_counter() - t0
    depot, customers = delivery_points(city, deliveries, seed=seed)
    # the first route of a fresh install compiles the search, smoothing, refinement and check
    # kernels (cached on disk afterwards): one untimed route through the same steps keeps that
    # one-time cost out of the per-route times
    warm = checked_route(planner, [depot, customers[0]], against=city, decimals=None, what="warm-up")
    skyroute.route_collides(warm.waypoints_m, city.field)
    results: list[Delivery] = []
    checked = []
    for i, c in enumerate(customers, start=1):
        # the exact safety check, against the footprints as read: a failure writes nothing; the demo
        # writes its (lon, lat) unrounded (decimals=None), as it always has; the minimum clearance
        # written is the verification's own
        done = checked_route(
            planner,
            [depot, c],
            against=city,
            decimals=None,
            what=f"delivery-{i}",
            tail=lambda ck: {
                "min_clearance_m": round(ck.report.min_clearance_m, 3),
                "clearance_m": DEFAULT_CLEARANCE_M,
                "altitude_m": DEFAULT_MAP_ALTITUDE_M,
                "bound": dec.bound,
                "min_cell_m": DEMO_MIN_CELL_M,
                "planner": f"skyroute {skyroute.__version__}",
            },
        )
        assert done.route is not None
        checked.append(done)
        results.append(
            Delivery(
                f"delivery-{i}",
                done.route,
                done.metrics,
                skyroute.route_collides(done.waypoints_m, city.field),
                done.report.min_clearance_m,
            )
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    exported = []
    for d, done in zip(results, checked, strict=True):
        lonlat = done.waypoints_lonlat
        exported.append(
            {
                "name": d.name,
                "waypoints_lonlat": lonlat,
                "altitude_m": DEFAULT_MAP_ALTITUDE_M,
                "properties": done.properties,
            }
        )
        write_route(out_dir / f"{d.name}.plan", lonlat, altitude_m=DEFAULT_MAP_ALTITUDE_M)
    write_routes(out_dir / "routes.geojson", exported)
    figure = out_dir / "deliveries.png"
    try:
        from skyroute.viz import save_route_figure

        save_route_figure(
            city,
            [d.route.waypoints for d in results],
            figure,
            decomposition=dec,
            labels=[d.name for d in results],
        )
    except (ImportError, MissingDependencyError) as exc:
        log.warning("figure skipped: %s", exc)
        figure = None  # type: ignore[assignment]
    if not quiet:
        s = city.summary()
        echo(
            f"Central Helsinki at {DEFAULT_MAP_ALTITUDE_M:g} m: {s.get('blocking', '?')} of "
            f"{s.get('buildings', '?')} buildings block the flight level "
            f"(radius {DEFAULT_MAP_RADIUS_M:g} m). © OpenStreetMap contributors"
        )
        st = dec.stats()
        echo(
            f"decomposition: {st['leaves']} leaves (cells {st['min_leaf_m']:.2f}-{st['max_leaf_m']:.0f} m), "
            f"map + decomposition + graph in {t_build:.2f} s"
            + (
                f"\nfirst run: {compiling.seconds:.1f} s of this run compiled kernels ({compiling.kernels} "
                "compilations, waits for the background compile included; cached from now on)"
                if compiling.kernels or compiling.seconds > 0.5
                else ""
            )
            + "\n"
        )
        echo(
            f"{'route':<12} {'length [m]':>10} {'peak risk':>10} {'cum. risk':>10} "
            f"{'time [ms]':>10} {'clear [m]':>10}"
        )
        for d in results:
            echo(
                f"{d.name:<12} {d.metrics.length_m:>10.1f} {d.metrics.peak_risk:>10.3f} "
                f"{d.metrics.cumulative_risk:>10.2f} {d.route.time_s * 1e3:>10.2f} "
                f"{d.verified_clearance_m:>10.2f}"
            )
        echo(
            f"\nevery route verified against the exact footprints: at least {DEFAULT_CLEARANCE_M:g} m "
            f"from every blocking building ({s['unknown_heights']} buildings without a usable height "
            "count as obstacles)"
        )
        echo(
            f"wrote {out_dir / 'routes.geojson'}, {len(results)} QGroundControl .plan files"
            + (f" and {figure}" if figure else " (no figure: pip install 'skyroute[viz]')")
        )
    return results
