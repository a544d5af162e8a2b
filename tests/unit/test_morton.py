"""Morton codes: the numpy encoder, its compiled scalar twin, and the leaf locator."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skyroute import Unit, decompose
from skyroute.decomposition.morton import MAX_DEPTH, locate_leaf, morton_code, morton_encode
from skyroute.field.risk_field import RiskField


def _reference(ix: int, iy: int) -> int:
    code = 0
    for bit in range(MAX_DEPTH):
        code |= ((ix >> bit) & 1) << (2 * bit)
        code |= ((iy >> bit) & 1) << (2 * bit + 1)
    return code


coords = st.integers(min_value=0, max_value=(1 << MAX_DEPTH) - 1)


@settings(max_examples=200, deadline=None)
@given(coords, coords)
def test_encode_interleaves_bits_like_the_reference(ix, iy):
    expected = _reference(ix, iy)
    assert int(morton_encode(np.array([ix]), np.array([iy]))[0]) == expected
    assert int(morton_code(ix, iy)) == expected


def test_z_order_of_a_2x2_block():
    ix, iy = np.array([0, 1, 0, 1]), np.array([0, 0, 1, 1])
    assert morton_encode(ix, iy).tolist() == [0, 1, 2, 3]


@pytest.fixture(scope="module")
def dec():
    field = RiskField(
        [Unit.rectangle((30.0, 30.0), (45.0, 38.0), 4.0), Unit.rectangle((60.0, 70.0), (64.0, 90.0), 9.0)],
        extent=(0.0, 0.0, 100.0, 100.0),
    )
    return decompose(field, min_cell_m=1.0)


def test_leaf_codes_are_sorted_and_read_only(dec):
    assert (np.diff(dec.codes) > 0).all()
    assert not dec.codes.flags.writeable


def test_compiled_locator_agrees_with_the_vectorised_one(dec):
    rng = np.random.default_rng(3)
    side = 1 << dec.depth
    cx = rng.integers(-2, side + 2, 500)
    cy = rng.integers(-2, side + 2, 500)
    inside = (cx >= 0) & (cy >= 0) & (cx < side) & (cy < side)
    vec = dec.locate_cells(np.where(inside, cx, 0), np.where(inside, cy, 0))
    for k in np.flatnonzero(inside):
        assert locate_leaf(int(cx[k]), int(cy[k]), dec.codes, dec.span) == vec[k]
        leaf = vec[k]
        assert dec.ix[leaf] <= cx[k] < dec.ix[leaf] + dec.span[leaf]
        assert dec.iy[leaf] <= cy[k] < dec.iy[leaf] + dec.span[leaf]
