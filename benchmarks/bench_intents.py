"""Operational intents and strategic deconfliction (issue 25): figures printed, not timed tests.

1. Reading and indexing: N intents (3 polygon volumes each, random over 2 km, random hour-long
   windows) as a JSON file -> ``read_intents`` -> ``IntentIndex``; also the same intents through
   the standard's models (``ImplicitDict.parse``) on a sample, for the design comparison.
2. Deconflicted queries on the 2 km synthetic city (``skyroute.synthetic_city`` footprints,
   heights seeded: most 8-30 m, one in eight a 40-150 m tower; a flight at 40 m), against 1,000
   random intents: median query time unconstrained (``LiveAirspace.plan``) vs ``deconflict``.
3. Random deconfliction cases with an independent 4D check: for each, a few intents placed on
   and near the unconstrained route with windows that open and close during the flight, then
   every accepted flight's volumes intersected by brute force (shapely, no index) with every
   intent volume of equal or higher priority. Prints the number of intersections (must be 0).

Usage::

    PYTHONPATH=src python benchmarks/bench_intents.py [--intents 10000] [--queries 60] [--cases 500]
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import shapely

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
    return {"value": (T0 + dt.timedelta(seconds=float(s))).isoformat().replace("+00:00", "Z"), "format": "RFC3339"}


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
        "reference": {"id": f"oi-{i:06d}", "manager": "uss-b", "uss_availability": "Normal", "version": 1,
                      "state": "Accepted", "time_start": vols[0]["time_start"], "time_end": vols[-1]["time_end"],
                      "uss_base_url": "https://uss-b.example", "subscription_id": "sub"},
        "details": {"volumes": vols, "off_nominal_volumes": [], "priority": priority},
    }  # fmt: skip


def random_intents(rng: np.random.Generator, n: int, size_m: float = 2000.0) -> list[dict]:
    out = []
    for i in range(n):
        a = float(rng.uniform(-600, 3600))
        vols = []
        for _ in range(3):
            x, y = rng.uniform(0, size_m, 2)
            lo = float(rng.uniform(0, 100))
            vols.append(box_volume(x, y, float(rng.uniform(10, 60)), lo, lo + float(rng.uniform(10, 50)), a, a + 300))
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
    table = BuildingTable(geoms, heights, np.zeros(n), blocking, ids, [None] * n, ["tagged"] * n, np.zeros(n, bool))
    units = [Unit(g, 20.0, properties={"osm_id": ids[i]}) for i, g in enumerate(geoms) if blocking[i]]
    extent = (-20.0, -20.0, size_m + 20, size_m + 20)
    return CityMap(RiskField(units, extent=extent), table, PROJ.center, PROJ, extent, ALT, None, None,
                   Path("synthetic"), "geojson", name="synthetic 2 km")  # fmt: skip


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
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            s = read_intents(path)
            index = IntentIndex(s, PROJ, ground_wgs84_m=0.0)
            times.append(time.perf_counter() - t0)
    print(f"[read+index] {args.intents} intents, {s.n_volumes} volumes, {size / 1e6:.1f} MB JSON: "
          f"median {statistics.median(times):.3f} s of 3 (read + index, file to IntentIndex); {index!r}")
    from implicitdict import ImplicitDict
    from uas_standards.astm.f3548.v21.api import OperationalIntent

    k = min(300, len(objs))
    t0 = time.perf_counter()
    for o in objs[:k]:
        ImplicitDict.parse(o, OperationalIntent)
    per = (time.perf_counter() - t0) / k
    print(f"[read design B] ImplicitDict.parse (uas-standards models): {per * 1e3:.2f} ms per intent, "
          f"{per * args.intents:.1f} s for {args.intents} (design A, the direct reader, is what ships)")


def section_queries(args: argparse.Namespace) -> None:
    rng = np.random.default_rng(1)
    city = height_city()
    t0 = time.perf_counter()
    live = LiveAirspace(city, min_cell_m=2.0, at=T0)
    print(f"[city] 2 km synthetic city at {ALT:g} m: {len(city.field)} blocking buildings, "
          f"{len(live.decomposition)} leaves, airspace built in {time.perf_counter() - t0:.1f} s")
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
            d = deconflict(live, a, b, index, Schedule(T0 + dt.timedelta(seconds=float(rng.uniform(0, 3000)))),
                           altitude_m=ALT, depart_within_s=1800)  # fmt: skip
            strategies[d.strategy] = strategies.get(d.strategy, 0) + 1
        except ConflictError:
            strategies["refused"] = strategies.get("refused", 0) + 1
        deconf.append(time.perf_counter() - t)
        deconf_cpu.append(time.process_time() - c)
    mp, md = statistics.median(plain), statistics.median(deconf)
    cp, cd = statistics.median(plain_cpu), statistics.median(deconf_cpu)
    print(f"[queries] {len(pairs)} random queries (300-1500 m) against 1000 intents: unconstrained median "
          f"{mp * 1e3:.1f} ms, deconflicted median {md * 1e3:.1f} ms ({md / mp:.2f}x); process CPU time "
          f"median {cp * 1e3:.1f} ms vs {cd * 1e3:.1f} ms ({cd / cp:.2f}x); p90 deconflicted "
          f"{np.percentile(deconf, 90) * 1e3:.1f} ms; outcomes {strategies}")


def brute_force(d, objs, priority: int) -> int:
    hits = 0
    own = d.volumes
    for obj in objs:
        if obj["details"]["priority"] < priority:
            continue
        for v in obj["details"]["volumes"]:
            ring = [(p["lng"], p["lat"]) for p in v["volume"]["outline_polygon"]["vertices"]]
            poly = shapely.Polygon(PROJ.to_local(np.array(ring)))
            lo, hi = v["volume"]["altitude_lower"]["value"], v["volume"]["altitude_upper"]["value"]
            a = dt.datetime.fromisoformat(v["time_start"]["value"]).timestamp()
            b = dt.datetime.fromisoformat(v["time_end"]["value"]).timestamp()
            for k in range(len(own)):
                if (own.time_s[k, 0] <= b and own.time_s[k, 1] >= a and own.altitude_m[k, 0] <= hi
                        and own.altitude_m[k, 1] >= lo and own.shapes[k].intersects(poly)):
                    hits += 1
    return hits


def section_cases(args: argparse.Namespace) -> None:
    rng = np.random.default_rng(2)
    city = height_city(size_m=800.0, seed=3)
    live = LiveAirspace(city, min_cell_m=4.0, at=T0)
    pairs = free_pairs(live, rng, args.cases, 200.0, 700.0)
    outcomes: dict[str, int] = {}
    hits = windows_during = 0
    t0 = time.perf_counter()
    for i, (a, b) in enumerate(pairs):
        base = live.plan(a, b)
        objs = []
        for j in range(int(rng.integers(1, 6))):
            p = base.waypoints[rng.integers(0, len(base.waypoints))] + rng.uniform(-50, 50, 2)
            start = float(rng.uniform(-30, base.length_m / 15 + 30))  # opens before or during the flight
            dur = float(rng.uniform(10, 200))  # and may close during it
            windows_during += start > 0 and start + dur < base.length_m / 15
            lo = float(rng.uniform(0, 45))
            objs.append(intent(i * 10 + j, [box_volume(*p, float(rng.uniform(6, 30)), lo, lo + float(rng.uniform(5, 60)),
                                                       start, start + dur)], priority=int(rng.integers(0, 2))))  # fmt: skip
        index = IntentIndex(read_intents(objs), PROJ, ground_wgs84_m=0.0)
        prio = int(rng.integers(0, 2))
        try:
            d = deconflict(live, a, b, index, Schedule(T0), altitude_m=ALT, priority=prio, depart_within_s=900,
                           step_s=30, buffers=Buffers(lateral_m=5, vertical_m=5, time_s=10))  # fmt: skip
        except ConflictError:
            outcomes["refused"] = outcomes.get("refused", 0) + 1
            continue
        outcomes[d.strategy] = outcomes.get(d.strategy, 0) + 1
        hits += brute_force(d, objs, prio)
    print(f"[cases] {len(pairs)} random deconfliction cases ({windows_during} intent windows open and close "
          f"during the flight) in {time.perf_counter() - t0:.0f} s: outcomes {outcomes}; "
          f"independent 4D intersections of accepted flights: {hits}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--intents", type=int, default=10_000)
    p.add_argument("--queries", type=int, default=60)
    p.add_argument("--cases", type=int, default=500)
    p.add_argument("--sections", default="read,queries,cases")
    args = p.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"load average {os.getloadavg()[0]:.2f}")
    for name in args.sections.split(","):
        globals()[f"section_{name}"](args)


if __name__ == "__main__":
    main()
