"""Run another benchmark script with its clock switched to process CPU time.

Run: python benchmarks/cpu_time.py bench_demo_search.py [its arguments...]

On a machine shared with other work, wall-clock figures of a benchmark swing with the load; the
process's CPU time swings much less. This wrapper replaces :func:`time.perf_counter` with
:func:`time.process_time` and runs the named script of this folder as ``__main__`` with the
remaining arguments, so its printed "ms" figures are CPU milliseconds of this process (all its
threads: set ``NUMBA_NUM_THREADS=1`` for a like-for-like comparison of serial work). Used to
compare two commits side by side, for example the commit before a change with
``PYTHONPATH=/path/to/old/src python benchmarks/cpu_time.py bench_planner.py --queries 30``.
"""

from __future__ import annotations

import runpy
import sys
import time
from pathlib import Path


def main() -> None:
    if len(sys.argv) < 2:
        raise SystemExit("usage: python benchmarks/cpu_time.py SCRIPT.py [ARGS...]")
    script = Path(__file__).resolve().parent / sys.argv[1]
    if not script.is_file():
        raise SystemExit(f"{sys.argv[1]}: no such benchmark in {script.parent}")
    time.perf_counter = time.process_time  # type: ignore[assignment]
    sys.argv = [str(script), *sys.argv[2:]]
    runpy.run_path(str(script), run_name="__main__")


if __name__ == "__main__":
    main()
