"""How tight the Ellipse cell bound is: leaf bound minus the sampled maximum risk (issue 17).

Run: python benchmarks/bench_ellipse_bound.py [--fields 10] [--seed 0]
Setting: random fields of 4 Ellipse units over a 100 m square (axes 0.5-20 m, any
orientation; A = a I with a in 1-100 m^2, or anisotropic with eigenvalues in 1-100 m^2),
decomposed with the exact bound (zones 0.8 ... 0.2, 0.05; min_cell_m 1). Each free leaf
below the safest zone is sampled on a 17 x 17 grid; the excess is its continuous bound
(Decomposition.max_risk) minus the sampled maximum. A negative excess would be a violation.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from skyroute import RiskField, Unit, decompose


def spd(l1: float, l2: float, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    q = np.array([[c, -s], [s, c]])
    return q @ np.diag([l1, l2]) @ q.T


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fields", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    t = np.linspace(0.0, 1.0, 17)
    gx, gy = np.meshgrid(t, t)
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    for isotropic in (True, False):
        excess = []
        for _ in range(args.fields):
            units = []
            for _ in range(4):
                a = (
                    rng.uniform(1, 100) * np.eye(2)
                    if isotropic
                    else spd(*rng.uniform(1, 100, 2), rng.uniform(0, math.pi))
                )
                s = spd(*rng.uniform(0.5, 20, 2), rng.uniform(0, math.pi))
                units.append(Unit.ellipse(tuple(rng.uniform(20, 80, 2)), s, a))
            field = RiskField(units, extent=(0.0, 0.0, 100.0, 100.0))
            dec = decompose(field, min_cell_m=1.0, zones=(0.8, 0.6, 0.4, 0.2, 0.05))
            leaves = np.flatnonzero((dec.zones > 0) & (dec.zones < dec.safest_zone))
            lo = dec.centers[leaves] - dec.sizes[leaves, None] / 2
            pts = lo[:, None, :] + grid[None] * dec.sizes[leaves, None, None]
            sampled = np.asarray(field.risk(pts.reshape(-1, 2))).reshape(len(leaves), -1).max(axis=1)
            excess.append(dec.max_risk[leaves] - sampled)
        e = np.concatenate(excess)
        print(
            f"A {'isotropic' if isotropic else 'anisotropic'}: {len(e)} leaves; bound - sampled max risk: "
            f"mean {e.mean():.4f}, median {np.median(e):.1e}, p99 {np.quantile(e, 0.99):.3f}, "
            f"max {e.max():.3f}, min {e.min():.1e} (violations: {(e < -1e-12).sum()})"
        )


if __name__ == "__main__":
    main()
