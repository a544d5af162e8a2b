"""Property: with Ellipse units in the field, a leaf's bound never under-estimates its risk.

Random fields mix Ellipse units (any invertible shape, any SPD repulsion) with the
other unit kinds; risk is sampled at the corners, edges and inside of leaves.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from helpers_bounds import EXTENT, geometries, repulsions, sample_in_leaves, spd_matrix
from skyroute import RiskField, Unit, decompose

cfg = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def ellipses(draw):  # type: ignore[no-untyped-def]
    s = spd_matrix(draw(st.floats(0.5, 10.0)), draw(st.floats(0.5, 10.0)), draw(st.floats(0.0, math.pi)))
    if draw(st.booleans()):  # a non-symmetric shape: the same ellipse family, mirrored basis
        s = s @ np.array([[0.0, 1.0], [1.0, 0.0]])
    c = (draw(st.floats(18.0, 46.0)), draw(st.floats(18.0, 46.0)))
    return Unit.ellipse(c, s, draw(repulsions()))


@st.composite
def mixed_fields(draw):  # type: ignore[no-untyped-def]
    units = draw(st.lists(ellipses(), min_size=1, max_size=3))
    for _ in range(draw(st.integers(0, 2))):
        units.append(Unit(draw(geometries()), draw(repulsions())))
    return RiskField(units, extent=EXTENT)


@cfg
@given(mixed_fields(), st.integers(0, 2**31 - 1))
def test_leaf_bound_is_never_below_sampled_risk(field, seed):
    dec = decompose(field, min_cell_m=1.0, zones=(0.8, 0.6, 0.4, 0.2, 0.05))
    pts, leaf = sample_in_leaves(dec, np.random.default_rng(seed), n_points=4000)
    r = np.asarray(field.risk(pts))
    assert (r <= dec.upper_risk[leaf] + 1e-12).all()
    assert (r <= dec.max_risk[leaf] * (1 + 1e-9) + 1e-12).all()
    # no free leaf holds a point inside an obstacle (risk 1)
    assert (dec.zones[leaf[r == 1.0]] == 0).all()
