"""Route metrics (paper Section IV) and exact collision checks.

Coordinates are the field's local metric coordinates [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.validate import as_waypoints
from skyroute.field.risk_field import RiskField

__all__ = ["RouteMetrics", "evaluate_route", "route_collides"]


@dataclass(frozen=True)
class RouteMetrics:
    """Risk and length figures of a polyline (paper Section IV metrics)."""

    peak_risk: float
    """Maximum field risk along the path."""
    cumulative_risk: float
    """Integral of risk along the path [risk x m] (trapezoid rule)."""
    length_m: float
    """Path length [m]."""
    min_clearance_m: float
    """Smallest Euclidean distance from the path to any unit's geometry [m]."""


def _geometries(field: RiskField) -> tuple[NDArray[np.object_], shapely.STRtree]:
    cache = getattr(field, "_skyroute_geom_cache", None)
    if cache is None:
        geoms = np.array([u.geometry for u in field.units], dtype=object)
        shapely.prepare(geoms)
        cache = (geoms, shapely.STRtree(geoms))
        field._skyroute_geom_cache = cache  # type: ignore[attr-defined]
    return cache  # type: ignore[no-any-return]


def evaluate_route(waypoints: ArrayLike, field: RiskField, *, step_m: float = 0.25) -> RouteMetrics:
    """Peak risk, cumulative risk, length and clearance of a path [m].

    The path is sampled at spacing <= ``step_m`` along every segment (segment
    end points included); ``cumulative_risk`` is the trapezoid integral of R ds.
    ``min_clearance_m`` is exact (shapely distance to the unit geometries).
    """
    w = as_waypoints(waypoints)
    if not (isinstance(step_m, int | float) and step_m > 0 and math.isfinite(step_m)):
        raise InvalidInputError(f"step_m must be > 0, got {step_m!r}")
    seg_len = np.hypot(*np.diff(w, axis=0).T) if len(w) > 1 else np.zeros(0)
    length = float(seg_len.sum())
    if len(w) == 1 or length == 0.0:
        r = np.atleast_1d(field.risk(w[:1]))
        peak = float(r[0])
        cum = 0.0
    else:
        n_sub = np.maximum(1, np.ceil(seg_len / step_m).astype(np.int64))
        seg_idx = np.repeat(np.arange(len(seg_len)), n_sub)
        local = np.arange(len(seg_idx)) - np.repeat(np.cumsum(n_sub) - n_sub, n_sub)
        t = local / n_sub[seg_idx]
        pts = w[seg_idx] + t[:, None] * (w[seg_idx + 1] - w[seg_idx])
        pts = np.vstack([pts, w[-1:]])
        r = np.asarray(field.risk(pts))
        ds = np.hypot(*np.diff(pts, axis=0).T)
        peak = float(r.max())
        cum = float(np.sum(0.5 * (r[:-1] + r[1:]) * ds))
    geoms, tree = _geometries(field)
    line = shapely.LineString(w) if len(w) > 1 and length > 0 else shapely.Point(w[0])
    nearest = tree.query_nearest(line, all_matches=False)
    clearance = float(shapely.distance(line, geoms[nearest]).min()) if len(nearest) else math.inf
    return RouteMetrics(peak_risk=peak, cumulative_risk=cum, length_m=length, min_clearance_m=clearance)


def route_collides(waypoints: ArrayLike, field: RiskField) -> bool:
    """Whether the polyline touches or crosses any unit's geometry (exact, no sampling).

    A segment that touches a polygon's boundary, crosses a line unit or passes
    through a point unit collides.
    """
    w = as_waypoints(waypoints)
    _, tree = _geometries(field)
    line = shapely.LineString(w) if len(w) > 1 else shapely.Point(w[0])
    hits = tree.query(line, predicate="intersects")
    return bool(len(hits))
