"""Why there is no route: points the exact free space does not connect (courtyards, walls).

When the planner finds no chain of free cells, this module looks at the exact
geometry (the obstacles :func:`~skyroute.route.verify.verify_route` checks,
grown by the map's clearance) to tell a point *enclosed by buildings* (its free
region does not reach the edge of the map, as in a courtyard) or *cut off* (the
obstacles wall the map in two) from a gap the decomposition did not resolve.
Coordinates are the map's local metres [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike

from skyroute._errors import InvalidInputError
from skyroute.common.validate import as_xy
from skyroute.route.verify import area_geometry, obstacle_geometries

__all__ = ["Enclosure", "find_enclosure"]

_TOUCH_M = 1e-6  # [m] an obstacle within this distance of a free region bounds it
_MAX_LABELS = 6


@dataclass(frozen=True)
class Enclosure:
    """A point of a route whose free region does not contain the next or previous point.

    Attributes
    ----------
    point
        Index (into the points given) of the point that is shut in.
    other
        Index of the neighbouring point it cannot reach.
    enclosed
        True when the point's free region does not reach the edge of the map
        (a courtyard): it is enclosed by obstacles. False when both regions
        reach the edge (the obstacles cut the map in two).
    area_m2
        Area [m^2] of the point's free region.
    labels
        The obstacles bounding that region (``building way/123 (Name)``, ...),
        largest contact first, at most six.
    bounding
        How many obstacles bound the region in all.
    """

    point: int
    other: int
    enclosed: bool
    area_m2: float
    labels: tuple[str, ...]
    bounding: int

    def __post_init__(self) -> None:
        if self.point < 0 or self.other < 0 or self.point == self.other:
            raise InvalidInputError(
                f"point and other must be two indices >= 0, got {self.point}, {self.other}"
            )

    def describe(self, names: tuple[str, ...] | list[str] | None = None) -> str:
        """``enclosed by buildings (a, b, ...)`` or ``cut off from ... by ...``, for a message."""
        obstacles = ", ".join(self.labels)
        if self.bounding > len(self.labels):
            obstacles += f" and {self.bounding - len(self.labels)} more"
        kinds = "buildings" if all(x.startswith("building") for x in self.labels) else "obstacles"
        if self.enclosed:
            yard = f"{self.area_m2:.0f} m^2"
            return f"is enclosed by {kinds} ({obstacles}): no opening leads out of its {yard} yard"
        other = names[self.other] if names is not None else f"point {self.other}"
        return f"is cut off from {other} by {kinds} ({obstacles}) that wall the map in two"


def find_enclosure(
    points_xy: ArrayLike, city_or_field: Any, *, clearance_m: float | None = None
) -> Enclosure | None:
    """The first leg whose two points lie in different regions of the exact free space, or None.

    Parameters
    ----------
    points_xy
        (K, 2) route points in order (start, vias, goal), local metres, K >= 2.
    city_or_field
        A :class:`~skyroute.CityMap`, a saved build or a
        :class:`~skyroute.RiskField`: its obstacles are those of
        :func:`~skyroute.route.verify.obstacle_geometries` and the free space is
        the map's area (clip circle, else extent) outside them.
    clearance_m
        Growth [m] of every obstacle before the free space is cut (a gap
        narrower than twice this cannot be flown). Default: the map's
        ``clearance_m``, else 0.

    Returns
    -------
    Enclosure or None
        None when every leg's points share a free region (or a point lies
        inside an obstacle or outside the area, which other checks report).

    Notes
    -----
    Exact (shapely) but not fast: the obstacles are unioned, so call it to
    explain a failure, not before every plan.

    Examples
    --------
    >>> import shapely
    >>> from skyroute import RiskField, Unit
    >>> yard = shapely.box(0, 0, 30, 30).difference(shapely.box(10, 10, 20, 20))
    >>> field = RiskField([Unit(yard, 20.0, properties={"name": "Block"})], extent=(-50, -50, 80, 80))
    >>> e = find_enclosure([(-20, -20), (15, 15)], field)
    >>> e.point, e.enclosed, e.labels
    (1, True, ('obstacle #0 (Block)',))
    >>> find_enclosure([(-20, -20), (60, 60)], field) is None
    True
    """
    pts, _ = as_xy(points_xy, "points_xy")
    if len(pts) < 2:
        raise InvalidInputError(f"points_xy must hold at least 2 points, got {len(pts)}")
    if clearance_m is None:
        clearance_m = float(getattr(city_or_field, "clearance_m", 0.0) or 0.0)
    if not (isinstance(clearance_m, int | float) and math.isfinite(clearance_m) and clearance_m >= 0):
        raise InvalidInputError(f"clearance_m must be a finite number >= 0, got {clearance_m!r}")
    geoms, _, labels = obstacle_geometries(city_or_field)
    if not len(geoms):
        return None
    grown = shapely.buffer(geoms, clearance_m) if clearance_m > 0 else geoms
    area = area_geometry(city_or_field)
    if area is None:
        x0, y0, x1, y1 = shapely.total_bounds(np.concatenate([grown, shapely.points(pts)]))
        pad = max(x1 - x0, y1 - y0, 1.0)
        area = shapely.box(x0 - pad, y0 - pad, x1 + pad, y1 + pad)
    free = shapely.difference(area, shapely.union_all(grown))
    regions = shapely.get_parts(free)
    if not len(regions):
        return None
    tree = shapely.STRtree(regions)
    which = []
    for p in shapely.points(pts):
        hit = tree.query(p, predicate="intersects")
        which.append(int(hit[0]) if len(hit) else -1)
    edge = area.exterior if isinstance(area, shapely.Polygon) else area.boundary
    for i in range(len(pts) - 1):
        a, b = which[i], which[i + 1]
        if a < 0 or b < 0 or a == b:
            continue
        touches = [bool(shapely.dwithin(regions[k], edge, _TOUCH_M)) for k in (a, b)]
        if touches[0] != touches[1]:
            k, point, other = (a, i, i + 1) if not touches[0] else (b, i + 1, i)
        else:  # both reach the edge, or neither: report the smaller region
            k, point, other = (a, i, i + 1) if regions[a].area <= regions[b].area else (b, i + 1, i)
        region = regions[k]
        near = np.flatnonzero(shapely.dwithin(grown, region, _TOUCH_M))
        contact = shapely.length(
            shapely.intersection(shapely.buffer(grown[near], _TOUCH_M * 10), region.boundary)
        )
        order = near[np.argsort(-contact, kind="stable")]
        return Enclosure(
            point=point,
            other=other,
            enclosed=not bool(shapely.dwithin(region, edge, _TOUCH_M)),
            area_m2=float(region.area),
            labels=tuple(labels[j] for j in order[:_MAX_LABELS]),
            bounding=len(order),
        )
    return None
