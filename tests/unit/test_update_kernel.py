"""The live update's compiled shortcuts against the build's own kernels (issue 13).

``_exact_m_culled`` skips segments that cannot hold a unit's minimum: it must return
the very number ``_unit_exact_m`` (the full build's bound) returns, whatever segment it
starts from. Whole updates are compared with full rebuilds in
``tests/property/test_live_props.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from skyroute.decomposition._kernels import _unit_exact_m
from skyroute.decomposition._update_kernel import _exact_m_culled, group_boxes
from skyroute.decomposition.builder import _whitening
from skyroute.field import RiskField, Unit

SCRATCH = (np.empty(4), np.empty(4))


def _units(rng: np.random.Generator) -> list[Unit]:
    out = []
    for k in range(12):
        x, y = rng.uniform(-100, 100, 2)
        a = rng.choice([4.0, 20.0, 300.0])
        if k % 4 == 3:  # anisotropic repulsion
            a = np.array([[30.0, 12.0], [12.0, 10.0]])
        if k % 3 == 0:
            g = shapely.Point(x, y).buffer(rng.uniform(5, 60), quad_segs=16)  # 64 segments
        elif k % 3 == 1:
            outer = shapely.box(x, y, x + 40, y + 30)
            g = outer.difference(shapely.box(x + 10, y + 10, x + 20, y + 20))  # with a hole
        else:
            g = shapely.LineString(rng.uniform(-100, 100, (6, 2)))
        out.append(Unit(g, a))
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_culled_bound_is_the_builds_bound_exactly(seed):
    rng = np.random.default_rng(seed)
    field = RiskField(_units(rng), origin=(0.0, 0.0))
    flat = field.flat
    w = _whitening(field)
    ai = flat.ainv
    hint = np.zeros(1, np.int64)
    differ = culled_some = 0
    for u in range(len(field)):
        sig2 = 0.999 * (0.5 * (ai[u, 0] + ai[u, 2]) - math.hypot(0.5 * (ai[u, 0] - ai[u, 2]), ai[u, 1]))
        n_seg = int(flat.unit_seg[u + 1] - flat.unit_seg[u])
        gbox = group_boxes(flat.seg, flat.unit_seg[u], flat.unit_seg[u + 1])
        for _ in range(150):
            cx, cy = rng.uniform(-170, 170, 2)
            half = float(rng.choice([0.5, 1.0, 4.0, 16.0, 64.0]))
            ref = _unit_exact_m(  # the unit as an int32, as the build passes it: one signature
                cx,
                cy,
                half,
                np.int32(u),
                flat.seg,
                flat.unit_seg,
                w,
                flat.part_seg,
                flat.unit_part,
                flat.ell,
                flat.unit_ell,
            )
            hint[0] = rng.integers(0, max(n_seg, 1))
            got = _exact_m_culled(
                cx,
                cy,
                half,
                np.int32(u),  # as the build passes it
                flat.seg,
                flat.unit_seg,
                w,
                flat.part_seg,
                flat.unit_part,
                flat.ell,
                flat.unit_ell,
                sig2,
                hint,
                False,
                *SCRATCH,
                gbox,
            )
            differ += got != ref
            if ref >= 0.0:  # outside the unit: a square inside this one is outside too
                sub = _exact_m_culled(
                    cx + 0.25 * half,
                    cy - 0.25 * half,
                    0.5 * half,
                    np.int32(u),
                    flat.seg,
                    flat.unit_seg,
                    w,
                    flat.part_seg,
                    flat.unit_part,
                    flat.ell,
                    flat.unit_ell,
                    sig2,
                    hint,
                    True,
                    *SCRATCH,
                    gbox,
                )
                differ += sub != _unit_exact_m(
                    cx + 0.25 * half,
                    cy - 0.25 * half,
                    0.5 * half,
                    np.int32(u),
                    flat.seg,
                    flat.unit_seg,
                    w,
                    flat.part_seg,
                    flat.unit_part,
                    flat.ell,
                    flat.unit_ell,
                )
            culled_some += ref > 0
    assert differ == 0
    assert culled_some > 100  # most cells are outside the units: culling had work to do


def test_culling_never_hides_a_touching_segment():
    """A square that only grazes a far segment of a long polygon is still zone 0 (-1)."""
    ring = shapely.Point(0, 0).buffer(100.0, quad_segs=32)
    field = RiskField([Unit(ring.boundary, 20.0)], origin=(0.0, 0.0))  # a line: no inside test
    flat = field.flat
    w = _whitening(field)
    hint = np.zeros(1, np.int64)
    x0, y0 = ring.exterior.coords[5]
    gbox = group_boxes(flat.seg, flat.unit_seg[0], flat.unit_seg[1])
    for start in range(int(flat.unit_seg[1])):
        hint[0] = start
        m = _exact_m_culled(
            x0 + 1.0,
            y0,
            1.0,
            np.int32(0),
            flat.seg,
            flat.unit_seg,
            w,
            flat.part_seg,
            flat.unit_part,
            flat.ell,
            flat.unit_ell,
            0.999 / 20.0,
            hint,
            False,
            *SCRATCH,
            gbox,
        )
        assert m == -1.0
