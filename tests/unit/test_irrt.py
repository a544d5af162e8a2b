"""Informed RRT* baseline (OMPL): around a wall, within its time budget."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from skyroute import RiskField, Unit, route_collides
from skyroute.baselines import Problem

pytest.importorskip("ompl", reason="the Informed RRT* baseline needs skyroute[rrt] (ompl)")

from skyroute.baselines.irrt import InformedRRTStar, ompl_available


@pytest.fixture(scope="module")
def wall() -> RiskField:
    # a thin wall (0.5 m) across most of the room: motions must not cut through it
    return RiskField([Unit(shapely.box(49.75, -40, 50.25, 40), 20.0)])


def test_available() -> None:
    assert ompl_available()


def test_finds_a_path_around_a_wall(wall: RiskField) -> None:
    problem = Problem((0.0, 0.0), (100.0, 0.0), (-10, -60, 110, 60))
    res = InformedRRTStar(wall).solve(problem, time_limit_s=3.0)
    assert res.status == "success"
    assert res.waypoints is not None
    np.testing.assert_allclose(res.waypoints[0], problem.start)
    assert np.hypot(*(res.waypoints[-1] - problem.goal)) <= 1.0
    assert not route_collides(res.waypoints, wall)
    # it had to go round the wall's end at y = +-40
    assert np.abs(res.waypoints[:, 1]).max() >= 40.0


def test_respects_the_time_budget(wall: RiskField) -> None:
    problem = Problem((0.0, 0.0), (100.0, 0.0), (-10, -60, 110, 60))
    res = InformedRRTStar(wall).solve(problem, time_limit_s=0.3)
    # the budget bounds the search, not a timing target: allow for a loaded machine
    assert res.time_s < 0.3 + 5.0


def test_blocked_start_is_reported(wall: RiskField) -> None:
    res = InformedRRTStar(wall).solve(
        Problem((50.0, 0.0), (100.0, 0.0), (-10, -60, 110, 60)), time_limit_s=0.2
    )
    assert res.status == "invalid start"
    assert res.waypoints is None


def test_exact_segment_check(wall: RiskField) -> None:
    planner = InformedRRTStar(wall)
    assert not planner.segment_valid(49.0, 0.0, 51.0, 0.0)
    assert planner.segment_valid(49.0, 41.0, 51.0, 41.0)
    assert not planner.state_valid(50.0, 0.0)
    assert not planner.state_valid(49.75, 0.0)  # touching the boundary counts as a collision
