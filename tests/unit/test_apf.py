"""M-APF baseline: open space, the U-shaped trap, no colliding success."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

import skyroute
from skyroute import InvalidInputError, RiskField, Unit, route_collides
from skyroute.baselines import Problem, Result
from skyroute.baselines.apf import MAPF


def test_reaches_goal_in_open_space() -> None:
    field = RiskField([Unit(shapely.box(500, 500, 510, 510), 20.0)])
    problem = Problem((0.0, 0.0), (80.0, 30.0), (-50, -50, 600, 600))
    res = MAPF(field).solve(problem, time_limit_s=600.0)
    assert isinstance(res, Result)
    assert res.status == "success"
    assert res.waypoints is not None
    np.testing.assert_allclose(res.waypoints[0], problem.start)
    np.testing.assert_allclose(res.waypoints[-1], problem.goal)
    assert not route_collides(res.waypoints, field)
    # a straight descent: length close to the distance
    length = float(np.hypot(*np.diff(res.waypoints, axis=0).T).sum())
    assert length == pytest.approx(np.hypot(80, 30), rel=0.02)


def test_passes_beside_a_building() -> None:
    field = RiskField([Unit(shapely.box(40, 3, 50, 13), 20.0)])
    res = MAPF(field).solve(Problem((0, 0), (100, 0), (-20, -50, 120, 50)), time_limit_s=600.0)
    assert res.success
    assert not route_collides(res.waypoints, field)


def test_u_shaped_trap_is_a_local_minimum() -> None:
    # a U open toward the start: the attraction pulls the robot into its pocket
    u = shapely.Polygon([(40, -20), (52, -20), (52, 20), (40, 20), (40, 17), (49, 17), (49, -17), (40, -17)])
    field = RiskField([Unit(u, 20.0)])
    res = MAPF(field).solve(Problem((0, 0), (100, 0), (-20, -80, 140, 80)), time_limit_s=600.0)
    assert res.status == "local minimum"
    assert res.waypoints is None
    assert not res.success


def test_leaving_the_map_fails() -> None:
    field = RiskField([Unit(shapely.box(500, 500, 510, 510), 20.0)])
    # the goal lies outside the extent: the descent walks off the map
    res = MAPF(field).solve(Problem((0, 0), (100, 0), (-10, -10, 50, 10)), time_limit_s=600.0)
    assert res.status == "left map"


def test_iteration_budget() -> None:
    field = RiskField([Unit(shapely.box(500, 500, 510, 510), 20.0)])
    res = MAPF(field, max_steps=10).solve(Problem((0, 0), (100, 0), (-10, -10, 600, 600)), time_limit_s=600.0)
    assert res.status == "iteration budget"
    assert res.iterations == 10


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_success_never_collides(seed: int) -> None:
    field = skyroute.synthetic_city(n_buildings=40, size_m=400, seed=seed)
    rng = np.random.default_rng(seed)
    planner = MAPF(field)
    ext = field.bounds
    seen = 0
    for _ in range(60):
        s, g = rng.uniform(ext[:2], ext[2:], size=(2, 2))
        if np.asarray(field.risk(np.stack([s, g]))).max() > 0.2:
            continue
        res = planner.solve(Problem(s, g, ext), time_limit_s=600.0)
        if res.success:
            seen += 1
            assert not route_collides(res.waypoints, field)
        else:
            assert res.waypoints is None
    assert seen > 0


def test_validates_options() -> None:
    field = RiskField([Unit(shapely.box(0, 0, 1, 1), 20.0)])
    with pytest.raises(InvalidInputError, match="step_m"):
        MAPF(field, step_m=-1.0)
    with pytest.raises(InvalidInputError, match="influence_risk"):
        MAPF(field, influence_risk=1.5)
    with pytest.raises(InvalidInputError, match="start"):
        Problem((0.0, np.nan), (1.0, 1.0), (0, 0, 2, 2))
