"""Cold start by phase: ``skyroute demo`` and ``skyroute plan`` with an empty kernel cache, then again.

Run: python benchmarks/bench_cold_start.py [--fresh-venv] [--skip-plan | --skip-demo] [--json out.json]

Each run is a new process started with ``NUMBA_CACHE_DIR`` pointing at a new temporary folder (so
numba compiles every kernel the command uses, as on a fresh install) and ``MPLCONFIGDIR`` at
another (so matplotlib builds its font cache). The second run reuses both folders (the on-disk
kernel cache is hit). ``--fresh-venv`` first builds a new virtual environment and installs the
checkout into it (non-editable, extra ``viz``), as a new user does, and runs there.

Phases of the demo (the real ``skyroute demo -q``, its steps timed by wrapping them): imports,
matplotlib's first import (and font cache), map load, decomposition, graph (the planner), every
route (``Planner.plan``, the demo's unrecorded first plan included), the figure; and every numba
compilation of a skyroute kernel, one line per specialisation (``numba:compile`` events:
inclusive times, nested compilations indented), with each dispatcher's ``signatures`` at the end.
``skyroute plan`` runs on the shared Boston map (``../shared/data/cities/boston_seaport.geojson``
or ``$SKYROUTE_SHARED_DATA``; skipped with the reason when absent). The machine's load average is
printed with the figures: on a shared machine they are upper bounds.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BOSTON = "boston_seaport.geojson"
# two free points 430 m apart on the Boston map at 40 m (skyroute.demo.delivery_points, seed 0)
BOSTON_ARGS = ["--altitude", "40", "--from", "42.35623,-71.05730", "--to", "42.35247,-71.05841"]


def _shared_city(name: str) -> Path:
    env = os.environ.get("SKYROUTE_SHARED_DATA")
    if env:
        return Path(env) / name
    # ../shared beside the checkout (or beside the folder of worktrees holding it)
    paths = [up / "shared" / "data" / "cities" / name for up in (ROOT.parent, ROOT.parent.parent)]
    return next((p for p in paths if p.exists()), paths[0])


# ----------------------------------------------------------------------------------------- child
def _child(command: str, out: Path, workdir: Path) -> None:
    """Run one command in this (fresh) process and write its phase times to ``out`` (JSON)."""
    t_start = time.perf_counter()
    phases: list[tuple[str, float, float]] = []  # (name, wall [s], process CPU [s])
    compiles: list[dict] = []
    stack: list[float] = []

    import numba.core.event as ev

    class _Listener(ev.Listener):  # type: ignore[misc]
        def on_start(self, event):  # type: ignore[no-untyped-def]
            stack.append((time.perf_counter(), time.thread_time()))

        def on_end(self, event):  # type: ignore[no-untyped-def]
            t0, c0 = stack.pop()
            d = event.data["dispatcher"]
            compiles.append(
                {
                    "kernel": f"{d.py_func.__module__}.{d.py_func.__name__}",
                    "args": str(tuple(event.data["args"])),
                    "s": time.perf_counter() - t0,
                    "cpu_s": time.thread_time() - c0,
                    "depth": len(stack),
                    "t": t0 - t_start,
                }
            )

    ev.register("numba:compile", _Listener())
    t0, c0 = time.perf_counter(), time.process_time()
    import skyroute
    import skyroute.cli

    phases.append(
        ("imports (skyroute, numpy, numba, shapely)", time.perf_counter() - t0, time.process_time() - c0)
    )
    if command == "demo":
        t0, c0 = time.perf_counter(), time.process_time()
        import matplotlib
        import matplotlib.font_manager

        matplotlib.use("Agg")
        import matplotlib.pyplot

        matplotlib.font_manager.findfont("DejaVu Sans")
        phases.append(
            ("matplotlib first import + font cache", time.perf_counter() - t0, time.process_time() - c0)
        )
        _wrap_demo(phases)
        argv = ["demo", "-q", "-o", str(workdir / "demo")]
    else:
        argv = ["plan", str(_shared_city(BOSTON)), *BOSTON_ARGS, "-q", "-o", str(workdir / "route.geojson")]
    t0, c0 = time.perf_counter(), time.process_time()
    rc = skyroute.cli.main(argv)
    phases.append(
        (f"skyroute {command} (all of main(), exit {rc})", time.perf_counter() - t0, time.process_time() - c0)
    )
    kernels = _signatures()
    try:  # the calls' waits for the first run's background compile (skyroute.kernel_cache)
        from skyroute.kernel_cache import background_wait_s

        waited = background_wait_s()
    except ImportError:  # a checkout from before the background compile
        waited = 0.0
    json.dump(
        {
            "phases": phases,
            "compiles": compiles,
            "kernels": kernels,
            "waited_s": waited,
            "total_s": time.perf_counter() - t_start,
        },
        out.open("w"),
    )


def _wrap_demo(phases: list[tuple[str, float, float]]) -> None:
    """Time the demo's steps by wrapping the functions it calls (the demo itself is unchanged)."""
    import skyroute
    import skyroute.demo
    import skyroute.viz

    def timed(label, fn):  # type: ignore[no-untyped-def]
        def run(*a, **k):  # type: ignore[no-untyped-def]
            t0, c0 = time.perf_counter(), time.process_time()
            try:
                return fn(*a, **k)
            finally:
                phases.append(
                    (
                        label() if callable(label) else label,
                        time.perf_counter() - t0,
                        time.process_time() - c0,
                    )
                )

        return run

    n_routes = iter(range(1000))
    skyroute.demo.load_city = timed("map load (embedded Helsinki)", skyroute.demo.load_city)
    skyroute.decompose = timed("decomposition", skyroute.decompose)
    plan = skyroute.Planner.plan
    init = skyroute.Planner.__init__
    skyroute.Planner.__init__ = timed("graph (Planner)", init)  # type: ignore[method-assign]
    skyroute.Planner.plan = timed(lambda: f"route {next(n_routes)}", plan)  # type: ignore[method-assign]
    skyroute.viz.save_route_figure = timed("figure", skyroute.viz.save_route_figure)


def _signatures() -> dict[str, list[str]]:
    """Every skyroute numba dispatcher loaded in this process and its compiled signatures."""
    from numba.core.registry import CPUDispatcher

    found: dict[str, list[str]] = {}
    for name, mod in list(sys.modules.items()):
        if not name.startswith("skyroute"):
            continue
        for obj in list(vars(mod).values()):
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == name:
                found[f"{name}.{obj.py_func.__name__}"] = [str(s) for s in obj.signatures]
    return found


# ---------------------------------------------------------------------------------------- parent
def _run(python: str, command: str, cache: Path, mpl: Path, workdir: Path) -> dict:
    out = workdir / f"{command}.json"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), MPLCONFIGDIR=str(mpl))
    t0 = time.perf_counter()
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(
        [python, __file__, "--child", command, "--out", str(out), "--workdir", str(workdir)],
        check=True,
        env=env,
        cwd=workdir,
    )
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    res = json.loads(out.read_text())
    res["wall_s"] = time.perf_counter() - t0
    # every process the command started (a background compile included), user + system [s]
    res["cpu_s"] = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return res


def _fresh_venv(where: Path) -> str:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "venv", str(where)], check=True)
    py = str(where / "bin" / "python")
    subprocess.run([py, "-m", "pip", "install", "-q", f"{ROOT}[viz]"], check=True)
    print(f"fresh virtual environment {where}: created and installed in {time.perf_counter() - t0:.1f} s")
    return py


def _report(command: str, first: dict, second: dict) -> None:
    print(f"\n== skyroute {command}: first run (empty kernel cache) / second run ==")
    print(f"{'phase (wall; process CPU in brackets)':<60} {'first [s]':>18} {'second [s]':>18}")
    sec = {p[0]: p[1:] for p in second["phases"]}
    for name, s, cpu in first["phases"]:
        s2, cpu2 = sec.get(name, (float("nan"), float("nan")))
        print(f"{name:<60} {s:>9.3f} ({cpu:>6.2f}) {s2:>9.3f} ({cpu2:>6.2f})")
    print(
        f"{'process wall time (interpreter start to exit)':<60} {first['wall_s']:>18.3f} "
        f"{second['wall_s']:>18.3f}"
    )
    print(
        f"{'CPU time, user + system (the process and its children)':<60} {first['cpu_s']:>18.3f} "
        f"{second['cpu_s']:>18.3f}"
    )
    # route 0 is the demo's untimed warm-up route (it compiles or waits for the search kernels)
    routes = [p[1] for p in first["phases"] if p[0].startswith("route ") and p[0] != "route 0"]
    if routes:
        med = sorted(routes)[len(routes) // 2]
        print(
            f"first run routes 1-{len(routes)} (route 0: the demo's untimed warm-up): median "
            f"{med * 1e3:.1f} ms, slowest {max(routes) * 1e3:.1f} ms ({max(routes) / med:.1f}x the median)"
        )
    print(
        f"\nkernel compilations, first run ({len(first['compiles'])}; inclusive times, "
        f"nested ones indented; second run: {len(second['compiles'])}):"
    )
    top = top_cpu = 0.0
    print(f"  {'kernel':<60} {'wall':>7}    {'CPU':>7}    argument types")
    for c in sorted(first["compiles"], key=lambda c: c["t"]):
        if c["depth"] == 0:
            top += c["s"]
            top_cpu += c.get("cpu_s", 0.0)
        print(
            f"  {'  ' * c['depth']}{c['kernel']:<60} {c['s']:>7.2f} s  {c.get('cpu_s', 0.0):>7.2f} s  "
            f"{c['args'][:90]}"
        )
    print(f"  total compile time (outermost, this process): {top:.1f} s wall, {top_cpu:.1f} s CPU")
    print(
        f"  waits for the background compile (another process, its CPU in the process CPU time "
        f"above): {first.get('waited_s', 0.0):.1f} s"
    )
    multi = {k: v for k, v in first["kernels"].items() if len(v) > 1}
    print(f"dispatchers with more than one signature: {len(multi) or 'none'}")
    for k, v in multi.items():
        print(f"  {k}: {len(v)}")
        for s in v:
            print(f"      {s[:140]}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fresh-venv", action="store_true", help="install into a new virtual environment first")
    ap.add_argument("--skip-plan", action="store_true", help="only the demo")
    ap.add_argument("--skip-demo", action="store_true", help="only skyroute plan")
    ap.add_argument("--json", help="also write the raw figures to this file")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    ap.add_argument("--workdir", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        _child(args.child, Path(args.out), Path(args.workdir))
        return
    print(
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, load average {os.getloadavg()[0]:.2f} at start"
    )
    results = {}
    with tempfile.TemporaryDirectory(prefix="skyroute-cold-") as tmp:
        base = Path(tmp)
        python = _fresh_venv(base / "venv") if args.fresh_venv else sys.executable
        commands = [] if args.skip_demo else ["demo"]
        if args.skip_plan:
            pass
        elif not _shared_city(BOSTON).exists():
            print(f"skyroute plan skipped: {_shared_city(BOSTON)} is absent (set SKYROUTE_SHARED_DATA)")
        else:
            commands.append("plan")
        for command in commands:
            cache = base / f"numba-cache-{command}"
            mpl = base / f"mpl-{command}"
            runs = []
            for i in range(2):
                work = base / f"{command}-{i}"
                work.mkdir()
                runs.append(_run(python, command, cache, mpl, work))
            results[command] = runs
            _report(command, *runs)
    print(f"\nload average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
