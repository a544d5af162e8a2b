"""Operational intents and strategic deconfliction (issue 25): figures printed, not timed tests.

1. Reading and indexing: N intents (3 polygon volumes each, random over 2 km, random hour-long
   windows) as a JSON file -> ``read_intents`` -> ``IntentIndex``; also the same intents through
   the standard's models (``ImplicitDict.parse``) on a sample, for the design comparison.
2. Deconflicted queries on the 2 km synthetic city (``skyroute.synthetic_city`` footprints,
   heights seeded: most 8-30 m, one in eight a 40-150 m tower; a flight at 40 m), against 1,000
   random intents: median query time unconstrained (``LiveAirspace.plan``) vs ``deconflict``.
3. Random deconfliction cases with an independent 4D check: for each, a few intents placed on
   and near the unconstrained route with windows that open and close during the flight, then
   every accepted flight checked by ``tests/fourd_helpers.py`` (its times recomputed from the
   waypoints and speeds, each leg buffered with shapely, every intent volume of equal or higher
   priority read from the raw JSON; no skyroute schedule, volume or index code). Prints the
   number of intersections (must be 0).
4. The same for 3D routes over flight levels 30/60/90 m (``deconflict_levels``: level change,
   detour, later departure).

Usage::

    PYTHONPATH=src python benchmarks/bench_intents.py [--intents 10000] [--queries 60] [--cases 500]
        [--level-cases 100] [--sections read,queries,cases,levels]
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from skyroute import synthetic_city
from skyroute.airspace import LiveAirspace
from skyroute.airspace.conflict import Buffers, IntentIndex
from skyroute.airspace.deconflict import ConflictError, deconflict
from skyroute.airspace.intent import read_intents
from skyroute.field.risk_field import RiskField
from skyroute.field.unit import Unit
from skyroute.map.city_map import BuildingTable, CityMap
from skyroute.map.projection import LocalProjection
from skyroute.route.schedule import Schedule

T0 = dt.datetime(2026, 12, 22, 10, tzinfo=dt.UTC)
PROJ = LocalProjection.from_center(24.94, 60.17)
ALT = 40.0


def rfc(s: float) -> dict:
    return {
        "value": (T0 + dt.timedelta(seconds=float(s))).isoformat().replace("+00:00", "Z"),
        "format": "RFC3339",
    }


def box_volume(x, y, r, lo, hi, t0, t1) -> dict:
    ll = PROJ.to_lonlat(np.array([[x - r, y - r], [x + r, y - r], [x + r, y + r], [x - r, y + r]]))
    return {
        "volume": {
            "outline_polygon": {"vertices": [{"lng": float(a), "lat": float(b)} for a, b in ll]},
            "altitude_lower": {"value": float(lo), "reference": "W84", "units": "M"},
            "altitude_upper": {"value": float(hi), "reference": "W84", "units": "M"},
        },
        "time_start": rfc(t0),
        "time_end": rfc(t1),
    }


def intent(i: int, vols: list, priority: int = 0) -> dict:
    return {
        "reference": {
            "id": f"oi-{i:06d}",
            "manager": "uss-b",
            "uss_availability": "Normal",
            "version": 1,
            "state": "Accepted",
            "time_start": vols[0]["time_start"],
            "time_end": vols[-1]["time_end"],
            "uss_base_url": "https://uss-b.example",
            "subscription_id": "sub",
        },
        "details": {"volumes": vols, "off_nominal_volumes": [], "priority": priority},
    }


def random_intents(rng: np.random.Generator, n: int, size_m: float = 2000.0) -> list[dict]:
    out = []
    for i in range(n):
        a = float(rng.uniform(-600, 3600))
        vols = []
        for _ in range(3):
            x, y = rng.uniform(0, size_m, 2)
            lo = float(rng.uniform(0, 100))
            vols.append(
                box_volume(x, y, float(rng.uniform(10, 60)), lo, lo + float(rng.uniform(10, 50)), a, a + 300)
            )
            a += 300
        out.append(intent(i, vols))
    return out


def height_city(size_m: float = 2000.0, seed: int = 1) -> CityMap:
    field = synthetic_city(size_m=size_m, n_buildings=300, seed=seed)
    rng = np.random.default_rng(seed)
    geoms = [u.geometry for u in field.units]
    n = len(geoms)
    heights = np.where(rng.random(n) < 0.125, rng.uniform(40, 150, n), rng.uniform(8, 30, n)).round(1)
    blocking = heights >= ALT
    ids = [f"s{i}" for i in range(n)]
    table = BuildingTable(
        geoms, heights, np.zeros(n), blocking, ids, [None] * n, ["tagged"] * n, np.zeros(n, bool)
    )
    units = [Unit(g, 20.0, properties={"osm_id": ids[i]}) for i, g in enumerate(geoms) if blocking[i]]
    extent = (-20.0, -20.0, size_m + 20, size_m + 20)
    return CityMap(
        RiskField(units, extent=extent),
        table,
        PROJ.center,
        PROJ,
        extent,
        ALT,
        None,
        None,
        Path("synthetic"),
        "geojson",
        name="synthetic 2 km",
    )


def free_pairs(live: LiveAirspace, rng: np.random.Generator, n: int, lo: float, hi: float) -> list:
    dec = live.decomposition
    free = np.flatnonzero(dec.zones > 0)
    out = []
    while len(out) < n:
        a, b = dec.centers[rng.choice(free, 2)]
        if lo <= np.hypot(*(b - a)) <= hi:
            out.append((a, b))
    return out


def section_read(args: argparse.Namespace) -> None:
    rng = np.random.default_rng(0)
    objs = random_intents(rng, args.intents)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "intents.json"
        path.write_text(json.dumps(objs), encoding="utf-8")
        size = path.stat().st_size
        times, cpu, parse = [], [], []
        for _ in range(3):
            t0, c0 = time.perf_counter(), time.process_time()
            s = read_intents(path)
            index = IntentIndex(s, PROJ, ground_wgs84_m=0.0)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            c0 = time.process_time()
            json.loads(path.read_text(encoding="utf-8"))  # the standard library's parse alone, side by side
            parse.append(time.process_time() - c0)
    print(
        f"[read+index] {args.intents} intents, {s.n_volumes} volumes, {size / 1e6:.1f} MB JSON: "
        f"median {statistics.median(times):.3f} s wall, {statistics.median(cpu):.3f} s process CPU of 3 "
        f"(read + index, file to IntentIndex; json.loads of the same file alone: "
        f"{statistics.median(parse):.3f} s CPU); {index!r}"
    )
    from implicitdict import ImplicitDict
    from uas_standards.astm.f3548.v21.api import OperationalIntent

    k = min(300, len(objs))
    t0 = time.perf_counter()
    for o in objs[:k]:
        ImplicitDict.parse(o, OperationalIntent)
    per = (time.perf_counter() - t0) / k
    print(
        f"[read design B] ImplicitDict.parse (uas-standards models): {per * 1e3:.2f} ms per intent, "
        f"{per * args.intents:.1f} s for {args.intents} (design A, the direct reader, is what ships)"
    )


def section_queries(args: argparse.Namespace) -> None:
    rng = np.random.default_rng(1)
    city = height_city()
    t0 = time.perf_counter()
    live = LiveAirspace(city, min_cell_m=2.0, at=T0)
    print(
        f"[city] 2 km synthetic city at {ALT:g} m: {len(city.field)} blocking buildings, "
        f"{len(live.decomposition)} leaves, airspace built in {time.perf_counter() - t0:.1f} s"
    )
    objs = random_intents(rng, 1000)
    index = IntentIndex(read_intents(objs), PROJ, ground_wgs84_m=0.0)
    pairs = free_pairs(live, rng, args.queries, 300.0, 1500.0)
    live.plan(*pairs[0])  # the kernels compiled (or loaded from the cache) before timing
    plain, deconf, plain_cpu, deconf_cpu, strategies = [], [], [], [], {}
    for a, b in pairs:  # side by side: each query unconstrained, then deconflicted
        t, c = time.perf_counter(), time.process_time()
        live.plan(a, b)
        plain.append(time.perf_counter() - t)
        plain_cpu.append(time.process_time() - c)
        t, c = time.perf_counter(), time.process_time()
        try:
            d = deconflict(
                live,
                a,
                b,
                index,
                Schedule(T0 + dt.timedelta(seconds=float(rng.uniform(0, 3000)))),
                altitude_m=ALT,
                depart_within_s=1800,
            )
            strategies[d.strategy] = strategies.get(d.strategy, 0) + 1
        except ConflictError:
            strategies["refused"] = strategies.get("refused", 0) + 1
        deconf.append(time.perf_counter() - t)
        deconf_cpu.append(time.process_time() - c)
    mp, md = statistics.median(plain), statistics.median(deconf)
    cp, cd = statistics.median(plain_cpu), statistics.median(deconf_cpu)
    print(
        f"[queries] {len(pairs)} random queries (300-1500 m) against 1000 intents: unconstrained median "
        f"{mp * 1e3:.1f} ms, deconflicted median {md * 1e3:.1f} ms ({md / mp:.2f}x); process CPU time "
        f"median {cp * 1e3:.1f} ms vs {cd * 1e3:.1f} ms ({cd / cp:.2f}x); p90 deconflicted "
        f"{np.percentile(deconf, 90) * 1e3:.1f} ms; outcomes {strategies}"
    )


def _independent(d, objs, priority: int, buffers: Buffers, *, altitude_m: float | None = None) -> int:
    """Intersections of the accepted flight with the intents by the independent 4D test
    (``tests/fourd_helpers.py``: times from the waypoints and speeds, legs buffered with shapely,
    intent volumes read from the raw JSON; no skyroute schedule, volume or index code)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from fourd_helpers import flight_hits

    return len(flight_hits(d, objs, PROJ.to_local, priority=priority, buffers=buffers, altitude_m=altitude_m))


def _case_intents(
    rng: np.random.Generator, i: int, points: np.ndarray, duration_s: float, z_max: float, levels: tuple = ()
) -> tuple[list, int]:
    """1-5 box intents on and near a route's waypoints, windows opening before or during the flight
    and (often) closing during it (with ``levels``, their bands around one of them); returns them
    and how many open and close within the flight."""
    objs, during = [], 0
    for j in range(int(rng.integers(1, 6))):
        p = points[rng.integers(0, len(points))] + rng.uniform(-50, 50, 2)
        start = float(rng.uniform(-30, duration_s + 30))  # opens before or during the flight
        dur = float(rng.uniform(5, 1.2 * duration_s + 10))  # and may close during it
        during += start > 0 and start + dur < duration_s
        lo = float(rng.choice(levels) - rng.uniform(0, 25)) if levels else float(rng.uniform(0, z_max))
        objs.append(
            intent(
                i * 10 + j,
                [
                    box_volume(
                        *p, float(rng.uniform(6, 30)), lo, lo + float(rng.uniform(5, 60)), start, start + dur
                    )
                ],
                priority=int(rng.integers(0, 2)),
            )
        )
    return objs, during


def section_cases(args: argparse.Namespace) -> None:
    rng = np.random.default_rng(2)
    city = height_city(size_m=800.0, seed=3)
    live = LiveAirspace(city, min_cell_m=4.0, at=T0)
    buffers = Buffers(lateral_m=5, vertical_m=5, time_s=10)
    pairs = free_pairs(live, rng, args.cases, 200.0, 700.0)
    outcomes: dict[str, int] = {}
    hits = windows_during = 0
    t0 = time.perf_counter()
    for i, (a, b) in enumerate(pairs):
        base = live.plan(a, b)
        objs, during = _case_intents(rng, i, base.waypoints, base.length_m / 15, 45.0)
        windows_during += during
        index = IntentIndex(read_intents(objs), PROJ, ground_wgs84_m=0.0)
        prio = int(rng.integers(0, 2))
        try:
            d = deconflict(
                live,
                a,
                b,
                index,
                Schedule(T0),
                altitude_m=ALT,
                priority=prio,
                depart_within_s=900,
                step_s=30,
                buffers=buffers,
            )
        except ConflictError:
            outcomes["refused"] = outcomes.get("refused", 0) + 1
            continue
        outcomes[d.strategy] = outcomes.get(d.strategy, 0) + 1
        hits += _independent(d, objs, prio, buffers, altitude_m=ALT)
    print(
        f"[cases] {len(pairs)} random deconfliction cases at {ALT:g} m ({windows_during} intent windows open "
        f"and close during the flight) in {time.perf_counter() - t0:.0f} s: outcomes {outcomes}; "
        f"independent 4D intersections of accepted flights: {hits}"
    )


def section_levels(args: argparse.Namespace) -> None:
    """3D cases: flights over levels 30/60/90 m deconflicted by level change, detour or later departure."""
    from skyroute.airspace.level_deconflict import ObstaclePlanners, deconflict_levels
    from skyroute.map.level import FlightLevels
    from skyroute.map.level_airspace import level_airspace
    from skyroute.route.level_planner import LevelPlanner

    rng = np.random.default_rng(4)
    city = height_city(size_m=800.0, seed=3)
    t0 = time.perf_counter()
    planner = LevelPlanner(level_airspace(city, FlightLevels((30.0, 60.0, 90.0))), min_cell_m=4.0)
    planners = ObstaclePlanners(planner)
    print(
        f"[levels] 800 m synthetic city, levels 30/60/90 m: {planner!r}, built in {time.perf_counter() - t0:.1f} s"
    )
    buffers = Buffers(lateral_m=5, vertical_m=5, time_s=10)

    def free() -> np.ndarray:
        while True:
            p = rng.uniform(20, 780, 2)
            try:
                planner.endpoint(p, "start")
                return p
            except Exception:  # a point in or under a building: draw again
                continue

    outcomes: dict[str, int] = {}
    hits = windows_during = 0
    times, plain = [], []
    t0 = time.perf_counter()
    for i in range(args.level_cases):
        a, b = free(), free()
        while not 200 <= np.hypot(*(b - a)) <= 700:
            b = free()
        c = time.perf_counter()
        try:
            base = planner.plan(a, b)
        except Exception:  # no chain of free cells between them
            continue
        plain.append(time.perf_counter() - c)
        duration = float(base.length_m / 15 + base.climb_m / 3 + base.descent_m / 1.5)
        objs, during = _case_intents(
            rng, i, base.waypoints[:, :2], duration, 100.0, levels=(30.0, 60.0, 90.0)
        )
        windows_during += during
        index = IntentIndex(read_intents(objs), PROJ, ground_wgs84_m=0.0)
        prio = int(rng.integers(0, 2))
        c = time.perf_counter()
        try:
            d = deconflict_levels(
                planners,
                a,
                b,
                index,
                Schedule(T0),
                priority=prio,
                depart_within_s=900,
                step_s=30,
                buffers=buffers,
            )
        except ConflictError:
            outcomes["refused"] = outcomes.get("refused", 0) + 1
            continue
        finally:
            times.append(time.perf_counter() - c)
        outcomes[d.strategy] = outcomes.get(d.strategy, 0) + 1
        hits += _independent(d, objs, prio, buffers)
    print(
        f"[levels] {len(times)} random 3D deconfliction cases ({windows_during} intent windows open and close "
        f"during the flight) in {time.perf_counter() - t0:.0f} s: outcomes {outcomes}; unconstrained median "
        f"{statistics.median(plain) * 1e3:.0f} ms, deconflicted median {statistics.median(times) * 1e3:.0f} ms; "
        f"independent 4D intersections of accepted flights: {hits}"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--intents", type=int, default=10_000)
    p.add_argument("--queries", type=int, default=60)
    p.add_argument("--cases", type=int, default=500)
    p.add_argument("--level-cases", type=int, default=100)
    p.add_argument("--sections", default="read,queries,cases,levels")
    args = p.parse_args()
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    for name in args.sections.split(","):
        globals()[f"section_{name}"](args)


if __name__ == "__main__":
    main()
