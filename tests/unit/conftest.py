"""Scenes shared by the unit tests of the graph and route stages."""

from __future__ import annotations

import pytest
import shapely

from skyroute import Planner, RiskField, Unit, decompose, synthetic_city


@pytest.fixture(scope="module")
def town() -> RiskField:
    return synthetic_city(size_m=400.0, n_buildings=24, seed=11)


@pytest.fixture(scope="module")
def planner(town) -> Planner:
    return Planner(decompose(town, min_cell_m=2.0, bound="exact"))


@pytest.fixture(scope="module")
def courtyard() -> RiskField:
    """A ring-shaped building around a closed courtyard, and a free-standing block."""
    ring = shapely.Polygon(
        [(30, 30), (70, 30), (70, 70), (30, 70)], [[(40, 40), (60, 40), (60, 60), (40, 60)]]
    )
    return RiskField(
        [Unit(ring, 4.0), Unit(shapely.box(80, 10, 90, 20), 4.0)], extent=(0.0, 0.0, 100.0, 100.0)
    )
