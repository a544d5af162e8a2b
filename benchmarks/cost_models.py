"""Experiment: how the risk-scale cost model changes route risk (bench_planner.py setting).

Run: python benchmarks/cost_models.py
Algorithm 1's tree (split_risk=None) and the paper's edge form s(q_b) |c_a - c_b| only: the
default objective and its cost resolution are measured in benchmarks/cost_resolution.py.
Compares the paper's zone-based scale s = 1 + 2 * upper_risk (NOTES.md) with
``Planner(risk="leaf")``, whose scale uses each leaf's own risk bound before binning
(``Decomposition.max_risk``), and with a *sampled* per-leaf risk (the field's risk at each leaf's
centre and four corners, passed through ``cost=``: an estimate, not a bound). Prints mean
cumulative risk, peak risk and length over the 50 queries of benchmarks/bench_planner.py.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_planner import queries

import skyroute
from skyroute import Planner, decompose, evaluate_route


def main() -> None:
    field = skyroute.synthetic_city(size_m=2000, n_buildings=300, repulsion=100.0, seed=0)
    qs = queries(field, 50, 0, 500.0)
    dec = decompose(field, extent=(0.0, 0.0, 2000.0, 2000.0), min_cell_m=3.91, split_risk=None)
    half = dec.sizes[:, None] / 2
    corners = [dec.centers + np.array(s) * half for s in ((1, 1), (1, -1), (-1, 1), (-1, -1))]
    sampled = np.max([np.asarray(field.risk(p)) for p in [dec.centers, *corners]], axis=0)
    sampled = np.where(dec.zones > 0, sampled, 1.0)
    models = {
        "zone: 1 + 2 upper_risk (paper)": ("zone", None),
        "zone: 1 + 10 upper_risk": ("zone", lambda r: 1 + 10 * r),
        "leaf: 1 + 2 max_risk": ("leaf", None),
        "leaf: 1 + 10 max_risk": ("leaf", lambda r: 1 + 10 * r),
        "sampled: 1 + 2 risk": ("zone", lambda r: 1 + 2 * sampled),
        "sampled: 1 + 10 risk": ("zone", lambda r: 1 + 10 * sampled),
    }
    print(f"{'cost model':<34} {'cum. risk':>9} {'peak risk':>9} {'length m':>9}")
    for name, (risk, cost) in models.items():
        planner = Planner(dec, cost=cost, risk=risk)
        m = [evaluate_route(planner.plan(a, b).waypoints, field) for a, b in qs]
        print(
            f"{name:<34} {np.mean([x.cumulative_risk for x in m]):>9.2f} "
            f"{np.mean([x.peak_risk for x in m]):>9.3f} {np.mean([x.length_m for x in m]):>9.1f}"
        )


if __name__ == "__main__":
    main()
