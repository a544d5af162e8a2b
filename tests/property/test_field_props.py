"""Property tests of the risk field (Hypothesis)."""

from __future__ import annotations

import math

import numpy as np
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from reference import field_risk
from skyroute import RiskField, Unit

coord = st.floats(-50, 50, allow_nan=False, allow_infinity=False)


@st.composite
def spd(draw):
    l1 = draw(st.floats(1.0, 200.0))
    l2 = draw(st.floats(1.0, 200.0))
    th = draw(st.floats(0, math.pi))
    c, s = math.cos(th), math.sin(th)
    q = np.array([[c, -s], [s, c]])
    a = q @ np.diag([l1, l2]) @ q.T
    return 0.5 * (a + a.T)


@st.composite
def geometry(draw):
    kind = draw(st.sampled_from(["point", "line", "poly", "rotbox", "multipoly", "holed"]))
    x, y = draw(coord), draw(coord)
    if kind == "point":
        return shapely.Point(x, y)
    if kind == "line":
        n = draw(st.integers(2, 5))
        pts = [(x, y)] + [(draw(coord), draw(coord)) for _ in range(n - 1)]
        return shapely.LineString(pts)
    w, h = draw(st.floats(1, 30)), draw(st.floats(1, 30))
    box = shapely.box(x, y, x + w, y + h)
    if kind == "poly":
        return box
    if kind == "rotbox":
        return shapely.affinity.rotate(box, draw(st.floats(0, 90)))
    if kind == "holed":
        return (
            shapely.Polygon(box.exterior.coords, [box.buffer(-min(w, h) / 4).exterior.coords[::-1]])
            if min(w, h) > 2
            else box
        )
    other = shapely.box(x + w + 5, y, x + 2 * w + 5, y + h)
    return shapely.MultiPolygon([box, other])


@st.composite
def fields(draw, tolerance=1e-12):
    n = draw(st.integers(1, 5))
    units = [Unit(draw(geometry()), draw(spd())) for _ in range(n)]
    return RiskField(units, tolerance=tolerance)


points = st.lists(st.tuples(coord, coord), min_size=1, max_size=40).map(np.array)
cfg = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@cfg
@given(fields(tolerance=0.0), points)
def test_risk_in_unit_interval(field, pts):
    r = field.risk(pts)
    d2 = field.mahalanobis_sq(pts)
    assert ((r > 0) | (d2 > 700)).all()
    assert (r <= 1.0).all()


@cfg
@given(fields(), points)
def test_risk_equals_reference_max(field, pts):
    ref = field_risk(pts, [(u.geometry, u.repulsion) for u in field.units])
    np.testing.assert_allclose(field.risk(pts), ref, rtol=0, atol=2e-12)


@cfg
@given(fields(), points, st.tuples(st.floats(-1e5, 1e5), st.floats(-1e5, 1e5)))
def test_translation_invariance(field, pts, shift):
    moved = RiskField(
        [Unit(shapely.affinity.translate(u.geometry, *shift), u.repulsion) for u in field.units]
    )
    np.testing.assert_allclose(moved.risk(pts + np.array(shift)), field.risk(pts), rtol=0, atol=1e-9)


@cfg
@given(fields(), points, st.floats(0, 2 * math.pi))
def test_rotation_invariance(field, pts, theta):
    c, s = math.cos(theta), math.sin(theta)
    q = np.array([[c, -s], [s, c]])
    rotated = RiskField(
        [
            Unit(
                shapely.affinity.rotate(u.geometry, theta, origin=(0, 0), use_radians=True),
                q @ u.repulsion @ q.T,
            )
            for u in field.units
        ]
    )
    np.testing.assert_allclose(rotated.risk(pts @ q.T), field.risk(pts), rtol=0, atol=1e-9)


@st.composite
def fenced_fields(draw):
    """Random units plus, sometimes, a large polygon with a many-sided hole (a clip fence)."""
    n = draw(st.integers(1, 6))
    units = [Unit(draw(geometry()), draw(spd())) for _ in range(n)]
    if draw(st.booleans()):
        r = draw(st.floats(20, 45))
        hole = shapely.Point(draw(coord) / 5, draw(coord) / 5).buffer(r, quad_segs=draw(st.integers(4, 40)))
        fence = shapely.Polygon(shapely.box(-60, -60, 60, 60).exterior.coords, [hole.exterior.coords[::-1]])
        units.append(Unit(fence, draw(spd())))
    tol = draw(st.sampled_from([1e-3, 1e-6, 1e-9]))
    return RiskField(units, tolerance=tol)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(fenced_fields(), st.integers(0, 2**31 - 1))
def test_pruned_candidate_lists_give_the_same_bits_as_the_full_lists(field, seed):
    """The pruned grid (segments that cannot be nearest, parts that hold no point of a cell)
    changes no output of the evaluation kernel, at random points and at points on and
    next to the grid's cell edges."""
    full = RiskField(field.units, tolerance=field.tolerance)
    full._build_grid(prune=False)
    full._grid_ready = True
    field._ensure_grid()
    assert len(field._cell_seg[1]) <= len(full._cell_seg[1])
    assert len(field._cell_part[1]) <= len(full._cell_part[1])
    rng = np.random.default_rng(seed)
    pts = [rng.uniform(-70, 70, size=(300, 2))]
    if field._nx:
        ix = rng.integers(0, field._nx + 1, size=200)
        iy = rng.integers(0, field._ny + 1, size=200)
        edge = np.column_stack([field._gx0 + ix * field._h, field._gy0 + iy * field._h])
        origin = field.flat.origin
        for d in (0.0, 1e-12, -1e-12, 1e-7, -1e-7):
            pts.append(edge + origin + d)
            pts.append(edge + origin + np.array([d, 0.37 * field._h]))
    p = np.vstack(pts)
    for exact in (False, True):
        got = field._run(p, exact=exact)[:4]
        ref = full._run(p, exact=exact)[:4]
        for g, r in zip(got, ref, strict=True):
            np.testing.assert_array_equal(g, r)
