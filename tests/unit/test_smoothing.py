"""Tests of line-of-sight smoothing (skyroute.route.smoothing)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from helpers_bounds import free_leaves, leaf_boxes
from skyroute import Planner, RiskField, Unit, decompose, route_collides, synthetic_city
from skyroute.route.smoothing import segment_allowed, smooth_path, transition_points


def _segments(waypoints: np.ndarray) -> list[shapely.LineString]:
    return [shapely.LineString([a, b]) for a, b in zip(waypoints[:-1], waypoints[1:], strict=True)]


# -- regression: smoothing must not cut through a wall next to the start or goal ----------

WALL = shapely.box(40.0, 10.0, 42.0, 90.0)  # a long, thin building between start and goal


def _rotated_wall() -> shapely.Polygon:
    return shapely.affinity.rotate(WALL, 30.0, origin=(41.0, 50.0))


def _beside(building: shapely.Polygon, toward: tuple[float, float], gap: float) -> np.ndarray:
    """A point ``gap`` m from ``building``, on the side of ``toward``, near the wall's middle."""
    target = shapely.Point(toward)
    edge = shapely.shortest_line(building.exterior, target)
    foot = np.array(edge.coords[0])
    away = np.array(toward) - foot
    return foot + gap * away / np.hypot(*away)


SCENES = [
    # (building, start side, goal side, which end sits at the wall, gap [m])
    (WALL, (10.0, 50.0), (80.0, 50.0), "start", 0.4),
    (WALL, (10.0, 50.0), (80.0, 50.0), "goal", 0.3),
    (WALL, (10.0, 50.0), (80.0, 52.0), "both", 0.45),
    (WALL, (10.0, 50.0), (80.0, 50.0), "start", 0.05),
    (_rotated_wall(), (10.0, 40.0), (80.0, 60.0), "start", 0.4),
    (_rotated_wall(), (10.0, 40.0), (80.0, 60.0), "goal", 0.2),
    (_rotated_wall(), (10.0, 40.0), (80.0, 60.0), "both", 0.5),
]


@pytest.mark.parametrize(("building", "left", "right", "which", "gap"), SCENES)
@pytest.mark.parametrize("bound", ["exact", "paper"])
@pytest.mark.parametrize(
    ("min_cell", "extent"),
    [(0.25, (0.0, 0.0, 100.0, 100.0)), (0.5, (-3.3, -1.7, 103.1, 101.9)), (1.0, None)],
)
def test_smoothing_does_not_cut_through_a_wall_next_to_an_endpoint(
    building, left, right, which, gap, bound, min_cell, extent
):
    field = RiskField([Unit(building, 20.0)], extent=extent or (0.0, 0.0, 100.0, 100.0))
    dec = decompose(field, min_cell_m=min_cell, bound=bound)
    planner = Planner(dec)
    start = _beside(building, left, gap) if which in ("start", "both") else np.array(left)
    goal = _beside(building, right, gap) if which in ("goal", "both") else np.array(right)
    assert shapely.distance(building, shapely.LineString([start, goal])) == 0.0  # blocked
    route = planner.plan(start, goal, snap_m=2.0 * min_cell + gap)
    for smooth_route in (route, planner.plan(start, goal, smooth=False, snap_m=3.0)):
        w = smooth_route.waypoints
        assert not route_collides(w, field)
        assert not any(shapely.intersects(s, building) for s in _segments(w))
        assert smooth_route.snapped_m[0] <= 2.0 * min_cell + gap
    # the endpoint moves only when its own leaf is blocked
    for p, moved in ((start, route.snapped_m[0]), (goal, route.snapped_m[1])):
        assert (moved > 0) == (dec.zones[dec.locate(p)] == 0)


def test_smoothing_shortens_a_detour_around_a_wall():
    field = RiskField([Unit(WALL, 20.0)], extent=(0.0, 0.0, 100.0, 100.0))
    planner = Planner(decompose(field, min_cell_m=0.5))
    route = planner.plan((39.6, 50.0), (42.4, 50.0))
    raw = planner.plan((39.6, 50.0), (42.4, 50.0), smooth=False)
    assert route.length_m < raw.length_m
    assert len(route.waypoints) < len(raw.waypoints)
    # still around an end of the wall: more than twice the distance to the nearer end
    assert route.length_m > 2 * 40.0
    assert not route_collides(route.waypoints, field)


# -- segment_allowed against an exact plain reference ----------------------------------


def _reference_allowed(dec, a, b, min_zone) -> bool:
    """Whether [0, 1] is covered by the parameter intervals of qualifying closed leaves."""
    boxes = leaf_boxes(dec)
    d = b - a
    t0 = np.zeros(len(dec))
    t1 = np.ones(len(dec))
    for k in range(2):
        lo, hi = boxes[:, k], boxes[:, k + 2]
        if d[k] == 0.0:
            out = (a[k] < lo) | (a[k] > hi)
            t1[out] = -1.0
        else:
            ta, tb = (lo - a[k]) / d[k], (hi - a[k]) / d[k]
            t0 = np.maximum(t0, np.minimum(ta, tb))
            t1 = np.minimum(t1, np.maximum(ta, tb))
    ok = (t0 <= t1) & (dec.zones > 0) & (dec.zones >= min_zone)
    order = np.argsort(t0[ok])
    reach = 0.0
    for s, e in zip(t0[ok][order], t1[ok][order], strict=True):
        if s > reach + 1e-9:
            return False
        reach = max(reach, e)
    return reach >= 1.0 - 1e-9


@pytest.fixture(scope="module")
def mixed():
    town = synthetic_city(size_m=160.0, n_buildings=5, seed=2)
    return town, decompose(town, min_cell_m=1.5)


def test_segment_allowed_matches_the_reference(mixed):
    _, dec = mixed
    rng = np.random.default_rng(10)
    xmin, ymin, xmax, ymax = dec.extent
    lo, hi = np.array([xmin, ymin]), np.array([xmax, ymax])
    outcomes = []
    for _ in range(300):
        a = rng.uniform(lo, hi)
        b = a + rng.normal(scale=rng.choice([3.0, 15.0, 60.0]), size=2)
        b = np.clip(b, lo, hi)
        z = int(rng.integers(1, dec.safest_zone + 1))
        got = segment_allowed(dec, a, b, z)
        assert got == _reference_allowed(dec, a, b, z), (a.tolist(), b.tolist(), z)
        outcomes.append(got)
    assert 0.1 < np.mean(outcomes) < 0.9


def test_segment_allowed_along_leaf_edges_and_through_corners(mixed):
    _, dec = mixed
    boxes = leaf_boxes(dec)
    rng = np.random.default_rng(11)
    free = np.flatnonzero(dec.zones > 0)
    for i in rng.choice(free, 200):
        x0, y0, x1, y1 = boxes[i]
        z = int(dec.zones[i])
        for a, b in (
            ((x0, y0), (x1, y1)),  # the diagonal, corner to corner
            ((x0, y1), (x1, y0)),
            ((x0, y0), (x1, y0)),  # along the bottom edge
            ((x1, y0), (x1, y1)),  # along the right edge
            ((x0, 0.5 * (y0 + y1)), (x1, 0.5 * (y0 + y1))),
        ):
            a, b = np.array(a), np.array(b)
            assert segment_allowed(dec, a, b, z), (i, a.tolist(), b.tolist())
            assert segment_allowed(dec, b, a, z), (i, b.tolist(), a.tolist())
        assert not segment_allowed(dec, boxes[i, :2], boxes[i, 2:], z + 1) or (
            _reference_allowed(dec, boxes[i, :2], boxes[i, 2:], z + 1)
        )


def test_segment_allowed_rejects_zone0_and_the_outside(mixed):
    _, dec = mixed
    blocked = np.flatnonzero(dec.zones == 0)
    c = dec.centers[blocked[0]]
    assert not segment_allowed(dec, c, c + 0.01, 1)
    assert not segment_allowed(dec, c, c, 1)
    ox, oy = dec.origin
    assert not segment_allowed(dec, np.array([ox - 5.0, oy + 1.0]), np.array([ox + 1, oy + 1]), 1)


# -- transition points and smooth_path -------------------------------------------------


def test_transition_points_lie_on_both_closed_squares(mixed):
    _, dec = mixed
    planner = Planner(dec)
    rng = np.random.default_rng(12)
    free = free_leaves(dec)
    boxes = leaf_boxes(dec)
    n_corner = 0
    for s_leaf, g_leaf in rng.choice(free, (15, 2)):
        route = planner.plan(dec.centers[s_leaf], dec.centers[g_leaf], smooth=False)
        cells = route.cells
        if len(cells) < 2:
            continue
        tp = transition_points(dec, cells)
        assert np.array_equal(route.waypoints[1:-1], tp)
        tol = 1e-9 * dec.root_size
        for cell in (cells[:-1], cells[1:]):
            b = boxes[cell]
            assert ((tp >= b[:, :2] - tol) & (tp <= b[:, 2:] + tol)).all()
        # the midpoint of the shared edge, or the shared corner
        a, b = boxes[cells[:-1]], boxes[cells[1:]]
        lo, hi = np.maximum(a[:, :2], b[:, :2]), np.minimum(a[:, 2:], b[:, 2:])
        np.testing.assert_allclose(tp, 0.5 * (lo + hi), rtol=0, atol=tol)
        n_corner += int(((hi - lo) < tol).all(axis=1).sum())
    assert n_corner > 0


def test_smooth_path_keeps_ends_and_picks_a_subsequence(mixed):
    town, dec = mixed
    planner = Planner(dec)
    rng = np.random.default_rng(13)
    free = free_leaves(dec)
    for s_leaf, g_leaf in rng.choice(free, (15, 2)):
        raw = planner.plan(dec.centers[s_leaf], dec.centers[g_leaf], smooth=False)
        out = smooth_path(dec, raw.waypoints, raw.cells)
        assert np.array_equal(out[0], raw.waypoints[0])
        assert np.array_equal(out[-1], raw.waypoints[-1])
        idx = [int(np.flatnonzero((raw.waypoints == p).all(axis=1))[0]) for p in out]
        assert idx == sorted(idx) and len(set(idx)) == len(idx)
        assert not route_collides(out, town)
    two = np.array([[1.0, 2.0], [3.0, 4.0]])
    got = smooth_path(dec, two, np.array([free[0]]))
    assert np.array_equal(got, two) and got is not two


def test_smooth_path_does_not_mutate_its_input(mixed):
    _, dec = mixed
    planner = Planner(dec)
    free = free_leaves(dec)
    raw = planner.plan(dec.centers[free[0]], dec.centers[free[-1]], smooth=False)
    w = np.array(raw.waypoints)
    before = w.copy()
    smooth_path(dec, w, raw.cells)
    assert np.array_equal(w, before)
    assert math.isfinite(raw.length_m)
