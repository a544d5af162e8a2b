"""Analytic tests of the risk field units and the field (paper Section II, NOTES.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from reference import field_risk
from skyroute import InvalidInputError, RiskField, Unit, synthetic_city
from skyroute.field.unit import influence_radius


def rot(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def test_point_unit_isotropic():
    f = RiskField([Unit(shapely.Point(1.0, 2.0), 20.0)])
    for d in (0.0, 1.0, 3.0, 7.5):
        assert f.risk([1.0 + d, 2.0]) == pytest.approx(math.exp(-(d**2) / 20.0), rel=1e-14)
    assert f.mahalanobis_sq([4.0, 6.0]) == pytest.approx(25.0 / 20.0)
    np.testing.assert_allclose(f.repulsion([4.0, 6.0]), [3.0, 4.0])


def test_point_unit_anisotropic_rotated():
    q = rot(0.3)
    a = q @ np.diag([50.0, 5.0]) @ q.T
    f = RiskField([Unit(shapely.Point(0, 0), a)])
    along_major = 4.0 * q[:, 0]
    along_minor = 4.0 * q[:, 1]
    assert f.risk(along_major) == pytest.approx(math.exp(-16.0 / 50.0), rel=1e-12)
    assert f.risk(along_minor) == pytest.approx(math.exp(-16.0 / 5.0), rel=1e-12)


def test_segment_unit_perpendicular_and_beyond_ends():
    f = RiskField([Unit(shapely.LineString([(0, 0), (10, 0)]), 10.0)])
    assert f.risk([5.0, 3.0]) == pytest.approx(math.exp(-0.9))  # foot inside the segment
    assert f.risk([13.0, 4.0]) == pytest.approx(math.exp(-2.5))  # beyond x2: distance 5 to the end
    assert f.risk([-3.0, 0.0]) == pytest.approx(math.exp(-0.9))  # beyond x1, on the line
    np.testing.assert_allclose(f.repulsion([5.0, 3.0]), [0.0, 3.0])
    np.testing.assert_allclose(f.repulsion([13.0, 4.0]), [3.0, 4.0])


def test_linestring_closest_segment_by_mahalanobis():
    # A is wide in x: a point 3 m above the horizontal segment is Mahalanobis-closer to the
    # horizontal one? With A = diag(100, 1): 3 m in y costs 9, 3 m in x costs 0.09.
    a = np.diag([100.0, 1.0])
    line = shapely.LineString([(0, 0), (10, 0), (10, 10)])
    f = RiskField([Unit(line, a)])
    p = np.array([7.0, 3.0])  # 3 m from both the horizontal (y) and vertical (x) parts
    assert f.mahalanobis_sq(p) == pytest.approx(9.0 / 100.0)
    np.testing.assert_allclose(f.repulsion(p), [-3.0, 0.0])


def test_polygon_inside_outside_edges_vertices():
    f = RiskField([Unit(shapely.box(0, 0, 10, 10), 20.0)])
    assert f.risk([5.0, 5.0]) == 1.0
    assert f.mahalanobis_sq([5.0, 5.0]) == 0.0
    np.testing.assert_array_equal(f.repulsion([5.0, 5.0]), [0.0, 0.0])
    for p in ([10.0, 5.0], [0.0, 0.0], [10.0, 10.0], [5.0, 0.0]):  # on edges and vertices
        assert f.risk(p) == 1.0
    assert f.risk([12.0, 5.0]) == pytest.approx(math.exp(-4.0 / 20.0))
    assert f.risk([13.0, 14.0]) == pytest.approx(math.exp(-25.0 / 20.0))  # nearest: the corner


def test_polygon_hole_is_outside():
    shell = [(0, 0), (30, 0), (30, 30), (0, 30)]
    hole = [(10, 10), (20, 10), (20, 20), (10, 20)]
    f = RiskField([Unit(shapely.Polygon(shell, [hole]), 10.0)])
    assert f.risk([15.0, 15.0]) == pytest.approx(math.exp(-25.0 / 10.0))  # 5 m from the hole's walls
    assert f.risk([5.0, 5.0]) == 1.0  # in the filled ring
    assert f.risk([10.0, 15.0]) == 1.0  # on the hole's edge


def test_multipolygon_interiors_are_all_obstacles():
    mp = shapely.MultiPolygon([shapely.box(0, 0, 10, 10), shapely.box(50, 50, 60, 70)])
    f = RiskField([Unit(mp, 20.0)])
    assert f.risk([5.0, 5.0]) == 1.0
    assert f.risk([55.0, 60.0]) == 1.0  # a peer gets the second part's interior wrong
    assert f.risk([30.0, 30.0]) < 1e-6


def test_collection_smallest_mahalanobis_decides():
    gc = shapely.GeometryCollection([shapely.Point(0, 0), shapely.LineString([(10, -5), (10, 5)])])
    f = RiskField([Unit(gc, 4.0)])
    assert f.mahalanobis_sq([8.0, 0.0]) == pytest.approx(1.0)  # 2 m from the line, 8 from the point
    assert f.mahalanobis_sq([-2.0, 0.0]) == pytest.approx(1.0)


def test_rectangle_unit():
    u = Unit.rectangle((10.0, 5.0), (0.0, 0.0), 20.0)
    assert u.kind == "Rectangle"
    f = RiskField([u])
    assert f.risk([5.0, 2.5]) == 1.0
    assert f.risk([12.0, 2.5]) == pytest.approx(math.exp(-0.2))
    with pytest.raises(InvalidInputError, match="corners must differ"):
        Unit.rectangle((0.0, 0.0), (0.0, 5.0), 20.0)


def test_field_is_max_over_units_and_nearest_unit():
    units = [Unit(shapely.Point(0, 0), 20.0), Unit(shapely.Point(10, 0), 80.0)]
    f = RiskField(units)
    p = np.array([[6.0, 0.0], [1.0, 0.0]])
    r = f.risk(p)
    expected = np.maximum(np.exp(-(p[:, 0] ** 2) / 20.0), np.exp(-((p[:, 0] - 10) ** 2) / 80.0))
    np.testing.assert_allclose(r, expected, rtol=1e-13)
    np.testing.assert_array_equal(f.nearest_unit(p), [1, 0])


def test_kernel_matches_reference_on_city():
    f = synthetic_city(n_buildings=40, size_m=600, seed=3, repulsion=[[30.0, 8.0], [8.0, 12.0]])
    rng = np.random.default_rng(1)
    pts = rng.uniform(-20, 620, (1500, 2))
    ref = field_risk(pts, [(u.geometry, u.repulsion) for u in f.units])
    np.testing.assert_allclose(f.risk(pts), ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.exp(-f.mahalanobis_sq(pts)), ref, rtol=1e-12, atol=0)


def test_skipping_far_units_stays_within_tolerance():
    exact = synthetic_city(n_buildings=60, size_m=800, seed=5)
    exact0 = exact.replace()
    no_skip = RiskField(exact0.units, tolerance=0.0)
    pts = np.random.default_rng(2).uniform(-100, 900, (20000, 2))
    diff = np.abs(exact.risk(pts) - no_skip.risk(pts))
    assert diff.max() < exact.tolerance
    near = no_skip.mahalanobis_sq(pts) < 700.0  # exp(-d2) is representable
    assert (no_skip.risk(pts)[near] > 0).all()


def test_large_projected_coordinates_keep_precision():
    base = synthetic_city(n_buildings=30, size_m=500, seed=7)
    far = synthetic_city(n_buildings=30, size_m=500, seed=7, origin=(500_000.0, 4_000_000.0))
    pts = np.random.default_rng(3).uniform(0, 500, (5000, 2))
    r0 = base.risk(pts)
    r1 = far.risk(pts + np.array([500_000.0, 4_000_000.0]))
    np.testing.assert_allclose(r1, r0, rtol=0, atol=1e-9)
    # a point 1 cm off a facade is still resolved at UTM magnitudes
    u = Unit(shapely.box(500_000, 4_000_000, 500_010, 4_000_010), 20.0)
    f = RiskField([u])
    assert f.risk([500_010.01, 4_000_005.0]) == pytest.approx(math.exp(-1e-4 / 20.0), rel=1e-9)


def test_single_point_and_array_shapes(city):
    assert isinstance(city.risk([1.0, 1.0]), float)
    assert city.risk(np.zeros((3, 2))).shape == (3,)
    assert city.repulsion(np.zeros((3, 2))).shape == (3, 2)
    assert city.risk(np.zeros((0, 2))).shape == (0,)
    assert city.nearest_unit(np.zeros((4, 2))).dtype.kind == "i"


@pytest.mark.parametrize(
    ("xy", "match"),
    [
        (np.zeros((3, 3)), "shape"),
        ([[np.nan, 0.0]], "finite"),
        ("abc", "array of numbers"),
    ],
)
def test_bad_query_points(city, xy, match):
    with pytest.raises(InvalidInputError, match=match):
        city.risk(xy)


@pytest.mark.parametrize(
    ("a", "match"),
    [
        ([[1.0, 2.0], [3.0, 4.0]], "symmetric"),
        ([[1.0, 0.0], [0.0, -1.0]], "positive definite"),
        ([[1.0, 2.0], [2.0, 1.0]], "positive definite"),
        ([1.0, 2.0, 3.0], "2x2"),
        ([[np.inf, 0.0], [0.0, 1.0]], "finite"),
        (-3.0, "positive definite"),
    ],
)
def test_bad_repulsion(a, match):
    with pytest.raises(InvalidInputError, match=match):
        Unit(shapely.Point(0, 0), a)


def test_empty_field_and_bad_units():
    with pytest.raises(InvalidInputError, match="at least one unit"):
        RiskField([])
    with pytest.raises(InvalidInputError, match="empty"):
        Unit(shapely.Polygon(), 1.0)
    with pytest.raises(InvalidInputError, match="skyroute Unit"):
        RiskField([shapely.Point(0, 0)])  # type: ignore[list-item]


def test_influence_radius_bounds_risk():
    q = rot(1.1)
    a = q @ np.diag([80.0, 3.0]) @ q.T
    r = influence_radius(a, 1e-12)
    f = RiskField([Unit(shapely.Point(0, 0), a)], tolerance=0.0)
    ang = np.linspace(0, 2 * math.pi, 721)
    ring = np.column_stack([np.cos(ang), np.sin(ang)]) * r
    assert f.risk(ring).max() <= 1e-12 * (1 + 1e-9)
    assert f.risk(ring * 0.99).max() > 1e-12


def test_field_accessors(city):
    assert len(city) == 300
    assert city[0].kind == "Polygon"
    assert city.units[0].repulsion.shape == (2, 2)
    xmin, ymin, xmax, ymax = city.bounds
    assert 0 <= xmin < xmax <= 2000 and 0 <= ymin < ymax <= 2000
    assert sum(city.kind_counts().values()) == 300
    assert city.repulsion_matrices()[0][2] == 300


def test_small_and_large_batches_give_identical_risk_and_gradient():
    """A point's risk and gradient do not depend on the batch it is evaluated in."""
    field = synthetic_city(size_m=300.0, n_buildings=12, seed=5)
    pts = np.random.default_rng(1).uniform(-20.0, 320.0, (135, 2))
    r_all, g_all = field.risk_and_gradient(pts)
    one = [field.risk_and_gradient(p) for p in pts[:20]]
    np.testing.assert_array_equal([r for r, _ in one], r_all[:20])
    np.testing.assert_array_equal([g for _, g in one], g_all[:20])
    np.testing.assert_array_equal(field.risk(pts[:5]), r_all[:5])


def test_extended_field_equals_a_fresh_field_of_all_units():
    base = synthetic_city(size_m=300.0, n_buildings=8, seed=4)
    extra = [
        Unit(shapely.Point(40.0, 60.0).buffer(15.0), 30.0),
        Unit.ellipse((200.0, 80.0), [[20.0, 5.0], [0.0, 8.0]], 12.0),
        Unit(shapely.LineString([(0.0, 0.0), (50.0, 10.0)]), 4.0),
    ]
    ext = base.extended(extra)
    o = base.flat.origin
    fresh = RiskField(
        [*base.units, *extra], extent=base.extent, tolerance=base.tolerance, origin=(float(o[0]), float(o[1]))
    )
    for name in ext.flat.__dataclass_fields__:
        assert np.array_equal(getattr(ext.flat, name), getattr(fresh.flat, name)), name
    assert np.array_equal(ext.influence_radii, fresh.influence_radii)
    assert ext.bounds == fresh.bounds and np.array_equal(ext._unit_bounds, fresh._unit_bounds)
    pts = np.random.default_rng(1).uniform(-20.0, 320.0, (500, 2))
    assert np.array_equal(ext.risk(pts), fresh.risk(pts))
    assert base.extended([]).units == base.units
    with pytest.raises(InvalidInputError, match=r"units\[0\]"):
        base.extended(["not a unit"])
