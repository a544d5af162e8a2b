"""CPU profile of 450 one-way ALT searches on the demo map (cProfile with a CPU-time clock).

Run: python benchmarks/profile_search.py   (one numba thread; the demo map as `skyroute serve`
loads it; 150 seeded pairs of free leaf centres, three times). Prints the 14 functions with the
most own CPU time: the search kernel, smoothing and the Python wrapper, to compare two commits
(``PYTHONPATH=/path/to/old/src python benchmarks/profile_search.py``) on a loaded machine.
"""

from __future__ import annotations

import contextlib
import cProfile
import pstats
import time

import numba
import numpy as np

import skyroute
from skyroute.cli import _build_parser
from skyroute.cli.serve import served_maps


def main() -> None:
    numba.set_num_threads(1)
    served = served_maps(_build_parser().parse_args(["serve", "-q"]), None)[0]
    dec = served.decomposition
    alt = skyroute.Planner(dec, landmarks=16)
    one_way = skyroute.Planner(dec, landmarks=alt.landmarks, bidirectional=False)
    free = np.flatnonzero(np.asarray(dec.zones) != 0)
    centres = np.asarray(dec.centers)
    rng = np.random.default_rng(1)
    pairs = [centres[rng.choice(free, 2, replace=False)] for _ in range(150)]
    for a, b in pairs[:5]:  # warm-up
        with contextlib.suppress(skyroute.SkyrouteError):
            one_way.plan(a, b, refine=False)
    pr = cProfile.Profile(timer=time.process_time)
    pr.enable()
    for _ in range(3):
        for a, b in pairs:
            with contextlib.suppress(skyroute.SkyrouteError):
                one_way.plan(a, b, refine=False)
    pr.disable()
    pstats.Stats(pr).sort_stats("tottime").print_stats(14)


if __name__ == "__main__":
    main()
