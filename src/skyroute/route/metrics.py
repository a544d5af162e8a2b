"""Route metrics (paper Section IV) and exact collision checks.

Coordinates are the field's local metric coordinates [m].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.validate import as_waypoints
from skyroute.decomposition.quadtree import DEFAULT_ZONES
from skyroute.field.risk_field import RiskField
from skyroute.field.unit import Unit
from skyroute.route.verify import nearest_obstacle

__all__ = ["CUMULATIVE_RTOL", "RouteMetrics", "evaluate_route", "route_clearance", "route_collides"]


@dataclass(frozen=True)
class RouteMetrics:
    """Risk and length figures of a polyline (paper Section IV metrics)."""

    peak_risk: float
    """Maximum field risk along the path."""
    cumulative_risk: float
    """Integral of risk along the path [risk x m] (adaptive quadrature, relative error
    about :data:`CUMULATIVE_RTOL`)."""
    length_m: float
    """Path length [m]."""
    min_clearance_m: float
    """Smallest Euclidean distance from the path to the nearest blocking footprint (any unit's
    geometry) [m]; 0 when the path touches one."""
    zone_bounds: tuple[float, ...] = ()
    """The risk levels of :attr:`length_above_m` (descending)."""
    length_above_m: tuple[float, ...] = ()
    """Length of the path where the field risk exceeds each of :attr:`zone_bounds` [m]
    (risk linearly interpolated between samples)."""

    def length_above(self, bound: float) -> float:
        """Length [m] flown where the risk exceeds ``bound`` (one of :attr:`zone_bounds`)."""
        for b, v in zip(self.zone_bounds, self.length_above_m, strict=True):
            if b == bound:
                return v
        raise InvalidInputError(
            f"bound {bound!r} is not one of the metrics' zone bounds {self.zone_bounds!r}"
        )


def _geometries(field: RiskField) -> tuple[NDArray[np.object_], shapely.STRtree]:
    cache = getattr(field, "_skyroute_geom_cache", None)
    if cache is None:
        geoms = np.array([u.geometry for u in field.units], dtype=object)
        shapely.prepare(geoms)
        cache = (geoms, shapely.STRtree(geoms))
        field._skyroute_geom_cache = cache  # type: ignore[attr-defined]
    return cache  # type: ignore[no-any-return]


def _length_above(
    r: NDArray[np.float64], ds: NDArray[np.float64], bounds: tuple[float, ...]
) -> tuple[float, ...]:
    """Length where the piecewise-linear risk profile (samples ``r``, steps ``ds``) exceeds each bound."""
    lo = np.minimum(r[:-1], r[1:])
    hi = np.maximum(r[:-1], r[1:])
    span = np.where(hi > lo, hi - lo, 1.0)
    out = []
    for b in bounds:
        frac = np.where(hi > lo, (hi - b) / span, (hi > b).astype(np.float64))
        out.append(float(np.sum(np.clip(frac, 0.0, 1.0) * ds)))
    return tuple(out)


def route_clearance(waypoints: ArrayLike, field: Any) -> float:
    """Smallest distance [m] from a polyline (K, 2) [m] to the nearest obstacle: exact (shapely,
    STRtree nearest), 0 when it touches one, inf without obstacles.

    ``field`` is a :class:`~skyroute.RiskField` (its unit geometries) or a map
    (:class:`~skyroute.CityMap`: its blocking footprints exactly as read and its
    restrictions; a saved build: its field). The one definition,
    :func:`skyroute.route.verify.nearest_obstacle`, which
    :func:`~skyroute.verify_route` reports as ``min_clearance_m`` too.
    """
    w = as_waypoints(waypoints)
    return nearest_obstacle(w, field)[0]


def evaluate_route(
    waypoints: ArrayLike,
    field: Any,
    *,
    step_m: float = 0.25,
    zone_bounds: Sequence[float] = DEFAULT_ZONES,
) -> RouteMetrics:
    """Peak risk, cumulative risk, length, clearance and length above each zone bound of a path [m].

    Parameters
    ----------
    waypoints
        (K, 2) polyline in the field's local metric coordinates [m].
    field
        The risk field, or a map (:class:`~skyroute.CityMap` or a saved build):
        then the risk is its field's and ``min_clearance_m`` is measured to its
        exact obstacles (see :func:`route_clearance`), the same number
        :func:`~skyroute.verify_route` gives.
    step_m
        Spacing [m] of the uniform samples (segment end points included) whose
        maximum, with the quadrature nodes', is ``peak_risk``, and on which
        ``length_above_m`` is measured.
    zone_bounds
        Risk levels of ``length_above_m`` (default the zone bounds 0.8, 0.6, 0.4, 0.2).

    Returns
    -------
    RouteMetrics
        ``cumulative_risk`` is the integral of R ds by adaptive Gauss-Kronrod
        (7-15) quadrature to a relative error of about :data:`CUMULATIVE_RTOL`
        (its own error estimate; measured against closed forms in the tests),
        independent of ``step_m``. ``min_clearance_m`` is exact
        (:func:`route_clearance`: shapely distance to the obstacles, for a field
        its unit geometries, for an Ellipse unit its circumscribed polygon, up to
        0.12 % closer than the ellipse; for a map its footprints as read).
        ``length_above_m[i]`` is the length [m] where the risk, linearly
        interpolated between the uniform samples, exceeds ``zone_bounds[i]``.

    Examples
    --------
    >>> import math, shapely
    >>> from skyroute import RiskField, Unit, evaluate_route
    >>> field = RiskField([Unit(shapely.Point(50.0, 50.0), 1.0)])
    >>> m = evaluate_route([(49.0, 50.0), (51.0, 50.0)], field)
    >>> round(m.cumulative_risk, 6), round(math.sqrt(math.pi) * math.erf(1.0), 6)
    (1.493648, 1.493648)

    The metrics of a 3D route over flight levels (``length_m`` horizontal, ``climb_m``,
    ``descent_m``, ``objective``) are :func:`~skyroute.route.verify3d.evaluate_route_3d` (issue 24).
    """
    w = as_waypoints(waypoints)
    obstacles = field
    if not isinstance(field, RiskField):
        field = getattr(field, "field", None)
        if not isinstance(field, RiskField):
            raise InvalidInputError(
                f"field must be a RiskField or a map with a .field, got {type(obstacles).__name__}"
            )
    try:
        bounds = tuple(float(b) for b in zone_bounds)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"zone_bounds must be a sequence of risk levels, got {zone_bounds!r}"
        ) from exc
    if not (isinstance(step_m, int | float) and step_m > 0 and math.isfinite(step_m)):
        raise InvalidInputError(f"step_m must be > 0, got {step_m!r}")
    seg_len = np.hypot(*np.diff(w, axis=0).T) if len(w) > 1 else np.zeros(0)
    length = float(seg_len.sum())
    if len(w) == 1 or length == 0.0:
        r = np.atleast_1d(field.risk(w[:1]))
        peak = float(r[0])
        cum = 0.0
        above = tuple(0.0 for _ in bounds)
    else:
        n_sub = np.maximum(1, np.ceil(seg_len / step_m).astype(np.int64))
        seg_idx = np.repeat(np.arange(len(seg_len)), n_sub)
        local = np.arange(len(seg_idx)) - np.repeat(np.cumsum(n_sub) - n_sub, n_sub)
        t = local / n_sub[seg_idx]
        pts = w[seg_idx] + t[:, None] * (w[seg_idx + 1] - w[seg_idx])
        pts = np.vstack([pts, w[-1:]])
        r = np.asarray(field.risk(pts))
        cum, node_peak = _risk_integral(field, w, seg_len, rtol=CUMULATIVE_RTOL)
        peak = max(float(r.max()), node_peak)
        above = _length_above(r, np.hypot(*np.diff(pts, axis=0).T), bounds)
    return RouteMetrics(
        peak_risk=peak,
        cumulative_risk=cum,
        length_m=length,
        min_clearance_m=route_clearance(w, obstacles),
        zone_bounds=bounds,
        length_above_m=above,
    )


# -- cumulative risk: adaptive Gauss-Kronrod ------------------------------------------

# Kronrod 15-point nodes on [-1, 1] (ascending) with their weights, and the embedded
# 7-point Gauss weights (zero at the Kronrod-only nodes). Piessens et al., QUADPACK (1983).
_XK = (
    0.991455371120812639206854697526329, 0.949107912342758524526189684047851,
    0.864864423359769072789712788640926, 0.741531185599394439863864773280788,
    0.586087235467691130294144845693013, 0.405845151377397166906606412076961,
    0.207784955007898467600689403773245, 0.0,
)  # fmt: skip
_WK = (
    0.022935322010529224963732008058970, 0.063092092629978553290700663189204,
    0.104790010322250183839876322541518, 0.140653259715525918745189590510238,
    0.169004726639267902826583426598550, 0.190350578064785409913256402421014,
    0.204432940075298892414161999234649, 0.209482141084727828012999174891714,
)  # fmt: skip
_WG = (
    0.129484966168869693270611432679082, 0.279705391489276667901467771423780,
    0.381830050505118944950369775488975, 0.417959183673469387755102040816327,
)  # fmt: skip
_GK_X = np.array([-x for x in _XK[:-1]] + list(reversed(_XK)))
_GK_WK = np.array(list(_WK[:-1]) + list(reversed(_WK)))
_GK_WG = np.zeros(15)
_GK_WG[1::2] = [_WG[0], _WG[1], _WG[2], _WG[3], _WG[2], _WG[1], _WG[0]]

CUMULATIVE_RTOL = 1e-5
"""Relative error the cumulative risk integral is computed to (the estimate's own bound)."""

_MAX_ROUNDS = 48  # panel halvings: 2^-48 of a segment is far below any coordinate's precision


def _risk_integral(
    field: RiskField, w: NDArray[np.float64], seg_len: NDArray[np.float64], *, rtol: float
) -> tuple[float, float]:
    """Integral of R ds along the polyline ``w`` [risk x m], and the largest R at the nodes.

    Adaptive Gauss-Kronrod (7-15) quadrature, vectorised: every round evaluates
    the field once at the 15 nodes of all open panels; a panel is accepted when
    its Kronrod and Gauss estimates differ by at most its share (by length) of
    ``rtol`` times the running total, and is halved otherwise. The first panels
    are at most ``4 * field.length_scale_m`` long, short enough that no risk
    feature (whose width along any line is at least the length scale) can fall
    between the nodes unseen.
    """
    total_len = float(seg_len.sum())
    h0 = max(4.0 * field.length_scale_m, total_len * 1e-5)
    n = np.maximum(1, np.ceil(seg_len / h0)).astype(np.int64)
    n[seg_len == 0.0] = 0
    seg = np.repeat(np.arange(len(seg_len)), n)
    k = np.arange(len(seg)) - np.repeat(np.cumsum(n) - n, n)
    t0 = k / n[seg]
    t1 = (k + 1) / n[seg]
    a = w[:-1]
    d = w[1:] - w[:-1]
    done = 0.0
    peak = 0.0
    for rounds in range(_MAX_ROUNDS + 1):
        if len(seg) == 0:
            break
        mid = 0.5 * (t0 + t1)
        hw = 0.5 * (t1 - t0)
        tt = mid[:, None] + hw[:, None] * _GK_X[None, :]  # (P, 15)
        pts = a[seg][:, None, :] + tt[..., None] * d[seg][:, None, :]
        r = np.asarray(field.risk(pts.reshape(-1, 2))).reshape(len(seg), 15)
        peak = max(peak, float(r.max()))
        half_m = hw * seg_len[seg]  # half the panel's length [m]
        kron = (r @ _GK_WK) * half_m
        err = np.abs(kron - (r @ _GK_WG) * half_m)
        allowed = rtol * (done + float(kron.sum())) * (2.0 * half_m / total_len)
        ok = (err <= allowed) | (rounds == _MAX_ROUNDS)
        done += float(kron[ok].sum())
        bad = ~ok
        s, lo, hi = seg[bad], t0[bad], t1[bad]
        m = 0.5 * (lo + hi)
        seg = np.concatenate([s, s])
        t0 = np.concatenate([lo, m])
        t1 = np.concatenate([m, hi])
    return done, peak


def route_collides(waypoints: ArrayLike, field: RiskField) -> bool:
    """Whether the polyline touches or crosses any unit's geometry (exact, no sampling).

    A segment that touches a polygon's boundary, crosses a line unit or passes
    through a point unit collides. Ellipse units are tested against the exact
    ellipse (the polyline mapped by ``x -> S^-1 (x - c)`` comes within 1 of the
    origin), not against their circumscribed polygon.
    """
    w = as_waypoints(waypoints)
    _, tree = _geometries(field)
    line = shapely.LineString(w) if len(w) > 1 else shapely.Point(w[0])
    for i in tree.query(line, predicate="intersects"):
        unit = field.units[int(i)]
        if unit.kind != "Ellipse" or _meets_ellipse(w, unit):
            return True
    return False


def _meets_ellipse(w: NDArray[np.float64], unit: Unit) -> bool:
    """Whether the closed polyline ``w`` meets the closed ellipse of an Ellipse unit."""
    assert unit.center is not None and unit.shape is not None
    z = np.linalg.solve(unit.shape, (w - np.asarray(unit.center)).T).T  # ellipse -> unit disk
    if len(z) == 1:
        return bool(np.hypot(*z[0]) <= 1.0)
    a, d = z[:-1], np.diff(z, axis=0)
    l2 = np.einsum("ij,ij->i", d, d)
    t = np.clip(-np.einsum("ij,ij->i", a, d) / np.where(l2 > 0, l2, 1.0), 0.0, 1.0)
    foot = a + t[:, None] * d
    return bool((np.einsum("ij,ij->i", foot, foot) <= 1.0).any())
