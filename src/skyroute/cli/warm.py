"""``skyroute warm`` (compile the planning kernels ahead of time) and the first-run compile line.

A fresh install compiles its numba kernels on first use (then loads them from the on-disk cache,
see :mod:`skyroute.kernel_cache`); a planning command's first run compiles about half of them in
a background process meanwhile (:func:`background_compile`). ``skyroute warm`` runs the pipeline
every command uses (map load, field, decomposition, graph, search, smoothing and refinement,
snapping, metrics, the exact check, a saved build and its landmarks) on a small part of the
embedded map, so that images and CI pay the compilation once, at build time. :func:`compile_line`
is the one line the CLI shows while a first run compiles.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, TextIO

from skyroute.cli.common import EXIT_OK, Progress
from skyroute.kernel_cache import BackgroundCompile, KernelCompile, compile_listener, kernel_dispatchers

__all__ = [
    "PLANNING_COMMANDS",
    "add_parser",
    "background_compile",
    "cmd_warm",
    "compile_line",
    "warm_kernels",
]

PLANNING_COMMANDS = frozenset({"demo", "plan", "build", "batch", "serve", "bench", "render", "view", "warm"})
"""Commands that decompose a map and plan on it: on a first run they compile part of the kernels
in a background process (:class:`skyroute.kernel_cache.BackgroundCompile`)."""

WARM_RADIUS_M = 120.0
"""Radius [m] of the part of the embedded map that ``skyroute warm`` plans on."""


def add_parser(sub: Any, common: argparse.ArgumentParser) -> None:
    """Register ``warm`` on the CLI's subparsers."""
    p = sub.add_parser(
        "warm",
        parents=[common],
        help="compile the planning kernels ahead of time (for images and CI; cached on disk)",
    )
    p.set_defaults(run=cmd_warm)


@contextlib.contextmanager
def compile_line(*, enabled: bool, stream: TextIO | None = None) -> Iterator[list[KernelCompile]]:
    """Show one line on ``stream`` (stderr, if a terminal) while kernels compile inside the block.

    The line is rewritten in place (``first run: compiling planning kernels, 12 of 30...``) and
    ends with how many were compiled and how long it took. Nothing is written when no kernel
    compiles (every later run loads them from the cache), when not ``enabled`` or when the
    stream is not a terminal (logs and pipes keep the output they had). Yields the list of
    compile events seen.
    """
    events: list[KernelCompile] = []
    out = sys.stderr if stream is None else stream
    if not enabled or not bool(getattr(out, "isatty", lambda: False)()):
        yield events
        return
    t0 = [0.0]

    def show(e: KernelCompile) -> None:
        events.append(e)
        if not e.started:
            return
        if e.count == 1:
            t0[0] = time.perf_counter()
        out.write(f"\rfirst run: compiling planning kernels, {e.count} of {e.total}...")
        out.flush()

    try:
        with compile_listener(show):
            yield events
    finally:
        n = sum(1 for e in events if e.started)
        if n:
            out.write(
                f"\rfirst run: compiled {n} planning kernels in {time.perf_counter() - t0[0]:.1f} s "
                "(cached on disk from now on)\x1b[K\n"
            )
            out.flush()


@contextlib.contextmanager
def background_compile(command: str) -> Iterator[BackgroundCompile]:
    """Inside the block, a first run of a planning command compiles the later-stage kernels in a
    background process (on the machine's second core); it is ended, if still running, on exit."""
    bg = BackgroundCompile()
    if command in PLANNING_COMMANDS:
        bg.start()
    try:
        yield bg
    finally:
        bg.stop()


def warm_kernels(*, radius_m: float = WARM_RADIUS_M) -> None:
    """Run every planning step once on a small part of the embedded map (compiles their kernels).

    The same calls, so the same argument types, as ``skyroute demo``, ``plan``, ``build``,
    ``batch`` and ``serve`` make: the kernels are compiled for their one signature and cached.
    """
    import numpy as np

    import skyroute
    from skyroute._errors import SkyrouteError
    from skyroute.build import load_build, save_build
    from skyroute.demo import DEMO_MIN_CELL_M, delivery_points
    from skyroute.map import DEFAULT_MAP_ALTITUDE_M, default_map_path
    from skyroute.map.height import DEFAULT_UNKNOWN_HEIGHT
    from skyroute.map.load import DEFAULT_CLEARANCE_M
    from skyroute.route.smoothing import path_cost, segments_free

    city = skyroute.load_city(
        default_map_path(),
        altitude_m=DEFAULT_MAP_ALTITUDE_M,
        radius_m=radius_m,
        unknown_height=DEFAULT_UNKNOWN_HEIGHT,
        clearance_m=DEFAULT_CLEARANCE_M,
    )
    dec = skyroute.decompose(city.field, min_cell_m=DEMO_MIN_CELL_M)
    planner = skyroute.Planner(dec, field=city.field)
    depot, customers = delivery_points(city, 1, seed=0, min_separation_m=0.5 * radius_m)
    route = planner.plan(depot, customers[0])
    skyroute.evaluate_route(route.waypoints, city)
    skyroute.verify_route(route.waypoints, city)
    skyroute.route_collides(route.waypoints, city.field)
    # what longer routes reach: refinement (the field's gradient, the segment checks) and a point
    # snapped out of an obstacle cell
    city.field.risk_and_gradient(route.waypoints)
    segments_free(dec, route.waypoints)
    path_cost(dec, route.waypoints, np.ones(len(dec)))
    blocked = np.flatnonzero(dec.zones == 0)
    if len(blocked):
        with contextlib.suppress(SkyrouteError):
            planner.plan(dec.centers[blocked[0]], customers[0], snap_m=radius_m)
    skyroute.Planner(dec, field=city.field, landmarks=2)
    with tempfile.TemporaryDirectory(prefix="skyroute-warm-") as tmp:
        path = Path(tmp) / "warm.skyroute"
        save_build(path, city, dec)
        saved = load_build(path)
        built = skyroute.Planner(saved.decomposition, field=saved.field)
        built.plan(depot, customers[0])
        del saved, built
    np.asarray(city.field.risk(np.asarray([depot])))


def cmd_warm(args: argparse.Namespace, progress: Progress) -> int:
    t0 = time.perf_counter()
    events: list[KernelCompile] = []
    with compile_listener(events.append):
        warm_kernels()
    compiled = sorted({e.kernel for e in events if e.started})
    ready = kernel_dispatchers()
    n_ready = sum(1 for d in ready.values() if d.signatures)
    if not args.quiet:
        paths = sorted({str(d.stats.cache_path) for d in ready.values() if d.signatures})
        print(
            f"warm: {len(compiled)} kernels compiled, {n_ready - len(compiled)} loaded from the cache "
            "(compiled by an earlier run or, meanwhile, by a background process), "
            f"in {time.perf_counter() - t0:.1f} s; {n_ready} of {len(ready)} kernels ready "
            "(the others compile on first use)"
        )
        for p in paths[:1]:
            print(f"kernel cache: {p}" + (f" (and {len(paths) - 1} more folders)" if len(paths) > 1 else ""))
    return EXIT_OK
