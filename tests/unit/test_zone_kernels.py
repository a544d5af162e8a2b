"""The compiled zone kernels against a plain shapely reference.

For isotropic A = a I the exact bound is the true maximum of each unit's risk
over the closed cell: exp(-dist(cell, unit)^2 / a), with dist the Euclidean
distance between the cell's square and the unit's geometry.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from skyroute import RiskField, Unit, decompose, synthetic_city


def reference_zones(dec, field) -> np.ndarray:
    boxes = shapely.box(
        dec.centers[:, 0] - dec.sizes / 2,
        dec.centers[:, 1] - dec.sizes / 2,
        dec.centers[:, 0] + dec.sizes / 2,
        dec.centers[:, 1] + dec.sizes / 2,
    )
    thresholds = [-math.log(b) for b in dec.zone_bounds]
    m = np.full(len(dec), np.inf)
    for u in field.units:
        a = float(u.repulsion[0, 0])
        m = np.minimum(m, shapely.distance(boxes, u.geometry) ** 2 / a)
    zones = 1 + sum((m >= t).astype(int) for t in thresholds)
    zones[m == 0] = 0
    return zones


def assert_matches(dec, field, ref):
    """Kernel zones equal the reference, except cells within 1e-6 m of geometry may be zone 0."""
    assert (dec.zones <= ref).all()  # never less conservative than the reference
    differ = np.flatnonzero(dec.zones != ref)
    if len(differ):
        boxes = shapely.box(
            dec.centers[differ, 0] - dec.sizes[differ] / 2,
            dec.centers[differ, 1] - dec.sizes[differ] / 2,
            dec.centers[differ, 0] + dec.sizes[differ] / 2,
            dec.centers[differ, 1] + dec.sizes[differ] / 2,
        )
        gap = np.min([shapely.distance(boxes, u.geometry) for u in field.units], axis=0)
        assert (dec.zones[differ] == 0).all() and (gap < 1e-6).all()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_exact_zones_equal_shapely_reference_for_isotropic_a(seed):
    field = synthetic_city(n_buildings=25, size_m=500, seed=seed, repulsion=30.0)
    dec = decompose(field, min_cell_m=3.0)
    assert_matches(dec, field, reference_zones(dec, field))


def test_exact_zones_reference_with_points_lines_and_holes():
    units = [
        Unit(shapely.Point(20, 30), 10.0),
        Unit(shapely.LineString([(50, 10), (80, 40), (60, 70)]), 25.0),
        Unit(
            shapely.Polygon(
                [(0, 60), (40, 60), (40, 100), (0, 100)], [[(10, 70), (30, 70), (30, 90), (10, 90)]]
            ),
            15.0,
        ),
    ]
    field = RiskField(units)
    dec = decompose(field, min_cell_m=1.0)
    ref = reference_zones(dec, field)
    assert_matches(dec, field, ref)
    # the hole's middle is free air
    assert dec.zones[dec.locate([20.0, 80.0])] > 0
