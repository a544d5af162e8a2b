"""Load test of the planning service on 127.0.0.1: sequential, closed-loop N clients, open-loop Poisson.

Starts ``skyroute serve`` (the embedded demo map) in a subprocess on a free loopback port,
unless ``--url`` names one already running on 127.0.0.1; with ``--baseline DIR`` it also starts
the service of another checkout (a ``git worktree`` of the commit before a change:
``git worktree add --detach /tmp/skyroute-base REV``) and runs the same load against both, one
after the other in this session, so every figure comes with its ratio to the baseline.

Requests are random routes (``POST /v1/maps/{id}/routes`` between free points of the map's
inner area, ``snap_m`` 10 by default, as clicks on the web page send them), pre-checked to be
routable with the batch API. Modes:

- ``--mode sequential``: one client, back to back (the route latency of an idle service);
- ``--mode closed --clients N``: N clients on keep-alive connections, each sending its next
  request when the last is answered; a client told 503/429 waits ``Retry-After`` (as a well-behaved
  client does; ``--ignore-retry-after`` hammers instead);
- ``--mode open --rate R``: Poisson arrivals at R requests/s (seeded), whatever the answers;
  latency counts from the scheduled arrival (no coordinated omission).

Printed per service: answered routes/s, latency percentiles of the 200s and of the shed
answers (503/429, each carrying ``Retry-After`` or not), status counts, transport errors and
time-outs, the server's RSS (VmRSS and peak VmHWM of its process tree) and CPU seconds.

    python benchmarks/load_service.py --mode closed --clients 200 --seconds 60 --baseline /work/wt/base
    python benchmarks/load_service.py --mode open --rate 100 --seconds 60 --baseline /work/wt/base
    python benchmarks/load_service.py --mode sequential --requests 200 --baseline /work/wt/base

``--target healthz`` sends ``GET /healthz`` instead: the HTTP stack alone. Bounded: at most 2000
clients, 1000 requests/s and 600 s; only 127.0.0.1 is ever contacted. The client runs in this
process (asyncio, raw HTTP/1.1), the servers in others, on the same machine: on a 2-core
machine they share the cores (with other jobs running the figures move; quote the load average).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import socket
import subprocess
import sys
import time
import urllib.parse
import urllib.request
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
MAX_CLIENTS, MAX_RATE, MAX_SECONDS = 2000, 1000.0, 600.0
TIMEOUT_S = 30.0  # a request unanswered this long is a time-out


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_server(root: Path, port: int, args: argparse.Namespace) -> subprocess.Popen[bytes]:
    env = {**os.environ, "PYTHONPATH": str(root / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}
    cmd = [sys.executable, "-m", "skyroute", "serve", "--host", "127.0.0.1", "--port", str(port),
           "--min-cell", str(args.min_cell), "--workers", str(args.workers), "-q",
           *([] if args.threads is None else ["--threads", str(args.threads)]), *args.serve_arg]  # fmt: skip
    return subprocess.Popen(cmd, env=env, cwd=str(root), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def wait_healthy(url: str, proc: subprocess.Popen[bytes] | None, timeout_s: float = 600.0) -> None:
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
        time.sleep(0.5)


def route_bodies(url: str, n: int, seed: int, snap_m: float) -> tuple[str, list[bytes]]:
    """Request bodies between random free points of the first map's inner area (routable pairs)."""
    with urllib.request.urlopen(url + "/v1/maps", timeout=30) as r:
        info = json.loads(r.read())["maps"][0]
    with urllib.request.urlopen(url + f"/v1/maps/{info['id']}/cells?format=compact", timeout=120) as r:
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
            return float(
                (a[j, i] * (1 - tx) + a[j, i + 1] * tx) * (1 - ty)
                + (a[j + 1, i] * (1 - tx) + a[j + 1, i + 1] * tx) * ty
            )

        return [round(bl(lon), 7), round(bl(lat), 7)]

    snap = {"snap_m": snap_m} if snap_m > 0 else {}
    bodies: list[bytes] = []
    while len(bodies) < n:  # keep the routable pairs (a free point may sit in a closed courtyard)
        pairs = [
            {"from": lonlat(a), "to": lonlat(b), **snap}
            for a, b in (rng.choice(ok, 2, replace=False) for _ in range(50))
        ]
        doc = {"pairs": [{"from": p["from"], "to": p["to"]} for p in pairs], **snap}
        req = urllib.request.Request(
            url + f"/v1/maps/{info['id']}/routes:batch",
            json.dumps(doc).encode(),
            headers={"Content-Type": "application/json"},
        )
        with urllib.request.urlopen(req, timeout=300) as resp:
            results = json.loads(resp.read())["results"]
        bodies += [json.dumps(pairs[x["index"]]).encode() for x in results if x["status"] == 200]
    return info["id"], bodies[:n]


@dataclass
class Tally:
    """What the clients saw: latencies [s] by kind, statuses, Retry-After presence."""

    ok: list[float] = field(default_factory=list)
    shed: list[float] = field(default_factory=list)
    other: list[float] = field(default_factory=list)
    statuses: Counter[str] = field(default_factory=Counter)
    shed_without_retry_after: int = 0

    def add(self, status: str, latency_s: float, retry_after: str | None) -> None:
        self.statuses[status] += 1
        if status == "200":
            self.ok.append(latency_s)
        elif status in ("503", "429"):
            self.shed.append(latency_s)
            self.shed_without_retry_after += retry_after is None
        else:
            self.other.append(latency_s)


class Connection:
    """One keep-alive HTTP/1.1 connection to the service."""

    def __init__(self, host: str, port: int) -> None:
        self.host, self.port = host, port
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None

    async def request(self, path: str, body: bytes | None) -> tuple[str, str | None]:
        """(status, Retry-After or None) of one request; raises on transport failures."""
        if body is not None:
            req = (
                f"POST {path} HTTP/1.1\r\nHost: {self.host}:{self.port}\r\nContent-Type: application/json\r\n"
                f"Content-Length: {len(body)}\r\n\r\n"
            ).encode() + body
        else:
            req = f"GET {path} HTTP/1.1\r\nHost: {self.host}:{self.port}\r\n\r\n".encode()
        reused = self.writer is not None
        if self.writer is None:
            self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
        assert self.reader is not None and self.writer is not None
        try:
            self.writer.write(req)
            await self.writer.drain()
            head = await self.reader.readuntil(b"\r\n\r\n")
        except (asyncio.IncompleteReadError, ConnectionResetError, BrokenPipeError) as exc:
            if not reused or getattr(exc, "partial", b""):
                raise
            # the server closed this idle keep-alive connection (its keep-alive time-out): send
            # the request again on a new one, as HTTP clients do
            self.close()
            self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
            self.writer.write(req)
            await self.writer.drain()
            head = await self.reader.readuntil(b"\r\n\r\n")
        lines = head.decode("latin-1").split("\r\n")
        status = lines[0].split(" ")[1]
        headers = {
            h.split(":", 1)[0].strip().lower(): h.split(":", 1)[1].strip() for h in lines[1:] if ":" in h
        }
        await self.reader.readexactly(int(headers["content-length"]))
        if headers.get("connection", "").lower() == "close":
            self.close()
        return status, headers.get("retry-after")

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
        self.reader = self.writer = None


_TRANSPORT = (
    OSError,
    asyncio.IncompleteReadError,
    asyncio.LimitOverrunError,
    KeyError,
    IndexError,
    ValueError,
)


async def _one(conn: Connection, path: str, body: bytes | None, t0: float, tally: Tally) -> str | None:
    """Send one request and record it; the Retry-After of a shed answer, or None."""
    try:
        status, retry = await asyncio.wait_for(conn.request(path, body), TIMEOUT_S)
    except TimeoutError:
        tally.statuses["timeout"] += 1
        conn.close()
        return None
    except _TRANSPORT as exc:
        tally.statuses[f"error {type(exc).__name__}"] += 1
        conn.close()
        await asyncio.sleep(0.05)
        return None
    tally.add(status, time.perf_counter() - t0, retry)
    return retry if status in ("503", "429") else None


async def closed_loop(
    host: str,
    port: int,
    path: str,
    bodies: list[bytes],
    clients: int,
    seconds: float,
    honour_retry_after: bool,
    limit: int | None = None,
) -> tuple[Tally, float]:
    tally = Tally()
    t_start = time.perf_counter()
    stop_at = t_start + seconds
    sent = [0]

    async def client(i: int) -> None:
        conn, k = Connection(host, port), i
        while time.perf_counter() < stop_at and (limit is None or sent[0] < limit):
            sent[0] += 1
            body = bodies[k % len(bodies)] if bodies else None
            k += 7
            retry = await _one(conn, path, body, time.perf_counter(), tally)
            if retry is not None and honour_retry_after:
                await asyncio.sleep(min(float(retry), max(0.0, stop_at - time.perf_counter())))
        conn.close()

    await asyncio.gather(*[client(i) for i in range(clients)])
    return tally, time.perf_counter() - t_start


async def open_loop(
    host: str, port: int, path: str, bodies: list[bytes], rate: float, seconds: float, seed: int
) -> tuple[Tally, float]:
    tally = Tally()
    idle: list[Connection] = []
    tasks: set[asyncio.Task[None]] = set()
    gaps = np.random.default_rng(seed).exponential(1.0 / rate, int(rate * seconds * 2) + 10)
    arrivals = np.cumsum(gaps)
    arrivals = arrivals[arrivals < seconds]

    async def fire(k: int, t0: float) -> None:
        conn = idle.pop() if idle else Connection(host, port)
        await _one(conn, path, bodies[(7 * k) % len(bodies)] if bodies else None, t0, tally)
        idle.append(conn)

    t_start = time.perf_counter()
    for k, at in enumerate(arrivals):
        delay = t_start + at - time.perf_counter()
        if delay > 0:
            await asyncio.sleep(delay)
        task = asyncio.create_task(fire(k, t_start + float(at)))
        tasks.add(task)
        task.add_done_callback(tasks.discard)
    if tasks:
        await asyncio.gather(*tasks)
    for c in idle:
        c.close()
    return tally, time.perf_counter() - t_start


def _tree_pids(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        with contextlib.suppress(OSError):
            todo += [int(c) for c in Path(f"/proc/{p}/task/{p}/children").read_text().split()]
    return out


def server_usage(pid: int) -> dict[str, float]:
    """RSS now and peak [MiB] and CPU seconds (user + system) of the server's process tree."""
    rss = hwm = cpu = 0.0
    tick = os.sysconf("SC_CLK_TCK")
    for p in _tree_pids(pid):
        try:
            status = Path(f"/proc/{p}/status").read_text()
            stat = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        kb = {ln.split(":")[0]: float(ln.split()[1]) for ln in status.splitlines() if ln.startswith("Vm")}
        rss += kb.get("VmRSS", 0.0) / 1024
        hwm += kb.get("VmHWM", 0.0) / 1024
        cpu += (int(stat[11]) + int(stat[12])) / tick
    return {"rss_mib": rss, "hwm_mib": hwm, "cpu_s": cpu}


def _pct(values: list[float]) -> str:
    if not values:
        return "none"
    ms = np.array(values) * 1e3
    p50, p90, p99 = np.percentile(ms, [50, 90, 99])
    return f"n {len(ms)}  p50 {p50:.1f}  p90 {p90:.1f}  p99 {p99:.1f}  max {ms.max():.1f} ms"


def run_one(name: str, root: Path | None, args: argparse.Namespace) -> dict[str, float]:
    """Start (or reach) one service, load it, print its figures; the figures compared."""
    proc = None
    if root is None:
        url = args.url.rstrip("/")
    else:
        port = free_port()
        url = f"http://127.0.0.1:{port}"
        proc = start_server(root, port, args)
    u = urllib.parse.urlsplit(url)
    host, port_ = u.hostname or "127.0.0.1", u.port or 80
    try:
        wait_healthy(url, proc)
        if args.target == "routes":
            map_id, bodies = route_bodies(url, 1000, args.seed, args.snap)
            path = f"/v1/maps/{map_id}/routes"
        else:
            bodies, path = [], "/healthz"
        asyncio.run(closed_loop(host, port_, path, bodies, 2, 3.0, True))  # warm-up: one-time work out
        before = server_usage(proc.pid) if proc is not None else {}
        load0 = os.getloadavg()[0]
        if args.mode == "open":
            tally, wall = asyncio.run(
                open_loop(host, port_, path, bodies, args.rate, args.seconds, args.seed)
            )
        else:
            clients = 1 if args.mode == "sequential" else args.clients
            limit = args.requests if args.mode == "sequential" else None
            tally, wall = asyncio.run(
                closed_loop(
                    host, port_, path, bodies, clients, args.seconds, not args.ignore_retry_after, limit
                )
            )
        after = server_usage(proc.pid) if proc is not None else {}
    finally:
        if proc is not None:
            proc.terminate()
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:  # still draining a backlog: stop it now
                proc.kill()
                proc.wait(timeout=60)
    errors = sum(v for k, v in tally.statuses.items() if k.startswith("error") or k == "timeout")
    fivexx = sum(v for k, v in tally.statuses.items() if k.startswith("5") and k != "503")
    cpu_s = after.get("cpu_s", 0.0) - before.get("cpu_s", 0.0)
    print(f"[{name}] {root or url}: load average {load0:.2f} -> {os.getloadavg()[0]:.2f}")
    print(f"  answered routes  {len(tally.ok)} in {wall:.1f} s = {len(tally.ok) / wall:.1f}/s")
    print(f"  200 latency      {_pct(tally.ok)}")
    print(f"  shed (503/429)   {_pct(tally.shed)}; without Retry-After: {tally.shed_without_retry_after}")
    print(f"  other statuses   {_pct(tally.other)}")
    print(
        f"  statuses         {dict(sorted(tally.statuses.items()))}; 5xx other than 503: {fivexx}; "
        f"transport errors and time-outs: {errors}"
    )
    if proc is not None:
        per = cpu_s / len(tally.ok) * 1e3 if tally.ok else float("nan")
        print(
            f"  server           RSS {after['rss_mib']:.0f} MiB (peak {after['hwm_mib']:.0f} MiB), "
            f"CPU {cpu_s:.1f} s = {per:.1f} ms per answered route"
        )
    ok_ms = np.array(tally.ok) * 1e3
    return {
        "routes_per_s": len(tally.ok) / wall,
        "p50_ms": float(np.percentile(ok_ms, 50)) if len(ok_ms) else float("nan"),
        "p99_ms": float(np.percentile(ok_ms, 99)) if len(ok_ms) else float("nan"),
        "cpu_ms_per_route": cpu_s / len(tally.ok) * 1e3 if tally.ok and proc is not None else float("nan"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", choices=("sequential", "closed", "open"), default="closed")
    ap.add_argument("--clients", type=int, default=200, help="closed loop: concurrent clients")
    ap.add_argument("--rate", type=float, default=100.0, help="open loop: mean arrivals per second")
    ap.add_argument("--requests", type=int, default=200, help="sequential: requests to send")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--url", help="a service already running on 127.0.0.1 (default: start one)")
    ap.add_argument("--baseline", type=Path, help="checkout (git worktree) of the commit to compare with")
    ap.add_argument("--min-cell", type=float, default=3.0, help="min cell [m] of the started services' map")
    ap.add_argument("--workers", type=int, default=1, help="worker processes of the started services")
    ap.add_argument("--threads", type=int, default=None, help="planning threads per worker (default theirs)")
    ap.add_argument(
        "--serve-arg", action="append", default=[], help="extra argument of this checkout's serve"
    )
    ap.add_argument("--snap", type=float, default=10.0, help="snap_m of the requests (0: none)")
    ap.add_argument("--ignore-retry-after", action="store_true", help="closed loop: do not wait on 503/429")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--target",
        choices=("routes", "healthz"),
        default="routes",
        help="what the clients ask: random routes (default) or GET /healthz (the HTTP stack alone)",
    )
    args = ap.parse_args()
    if not (
        1 <= args.clients <= MAX_CLIENTS and 0 < args.seconds <= MAX_SECONDS and 0 < args.rate <= MAX_RATE
    ):
        raise SystemExit(
            f"--clients 1..{MAX_CLIENTS}, --rate in (0, {MAX_RATE:g}], --seconds in (0, {MAX_SECONDS:g}]"
        )
    if args.url and urllib.parse.urlsplit(args.url).hostname != "127.0.0.1":
        raise SystemExit("--url must be on 127.0.0.1: this benchmark never leaves the machine")
    what = {
        "sequential": f"{args.requests} requests, one client",
        "closed": f"{args.clients} closed-loop clients",
        "open": f"Poisson arrivals at {args.rate:g}/s",
    }[args.mode]
    print(
        f"load_service: {what} for at most {args.seconds:g} s, {args.target}, snap_m {args.snap:g}; "
        f"{os.cpu_count()} CPU cores, load average {os.getloadavg()[0]:.2f}"
    )
    runs = []
    if args.baseline is not None:
        saved, args.serve_arg = args.serve_arg, []  # the baseline takes its own defaults
        runs.append(("baseline", run_one("baseline", args.baseline.resolve(), args)))
        args.serve_arg = saved
    runs.append(("this", run_one("this", None if args.url else ROOT, args)))
    if len(runs) == 2:
        b, t = runs[0][1], runs[1][1]
        print(
            "ratios this / baseline (same session): "
            + ", ".join(f"{k} {t[k] / b[k]:.2f}" if b[k] and b[k] == b[k] else f"{k} n/a" for k in t)
        )


if __name__ == "__main__":
    main()
