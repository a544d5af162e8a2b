"""Load test of the planning service: N concurrent clients for T seconds against 127.0.0.1.

Starts ``skyroute serve`` (the embedded demo map) in a subprocess on a free
loopback port, unless ``--url`` names one already running on 127.0.0.1; then N
clients, each on its own keep-alive HTTP/1.1 connection, post random route
requests (``POST /v1/maps/{id}/routes`` between free points of the map) back to
back (or with ``--think-s`` between requests) for T seconds, and stop. Prints
requests/s, latency percentiles, the status counts and errors (transport
failures and any status other than 200).

    python benchmarks/load_service.py --clients 200 --seconds 60 [--workers 2] [--target healthz]

``--target healthz`` sends ``GET /healthz`` instead of routes: the HTTP stack alone (uvicorn,
FastAPI, this client), the ceiling no planning speed-up can pass on the same machine.

Bounded: at most 2000 clients and 600 s; only 127.0.0.1 is ever contacted. The
client runs in this process (asyncio, raw HTTP/1.1), the server in another, on
the same machine: on a 2-core machine they share the cores (and with other
jobs running, the figures move; say so when quoting them).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import statistics
import subprocess
import sys
import time
import urllib.parse
import urllib.request
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
MAX_CLIENTS, MAX_SECONDS = 2000, 600.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_server(port: int, min_cell_m: float, workers: int, threads: int | None) -> subprocess.Popen[bytes]:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}
    cmd = [sys.executable, "-m", "skyroute", "serve", "--host", "127.0.0.1", "--port", str(port),
           "--min-cell", str(min_cell_m), "--workers", str(workers), "-q",
           *([] if threads is None else ["--threads", str(threads)])]  # fmt: skip
    return subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def wait_healthy(url: str, proc: subprocess.Popen[bytes] | None, timeout_s: float = 180.0) -> None:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            with urllib.request.urlopen(url + "/healthz", timeout=2) as r:
                if r.status == 200:
                    return
        except OSError:
            pass
        if (proc is not None and proc.poll() is not None) or time.monotonic() > deadline:
            raise SystemExit(f"the service at {url} did not come up")
        time.sleep(0.3)


def route_bodies(url: str, n: int, seed: int) -> tuple[str, list[bytes]]:
    """Request bodies between random free points of the first map (from its compact cells)."""
    with urllib.request.urlopen(url + "/v1/maps", timeout=30) as r:
        info = json.loads(r.read())["maps"][0]
    with urllib.request.urlopen(url + f"/v1/maps/{info['id']}/cells?format=compact", timeout=60) as r:
        cells = json.loads(r.read())
    g = cells["grid"]
    lon = np.array(g["lon"]).reshape(g["n"], g["n"])
    lat = np.array(g["lat"]).reshape(g["n"], g["n"])
    x0, y0, x1, y1 = g["box"]
    zone = np.array(cells["zone"])
    s = np.array(cells["s"]) * cells["unit_m"]
    cx = cells["origin"][0] + np.array(cells["x"]) * cells["unit_m"] + s / 2
    cy = cells["origin"][1] + np.array(cells["y"]) * cells["unit_m"] + s / 2
    r = info["radius_m"] or float("inf")
    ok = np.flatnonzero((zone == zone.max()) & (np.hypot(cx, cy) < 0.9 * r))
    rng = np.random.default_rng(seed)

    def lonlat(k: int) -> list[float]:  # bilinear in the grid, as the page does
        fx = (cx[k] - x0) / (x1 - x0) * (g["n"] - 1)
        fy = (cy[k] - y0) / (y1 - y0) * (g["n"] - 1)
        i, j = min(int(fx), g["n"] - 2), min(int(fy), g["n"] - 2)
        tx, ty = fx - i, fy - j

        def bl(a: np.ndarray) -> float:
            return float((a[j, i] * (1 - tx) + a[j, i + 1] * tx) * (1 - ty)
                         + (a[j + 1, i] * (1 - tx) + a[j + 1, i + 1] * tx) * ty)  # fmt: skip

        return [round(bl(lon), 7), round(bl(lat), 7)]

    # keep the routable pairs (a free point may sit in a closed courtyard): checked once with the batch API
    bodies: list[bytes] = []
    while len(bodies) < n:
        pairs = [
            {"from": lonlat(a), "to": lonlat(b)}
            for a, b in (rng.choice(ok, 2, replace=False) for _ in range(50))
        ]
        req = urllib.request.Request(url + f"/v1/maps/{info['id']}/routes:batch", json.dumps({"pairs": pairs}).encode(),
                                     headers={"Content-Type": "application/json"})  # fmt: skip
        with urllib.request.urlopen(req, timeout=120) as r:
            results = json.loads(r.read())["results"]
        bodies += [json.dumps(pairs[x["index"]]).encode() for x in results if x["status"] == 200]
    return info["id"], bodies[:n]


async def client(host: str, port: int, path: str, bodies: list[bytes], start: int, stop_at: float,
                 think_s: float, latencies: list[float], statuses: Counter[str]) -> None:  # fmt: skip
    reader = writer = None
    k = start
    while time.perf_counter() < stop_at:
        if bodies:
            body = bodies[k % len(bodies)]
            k += 7
            req = (f"POST {path} HTTP/1.1\r\nHost: {host}:{port}\r\nContent-Type: application/json\r\n"
                   f"Content-Length: {len(body)}\r\n\r\n").encode() + body  # fmt: skip
        else:
            req = f"GET {path} HTTP/1.1\r\nHost: {host}:{port}\r\n\r\n".encode()
        t0 = time.perf_counter()
        try:
            if writer is None:
                reader, writer = await asyncio.open_connection(host, port)
            assert reader is not None
            writer.write(req)
            await writer.drain()
            head = await reader.readuntil(b"\r\n\r\n")
            lines = head.decode("latin-1").split("\r\n")
            status = lines[0].split(" ")[1]
            length = next(
                int(h.split(":", 1)[1]) for h in lines[1:] if h.lower().startswith("content-length:")
            )
            await reader.readexactly(length)
        except (
            OSError,
            asyncio.IncompleteReadError,
            asyncio.LimitOverrunError,
            StopIteration,
            IndexError,
        ) as exc:
            statuses[f"error {type(exc).__name__}"] += 1
            if writer is not None:
                writer.close()
            reader = writer = None
            await asyncio.sleep(0.05)
            continue
        latencies.append(time.perf_counter() - t0)
        statuses[status] += 1
        if think_s > 0:
            await asyncio.sleep(think_s)
    if writer is not None:
        writer.close()


async def run_load(url: str, path: str, bodies: list[bytes], clients: int, seconds: float,
                   think_s: float) -> tuple[list[float], Counter[str], float]:  # fmt: skip
    u = urllib.parse.urlsplit(url)
    latencies: list[float] = []
    statuses: Counter[str] = Counter()
    t0 = time.perf_counter()
    stop_at = t0 + seconds
    await asyncio.gather(*[client(u.hostname or "127.0.0.1", u.port or 80, path, bodies, i, stop_at, think_s,
                                  latencies, statuses) for i in range(clients)])  # fmt: skip
    return latencies, statuses, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clients", type=int, default=200)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--think-s", type=float, default=0.0, help="pause of each client between requests [s]")
    ap.add_argument("--url", help="a service already running on 127.0.0.1 (default: start one)")
    ap.add_argument("--min-cell", type=float, default=3.0, help="min cell [m] of the started service's map")
    ap.add_argument("--workers", type=int, default=1, help="worker processes of the started service")
    ap.add_argument(
        "--threads", type=int, default=None, help="planning threads per worker of the started service"
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--target", choices=("routes", "healthz"), default="routes",
                    help="what the clients ask: random routes (default) or GET /healthz (the HTTP stack alone)")  # fmt: skip
    args = ap.parse_args()
    if not (1 <= args.clients <= MAX_CLIENTS and 0 < args.seconds <= MAX_SECONDS and args.think_s >= 0):
        raise SystemExit(f"--clients must be 1..{MAX_CLIENTS} and --seconds in (0, {MAX_SECONDS:g}]")
    proc = None
    if args.url:
        host = urllib.parse.urlsplit(args.url).hostname
        if host != "127.0.0.1":
            raise SystemExit("--url must be on 127.0.0.1: this benchmark never leaves the machine")
        url = args.url.rstrip("/")
    else:
        port = free_port()
        url = f"http://127.0.0.1:{port}"
        proc = start_server(port, args.min_cell, args.workers, args.threads)
    try:
        wait_healthy(url, proc)
        if args.target == "routes":
            map_id, bodies = route_bodies(url, 1000, args.seed)
            path = f"/v1/maps/{map_id}/routes"
        else:
            bodies, path = [], "/healthz"
        # warm-up: a few requests so one-time work is not in the figures
        asyncio.run(run_load(url, path, bodies, 4, 2.0, 0.0))
        lat, statuses, wall = asyncio.run(
            run_load(url, path, bodies, args.clients, args.seconds, args.think_s)
        )
    finally:
        if proc is not None:
            proc.terminate()
            proc.wait(timeout=30)
    ms = np.array(lat) * 1e3
    n = len(lat)
    errors = sum(v for k, v in statuses.items() if k != "200")
    served = "" if args.url else f" ({args.workers} worker(s), min cell {args.min_cell:g} m)"
    print(f"load_service: {args.clients} clients x {args.seconds:g} s (think {args.think_s:g} s) "
          f"against {url}{path}{served}, {os.cpu_count()} CPU cores, load {os.getloadavg()[0]:.2f}")  # fmt: skip
    print(f"  requests      {n} in {wall:.1f} s = {n / wall:.1f} req/s")
    if n:
        p50, p90, p99, p999 = np.percentile(ms, [50, 90, 99, 99.9])
        print(f"  latency [ms]  mean {statistics.fmean(ms):.1f}  p50 {p50:.1f}  p90 {p90:.1f}  p99 {p99:.1f}  "
              f"p99.9 {p999:.1f}  max {ms.max():.1f}")  # fmt: skip
    print(f"  statuses      {dict(sorted(statuses.items()))}")
    print(f"  errors        {errors}")


if __name__ == "__main__":
    main()
