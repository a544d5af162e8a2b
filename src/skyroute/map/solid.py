"""Solids: the exact 3D obstacles of a map, footprints extruded between a bottom and a top (issue 24).

A 3D route is checked against :class:`Solids`, never against the decompositions it was
planned on: every building footprint exactly as read, extruded from its bottom to its top
(unknown heights treated as obstacles are infinitely tall), every static no-fly restriction
(all altitudes) and every blocking geographical zone volume in force (its vertical band above
ground, ED-269 / ED-318 limits).

Clearance ``c`` [m]: a point ``(x, y, z)`` violates a solid when it lies within ``c``
horizontally of its footprint (or in it) *and* within ``[bottom - c, top + c]`` vertically.
That region contains every point closer than ``c`` in 3D (Euclidean), so a route that
violates no solid keeps at least ``c`` from every one in 3D; at ``c = 0`` touching is a
violation. The same rule decides which buildings block a flight level
(:meth:`Solids.band_mask`).

Coordinates: local metres of the map [m]; altitudes above ground [m].
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import math
from collections.abc import Collection, Iterable, Sequence
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.map.city_map import CityMap
from skyroute.map.geozone import Ground, Zone
from skyroute.map.restriction import applicable_zones, local_shape

__all__ = ["SOLID_KINDS", "Solids", "solids_of"]

SOLID_KINDS = ("building", "restriction", "zone")
"""Values of :attr:`Solids.kinds`."""

_TOL_M = 1e-6  # floating slack of exact distances, as verify_route's CLEARANCE_TOLERANCE_M


@dataclasses.dataclass(frozen=True, eq=False)
class Solids:
    """Footprints extruded between a bottom and a top, as a struct of read-only arrays.

    Attributes
    ----------
    geoms
        (S,) shapely footprints in local metres [m].
    bottom_m, top_m
        (S,) bottom and top above ground [m]; ``-inf`` / ``inf`` for unlimited.
    kinds
        (S,) one of :data:`SOLID_KINDS` each.
    labels
        (S,) human-readable names (``building way/12 (Hall)``, ``zone 'TFR-1'``).
    """

    geoms: NDArray[np.object_]
    bottom_m: NDArray[np.float64]
    top_m: NDArray[np.float64]
    kinds: tuple[str, ...]
    labels: tuple[str, ...]

    def __post_init__(self) -> None:
        n = len(self.geoms)
        g = np.empty(n, dtype=object)
        g[:] = list(self.geoms)
        lo = np.array(self.bottom_m, dtype=np.float64).reshape(-1)
        hi = np.array(self.top_m, dtype=np.float64).reshape(-1)
        hi = np.where(np.isnan(hi), np.inf, hi)  # no height known: an obstacle at every altitude
        lo = np.where(np.isnan(lo), -np.inf, lo)
        if lo.shape != (n,) or hi.shape != (n,) or len(self.kinds) != n or len(self.labels) != n:
            raise InvalidInputError("Solids arrays must all have one entry per footprint")
        bad = [k for k in self.kinds if k not in SOLID_KINDS]
        if bad:
            raise InvalidInputError(f"Solids.kinds must be in {SOLID_KINDS}, got {bad[0]!r}")
        if (lo > hi).any():
            i = int(np.flatnonzero(lo > hi)[0])
            raise InvalidInputError(f"solid {i}: bottom {lo[i]!r} m is above its top {hi[i]!r} m")
        for arr in (g, lo, hi):
            arr.setflags(write=False)
        shapely.prepare(g)
        object.__setattr__(self, "geoms", g)
        object.__setattr__(self, "bottom_m", lo)
        object.__setattr__(self, "top_m", hi)
        object.__setattr__(self, "kinds", tuple(self.kinds))
        object.__setattr__(self, "labels", tuple(self.labels))
        object.__setattr__(self, "_tree", shapely.STRtree(g))
        object.__setattr__(self, "_bounds", shapely.bounds(g).reshape(n, 4))

    def __len__(self) -> int:
        return len(self.geoms)

    def __repr__(self) -> str:
        counts = {k: self.kinds.count(k) for k in SOLID_KINDS}
        return "Solids(" + ", ".join(f"{v} {k}s" for k, v in counts.items()) + ")"

    @property
    def tree(self) -> shapely.STRtree:
        """STRtree over :attr:`geoms` (queries return indices into them)."""
        return self._tree  # type: ignore[attr-defined,no-any-return]

    def band_mask(
        self, z_lo: float, z_hi: float | None = None, *, clearance_m: float = 0.0
    ) -> NDArray[np.bool_]:
        """(S,) True where ``[bottom - c, top + c]`` meets ``[z_lo, z_hi]`` (``z_hi`` default ``z_lo``).

        At a single altitude this is "the solid blocks a flight at ``z_lo``" with clearance ``c``.
        """
        hi = z_lo if z_hi is None else z_hi
        c = float(clearance_m)
        return (self.bottom_m - c <= hi) & (self.top_m + c >= z_lo)

    def column_clear(
        self, points_xy: ArrayLike, z_lo: float, z_hi: float, *, clearance_m: float = 0.0
    ) -> NDArray[np.bool_]:
        """(N,) True where the vertical segment at each point from ``z_lo`` to ``z_hi`` [m] is free.

        Free: it violates no solid (module notes), exact shapely distances.
        """
        pts = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
        ok = np.ones(len(pts), dtype=bool)
        if not len(pts) or not len(self):
            return ok
        band = np.flatnonzero(self.band_mask(min(z_lo, z_hi), max(z_lo, z_hi), clearance_m=clearance_m))
        if not len(band):
            return ok
        # candidate pairs by bounding box (grown by the clearance), then exact distances
        c = float(clearance_m)
        box = self._bounds[band]
        order = np.argsort(pts[:, 0], kind="stable")
        xs, ys = pts[order, 0], pts[order, 1]
        ii, jj = [], []
        for j, (x0, y0, x1, y1) in zip(band.tolist(), box.tolist(), strict=True):
            a, b = np.searchsorted(xs, x0 - c, side="left"), np.searchsorted(xs, x1 + c, side="right")
            sel = (ys[a:b] >= y0 - c) & (ys[a:b] <= y1 + c)
            i = order[a:b][sel]
            if len(i):
                ii.append(i)
                jj.append(np.full(len(i), j))
        if not ii:
            return ok
        i_all, j_all = np.concatenate(ii), np.concatenate(jj)
        d = shapely.distance(shapely.points(pts[i_all]), self.geoms[j_all])
        hit = (d <= 0.0) | (d < c - _TOL_M)
        ok[i_all[hit]] = False
        return ok

    def _near_pairs(self, geoms: NDArray[np.object_], clearance_m: float) -> Iterable[tuple[int, int, float]]:
        """(input index, solid index, horizontal distance) of every pair closer than the clearance."""
        c = float(clearance_m)
        if c > _TOL_M:
            pairs = self.tree.query(geoms, predicate="dwithin", distance=c - _TOL_M)
        else:
            pairs = self.tree.query(geoms, predicate="intersects")
        if not pairs.shape[1]:
            return []
        d = shapely.distance(geoms[pairs[0]], self.geoms[pairs[1]])
        keep = (d <= 0.0) | (d < c - _TOL_M)
        return zip(pairs[0][keep].tolist(), pairs[1][keep].tolist(), d[keep].tolist(), strict=True)

    def segment_hits(
        self, waypoints_xyz: ArrayLike, *, clearance_m: float = 0.0
    ) -> list[tuple[int, int, tuple[float, float, float], float]]:
        """Every (segment, solid, location (x, y, z), horizontal distance) where a 3D polyline violates.

        Each segment is cut to the part whose altitude lies in the solid's band grown by the
        clearance; that part's exact horizontal distance to the footprint decides.
        """
        w = _as_xyz(waypoints_xyz)
        c = float(clearance_m)
        out: list[tuple[int, int, tuple[float, float, float], float]] = []
        if len(w) < 2 or not len(self):
            if len(w) == 1 and len(self):
                for _i, j, d in self._near_pairs(shapely.points(w[:, :2]), c):
                    if self.band_mask(w[0, 2], clearance_m=c)[j]:
                        out.append((0, j, (float(w[0, 0]), float(w[0, 1]), float(w[0, 2])), d))
            return out
        segs = np.array([_segment(a[:2], b[:2]) for a, b in zip(w[:-1], w[1:], strict=True)], dtype=object)
        if c > _TOL_M:
            pairs = self.tree.query(segs, predicate="dwithin", distance=c - _TOL_M)
        else:
            pairs = self.tree.query(segs, predicate="intersects")
        for k, j in zip(pairs[0].tolist(), pairs[1].tolist(), strict=True):
            a, b = w[k], w[k + 1]
            lo, hi = self.bottom_m[j] - c, self.top_m[j] + c
            t0, t1 = _band_interval(a[2], b[2], lo, hi)
            if t0 > t1:
                continue
            pa, pb = a + t0 * (b - a), a + t1 * (b - a)
            part = _segment(pa[:2], pb[:2])
            d = float(shapely.distance(part, self.geoms[j]))
            if d <= 0.0 or d < c - _TOL_M:
                if d <= 0.0:
                    inside = shapely.intersection(part, self.geoms[j])
                    q = shapely.get_coordinates(
                        shapely.point_on_surface(inside) if not inside.is_empty else part
                    )[0]
                else:
                    q = shapely.get_coordinates(shapely.shortest_line(part, self.geoms[j]))[0]
                z = _z_at(pa, pb, q)
                out.append((k, j, (float(q[0]), float(q[1]), z), d))
        out.sort(key=lambda h: (h[3], h[0], h[1]))
        return out

    def clearance(self, waypoints_xyz: ArrayLike) -> tuple[float, str | None]:
        """Smallest 3D distance [m] from a polyline of horizontal and vertical legs to a solid, and its label.

        Exact for horizontal and vertical segments (footprint distance combined with the
        vertical gap to the solid's band); a sloped segment gets a lower bound (its smallest
        horizontal distance with its smallest vertical gap). ``(inf, None)`` without solids.
        """
        w = _as_xyz(waypoints_xyz)
        if not len(self):
            return math.inf, None
        best, label = math.inf, None
        legs = [(w[0], w[0])] if len(w) == 1 else list(zip(w[:-1], w[1:], strict=True))
        for a, b in legs:
            seg = _segment(a[:2], b[:2])
            d_h = np.asarray(shapely.distance(seg, self.geoms), dtype=float)
            z0, z1 = min(a[2], b[2]), max(a[2], b[2])
            gap = np.maximum(0.0, np.maximum(self.bottom_m - z1, z0 - self.top_m))
            d = np.hypot(d_h, gap)
            j = int(np.argmin(d))
            if d[j] < best:
                best, label = float(d[j]), self.labels[j]
        return best, label

    def restricted(self, keep: NDArray[np.bool_]) -> Solids:
        """The solids where ``keep`` is True, in order."""
        idx = np.flatnonzero(np.asarray(keep, dtype=bool))
        return Solids(
            self.geoms[idx],
            self.bottom_m[idx],
            self.top_m[idx],
            tuple(self.kinds[i] for i in idx),
            tuple(self.labels[i] for i in idx),
        )


def _as_xyz(waypoints_xyz: ArrayLike) -> NDArray[np.float64]:
    try:
        w = np.array(waypoints_xyz, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"waypoints must be a (K, 3) array of numbers, got {waypoints_xyz!r}"
        ) from exc
    if w.ndim != 2 or w.shape[1] != 3 or len(w) < 1:
        raise InvalidInputError(f"waypoints must have shape (K, 3) (x, y, altitude) [m], got {w.shape}")
    if not np.isfinite(w).all():
        raise InvalidInputError("waypoints must be finite")
    return w


def _segment(a: NDArray[np.float64], b: NDArray[np.float64]) -> shapely.Geometry:
    if a[0] == b[0] and a[1] == b[1]:
        return shapely.Point(float(a[0]), float(a[1]))
    return shapely.LineString([a, b])


def _band_interval(z0: float, z1: float, lo: float, hi: float) -> tuple[float, float]:
    """The parameter interval [t0, t1] of a segment whose altitude lies in [lo, hi] (t0 > t1: none)."""
    if z0 == z1:
        return (0.0, 1.0) if lo <= z0 <= hi else (1.0, 0.0)
    ta, tb = (lo - z0) / (z1 - z0), (hi - z0) / (z1 - z0)
    if ta > tb:
        ta, tb = tb, ta
    return max(0.0, ta), min(1.0, tb)


def _z_at(pa: NDArray[np.float64], pb: NDArray[np.float64], q: NDArray[np.float64]) -> float:
    dx = pb[:2] - pa[:2]
    n2 = float(dx @ dx)
    if n2 == 0.0:
        return float(pa[2])
    t = float(np.clip((q[:2] - pa[:2]) @ dx / n2, 0.0, 1.0))
    return float(pa[2] + t * (pb[2] - pa[2]))


def _building_label(ident: Any, name: Any, i: int) -> str:
    text = f"building {ident}" if ident is not None else f"building #{i}"
    return f"{text} ({name})" if name else text


def solids_of(
    city: CityMap,
    *,
    zones: Sequence[Zone] = (),
    at: dt.datetime | str | None = None,
    ground: Ground | None = None,
    authorisations: Collection[str] = (),
) -> Solids:
    """The :class:`Solids` of a map: every building, its static restrictions, the blocking zones in force.

    Parameters
    ----------
    city
        The map (every building of its :class:`~skyroute.map.city_map.BuildingTable`, blocking at
        its altitude or not, with its bottom and top; RGeoJSON units have no height: infinitely tall).
    zones
        Geographical zones; those in force at ``at`` that block this operator (PROHIBITED,
        REQ_AUTHORISATION without an authorisation) become solids, one per volume, with the
        volume's vertical band above ground.
    at
        Planned time (default now, UTC), as :func:`~skyroute.map.restriction.applicable_zones`.
    ground
        Ground elevation for zone limits given above MSL or the ellipsoid.
    authorisations
        REQ_AUTHORISATION zones the operator may enter.

    Raises
    ------
    InvalidInputError
        For zones without a geographic reference (RGeoJSON map) or whose limits need an
        unknown ground elevation.
    """
    b = city.buildings
    geoms: list[Any] = list(b.footprints)
    lo: list[float] = list(np.asarray(b.bottoms, dtype=float))
    hi: list[float] = list(np.asarray(b.heights, dtype=float))
    kinds = ["building"] * len(b)
    labels = [_building_label(b.ids[i], b.names[i], i) for i in range(len(b))]
    for j, g in enumerate(city.restriction_footprints):
        geoms.append(g)
        lo.append(-math.inf)
        hi.append(math.inf)
        kinds.append("restriction")
        labels.append(f"no-fly restriction #{j}")
    if zones:
        if city.projection is None:
            raise InvalidInputError("zones need a map with a geographic reference (not RGeoJSON)")
        g0 = ground or Ground()
        # every volume at any altitude: the time filter of applicable_zones, not its band filter
        for zone, vols in applicable_zones(zones, at=at, altitude_m=-1e9, band_m=2e9, ground=g0):
            if not zone.blocks(authorisations):
                continue
            for v in vols:
                bottom, top = v.band_m(g0)
                geoms.append(local_shape(zone, city.projection, volumes=[v]))
                lo.append(bottom)
                hi.append(top)
                kinds.append("zone")
                labels.append(f"zone {zone.identifier!r}" + (f" ({zone.name})" if zone.name else ""))
    return Solids(
        np.array([*geoms, None], dtype=object)[:-1], np.array(lo), np.array(hi), tuple(kinds), tuple(labels)
    )
