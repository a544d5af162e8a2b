"""A slow, plain-Python reference of the risk field, written straight from NOTES.md.

Used to test the compiled kernels. It shares no code with the library.
"""

from __future__ import annotations

import math

import numpy as np
import shapely


def _seg_vec(p, a, b):
    ax, ay = a
    bx, by = b
    dx, dy = bx - ax, by - ay
    l2 = dx * dx + dy * dy
    t = 0.0 if l2 == 0 else ((p[0] - ax) * dx + (p[1] - ay) * dy) / l2
    t = min(1.0, max(0.0, t))
    return (p[0] - (ax + t * dx), p[1] - (ay + t * dy))


def _mahal(v, ainv):
    return v[0] * (ainv[0][0] * v[0] + ainv[0][1] * v[1]) + v[1] * (ainv[1][0] * v[0] + ainv[1][1] * v[1])


def _parts(geom):
    if geom.geom_type in ("Point", "LineString", "Polygon"):
        return [geom]
    out = []
    for g in geom.geoms:
        out.extend(_parts(g))
    return out


def unit_d2(p, geometry, repulsion):
    """Squared Mahalanobis distance of point p to one unit (paper's definition)."""
    ainv = np.linalg.inv(np.asarray(repulsion, dtype=float)).tolist()
    best = math.inf
    pt = shapely.Point(p)
    for part in _parts(geometry):
        if part.geom_type == "Point":
            c = part.coords[0]
            best = min(best, _mahal((p[0] - c[0], p[1] - c[1]), ainv))
            continue
        if part.geom_type == "Polygon":
            if part.covers(pt):
                return 0.0
            rings = [part.exterior, *part.interiors]
        else:
            rings = [part]
        for ring in rings:
            cs = list(ring.coords)
            if len(cs) == 1:
                cs = cs * 2
            for a, b in zip(cs[:-1], cs[1:], strict=True):
                best = min(best, _mahal(_seg_vec(p, a, b), ainv))
    return best


def field_risk(points, units):
    """R(x) = max_u exp(-d~^2_u(x)) over (geometry, repulsion) pairs."""
    out = []
    for p in np.asarray(points, dtype=float):
        out.append(max(math.exp(-unit_d2(p, g, a)) for g, a in units))
    return np.array(out)


def ellipse_d2(p, center, shape, repulsion):
    """Squared Mahalanobis distance of p to an Ellipse unit (authors' dialect, from the issue).

    Inside ``||S^-1 (x - c)|| <= 1`` the repulsion vector is 0; outside it is the radial
    offset from the boundary, ``(x - c) (1 - 1 / ||S^-1 (x - c)||)``.
    """
    u = np.asarray(p, dtype=float) - np.asarray(center, dtype=float)
    k = float(np.linalg.norm(np.linalg.solve(np.asarray(shape, dtype=float), u)))
    if k <= 1.0:
        return 0.0
    v = u * (1.0 - 1.0 / k)
    return float(v @ np.linalg.solve(np.asarray(repulsion, dtype=float), v))
