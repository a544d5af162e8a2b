"""Experiment: how the risk-scale cost model changes route risk (bench_planner.py setting).

Run: python benchmarks/cost_models.py
Compares the default zone-based scale s = 1 + 2 * upper_risk (NOTES.md) with scales built from a
per-leaf *sampled* risk (the field's risk at each leaf's centre and four corners: not a bound,
an estimate) passed through ``Planner(cost=...)``. Prints mean cumulative risk, peak risk and
length over the 50 queries of benchmarks/bench_planner.py. An input for the next design
decision on the cost model, not a shipped feature.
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
    dec = decompose(field, extent=(0.0, 0.0, 2000.0, 2000.0), min_cell_m=3.91)
    half = dec.sizes[:, None] / 2
    samples = [dec.centers] + [dec.centers + np.array(s) * half for s in ((1, 1), (1, -1), (-1, 1), (-1, -1))]
    sampled = np.max([np.asarray(field.risk(p)) for p in samples], axis=0)
    leaf_risk = np.where(dec.zones > 0, sampled, 1.0)
    models = {
        "zone: 1 + 2 upper_risk (default)": None,
        "zone: 1 + 10 upper_risk": lambda u: 1 + 10 * u,
        "leaf: 1 + 2 sampled risk": lambda u: 1 + 2 * leaf_risk,
        "leaf: 1 + 10 sampled risk": lambda u: 1 + 10 * leaf_risk,
    }
    print(f"{'cost model':<34} {'cum. risk':>9} {'peak risk':>9} {'length m':>9}")
    for name, cost in models.items():
        planner = Planner(dec, cost=cost)
        m = [evaluate_route(planner.plan(a, b).waypoints, field) for a, b in qs]
        print(
            f"{name:<34} {np.mean([x.cumulative_risk for x in m]):>9.2f} "
            f"{np.mean([x.peak_risk for x in m]):>9.3f} {np.mean([x.length_m for x in m]):>9.1f}"
        )


if __name__ == "__main__":
    main()
