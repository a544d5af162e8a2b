"""Strategic conflicts in 4D: a flight's own volumes against others' operational intents.

A timed route (:class:`~skyroute.route.schedule.TimedRoute`) is wholly contained in its own
volumes (:func:`own_volumes`): one per leg, the leg's lateral buffer polygon (a capsule of
``lateral_m`` around it), its altitude band widened by ``vertical_m`` and its time window
widened by ``time_s`` on both sides (:class:`Buffers`). Another intent's volume conflicts with
one of ours when the two outlines intersect, the altitude bands overlap and the time windows
overlap (closed intervals: touching counts, as F3548 asks intersections to be found to 1 cm).

:class:`IntentIndex` projects an :class:`~skyroute.airspace.intent.IntentSet` onto a map's
local metres and indexes it in 4D: an STR-tree over the outlines' bounding boxes, then the
altitude and time intervals as arrays filtered with numpy, then the exact shapely test only for
what survives; thousands of intents cost little.

Altitudes: intents are W84 (metres above the WGS84 ellipsoid); a route's z is above ground.
``ground_wgs84_m`` (the ground's height above the ellipsoid) converts one to the other. Without
it the vertical extent of every intent volume is unknown, and the index takes each one to span
every altitude (conservative: it may see conflicts that are not there, never the reverse).

Coordinates: local metres of the map's :class:`~skyroute.map.projection.LocalProjection`;
outlines given in WGS84 (lon, lat). Times: seconds since the Unix epoch (UTC).
"""

from __future__ import annotations

import datetime as dt
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.airspace.intent import IntentSet
from skyroute.common.validate import is_finite_number
from skyroute.map.projection import LocalProjection
from skyroute.route.schedule import TimedRoute, format_time

__all__ = ["Buffers", "Conflict", "IntentIndex", "OwnVolumes", "own_volumes"]

log = logging.getLogger(__name__)

_CAPSULE_QUAD_SEGS = 4
_CIRCLE_SCALE = 1.0 + 1e-4
"""Local circles are drawn 0.01 % larger than given: the projection's scale error within 5 km."""
_PRECISION_M = 0.01
"""Intersections are found to 1 cm (F3548 ``IntersectionMinimumPrecisionCm``)."""


@dataclass(frozen=True)
class Buffers:
    """Navigation and timing buffers of a flight's own volumes.

    Attributes
    ----------
    lateral_m
        Horizontal distance [m] around the route's legs (navigation error + wind); default 10.
    vertical_m
        Below and above the route's altitudes [m]; default 10.
    time_s
        Before and after each leg's ETA window [s] (departure and speed uncertainty); default 30.
    """

    lateral_m: float = 10.0
    vertical_m: float = 10.0
    time_s: float = 30.0

    def __post_init__(self) -> None:
        for name in ("lateral_m", "vertical_m", "time_s"):
            v = getattr(self, name)
            if not (is_finite_number(v) and 0 <= v <= 10_000):
                raise InvalidInputError(f"buffer {name} must be a number in [0, 10000], got {v!r}")
            object.__setattr__(self, name, float(v))
        if self.lateral_m <= 0:
            raise InvalidInputError("buffer lateral_m must be > 0 (an outline needs an area)")


@dataclass(frozen=True, eq=False)
class OwnVolumes:
    """The volumes that wholly contain a timed route, one per leg (struct of arrays).

    Attributes
    ----------
    shapes
        (K,) shapely Polygons in local metres.
    altitude_m
        (K, 2) lower, upper [m above ground].
    time_s
        (K, 2) start, end [s since the Unix epoch, UTC].
    leg
        (K,) index of the route leg (waypoint i to i + 1) each volume contains.
    """

    shapes: NDArray[np.object_]
    altitude_m: NDArray[np.float64]
    time_s: NDArray[np.float64]
    leg: NDArray[np.int64]

    def __len__(self) -> int:
        return len(self.shapes)


def own_volumes(route: TimedRoute, buffers: Buffers = Buffers()) -> OwnVolumes:
    """One volume per leg of ``route``: the leg buffered by ``buffers`` in space and time.

    Consecutive legs share their end points, so the volumes overlap and leave no gap; a
    vertical leg (take-off, landing, level change) is a disc around its column.
    """
    w, t = route.waypoints, route.offsets_s + route.schedule.depart.timestamp()
    if len(w) < 2:
        raise InvalidInputError("a route needs at least 2 waypoints to have volumes")
    a, b = w[:-1], w[1:]
    lines = shapely.linestrings(np.stack([a[:, :2], b[:, :2]], axis=1))
    same = np.all(a[:, :2] == b[:, :2], axis=1)
    if same.any():
        lines[same] = shapely.points(a[same, :2])
    shapes = shapely.buffer(lines, buffers.lateral_m, quad_segs=_CAPSULE_QUAD_SEGS)
    z = np.stack(
        [
            np.minimum(a[:, 2], b[:, 2]) - buffers.vertical_m,
            np.maximum(a[:, 2], b[:, 2]) + buffers.vertical_m,
        ],
        1,
    )
    times = np.stack([t[:-1] - buffers.time_s, t[1:] + buffers.time_s], axis=1)
    return OwnVolumes(shapes=shapes, altitude_m=z, time_s=times, leg=np.arange(len(a), dtype=np.int64))


@dataclass(frozen=True)
class Conflict:
    """One volume of another intent that meets one of the flight's own volumes.

    Attributes
    ----------
    intent_id, intent_index, priority, state
        The other intent (its id, position in the file, priority and state).
    volume
        Index of its volume in the :class:`~skyroute.airspace.intent.IntentSet`.
    leg
        The route leg whose own volume it meets.
    start, end
        When both are occupied (UTC).
    where_lonlat
        A point of the shared outline (WGS84 lon, lat), or None when the index has no projection.
    altitude_m
        The shared altitude band [m above ground] (infinite ends when the ground is unknown).
    """

    intent_id: str
    intent_index: int
    priority: int
    state: str
    volume: int
    leg: int
    start: dt.datetime
    end: dt.datetime
    where_lonlat: tuple[float, float] | None
    altitude_m: tuple[float, float]

    def describe(self) -> str:
        where = f" near {self.where_lonlat[1]:.6f},{self.where_lonlat[0]:.6f}" if self.where_lonlat else ""
        lo, hi = self.altitude_m
        band = f" at {max(lo, 0):.0f}-{hi:.0f} m" if math.isfinite(hi) else ""
        return (
            f"{self.intent_id} (priority {self.priority}, {self.state}) from {format_time(self.start)} "
            f"to {format_time(self.end)}{where}{band}"
        )


class IntentIndex:
    """Others' intents on a map's local frame, indexed in 4D (outline box x altitude x time).

    Parameters
    ----------
    intents
        The intents (:func:`~skyroute.airspace.intent.read_intents`).
    projection
        The map's local projection (outlines are projected once, here).
    ground_wgs84_m
        Ground height above the WGS84 ellipsoid [m]; None: every volume spans all altitudes.
    """

    def __init__(
        self, intents: IntentSet, projection: LocalProjection, *, ground_wgs84_m: float | None = None
    ) -> None:
        if ground_wgs84_m is not None and not is_finite_number(ground_wgs84_m):
            raise InvalidInputError(
                f"ground_wgs84_m must be a finite number [m] or None, got {ground_wgs84_m!r}"
            )
        self.intents = intents
        self.projection = projection
        self.ground_wgs84_m = None if ground_wgs84_m is None else float(ground_wgs84_m)
        n = intents.n_volumes
        circle = ~np.isnan(intents.circles[:, 0])
        shapes = np.empty(n, dtype=object)
        if n:
            shapes[:] = projection.project_geometries(intents.outlines)
        centers = np.full((n, 2), np.nan)
        if circle.any():
            centers[circle] = projection.to_local(intents.circles[circle, :2])
            shapes[circle] = shapely.buffer(
                shapely.points(centers[circle]),
                intents.circles[circle, 2] * _CIRCLE_SCALE + _PRECISION_M,
                quad_segs=16,
            )
            # the buffer's chords cut inside the circle: the exact test below uses the distance
        self.shapes = shapes
        self._circle = circle
        self._centers = centers
        self._radius = np.where(circle, intents.circles[:, 2] * _CIRCLE_SCALE, np.nan)
        bounds = shapely.bounds(shapes) if n else np.zeros((0, 4))
        if circle.any():
            r = self._radius[circle, None]
            bounds[circle] = np.hstack([centers[circle] - r, centers[circle] + r])
        self._tree = shapely.STRtree(shapely.box(*bounds.T)) if n else None
        if self.ground_wgs84_m is None:
            self.altitude_m = np.tile([-math.inf, math.inf], (n, 1))
            if n:
                log.warning(
                    "no ground elevation (ground_wgs84_m): each of the %d intent volumes is taken to "
                    "span every altitude",
                    n,
                )
        else:
            self.altitude_m = intents.altitude_w84 - self.ground_wgs84_m
        self.priority = intents.priority

    def __len__(self) -> int:
        return len(self.shapes)

    def candidates(
        self,
        bounds: Sequence[float],
        altitude_m: Sequence[float],
        time_s: Sequence[float],
        *,
        min_priority: int,
    ) -> NDArray[np.int64]:
        """Volumes whose box, altitude band and time window meet the given ones (priority >= min)."""
        if self._tree is None:
            return np.zeros(0, dtype=np.int64)
        idx = self._tree.query(shapely.box(*bounds)).astype(np.int64)
        if not len(idx):
            return idx
        alt, tim = self.altitude_m[idx], self.intents.time_s[idx]
        keep = (
            (alt[:, 0] <= altitude_m[1])
            & (alt[:, 1] >= altitude_m[0])
            & (tim[:, 0] <= time_s[1])
            & (tim[:, 1] >= time_s[0])
            & (self.priority[idx] >= min_priority)
        )
        return np.sort(idx[keep])

    def meets(self, volume: int, shape: shapely.Geometry) -> bool:
        """Exact test: does intent volume ``volume`` meet ``shape`` (local metres) horizontally?"""
        if self._circle[volume]:
            d = shapely.distance(shape, shapely.Point(self._centers[volume]))
            return bool(d <= self._radius[volume] + _PRECISION_M)
        return bool(shapely.intersects(shape, self.shapes[volume])) or bool(
            shapely.distance(shape, self.shapes[volume]) <= _PRECISION_M
        )

    def pairs(self, own: OwnVolumes, *, priority: int = 0) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Every (own volume, intent volume) pair in conflict, for intents of priority >= ``priority``.

        One vectorised pass: the STR-tree query of all own outlines at once, the altitude, time and
        priority intervals filtered as arrays, then the exact outline test on what is left.
        Returns ``(k, v)``: own volume indices and intent volume indices, sorted by ``k`` then ``v``.
        """
        empty = np.zeros(0, dtype=np.int64)
        if self._tree is None or not len(own):
            return empty, empty
        k, v = (a.astype(np.int64) for a in self._tree.query(own.shapes))
        if len(k):
            alt, tim = self.altitude_m[v], self.intents.time_s[v]
            keep = (
                (alt[:, 0] <= own.altitude_m[k, 1])
                & (alt[:, 1] >= own.altitude_m[k, 0])
                & (tim[:, 0] <= own.time_s[k, 1])
                & (tim[:, 1] >= own.time_s[k, 0])
                & (self.priority[v] >= priority)
            )
            k, v = k[keep], v[keep]
        if not len(k):
            return empty, empty
        shapes = own.shapes[k]
        hit = np.zeros(len(k), dtype=bool)
        circle = self._circle[v]
        if circle.any():
            d = shapely.distance(shapes[circle], shapely.points(self._centers[v[circle]]))
            hit[circle] = d <= self._radius[v[circle]] + _PRECISION_M
        poly = ~circle
        if poly.any():
            a, b = shapes[poly], self.shapes[v[poly]]
            hit[poly] = shapely.intersects(a, b) | (shapely.distance(a, b) <= _PRECISION_M)
        k, v = k[hit], v[hit]
        order = np.lexsort((v, k))
        return k[order], v[order]

    def conflicts(self, own: OwnVolumes, *, priority: int = 0, first_only: bool = False) -> list[Conflict]:
        """Every (other volume, own leg) pair in conflict, for intents of priority >= ``priority``."""
        k, v = self.pairs(own, priority=priority)
        if first_only:
            k, v = k[:1], v[:1]
        return [self._conflict(int(b), int(a), own) for a, b in zip(k, v, strict=True)]

    def _conflict(self, v: int, k: int, own: OwnVolumes) -> Conflict:
        it = self.intents.intents[int(self.intents.volume_intent[v])]
        t0 = max(own.time_s[k, 0], self.intents.time_s[v, 0])
        t1 = min(own.time_s[k, 1], self.intents.time_s[v, 1])
        shared = shapely.intersection(own.shapes[k], self.shapes[v])
        p = shapely.point_on_surface(shared if not shared.is_empty else own.shapes[k])
        lonlat = self.projection.to_lonlat([p.x, p.y])
        lo = max(own.altitude_m[k, 0], self.altitude_m[v, 0])
        hi = min(own.altitude_m[k, 1], self.altitude_m[v, 1])
        return Conflict(
            intent_id=it.id,
            intent_index=it.index,
            priority=it.priority,
            state=it.state,
            volume=v,
            leg=int(own.leg[k]),
            start=dt.datetime.fromtimestamp(t0, dt.UTC),
            end=dt.datetime.fromtimestamp(t1, dt.UTC),
            where_lonlat=(float(lonlat[0]), float(lonlat[1])),
            altitude_m=(float(lo), float(hi)),
        )

    def __repr__(self) -> str:
        return f"IntentIndex({len(self.intents)} intents, {len(self)} volumes)"
