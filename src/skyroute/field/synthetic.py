"""A reproducible synthetic city for tests and benchmarks."""

from __future__ import annotations

import math

import numpy as np
import shapely
from numpy.typing import ArrayLike

from skyroute._errors import InvalidInputError
from skyroute.field.risk_field import RiskField
from skyroute.field.unit import Unit, validate_repulsion

__all__ = ["synthetic_city"]

_STREET_M = 18.0  # street width between blocks [m]
_SETBACK_M = 4.0  # gap between a building and its lot edge [m]


def _building(rng: np.random.Generator, x0: float, y0: float, w: float, h: float, kind: str):
    """A building footprint of ``kind`` inside the lot [x0, x0 + w] x [y0, y0 + h]."""
    cx, cy = x0 + w / 2, y0 + h / 2
    if kind == "rect":
        fw, fh = rng.uniform(0.5, 1.0) * w, rng.uniform(0.5, 1.0) * h
        ox = rng.uniform(-(w - fw) / 2, (w - fw) / 2)
        oy = rng.uniform(-(h - fh) / 2, (h - fh) / 2)
        return shapely.box(cx + ox - fw / 2, cy + oy - fh / 2, cx + ox + fw / 2, cy + oy + fh / 2)
    if kind == "rotated":
        angle = rng.uniform(10, 80)
        fw, fh = rng.uniform(0.6, 1.0) * w, rng.uniform(0.3, 0.6) * h
        poly = shapely.affinity.rotate(
            shapely.box(cx - fw / 2, cy - fh / 2, cx + fw / 2, cy + fh / 2), angle, origin=(cx, cy)
        )
        bx0, by0, bx1, by1 = poly.bounds
        scale = min(w / (bx1 - bx0), h / (by1 - by0), 1.0)
        return shapely.affinity.scale(poly, scale, scale, origin=(cx, cy))
    if kind == "L":
        fw, fh = rng.uniform(0.7, 1.0) * w, rng.uniform(0.7, 1.0) * h
        tw, th = rng.uniform(0.3, 0.5) * fw, rng.uniform(0.3, 0.5) * fh
        ax, ay = cx - fw / 2, cy - fh / 2
        pts = [
            (ax, ay),
            (ax + fw, ay),
            (ax + fw, ay + th),
            (ax + tw, ay + th),
            (ax + tw, ay + fh),
            (ax, ay + fh),
        ]
        poly = shapely.Polygon(pts)
        k = int(rng.integers(4))
        return shapely.affinity.rotate(poly, 90 * k, origin=(cx, cy)) if w == h else poly
    # convex: hull of points on an ellipse inscribed in the lot
    n = int(rng.integers(5, 9))
    t = np.sort(rng.uniform(0, 2 * math.pi, n))
    rx, ry = rng.uniform(0.35, 0.5) * w, rng.uniform(0.35, 0.5) * h
    hull = shapely.MultiPoint(np.column_stack([cx + rx * np.cos(t), cy + ry * np.sin(t)])).convex_hull
    if hull.geom_type != "Polygon" or hull.area < 0.05 * w * h:
        return shapely.box(cx - rx, cy - ry, cx + rx, cy + ry)
    return hull


def synthetic_city(
    *,
    size_m: float = 2000.0,
    n_buildings: int = 300,
    seed: int = 0,
    repulsion: ArrayLike = 20.0,
    origin: tuple[float, float] = (0.0, 0.0),
) -> RiskField:
    """A reproducible synthetic city as a :class:`RiskField`, in metres.

    A square street grid of side ``size_m`` [m] whose blocks are cut into four
    lots; lots get rectangular, rotated, L-shaped or convex buildings (never
    overlapping), and about a third stay empty (squares and parks).

    Parameters
    ----------
    size_m
        Side of the square city [m].
    n_buildings
        Number of buildings (polygon units).
    seed
        Seed of the generator; the same seed gives the same city.
    repulsion
        Repulsion matrix ``A`` [m^2] of every building (a scalar means ``a I``).
    origin
        Lower-left corner of the city [m] (use large values to test projected coordinates).

    Examples
    --------
    >>> field = synthetic_city(n_buildings=20, size_m=500, seed=1)
    >>> len(field)
    20
    """
    if not (isinstance(n_buildings, int) and n_buildings >= 1):
        raise InvalidInputError(f"n_buildings must be a positive integer, got {n_buildings!r}")
    if not (math.isfinite(size_m) and size_m > 0):
        raise InvalidInputError(f"size_m must be > 0, got {size_m!r}")
    a = validate_repulsion(repulsion)
    rng = np.random.default_rng(seed)
    n_lots_needed = math.ceil(n_buildings * 1.5)
    k = max(1, math.ceil(math.sqrt(n_lots_needed / 4)))
    pitch = size_m / k
    block = pitch - _STREET_M
    lot = block / 2
    if lot <= 2 * _SETBACK_M + 2:
        raise InvalidInputError(
            f"size_m={size_m!r} is too small for {n_buildings} buildings (lots would be {lot:.1f} m)"
        )
    lots = [
        (bx * pitch + _STREET_M / 2 + lx * lot, by * pitch + _STREET_M / 2 + ly * lot)
        for by in range(k)
        for bx in range(k)
        for ly in range(2)
        for lx in range(2)
    ]
    chosen = rng.choice(len(lots), size=n_buildings, replace=False)
    kinds = ("rect", "rotated", "L", "convex")
    units = []
    inner = lot - 2 * _SETBACK_M
    ox, oy = origin
    for i, li in enumerate(sorted(chosen)):
        x0, y0 = lots[li]
        kind = kinds[int(rng.integers(len(kinds)))]
        poly = _building(rng, x0 + _SETBACK_M, y0 + _SETBACK_M, inner, inner, kind)
        poly = shapely.affinity.translate(shapely.normalize(poly), ox, oy)
        units.append(Unit(poly, a, properties={"id": i, "shape": kind}))
    return RiskField(units, metadata={"name": f"synthetic_city(seed={seed})"})
