"""RiskField.gradient: the issue's expected values, finite differences, documented choices."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from skyroute import RiskField, Unit

E = math.e


@pytest.fixture(scope="module")
def authors_field() -> RiskField:
    """The authors' gradient test: a point, a line string, a rectangle and an ellipse."""
    return RiskField(
        [
            Unit(shapely.Point(50.0, 50.0), 1.0),
            Unit(shapely.LineString([(10, 10), (10, 20), (20, 20), (20, 10)]), 2.0),
            Unit.rectangle((30.0, 30.0), (25.0, 25.0), 1.0),
            Unit.ellipse((80.0, 80.0), 2.0 * np.eye(2), 4.0),
        ]
    )


@pytest.mark.parametrize(
    ("xy", "expected"),
    [((49.0, 50.0), (2 / E, 0.0)), ((51.0, 50.0), (-2 / E, 0.0)), ((51.0, 51.0), (-2 / E**2, -2 / E**2))],
)
def test_gradient_matches_the_authors_expectations(authors_field, xy, expected) -> None:
    g = authors_field.gradient(xy)
    assert g.shape == (2,)
    assert g == pytest.approx(expected, rel=1e-14, abs=1e-300)


def test_gradient_is_vectorised_and_consistent_with_risk(authors_field) -> None:
    pts = np.array([[49.0, 50.0], [51.0, 51.0], [0.0, 0.0], [27.0, 27.0]])
    risk, g = authors_field.risk_and_gradient(pts)
    assert g.shape == (4, 2)
    np.testing.assert_array_equal(risk, authors_field.risk(pts))
    np.testing.assert_array_equal(g, authors_field.gradient(pts))
    assert g[3].tolist() == [0.0, 0.0]  # inside the rectangle: R = 1, flat
    empty = authors_field.gradient(np.empty((0, 2)))
    assert empty.shape == (0, 2)


def _mixed_field() -> RiskField:
    a = np.array([[30.0, 8.0], [8.0, 5.0]])
    b = np.array([[4.0, -1.5], [-1.5, 9.0]])
    return RiskField(
        [
            Unit(shapely.Point(50.0, 50.0), [[100.0, 0.0], [0.0, 25.0]]),
            Unit(shapely.LineString([(60, 20), (75, 35), (70, 50)]), a),
            Unit.ellipse((40.0, 70.0), [[6.0, 2.0], [-1.0, 3.0]], b),
            Unit(shapely.Polygon([(0, 60), (15, 60), (15, 80), (0, 75)], [[(4, 64), (8, 64), (8, 70)]]), a),
            Unit(shapely.MultiPoint([(85, 85), (90, 70)]), b),
            Unit.rectangle((85.0, 10.0), (95.0, 30.0), 9.0),
        ],
        tolerance=0.0,
    )


def test_gradient_matches_central_differences() -> None:
    field = _mixed_field()
    pts = np.random.default_rng(3).uniform(-5.0, 105.0, (5000, 2))
    g = field.gradient(pts)
    h = 1e-6
    dx, dy = np.array([h, 0.0]), np.array([0.0, h])
    fd = np.column_stack(
        [
            (field.risk(pts + dx) - field.risk(pts - dx)) / (2 * h),
            (field.risk(pts + dy) - field.risk(pts - dy)) / (2 * h),
        ]
    )
    # away from the measure-zero kinks (ties between parts), the two agree to FD accuracy
    one_sided = np.column_stack(
        [
            (field.risk(pts + dx) - field.risk(pts)) / h,
            (field.risk(pts + dy) - field.risk(pts)) / h,
        ]
    )
    smooth = np.abs(one_sided - fd).max(axis=1) < 1e-4
    assert smooth.mean() > 0.99
    np.testing.assert_allclose(g[smooth], fd[smooth], atol=1e-7)
    assert np.abs(g).max() > 0.05  # the test saw real slopes


def test_gradient_points_away_from_the_obstacle_and_vanishes_on_its_boundary() -> None:
    field = RiskField([Unit.ellipse((0.0, 0.0), [[4.0, 0.0], [0.0, 1.0]], 2.0)])
    g = field.gradient([[0.0, 2.0], [5.0, 0.0], [4.0, 0.0], [0.0, 0.5]])
    assert g[0, 1] < 0 and g[0, 0] == 0.0  # above the ellipse: risk falls upwards
    assert g[1, 0] < 0 and g[1, 1] == 0.0
    assert g[2:].tolist() == [[0.0, 0.0], [0.0, 0.0]]  # on the boundary and inside


def test_gradient_at_a_tie_between_units_is_the_lowest_index_branch() -> None:
    field = RiskField([Unit(shapely.Point(-1.0, 0.0), 1.0), Unit(shapely.Point(1.0, 0.0), 1.0)])
    g = field.gradient([0.0, 0.0])  # equidistant: the kink of R; unit 0 decides
    assert field.nearest_unit([0.0, 0.0]) == 0
    assert g == pytest.approx([-2.0 / E, 0.0])


def test_gradient_along_an_anisotropic_segment_uses_the_projected_jacobian() -> None:
    a = np.array([[10.0, 4.0], [4.0, 3.0]])
    field = RiskField([Unit(shapely.LineString([(0.0, 0.0), (10.0, 0.0)]), a)], tolerance=0.0)
    x = np.array([4.0, 1.5])
    v = np.array([0.0, 1.5])  # Euclidean foot point (4, 0)
    ainv = np.linalg.inv(a)
    r = math.exp(-v @ ainv @ v)
    q = ainv @ v
    want = -r * 2.0 * np.array([0.0, q[1]])  # (I - e_x e_x^T) A^-1 xbar
    assert field.gradient(x) == pytest.approx(want, rel=1e-12)
