"""Test helpers for the decomposition and planner tests: random fields, leaf sampling.

Import from a test module as ``from helpers_bounds import ...`` (``tests/`` is on
``sys.path`` because ``tests/conftest.py`` lives there). Everything here is
written from NOTES.md and shapely, independently of the library's kernels.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from hypothesis import strategies as st
from numpy.typing import NDArray

from skyroute import Decomposition, RiskField, Unit

EXTENT = (0.0, 0.0, 64.0, 64.0)
"""Area of the random fields [m]: a dyadic square, so leaf edges are exact binary numbers."""

# geometry is kept inside [8, 56]^2 so the extent holds its whole influence zone
_coord = st.floats(8.0, 56.0, allow_nan=False, allow_infinity=False)


def spd_matrix(l1: float, l2: float, angle: float) -> NDArray[np.float64]:
    """The SPD matrix with eigenvalues ``l1``, ``l2`` [m^2], major axis at ``angle`` [rad]."""
    c, s = math.cos(angle), math.sin(angle)
    q = np.array([[c, -s], [s, c]])
    a = q @ np.diag([l1, l2]) @ q.T
    return 0.5 * (a + a.T)


@st.composite
def repulsions(draw, *, isotropic: bool = False):  # type: ignore[no-untyped-def]
    """A repulsion matrix A with eigenvalues in [2, 200] m^2 (a rotated ellipse unless isotropic)."""
    l1 = draw(st.floats(2.0, 200.0))
    if isotropic:
        return l1 * np.eye(2)
    l2 = draw(st.floats(2.0, 200.0))
    return spd_matrix(l1, l2, draw(st.floats(0.0, math.pi)))


@st.composite
def geometries(draw):  # type: ignore[no-untyped-def]
    """One unit geometry: point, segment/linestring, (rotated) rectangle, holed polygon, multipolygon."""
    kind = draw(st.sampled_from(["point", "segment", "linestring", "box", "rotbox", "holed", "multi"]))
    x, y = draw(_coord), draw(_coord)
    if kind == "point":
        return shapely.Point(x, y)
    if kind in ("segment", "linestring"):
        n = 2 if kind == "segment" else draw(st.integers(3, 5))
        pts = [(x, y)]
        while len(pts) < n:
            p = (draw(_coord), draw(_coord))
            if p != pts[-1]:
                pts.append(p)
            else:
                pts.append((p[0] + 1.0, p[1]))
        return shapely.LineString(pts)
    w = draw(st.floats(1.0, 12.0))
    h = draw(st.floats(1.0, 12.0))
    x, y = min(x, 56.0 - w), min(y, 56.0 - h)
    box = shapely.box(x, y, x + w, y + h)
    if kind == "box":
        return box
    if kind == "rotbox":
        g = shapely.affinity.rotate(box, draw(st.floats(0.0, 180.0)), origin="centroid")
        return shapely.affinity.translate(g, *_recentre(g))
    if kind == "holed":
        fx, fy = draw(st.floats(0.2, 0.7)), draw(st.floats(0.2, 0.7))
        hw, hh = fx * w, fy * h
        hx, hy = x + (w - hw) / 2, y + (h - hh) / 2
        hole = [(hx, hy), (hx + hw, hy), (hx + hw, hy + hh), (hx, hy + hh)]
        return shapely.Polygon(box.exterior.coords, [hole])
    # a MultiPolygon of two boxes (one when they would touch)
    x2, y2 = draw(_coord), draw(_coord)
    w2, h2 = draw(st.floats(1.0, 6.0)), draw(st.floats(1.0, 6.0))
    x2, y2 = min(x2, 56.0 - w2), min(y2, 56.0 - h2)
    other = shapely.box(x2, y2, x2 + w2, y2 + h2)
    if shapely.distance(box, other) > 0.0:
        return shapely.MultiPolygon([box, other])
    return shapely.MultiPolygon([box])


def _recentre(g: shapely.Geometry) -> tuple[float, float]:
    """Shift that brings a rotated geometry back inside [8, 56]^2."""
    xmin, ymin, xmax, ymax = g.bounds
    dx = max(0.0, 8.0 - xmin) - max(0.0, xmax - 56.0)
    dy = max(0.0, 8.0 - ymin) - max(0.0, ymax - 56.0)
    return dx, dy


@st.composite
def random_fields(draw, *, isotropic: bool = False, max_units: int = 6):  # type: ignore[no-untyped-def]
    """A small random risk field over :data:`EXTENT` with 1..``max_units`` units."""
    n = draw(st.integers(1, max_units))
    units = [Unit(draw(geometries()), draw(repulsions(isotropic=isotropic))) for _ in range(n)]
    return RiskField(units, extent=EXTENT)


def leaf_boxes(dec: Decomposition) -> NDArray[np.float64]:
    """(L, 4) closed squares xmin, ymin, xmax, ymax [m] of the leaves, from the integer layout."""
    u = dec.unit_m
    ox, oy = dec.origin
    # each edge from its own integer coordinate, so neighbours share edges bit for bit
    return np.column_stack(
        [ox + dec.ix * u, oy + dec.iy * u, ox + (dec.ix + dec.span) * u, oy + (dec.iy + dec.span) * u]
    )


def leaves_meeting_geometry(dec: Decomposition, field: RiskField) -> NDArray[np.bool_]:
    """Whether each leaf's closed square intersects some unit's geometry (shapely, vectorised)."""
    b = leaf_boxes(dec)
    boxes = shapely.box(b[:, 0], b[:, 1], b[:, 2], b[:, 3])
    tree = shapely.STRtree(np.array([u.geometry for u in field.units], dtype=object))
    hit = np.zeros(len(dec), dtype=bool)
    idx = tree.query(boxes, predicate="intersects")
    hit[idx[0]] = True
    return hit


def sample_in_leaves(
    dec: Decomposition, rng: np.random.Generator, *, n_points: int = 10_000, leaves=None
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Points inside leaves and the leaf each was drawn from.

    Every chosen leaf gets its 4 corners, 4 points on its edges and uniform
    interior points; leaves are chosen uniformly (all of them when there are
    few), so small leaves next to obstacles are well covered.
    """
    cand = np.arange(len(dec)) if leaves is None else np.asarray(leaves)
    per_leaf = 12
    n_leaves = max(1, math.ceil(n_points / per_leaf))
    chosen = cand if len(cand) <= n_leaves else rng.choice(cand, n_leaves, replace=False)
    reps = max(1, math.ceil(n_points / (per_leaf * len(chosen))))
    chosen = np.repeat(chosen, reps)
    b = leaf_boxes(dec)[chosen]
    k = len(chosen)
    corners = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], dtype=float)
    u_c = np.broadcast_to(corners, (k, 4, 2))
    t = rng.uniform(size=(k, 4))
    edges = np.stack(
        [
            np.column_stack([t[:, 0], np.zeros(k)]),
            np.column_stack([t[:, 1], np.ones(k)]),
            np.column_stack([np.zeros(k), t[:, 2]]),
            np.column_stack([np.ones(k), t[:, 3]]),
        ],
        axis=1,
    )
    inner = rng.uniform(size=(k, per_leaf - 8, 2))
    unit = np.concatenate([u_c, edges, inner], axis=1)  # (k, per_leaf, 2) in [0, 1]^2
    lo = b[:, None, :2]
    span = (b[:, 2:] - b[:, :2])[:, None, :]
    pts = lo + unit * span
    return pts.reshape(-1, 2), np.repeat(chosen, per_leaf)


def violation_rate(dec: Decomposition, field: RiskField, *, n_points: int = 10_000, seed: int = 0) -> float:
    """Fraction of points sampled inside leaves whose risk exceeds the leaf's upper risk."""
    rng = np.random.default_rng(seed)
    pts, leaf = sample_in_leaves(dec, rng, n_points=n_points)
    r = np.asarray(field.risk(pts))
    return float(np.mean(r > dec.upper_risk[leaf] + 1e-12))


def zone_at(dec: Decomposition, pts: NDArray[np.float64]) -> NDArray[np.int64]:
    """Best zone among the closed leaves holding each point (-1 outside every leaf).

    A point on a leaf edge or corner belongs to every leaf around it; the
    smoother may use any of them, so the best zone counts.
    """
    eps = 1e-9 * dec.unit_m
    best = np.full(len(pts), -1, dtype=np.int64)
    for dx in (-eps, eps):
        for dy in (-eps, eps):
            idx = dec.locate(pts + np.array([dx, dy]))
            z = np.where(idx >= 0, dec.zones[np.maximum(idx, 0)], -1)
            best = np.maximum(best, z)
    return best


def densify(waypoints: NDArray[np.float64], step_m: float) -> NDArray[np.float64]:
    """Points along a polyline at spacing <= ``step_m`` (vertices included)."""
    out = [waypoints[:1]]
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        n = max(1, math.ceil(float(np.hypot(*(b - a))) / step_m))
        t = np.arange(1, n + 1) / n
        out.append(a + t[:, None] * (b - a))
    return np.vstack(out)


def free_points(dec: Decomposition, rng: np.random.Generator, n: int) -> NDArray[np.float64]:
    """``n`` random points inside free (zone > 0) leaves and inside the extent [m]."""
    xmin, ymin, xmax, ymax = dec.extent
    c, h = dec.centers, 0.5 * dec.sizes
    inside = (c[:, 0] - h >= xmin) & (c[:, 0] + h <= xmax)
    inside &= (c[:, 1] - h >= ymin) & (c[:, 1] + h <= ymax)
    leaf = rng.choice(np.flatnonzero((dec.zones > 0) & inside), n)
    return c[leaf] + rng.uniform(-0.999, 0.999, size=(n, 2)) * h[leaf][:, None]


def free_leaves(dec: Decomposition) -> NDArray[np.int64]:
    """Free (zone > 0) leaves whose centre lies inside the extent."""
    xmin, ymin, xmax, ymax = dec.extent
    c = dec.centers
    inside = (c[:, 0] >= xmin) & (c[:, 0] <= xmax) & (c[:, 1] >= ymin) & (c[:, 1] <= ymax)
    return np.flatnonzero((dec.zones > 0) & inside)
