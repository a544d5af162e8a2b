"""The Ellipse unit (the authors' RGeoJSON dialect): repulsion, risk, zone-0 test and cell bound."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from reference import ellipse_d2, unit_d2
from skyroute import InvalidInputError, RiskField, Unit, decompose
from skyroute.field.unit import ELLIPSE_SIDES

R = (math.sqrt(2.0) - 1.0) / math.sqrt(2.0)


# -- the expectations ---------------------------------------------------------


def test_repulsion_of_the_unit_circle_matches_the_authors_expectations() -> None:
    field = RiskField([Unit.ellipse((0.0, 0.0), np.eye(2), 1.0)])
    vec = field.repulsion([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0], [1.0, 1.0]])
    assert vec[:3].tolist() == [[0.0, 0.0]] * 3
    assert vec[3] == pytest.approx([R, R], rel=1e-15)


def test_repulsion_of_a_circle_of_radius_two() -> None:
    field = RiskField([Unit.ellipse((0.0, 0.0), 2.0 * np.eye(2), 1.0)])
    vec = field.repulsion([[1.0, 1.0], [2.0, 2.0]])
    assert vec[0].tolist() == [0.0, 0.0]
    assert vec[1] == pytest.approx([2.0 * R, 2.0 * R], rel=1e-15)


def test_repulsion_is_the_radial_offset_not_the_nearest_point() -> None:
    # a 4 x 1 ellipse: at (4, 1) the ray leaves the ellipse at (4, 1) / sqrt(2)
    field = RiskField([Unit.ellipse((0.0, 0.0), [[4.0, 0.0], [0.0, 1.0]], 1.0)])
    k = math.sqrt(2.0)
    assert field.repulsion([4.0, 1.0]) == pytest.approx([4.0 * (1 - 1 / k), 1.0 * (1 - 1 / k)])


# -- risk against the reference --------------------------------------------------------


def _random_ellipses(rng: np.random.Generator, n: int) -> list[Unit]:
    units = []
    for _ in range(n):
        s = rng.uniform(-6.0, 6.0, (2, 2)) + np.diag(rng.uniform(3.0, 8.0, 2))  # not symmetric
        q = rng.uniform(2.0, 40.0, 3)
        a = np.array([[q[0], 0.3 * math.sqrt(q[0] * q[1])], [0.3 * math.sqrt(q[0] * q[1]), q[1]]])
        units.append(Unit.ellipse(tuple(rng.uniform(10.0, 90.0, 2)), s, a))
    return units


def test_risk_matches_the_reference_for_random_ellipses(rng: np.random.Generator) -> None:
    units = [*_random_ellipses(rng, 6), Unit(shapely.LineString([(0, 0), (30, 80)]), 12.0)]
    field = RiskField(units, tolerance=0.0)
    pts = rng.uniform(-10.0, 110.0, (400, 2))
    got = field.risk(pts)
    want = []
    for p in pts:
        d2 = [ellipse_d2(p, u.center, u.shape, u.repulsion) for u in units[:-1]]
        d2.append(unit_d2(p, units[-1].geometry, units[-1].repulsion))
        want.append(math.exp(-min(d2)))
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-300)
    assert (field.mahalanobis_sq(pts) >= 0).all()


def test_inside_the_ellipse_the_risk_is_one_and_the_nearest_unit_is_it() -> None:
    units = [Unit(shapely.Point(0.0, 0.0), 5.0), Unit.ellipse((20.0, 0.0), [[3.0, 1.0], [0.0, 2.0]], 5.0)]
    field = RiskField(units)
    assert field.risk([20.5, 0.5]) == 1.0
    assert field.nearest_unit([20.5, 0.5]) == 1
    assert field.risk([0.0, 0.0]) == 1.0


def test_geometry_circumscribes_the_ellipse() -> None:
    unit = Unit.ellipse((3.0, -2.0), [[5.0, 2.0], [-1.0, 2.0]], 4.0)
    theta = np.linspace(0.0, 2 * math.pi, 997)
    boundary = (unit.shape @ np.vstack([np.cos(theta), np.sin(theta)])).T + unit.center
    assert unit.geometry.geom_type == "Polygon" and len(unit.geometry.exterior.coords) == ELLIPSE_SIDES + 1
    assert shapely.covers(unit.geometry, shapely.points(boundary)).all()
    # and it is tight: its vertices lie within 0.13 % of the ellipse along their rays
    k = np.linalg.norm(
        np.linalg.solve(unit.shape, (shapely.get_coordinates(unit.geometry) - unit.center).T), axis=0
    )
    assert (k > 1.0).all() and (k < 1.0013).all()


def test_field_of_ellipses_only_has_bounds_and_a_grid() -> None:
    field = RiskField([Unit.ellipse((0.0, 0.0), [[2.0, 0.0], [0.0, 1.0]], 1.0)])
    xmin, ymin, xmax, ymax = field.bounds
    assert xmin < -2.0 and xmax > 2.0 and ymin < -1.0 and ymax > 1.0
    assert field.risk([3.0, 0.0]) == pytest.approx(math.exp(-1.0))
    assert field.risk([1000.0, 0.0]) == 0.0  # beyond the influence radius, skipped


@pytest.mark.parametrize(
    ("shape", "message"),
    [
        ([[1.0, 2.0], [2.0, 4.0]], "invertible"),
        ([[1.0, 0.0]], "2x2"),
        ([[math.nan, 0.0], [0.0, 1.0]], "finite"),
        ("wide", "2x2 matrix of numbers"),
    ],
)
def test_bad_shapes_are_rejected(shape, message) -> None:
    with pytest.raises(InvalidInputError, match=message):
        Unit.ellipse((0.0, 0.0), shape, 1.0)


def test_bad_centres_and_misused_members_are_rejected() -> None:
    with pytest.raises(InvalidInputError, match="center"):
        Unit.ellipse((0.0, math.inf), 1.0, 1.0)
    with pytest.raises(InvalidInputError, match="center"):
        Unit.ellipse((1.0, 2.0, 3.0), 1.0, 1.0)
    with pytest.raises(InvalidInputError, match="Ellipse units only"):
        Unit(shapely.Point(0, 0), 1.0, shape=np.eye(2))
    with pytest.raises(InvalidInputError, match="needs a center and a shape"):
        Unit(shapely.box(0, 0, 1, 1), 1.0, "Ellipse")


def test_scalar_shape_is_a_circle() -> None:
    unit = Unit.ellipse((0.0, 0.0), 3.0, 2.0)
    assert unit.shape.tolist() == [[3.0, 0.0], [0.0, 3.0]]
    assert not unit.shape.flags.writeable


# -- decomposition: exact zone 0 and a sound bound -------------------------------------


def _boxes(dec):
    h = dec.sizes / 2
    return dec.centers - h[:, None], dec.centers + h[:, None]


def _box_meets_ellipse(lo, hi, center, shape) -> np.ndarray:
    """Reference zone-0 test: a dense polygon of the ellipse (inscribed and circumscribed)."""
    theta = np.linspace(0.0, 2 * math.pi, 4096, endpoint=False)
    ring = np.vstack([np.cos(theta), np.sin(theta)])
    inner = shapely.Polygon((shape @ ring).T + center)
    outer = shapely.Polygon((shape @ (ring / math.cos(math.pi / 4096))).T + center)
    boxes = shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])
    sure = shapely.intersects(boxes, inner)
    maybe = shapely.intersects(boxes, outer)
    return sure, maybe


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_zone_zero_is_exactly_the_cells_meeting_the_ellipse(seed: int) -> None:
    rng = np.random.default_rng(seed)
    units = _random_ellipses(rng, 3)
    field = RiskField(units, extent=(0.0, 0.0, 100.0, 100.0))
    dec = decompose(field, min_cell_m=1.0)
    lo, hi = _boxes(dec)
    sure = np.zeros(len(dec), dtype=bool)
    maybe = np.zeros(len(dec), dtype=bool)
    for u in units:
        s, m = _box_meets_ellipse(lo, hi, np.asarray(u.center), u.shape)
        sure |= s
        maybe |= m
    zero = dec.zones == 0
    assert zero[sure].all()  # every cell meeting an ellipse is an obstacle cell
    assert not zero[~maybe].any()  # and no cell clear of them is
    assert sure.sum() > 20


def test_bound_is_exact_for_a_circle_with_isotropic_repulsion() -> None:
    a = 6.0
    field = RiskField([Unit.ellipse((31.3, 28.9), 7.5, a)], extent=(0.0, 0.0, 64.0, 64.0))
    dec = decompose(field, min_cell_m=1.0, zones=(0.8, 0.6, 0.4, 0.2, 0.05))
    lo, hi = _boxes(dec)
    boxes = shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])
    gap = np.maximum(shapely.distance(boxes, shapely.Point(31.3, 28.9)) - 7.5, 0.0)
    want = np.exp(-(gap**2) / a)
    free = (dec.zones > 0) & (dec.zones < dec.safest_zone)
    np.testing.assert_allclose(dec.max_risk[free], want[free], rtol=1e-9)


def test_bound_never_under_estimates_the_sampled_risk_and_is_tight_on_average() -> None:
    rng = np.random.default_rng(7)
    units = _random_ellipses(rng, 4)
    field = RiskField(units, extent=(0.0, 0.0, 100.0, 100.0))
    dec = decompose(field, min_cell_m=0.8, zones=(0.8, 0.6, 0.4, 0.2, 0.05))
    free = np.flatnonzero(dec.zones > 0)
    lo, hi = _boxes(dec)
    t = np.linspace(0.0, 1.0, 9)
    gx, gy = np.meshgrid(t, t)
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    pts = lo[free][:, None, :] + grid[None] * (hi[free] - lo[free])[:, None, :]
    sampled = np.asarray(field.risk(pts.reshape(-1, 2))).reshape(len(free), -1).max(axis=1)
    assert (dec.max_risk[free] >= sampled * (1 - 1e-12)).all()
    inner = dec.zones[free] < dec.safest_zone
    excess = dec.max_risk[free][inner] - sampled[inner]
    assert np.median(excess) < 0.02  # sound, and not loose


def test_paper_bound_dispatches_to_the_ellipse() -> None:
    field = RiskField([Unit.ellipse((32.0, 32.0), [[6.0, 0.0], [0.0, 3.0]], 4.0)], extent=(0, 0, 64, 64))
    dec = decompose(field, min_cell_m=1.0, bound="paper")
    assert dec.zones[dec.locate([32.0, 32.0])] == 0
    assert dec.zones[dec.locate([2.0, 2.0])] == dec.safest_zone


def test_box_containment_and_meeting_kernels_against_sampled_ellipses() -> None:
    from skyroute.decomposition._kernels import ellipse_contains_box, ellipse_meets_box

    rng = np.random.default_rng(11)
    unit = Unit.ellipse((0.0, 0.0), [[6.0, 2.0], [-1.0, 3.0]], 1.0)
    row = RiskField([unit]).flat.ell[0]  # centre relative to the field origin
    origin = RiskField([unit]).flat.origin
    n_in = n_meet = 0
    for _ in range(300):
        lo = rng.uniform(-9.0, 7.0, 2)
        hi = lo + rng.uniform(0.1, 4.0)
        g = np.linspace(0.0, 1.0, 41)
        gx, gy = np.meshgrid(g, g)
        pts = lo + np.column_stack([gx.ravel(), gy.ravel()]) * (hi - lo)
        k = np.linalg.norm(np.linalg.solve(unit.shape, (pts - unit.center).T), axis=0)
        a, b = lo - origin, hi - origin
        inside = ellipse_contains_box(a[0], a[1], b[0], b[1], row)
        meets = ellipse_meets_box(a[0], a[1], b[0], b[1], row)
        assert inside == bool((k <= 1.0).all())  # convex: the corners decide
        if (k <= 1.0).any():
            assert meets
        n_in += inside
        n_meet += meets
    assert n_in > 10 and n_meet > n_in
