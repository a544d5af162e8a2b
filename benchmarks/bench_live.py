"""Live airspace benchmark (issue 13): zones added and removed without a rebuild.

On marina_bay (radius 1000 m, altitude 50 m) it times

- adding one 200 m-radius PROHIBITED zone through :class:`skyroute.airspace.LiveAirspace`
  (zone -> unit, new field, decomposition patch, graph patch), against a full
  rebuild of the same field (decomposition + graph), and checks that removing
  it restores the previous build exactly;
- a sequence of random adds/removes (zones of 20-200 m radius anywhere on the
  map), each state compared with a full rebuild (leaves, zones, risk bounds, graph).

Usage::

    python benchmarks/bench_live.py [--min-cell 2] [--steps 100] [--repeats 7] [--no-verify]

Prints figures only; nothing is written. The machine's load is printed too:
timings on a shared 2-core machine vary with what else runs. The rebuild runs on
every core and suffers most from other jobs, so the ratio grows with the load; the
add is mostly one thread.

Measured (2026-12-15 10:58 UTC, main c016674, load average 1.1, nothing else running),
``python benchmarks/bench_live.py --steps 30``::

    base build: 214612 leaves, 1009890 directed edges
    add one 200 m zone (7 places): median 19.8 ms (min 17.9, max 84.8), 4315 leaves added,
      8569 replaced (4.0 % of the map's leaves)
      remove it: median 46.7 ms; restores the previous build exactly: True
      full rebuild (decomposition + graph): median 459.8 ms -> add is 23.3x faster
    30 random adds/removes (radius 20-200 m): median 19.6 ms, 90th percentile 39.3 ms,
      max 81.8 ms; identical to a full rebuild at every step: True

Four minutes earlier (load 1.0) the same command gave 23.5 ms against 495.4 ms (21.1x);
with another job on one core (10:46, load 2.4) 24.2 ms against 899.7 ms (37.2x). With the
defaults (``python benchmarks/bench_live.py``, 11:01 UTC, load 1.7): add 18.9 ms against
476.2 ms (25.2x); 100 random adds/removes: median 22.1 ms, 90th percentile 54.1 ms, 16 zones
active at the end, identical to a full rebuild at every step.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import skyroute
from skyroute.airspace import LiveAirspace, Volume, Zone
from skyroute.map.geozone_file import circle_polygon

ROOT = Path(__file__).resolve().parents[1]
ARRAYS = ("ix", "iy", "level", "zones", "risk_m")


def city_path(name: str) -> Path:
    env = os.environ.get("SKYROUTE_SHARED_DATA")
    base = Path(env) if env else ROOT.parent / "shared" / "data" / "cities"
    return base / name


def circle_zone(city: skyroute.CityMap, ident: str, xy: tuple[float, float], radius_m: float) -> Zone:
    lon, lat = (float(v) for v in city.to_lonlat(np.asarray(xy, dtype=float)))
    return Zone(
        ident, "PROHIBITED", (Volume(circle_polygon(lon, lat, radius_m), circle=(lon, lat, radius_m)),)
    )


def same(live: LiveAirspace, dec: skyroute.Decomposition, adj) -> bool:  # type: ignore[no-untyped-def]
    d = live.decomposition
    return (
        len(d) == len(dec)
        and all(np.array_equal(getattr(d, n), getattr(dec, n)) for n in ARRAYS)
        and np.array_equal(live.adjacency.indptr, adj.indptr)
        and np.array_equal(live.adjacency.indices, adj.indices)
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--city", default="marina_bay.geojson")
    ap.add_argument("--radius", type=float, default=1000.0)
    ap.add_argument("--altitude", type=float, default=50.0)
    ap.add_argument("--min-cell", type=float, default=2.0)
    ap.add_argument("--zone-radius", type=float, default=200.0)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--seed", type=int, default=13)
    ap.add_argument(
        "--no-verify", action="store_true", help="skip the full-rebuild comparison of the sequence"
    )
    args = ap.parse_args()
    path = city_path(args.city)
    if not path.exists():
        print(f"shared city data {path} is absent (set SKYROUTE_SHARED_DATA)")
        return 1
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"load average {os.getloadavg()[0]:.1f} (other jobs share the cores); python {sys.version.split()[0]}"
    )
    city = skyroute.load_city(path, altitude_m=args.altitude, radius_m=args.radius)
    print(
        f"map: {args.city}, radius {args.radius:g} m, altitude {args.altitude:g} m: {len(city.field)} units; "
        f"min_cell_m={args.min_cell:g}"
    )
    live = LiveAirspace(city, min_cell_m=args.min_cell, at="2026-12-20T10:00Z")
    base_dec, base_adj = live.decomposition, live.adjacency
    print(f"base build: {len(base_dec)} leaves, {base_adj.n_edges} directed edges")

    # -- full rebuild of the map with one zone, the reference -----------------------
    rng = np.random.default_rng(args.seed)
    lim = args.radius - args.zone_radius
    spots = [(float(x), float(y)) for x, y in rng.uniform(-lim, lim, (args.repeats, 2)) * 0.7]
    add_ms, remove_ms, full_ms, leaves_added, leaves_removed = [], [], [], [], []
    restored = True
    for k, xy in enumerate(spots):
        zone = circle_zone(city, f"Z{k}", xy, args.zone_radius)
        t0 = time.perf_counter()
        live.add(zone)
        add_ms.append(1e3 * (time.perf_counter() - t0))
        leaves_added.append(live.last_update.leaves_added)
        leaves_removed.append(live.last_update.leaves_removed)
        t0 = time.perf_counter()
        dec, adj = live.rebuild()
        full_ms.append(1e3 * (time.perf_counter() - t0))
        if not same(live, dec, adj):
            print(f"MISMATCH after adding zone {k} at {xy}")
            return 2
        t0 = time.perf_counter()
        live.remove(zone.identifier)
        remove_ms.append(1e3 * (time.perf_counter() - t0))
        restored &= same(live, base_dec, base_adj)
    med_add, med_full = statistics.median(add_ms), statistics.median(full_ms)
    print(
        f"\nadd one {args.zone_radius:g} m zone ({args.repeats} places): median {med_add:.1f} ms "
        f"(min {min(add_ms):.1f}, max {max(add_ms):.1f}), {statistics.median(leaves_added):.0f} leaves added, "
        f"{statistics.median(leaves_removed):.0f} replaced "
        f"({100 * statistics.median(leaves_removed) / len(base_dec):.1f} % of the map's leaves)"
    )
    print(
        f"  remove it: median {statistics.median(remove_ms):.1f} ms; restores the previous build exactly: {restored}"
    )
    print(
        f"  full rebuild (decomposition + graph): median {med_full:.1f} ms "
        f"-> add is {med_full / med_add:.1f}x faster"
    )

    # -- random sequence ------------------------------------------------------------------
    times, modes, ok = [], {"patch": 0, "rebuild": 0, "none": 0}, True
    n = 0
    for step in range(args.steps):
        if live.zones and rng.random() < 0.45:
            z = live.zones[int(rng.integers(len(live.zones)))]
            t0 = time.perf_counter()
            live.remove(z.identifier)
        else:
            r = float(rng.uniform(20.0, args.zone_radius))
            xy = tuple(float(v) for v in rng.uniform(-args.radius + r, args.radius - r, 2))
            z = circle_zone(city, f"S{n}", xy, r)  # type: ignore[arg-type]
            n += 1
            t0 = time.perf_counter()
            live.add(z)
        times.append(1e3 * (time.perf_counter() - t0))
        modes[live.last_update.mode] += 1
        if not args.no_verify:
            dec, adj = live.rebuild()
            if not same(live, dec, adj):
                ok = False
                print(f"MISMATCH at step {step}")
                break
    print(
        f"\n{len(times)} random adds/removes (radius 20-{args.zone_radius:g} m): median {statistics.median(times):.1f} ms, "
        f"90th percentile {np.percentile(times, 90):.1f} ms, max {max(times):.1f} ms; {modes}; "
        f"{len(live.active)} zones active at the end"
    )
    if not args.no_verify:
        print(f"  identical to a full rebuild at every step: {ok}")
    targets = med_add <= 50.0 and med_full / med_add >= 20.0
    print(f"\ntargets (<= 50 ms and >= 20x faster than a rebuild): {'met' if targets else 'NOT met'}")
    return 0 if ok and restored else 2


if __name__ == "__main__":
    raise SystemExit(main())
