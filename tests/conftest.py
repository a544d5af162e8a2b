"""Shared scenes: a tiny room, a synthetic city, the shared real cities."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import shapely

import skyroute

ROOT = Path(__file__).resolve().parents[1]


def shared_cities_dir() -> Path:
    """Where the shared OpenStreetMap city files live (../shared/data/cities beside the checkout)."""
    env = os.environ.get("SKYROUTE_SHARED_DATA")
    if env:
        return Path(env)
    return ROOT.parent / "shared" / "data" / "cities"


def shared_city(name: str) -> Path:
    """Path of a shared city file, or skip the test with the reason."""
    path = shared_cities_dir() / name
    if not path.exists():
        pytest.skip(f"shared city data {path} is absent (set SKYROUTE_SHARED_DATA to its folder)")
    return path


@pytest.fixture(scope="session")
def tiny_room() -> skyroute.RiskField:
    """A 40 m x 30 m room: four wall segments and a pillar (A = 4 I)."""
    walls = shapely.LineString([(0, 0), (40, 0), (40, 30), (0, 30), (0, 0)])
    pillar = shapely.box(18, 12, 22, 18)
    return skyroute.RiskField(
        [skyroute.Unit(walls, 4.0), skyroute.Unit(pillar, 4.0)], extent=(0.0, 0.0, 40.0, 30.0)
    )


@pytest.fixture(scope="session")
def city() -> skyroute.RiskField:
    """The default synthetic city (2 km, 300 buildings, A = 20 I)."""
    return skyroute.synthetic_city()


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Run the kernel-signature check (tests/unit/test_kernel_signatures.py) after every other test.

    It reads which signatures each numba kernel was compiled for during the session, so it must
    come last; a failure there is an ordinary test failure.
    """
    last = [it for it in items if it.get_closest_marker("after_all_tests") is not None]
    if last:
        items[:] = [it for it in items if it.get_closest_marker("after_all_tests") is None] + last


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "after_all_tests: run after every other collected test")
