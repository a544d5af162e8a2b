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
