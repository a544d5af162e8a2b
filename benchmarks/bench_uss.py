"""skyroute as a USS under load: 50 clients, 2 replicas, one PostgreSQL; figures printed.

    python benchmarks/bench_uss.py [--seconds 60] [--clients 50] [--stored 10000] [--restart-at 20]
                                   [--lock advisory|serializable] [--rate R]

Starts a throw-away PostgreSQL cluster (``initdb`` + ``postgres`` on 127.0.0.1; as root run as
the ``postgres`` user), stores ``--stored`` flight plans (a grid of squares, none meeting
another) in the area and time range the clients use (half of them in the clients' altitude
band), then runs two ``skyroute serve --store postgresql://...`` processes (127.0.0.1, no auth:
loopback) and ``--clients`` threads that PUT InterUSS flight plans for ``--seconds``: half
aimed at a few hot cells (they conflict with each other), half spread over the area; a tenth
at priority 1; a tenth of the requests delete an accepted plan again. Each client sends its
next request as soon as it has the answer (closed loop), or at most ``--rate`` per second.
Afterwards, an independent 4D check reads every stored volume straight from the database and
intersects all pairs with shapely (not the store's own test): two intersecting plans of equal
priority, or a lower priority plan accepted after a higher one it meets, are double bookings
(must be 0). Printed: requests, outcomes, 5xx count, upsert latency p50/p99, the replicas' and
PostgreSQL's process CPU time per request, double bookings, PostgreSQL's committed and rolled
back transactions, and with ``--restart-at`` a PostgreSQL restart during the run (503s while
down, a timeline, when each replica answered again, accepted plans lost afterwards: must be 0).
"""

from __future__ import annotations

import argparse
import datetime as dt
import http.client
import json
import math
import os
import random
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path

import numpy as np
import shapely

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from live_helpers import free_port  # noqa: E402
from pg_helpers import PostgresCluster, pg_bin  # noqa: E402
from skyroute.store import FlightPlanRecord, Volume4, open_store  # noqa: E402

LON0, LAT0 = 24.90, 60.15  # [deg] south-west corner of the area
SPAN = 0.05  # [deg] the area's side
W = 0.001  # [deg] a plan's square side (~56 m x 111 m)


def rfc3339(t: float) -> str:
    return dt.datetime.fromtimestamp(t, dt.UTC).isoformat().replace("+00:00", "Z")


def area_body(lon: float, lat: float, t0: float, t1: float, alt: tuple[float, float], priority: int) -> dict:
    verts = [(lon, lat), (lon + W, lat), (lon + W, lat + W), (lon, lat + W)]
    vol = {
        "volume": {
            "outline_polygon": {"vertices": [{"lng": x, "lat": y} for x, y in verts]},
            "altitude_lower": {"value": alt[0], "reference": "W84", "units": "M"},
            "altitude_upper": {"value": alt[1], "reference": "W84", "units": "M"},
        },
        "time_start": {"value": rfc3339(t0), "format": "RFC3339"},
        "time_end": {"value": rfc3339(t1), "format": "RFC3339"},
    }
    return {
        "flight_plan": {
            "basic_information": {"usage_state": "Planned", "uas_state": "Nominal", "area": [vol]},
            "astm_f3548_21": {"priority": priority},
        },
        "execution_style": "IfAllowed",
        "request_id": str(uuid.uuid4()),
    }


def preload(dsn: str, n: int, t_base: float, rng: random.Random) -> None:
    store = open_store(dsn)
    t0 = time.perf_counter()
    side = math.ceil(math.sqrt(n))
    step = SPAN / side  # [deg] a grid over the area: the stored plans never meet each other
    w = 0.8 * step
    for i in range(n):
        lon, lat = LON0 + step * (i % side), LAT0 + step * (i // side)
        s = t_base + rng.uniform(0, 3000)
        vol = Volume4(
            {"polygon": [(lon, lat), (lon + w, lat), (lon + w, lat + w), (lon, lat + w)]},
            (200.0, 260.0) if i % 2 else (rng.uniform(0, 100), rng.uniform(150, 300)),
            (s, s + rng.uniform(120, 900)),
        )
        store.accept(FlightPlanRecord(f"stored-{i}", (vol,), priority=0))
    print(f"stored plans: {store.count()} written in {time.perf_counter() - t0:.1f} s")
    store.close()


def start_replica(dsn: str, port: int, log: Path) -> subprocess.Popen[bytes]:
    cmd = [
        sys.executable,
        "-m",
        "skyroute",
        "serve",
        "--store",
        dsn,
        "--port",
        str(port),
        "--threads",
        "8",
        "-q",
    ]
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    with log.open("wb") as f:
        return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=f, env=env)


def wait_up(port: int, proc: subprocess.Popen[bytes], log: Path, deadline_s: float = 900) -> None:
    t_end = time.monotonic() + deadline_s
    while time.monotonic() < t_end:
        if proc.poll() is not None:
            raise RuntimeError(
                f"replica on port {port} exited ({proc.returncode}):\n{log.read_text()[-3000:]}"
            )
        try:
            c = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
            c.request("GET", "/flight_planning/v1/status")
            if c.getresponse().status == 200:
                return
        except OSError:
            pass
        time.sleep(0.5)
    raise RuntimeError(f"replica on port {port} did not come up in {deadline_s:.0f} s; see {log}")


def cpu_s(pid: int, *, with_children: bool = False) -> float:
    """CPU time [s] (user + system) of process ``pid`` from /proc; with its live children and the
    children it has reaped (a PostgreSQL server's backends)."""
    tick = os.sysconf("SC_CLK_TCK")

    def stat(p: int) -> list[str]:
        text = Path(f"/proc/{p}/stat").read_text()
        return text[text.rindex(")") + 2 :].split()

    f = stat(pid)
    total = (int(f[11]) + int(f[12])) / tick
    if with_children:
        total += (int(f[13]) + int(f[14])) / tick
        for d in Path("/proc").iterdir():
            if d.name.isdigit():
                try:
                    g = stat(int(d.name))
                except (OSError, ValueError):
                    continue
                if int(g[1]) == pid:
                    total += (int(g[11]) + int(g[12])) / tick
    return total


class Stats:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.upsert_ms: list[float] = []
        self.outcomes: dict[str, int] = {}
        self.accepted: dict[str, float] = {}  # plan id -> when its acceptance was answered
        self.deleted: set[str] = set()
        self.status_5xx: dict[int, int] = {}
        self.errors = 0
        self.events: list[tuple[float, int, int]] = []  # (monotonic time answered, replica, HTTP status)

    def add(self, key: str) -> None:
        self.outcomes[key] = self.outcomes.get(key, 0) + 1


def client(
    k: int, ports: list[int], t_stop: float, t_base: float, stats: Stats, seed: int, rate: float | None
) -> None:
    rng = random.Random(seed)
    t_next = time.monotonic() + (rng.uniform(0, 1 / rate) if rate else 0.0)
    port = ports[k % len(ports)]
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    mine: list[str] = []
    hot = [(LON0 + 0.01 * i, LAT0 + 0.01 * i) for i in range(5)]
    while time.monotonic() < t_stop:
        if rate:  # paced: at most `rate` requests per second from this client
            time.sleep(max(0.0, t_next - time.monotonic()))
            t_next = max(t_next + 1 / rate, time.monotonic() - 1.0)
        try:
            if mine and rng.random() < 0.1:
                pid = mine.pop(rng.randrange(len(mine)))
                conn.request("DELETE", f"/flight_planning/v1/flight_plans/{pid}")
                r = conn.getresponse()
                r.read()
                with stats.lock:
                    if r.status == 200:
                        stats.deleted.add(pid)
                    if r.status >= 500:
                        stats.status_5xx[r.status] = stats.status_5xx.get(r.status, 0) + 1
                continue
            if rng.random() < 0.5:
                lon, lat = rng.choice(hot)
                lon, lat = lon + rng.uniform(0, W / 2), lat + rng.uniform(0, W / 2)
            else:
                lon, lat = LON0 + rng.uniform(0, SPAN), LAT0 + rng.uniform(0, SPAN)
            s = t_base + rng.uniform(0, 3000)
            body = area_body(
                lon, lat, s, s + rng.uniform(120, 900), (50.0, 120.0), 1 if rng.random() < 0.1 else 0
            )
            pid = f"c{k}-{uuid.uuid4().hex[:10]}"
            t0 = time.perf_counter()
            conn.request(
                "PUT",
                f"/flight_planning/v1/flight_plans/{pid}",
                json.dumps(body),
                {"Content-Type": "application/json"},
            )
            r = conn.getresponse()
            doc = json.loads(r.read() or b"null")
            ms = (time.perf_counter() - t0) * 1000
            with stats.lock:
                stats.events.append((time.monotonic(), k % len(ports), r.status))
                if r.status == 200:
                    stats.upsert_ms.append(ms)
                    stats.add(doc["planning_result"])
                    if doc["planning_result"] == "Completed":
                        stats.accepted[pid] = time.time()
                        mine.append(pid)
                else:
                    stats.add(f"HTTP {r.status}")
                    if r.status >= 500:
                        stats.status_5xx[r.status] = stats.status_5xx.get(r.status, 0) + 1
            if r.status == 503:  # as Retry-After asks (outside the lock: other clients go on)
                time.sleep(0.2)
        except (OSError, http.client.HTTPException) as exc:
            with stats.lock:
                stats.events.append((time.monotonic(), k % len(ports), -1))
                stats.errors += 1
                stats.add(f"client error {type(exc).__name__}")
            conn.close()
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
            time.sleep(0.1)


def audit(dsn: str) -> tuple[int, int, int]:
    """(plans, volumes, double bookings) from the database, by shapely, independently of the store."""
    import psycopg

    with psycopg.connect(dsn) as c:
        rows = c.execute(
            "SELECT v.plan_id, p.priority, p.updated_s, v.outline, v.alt_lo, v.alt_hi, v.t0, v.t1 "
            "FROM volumes v JOIN flight_plans p ON p.id = v.plan_id WHERE v.counted = 1"
        ).fetchall()
    plans = {r[0] for r in rows}
    shapes = [shapely.Polygon(json.loads(r[3])["polygon"]) for r in rows]
    tree = shapely.STRtree(shapes)
    pairs = tree.query(np.array(shapes, dtype=object), predicate="intersects")
    bad = set()
    for i, j in pairs.T:
        if i >= j or rows[i][0] == rows[j][0]:
            continue
        a, b = rows[i], rows[j]
        if a[4] > b[5] or b[4] > a[5] or a[6] > b[7] or b[6] > a[7]:
            continue
        lower, higher = (a, b) if a[1] < b[1] else (b, a)
        if a[1] == b[1] or lower[2] > higher[2]:  # equal priority, or the lower accepted later
            bad.add(tuple(sorted((a[0], b[0]))))
    return len(plans), len(rows), len(bad)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--clients", type=int, default=50)
    ap.add_argument("--stored", type=int, default=10_000)
    ap.add_argument(
        "--restart-at", type=float, default=None, help="restart PostgreSQL this many s into the run"
    )
    ap.add_argument("--down-s", type=float, default=3.0, help="how long PostgreSQL stays down")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument(
        "--rate",
        type=float,
        default=None,
        help="requests per second per client (default: none, each client sends its next request at once)",
    )
    ap.add_argument(
        "--lock",
        choices=["advisory", "serializable"],
        default="advisory",
        help="how the PostgreSQL store makes accepts exclusive (default advisory locks)",
    )
    args = ap.parse_args()
    rng = random.Random(args.seed)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start")
    t_base = time.time() + 120
    with PostgresCluster(pg_bin()) as pg:
        ports = [free_port(), free_port()]
        log_dir = Path(tempfile.mkdtemp(prefix="bench-uss-"))
        logs = [log_dir / f"replica{i}.log" for i in range(2)]
        url = pg.dsn + ("?skyroute_lock=serializable" if args.lock == "serializable" else "")
        preload(url, args.stored, t_base, rng)  # the replicas' design: the store records it
        print(f"store: PostgreSQL, accepts made exclusive by {args.lock}")
        procs = [start_replica(url, p, log) for p, log in zip(ports, logs, strict=True)]
        try:
            for p, proc, log in zip(ports, procs, logs, strict=True):
                wait_up(p, proc, log)
            print(f"replicas up (logs in {log_dir})")
            stats = Stats()
            t_stop = time.monotonic() + args.seconds
            threads = [
                threading.Thread(
                    target=client, args=(k, ports, t_stop, t_base, stats, args.seed * 1000 + k, args.rate)
                )
                for k in range(args.clients)
            ]
            t0 = time.monotonic()
            cpu0 = [cpu_s(p.pid) for p in procs], cpu_s(pg.proc.pid, with_children=True)
            for t in threads:
                t.start()
            if args.restart_at is not None:
                time.sleep(args.restart_at)
                with stats.lock:
                    before = dict(stats.outcomes)
                t_down = time.monotonic()
                pg.stop()
                time.sleep(args.down_s)
                pg.start()
                t_up = time.monotonic()
                print(
                    f"postgres restarted {args.restart_at:.0f} s into the run, down {time.monotonic() - t_down:.1f} s"
                )
            for t in threads:
                t.join()
            elapsed = time.monotonic() - t0
            load = os.getloadavg()[0]
            cpu_rep = sum(cpu_s(p.pid) for p in procs) - sum(cpu0[0])
            cpu_pg = cpu_s(pg.proc.pid, with_children=True) - cpu0[1]
        finally:
            for p in procs:
                p.terminate()
            for p in procs:
                p.wait(timeout=30)
        n_plans, n_vols, double = audit(pg.dsn)
        import psycopg

        with psycopg.connect(pg.dsn) as c:
            commits, rollbacks = c.execute(
                "SELECT xact_commit, xact_rollback FROM pg_stat_database WHERE datname = current_database()"
            ).fetchone()
        store = open_store(url)
        alive = set(stats.accepted) - stats.deleted
        lost = sum(1 for pid in alive if store.get(pid) is None)
        store.close()
    ms = np.array(stats.upsert_ms)
    n = sum(stats.outcomes.values()) + len(stats.deleted)
    pacing = f", each at most {args.rate:g} requests/s" if args.rate else ", closed loop (no pause)"
    print(
        f"run: {args.clients} clients{pacing}, 2 replicas, {elapsed:.1f} s, load average {load:.2f} at the end"
    )
    print(
        f"requests answered: {n} ({n / elapsed:.0f}/s); outcomes: {dict(sorted(stats.outcomes.items()))}; "
        f"deletes: {len(stats.deleted)}; connection errors: {stats.errors}"
    )
    if n:
        pg_part = f", PostgreSQL {1000 * cpu_pg / n:.2f} ms" if args.restart_at is None else ""
        print(
            f"CPU per answered request: replicas {1000 * cpu_rep / n:.2f} ms{pg_part} "
            f"(process CPU time over the run; the cores were shared with the load above)"
        )
    print(
        f"5xx other than 503: {sum(v for k, v in stats.status_5xx.items() if k != 503)}; "
        f"503: {stats.status_5xx.get(503, 0)}"
    )
    if len(ms):
        print(
            f"upsert latency (200 answers): p50 {np.percentile(ms, 50):.1f} ms, p99 {np.percentile(ms, 99):.1f} ms, "
            f"max {ms.max():.1f} ms"
        )
    print(
        f"store after: {n_plans} plans, {n_vols} counted volumes; double bookings (independent 4D check): {double}"
    )
    print(f"accepted and not deleted: {len(alive)}; lost: {lost}")
    print(
        f"PostgreSQL transactions (the preload included): {commits} committed, {rollbacks} rolled back "
        "(with --lock serializable: serialization failures, each retried)"
    )
    if args.restart_at is not None:
        print(f"outcomes before the restart: {before}")
        during = [st for t, _, st in stats.events if t_down <= t < t_up]
        print(
            f"while PostgreSQL was stopped or starting ({t_up - t_down:.1f} s): {len(during)} upserts answered, "
            f"statuses {dict(sorted((c, during.count(c)) for c in set(during)))}"
        )
        print("timeline around the restart (1 s bins from the stop; status: count, -1 = connection error):")
        for b in range(-2, int(t_up - t_down) + 8):
            in_bin = [st for t, _, st in stats.events if b <= t - t_down < b + 1]
            print(f"  {b:+3d} s: {dict(sorted((c, in_bin.count(c)) for c in set(in_bin)))}")
        for rep in range(2):
            ok = [t for t, r, st in stats.events if r == rep and st == 200 and t >= t_up]
            late = [st for t, r, st in stats.events if r == rep and t >= t_up and st != 200]
            first = f"{ok[0] - t_up:.2f} s" if ok else "never"
            print(
                f"replica {rep}: first accepted/rejected answer {first} after PostgreSQL was back; "
                f"non-200 answers after it was back: {len(late)}"
            )


if __name__ == "__main__":
    main()
