"""Exact verification of a route against the blocking geometry of its map.

Every route that leaves a user-facing path of skyroute (the CLI, the API's
high-level helpers, the service, fleet batches, exports) goes through
:func:`verify_route` first: the polyline is checked with shapely against the
*exact* obstacle geometry (the blocking building footprints as read from the
map, the no-fly restrictions, any extra zones given), never against the
quadtree decomposition that the planner searched. The decomposition can be
wrong (a tampered saved build, a bug, a too-coarse bound); this check cannot be
fooled by it.

Coordinates are the map's local metric coordinates [m] (see
:meth:`skyroute.CityMap.to_local`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import weakref
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Literal

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError, UnsafeRouteError
from skyroute.common.validate import as_xy, is_number
from skyroute.field.risk_field import RiskField
from skyroute.field.unit import Unit

__all__ = [
    "CLEARANCE_TOLERANCE_M",
    "VIOLATION_KINDS",
    "RouteVerification",
    "Violation",
    "area_geometry",
    "nearest_obstacle",
    "obstacle_geometries",
    "point_clearances",
    "segment_clearances",
    "verify_route",
]

VIOLATION_KINDS = ("building", "restriction", "obstacle", "outside_map")
"""Values of :attr:`Violation.kind`: a blocking building, a no-fly restriction
(or extra zone), another field unit (RGeoJSON maps, saved builds), or a route
leaving the area the map covers (where obstacles are unknown)."""

CLEARANCE_TOLERANCE_M = 1e-6
"""A route may come this much closer [m] than the required clearance (floating
point slack of the exact distance); touching an obstacle is always a violation."""

_MAX_LISTED = 20  # violations spelled out in an error message


@dataclasses.dataclass(frozen=True)
class Violation:
    """One place where a route breaks the rules.

    Attributes
    ----------
    kind
        One of :data:`VIOLATION_KINDS`.
    index
        Index of the obstacle in :func:`obstacle_geometries` order (buildings,
        then restrictions, then extra zones); -1 for ``outside_map``.
    label
        Human-readable name of the obstacle: ``building way/123 (Lucky Plaza)``,
        ``restriction 0 (Airport)``.
    location_xy
        (x, y) [m]: the route's point nearest to the obstacle (inside it when
        the route enters it; the farthest point outside for ``outside_map``).
    distance_m
        Distance [m] from the route to the obstacle; 0 when the route touches
        or enters it. For ``outside_map``, how far the route leaves the area.
    segment
        Index ``i`` of the route segment (waypoint ``i`` to ``i + 1``) holding
        :attr:`location_xy`.
    """

    kind: str
    index: int
    label: str
    location_xy: tuple[float, float]
    distance_m: float
    segment: int

    def __post_init__(self) -> None:
        if self.kind not in VIOLATION_KINDS:
            raise InvalidInputError(f"Violation.kind must be one of {VIOLATION_KINDS}, got {self.kind!r}")

    def describe(self, to_lonlat: Callable[[ArrayLike], Any] | None = None) -> str:
        """One line: what is violated, where (LAT,LON when ``to_lonlat`` is given), how close."""
        if to_lonlat is not None:
            lon, lat = (float(v) for v in np.asarray(to_lonlat(np.array(self.location_xy))).reshape(-1)[:2])
            where = f"at {lat:.6f},{lon:.6f} (LAT,LON)"
        else:
            where = f"at x={self.location_xy[0]:.2f}, y={self.location_xy[1]:.2f} m"
        if self.kind == "outside_map":
            return f"leaves the map area by {self.distance_m:.2f} m {where} (segment {self.segment})"
        if self.distance_m <= 0.0:
            return f"enters {self.label} {where} (segment {self.segment})"
        return f"passes {self.distance_m:.2f} m from {self.label} {where} (segment {self.segment})"


@dataclasses.dataclass(frozen=True)
class RouteVerification:
    """The result of :func:`verify_route`.

    Attributes
    ----------
    violations
        Every violation found, nearest first (``outside_map`` last); empty
        when the route is safe.
    min_clearance_m
        Smallest exact distance [m] from the route to any obstacle (0 when it
        touches one; ``inf`` when the map has none).
    nearest
        Label of the obstacle at :attr:`min_clearance_m`, or None.
    clearance_m
        The clearance [m] that was required.
    obstacles
        How many obstacle geometries were checked.
    """

    violations: tuple[Violation, ...]
    min_clearance_m: float
    nearest: str | None
    clearance_m: float
    obstacles: int

    @property
    def ok(self) -> bool:
        """True when the route has no violation."""
        return not self.violations

    def __bool__(self) -> bool:
        return self.ok

    def message(self, *, what: str = "route", to_lonlat: Callable[[ArrayLike], Any] | None = None) -> str:
        """A summary line, then one line per violation (at most 20 spelled out)."""
        if self.ok:
            near = f" (nearest: {self.nearest})" if self.nearest else ""
            return (
                f"{what} verified against {self.obstacles} obstacles: minimum clearance "
                f"{self.min_clearance_m:.2f} m{near}, required {self.clearance_m:g} m"
            )
        head = (
            f"{what} failed the safety check against the exact map geometry "
            f"({len(self.violations)} violation(s), required clearance {self.clearance_m:g} m)"
        )
        lines = [f"  - {v.describe(to_lonlat)}" for v in self.violations[:_MAX_LISTED]]
        if len(self.violations) > _MAX_LISTED:
            lines.append(f"  ... and {len(self.violations) - _MAX_LISTED} more")
        return "\n".join([head, *lines])

    def raise_for_violations(
        self, *, what: str = "route", to_lonlat: Callable[[ArrayLike], Any] | None = None
    ) -> None:
        """Raise :class:`~skyroute.UnsafeRouteError` (carrying this report) unless :attr:`ok`."""
        if not self.ok:
            raise UnsafeRouteError(self.message(what=what, to_lonlat=to_lonlat), report=self)


# -- obstacles ------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class _Obstacles:
    geoms: NDArray[np.object_]
    kinds: tuple[str, ...]
    labels: tuple[str, ...]
    tree: shapely.STRtree


_CACHE: weakref.WeakKeyDictionary[Any, _Obstacles] = weakref.WeakKeyDictionary()


def _label(kind: str, i: int, props: Mapping[str, Any] | None, ident: Any = None, name: Any = None) -> str:
    props = props or {}
    ident = ident if ident is not None else props.get("osm_id", props.get("id"))
    name = name if name is not None else props.get("name")
    word = {"building": "building", "restriction": "no-fly restriction", "obstacle": "obstacle"}[kind]
    text = f"{word} {ident}" if ident is not None else f"{word} #{i}"
    return f"{text} ({name})" if name else text


def _field_obstacles(field: RiskField) -> tuple[list[Any], list[str], list[str]]:
    geoms, kinds, labels = [], [], []
    for i, u in enumerate(field.units):
        kind = "restriction" if u.properties.get("restriction") else "obstacle"
        if kind == "obstacle" and ("height_source" in u.properties or "osm_id" in u.properties):
            kind = "building"
        geoms.append(u.geometry)
        kinds.append(kind)
        labels.append(_label(kind, i, u.properties))
    return geoms, kinds, labels


def _map_obstacles(obj: Any) -> _Obstacles:
    try:
        cached = _CACHE.get(obj)
    except TypeError:  # not weak-referenceable
        cached = None
    if cached is not None:
        return cached
    geoms: list[Any] = []
    kinds: list[str] = []
    labels: list[str] = []
    table = getattr(obj, "buildings", None)
    field = obj if isinstance(obj, RiskField) else getattr(obj, "field", None)
    if table is not None and hasattr(table, "blocking"):
        kind = "obstacle" if getattr(obj, "format", None) == "rgeojson" else "building"
        for i in np.flatnonzero(np.asarray(table.blocking)):
            geoms.append(table.footprints[i])
            kinds.append(kind)
            labels.append(_label(kind, int(i), None, table.ids[i], table.names[i]))
        exact = getattr(obj, "restriction_footprints", None)
        if exact is not None:
            units = [u for u in field.units if u.properties.get("restriction")] if field is not None else []
            for j, g in enumerate(exact):
                props = units[j].properties if j < len(units) else None
                geoms.append(g)
                kinds.append("restriction")
                labels.append(_label("restriction", j, props))
        elif field is not None:
            for u in field.units:
                if u.properties.get("restriction"):
                    geoms.append(u.geometry)
                    kinds.append("restriction")
                    labels.append(_label("restriction", len(geoms) - 1, u.properties))
    elif isinstance(field, RiskField):
        geoms, kinds, labels = _field_obstacles(field)
    else:
        raise InvalidInputError(
            "verify_route needs a CityMap, a saved build (with .field) or a RiskField, "
            f"got {type(obj).__name__}"
        )
    arr = np.empty(len(geoms), dtype=object)
    arr[:] = geoms
    shapely.prepare(arr)
    obs = _Obstacles(arr, tuple(kinds), tuple(labels), shapely.STRtree(arr))
    with contextlib.suppress(TypeError):  # not weak-referenceable: no caching
        _CACHE[obj] = obs
    return obs


def _extra_obstacles(restrictions: Any) -> tuple[list[Any], list[str], list[str]]:
    if restrictions is None:
        return [], [], []
    if isinstance(restrictions, RiskField):
        items: Sequence[Any] = restrictions.units
    elif isinstance(restrictions, shapely.Geometry | Unit):
        items = [restrictions]
    else:
        items = list(restrictions)
    geoms, kinds, labels = [], [], []
    for i, item in enumerate(items):
        if isinstance(item, Unit):
            g, props = item.geometry, item.properties
        elif isinstance(item, shapely.Geometry):
            g, props = item, None
        else:
            raise InvalidInputError(
                f"restrictions[{i}] must be a shapely geometry or a Unit in local metres, "
                f"got {type(item).__name__}"
            )
        if g.is_empty or not np.isfinite(shapely.get_coordinates(g)).all():
            raise InvalidInputError(f"restrictions[{i}] must be a non-empty geometry with finite coordinates")
        geoms.append(g)
        kinds.append("restriction")
        labels.append(_label("restriction", i, props))
    return geoms, kinds, labels


def obstacle_geometries(city_or_field: Any) -> tuple[NDArray[np.object_], tuple[str, ...], tuple[str, ...]]:
    """The exact obstacle geometries :func:`verify_route` checks, their kinds and labels.

    For a :class:`~skyroute.CityMap`: the blocking footprints exactly as read
    (not grown by the clearance), then the no-fly restrictions. For a saved
    build or a :class:`~skyroute.RiskField`: the field's unit geometries.
    Local metres.
    """
    obs = _map_obstacles(city_or_field)
    return obs.geoms, obs.kinds, obs.labels


def _nearest(
    line: shapely.Geometry, geoms: NDArray[np.object_], labels: Sequence[str], tree: shapely.STRtree
) -> tuple[float, str | None]:
    if not len(geoms):
        return math.inf, None
    idx, dist = tree.query_nearest(line, return_distance=True, all_matches=False)
    if not len(idx):
        return math.inf, None
    return float(dist[0]), labels[int(idx[0])]


def _line(w: NDArray[np.float64]) -> shapely.Geometry:
    return shapely.LineString(w) if len(w) > 1 and np.ptp(w, axis=0).any() else shapely.Point(w[0])


def nearest_obstacle(waypoints_xy: ArrayLike, city_or_field: Any) -> tuple[float, str | None]:
    """The route's clearance: exact distance [m] to the nearest obstacle, and that obstacle's label.

    This is the one clearance definition of skyroute: the shapely distance from
    the polyline to the obstacles of :func:`obstacle_geometries` (for a
    :class:`~skyroute.CityMap`, its blocking footprints exactly as read, not
    grown by its clearance, and its restrictions; for a saved build or a
    :class:`~skyroute.RiskField`, the unit geometries). 0 when the route
    touches one; ``(inf, None)`` without obstacles. It is
    :attr:`RouteVerification.min_clearance_m` and, given the same object,
    :func:`skyroute.route.metrics.route_clearance` and ``evaluate_route(...).min_clearance_m``.
    """
    w, _ = as_xy(waypoints_xy, "waypoints_xy")
    if len(w) < 1:
        raise InvalidInputError("waypoints_xy must hold at least one point, got none")
    obs = _map_obstacles(city_or_field)
    return _nearest(_line(w), obs.geoms, obs.labels, obs.tree)


def _distances(parts: NDArray[np.object_], city_or_field: Any) -> NDArray[np.float64]:
    obs = _map_obstacles(city_or_field)
    out = np.full(len(parts), np.inf)
    if len(parts) and len(obs.geoms):
        idx, dist = obs.tree.query_nearest(parts, return_distance=True, all_matches=False)
        out[idx[0]] = dist
    return out


def segment_clearances(starts_xy: ArrayLike, ends_xy: ArrayLike, city_or_field: Any) -> NDArray[np.float64]:
    """Each segment's clearance: (N,) exact distances [m] to the nearest obstacle (inf: none).

    Segment ``i`` joins ``starts_xy[i]`` and ``ends_xy[i]`` ((N, 2) each, local metres [m]);
    its distance is :func:`nearest_obstacle`'s of those two points (a zero-length segment is
    its point), computed for all segments in one query of the obstacle index.

    Examples
    --------
    >>> import shapely, skyroute
    >>> field = skyroute.RiskField([skyroute.Unit(shapely.box(4, 4, 6, 6), 1.0)])
    >>> segment_clearances([(0.0, 0.0), (10.0, 0.0)], [(10.0, 0.0), (10.0, 10.0)], field).tolist()
    [4.0, 4.0]
    """
    a, _ = as_xy(starts_xy, "starts_xy")
    b, _ = as_xy(ends_xy, "ends_xy")
    if a.shape != b.shape:
        raise InvalidInputError(f"starts_xy and ends_xy must have one shape, got {a.shape} and {b.shape}")
    moving = (a != b).any(axis=1)
    parts = np.empty(len(a), dtype=object)
    if moving.any():
        parts[moving] = shapely.linestrings(np.stack([a[moving], b[moving]], axis=1))
    if not moving.all():
        parts[~moving] = shapely.points(a[~moving])
    return _distances(parts, city_or_field)


def point_clearances(xy: ArrayLike, city_or_field: Any) -> NDArray[np.float64]:
    """Each point's exact distance [m] to the nearest obstacle (as :func:`nearest_obstacle` of it).

    ``xy`` is (N, 2) [m, local metres]; returns (N,) (inf without obstacles).

    Examples
    --------
    >>> import shapely, skyroute
    >>> field = skyroute.RiskField([skyroute.Unit(shapely.box(4, 4, 6, 6), 1.0)])
    >>> point_clearances([(0.0, 5.0), (5.0, 5.0)], field).tolist()
    [4.0, 0.0]
    """
    pts, _ = as_xy(xy, "xy")
    return _distances(shapely.points(pts), city_or_field)


# -- the check ------------------------------------------------------------------


def _area(obj: Any) -> tuple[Literal["circle", "box"], tuple[float, ...]] | None:
    radius = getattr(obj, "radius_m", None)
    has_origin = getattr(obj, "projection", None) is not None or getattr(obj, "center", None) is not None
    if radius is not None and has_origin:
        return "circle", (float(radius),)
    extent = getattr(obj, "extent", None)
    if extent is None and not isinstance(obj, RiskField):
        field = getattr(obj, "field", None)
        extent = getattr(field, "extent", None)
    if extent is None:
        return None
    return "box", tuple(float(v) for v in extent)


def area_geometry(city_or_field: Any) -> shapely.Polygon | None:
    """The area a map covers (its clip circle, else its extent) as a polygon [m], or None.

    The circle is a 256-gon circumscribing the clip circle (its vertices lie a
    little outside), so every point of the circle is inside it.
    """
    area = _area(city_or_field)
    if area is None:
        return None
    kind, params = area
    if kind == "circle":
        r = params[0] / math.cos(math.pi / 256)
        return shapely.Point(0.0, 0.0).buffer(r, quad_segs=64)
    return shapely.box(*params)


def _segment_of(w: NDArray[np.float64], p: NDArray[np.float64]) -> int:
    if len(w) < 2:
        return 0
    a, b = w[:-1], w[1:]
    ab = b - a
    denom = np.einsum("ij,ij->i", ab, ab)
    t = np.where(denom > 0, np.einsum("ij,ij->i", p - a, ab) / np.where(denom > 0, denom, 1.0), 0.0)
    q = a + np.clip(t, 0.0, 1.0)[:, None] * ab
    return int(np.argmin(np.hypot(*(q - p).T)))


def _outside(w: NDArray[np.float64], area: tuple[str, tuple[float, ...]]) -> Violation | None:
    kind, params = area
    line = shapely.LineString(w) if len(w) > 1 else shapely.Point(w[0])
    if kind == "circle":
        (r,) = params
        # the route is a polyline, so its farthest point from the centre is a vertex
        d = np.hypot(*w.T)
        k = int(np.argmax(d))
        excess = float(d[k] - r)
        if excess <= CLEARANCE_TOLERANCE_M + 1e-9 * r:
            return None
        return Violation(
            "outside_map",
            -1,
            "the map area",
            (float(w[k, 0]), float(w[k, 1])),
            excess,
            max(0, min(k, len(w) - 2)),
        )
    x0, y0, x1, y1 = params
    box = shapely.box(x0, y0, x1, y1)
    tol = CLEARANCE_TOLERANCE_M + 1e-9 * max(abs(v) for v in params)
    if box.buffer(tol, join_style="mitre").covers(line):
        return None
    d = shapely.distance(shapely.points(w), box)
    k = int(np.argmax(d))
    return Violation(
        "outside_map",
        -1,
        "the map area",
        (float(w[k, 0]), float(w[k, 1])),
        float(d[k]),
        max(0, min(k, len(w) - 2)),
    )


def verify_route(
    waypoints_xy: ArrayLike,
    city_or_field: Any,
    *,
    clearance_m: float | None = None,
    restrictions: Any = None,
    check_area: bool = True,
) -> RouteVerification:
    """Check a route exactly against the obstacles of its map.

    Parameters
    ----------
    waypoints_xy
        (K, 2) route waypoints in the map's local metres (K >= 1), as a
        planner returns them.
    city_or_field
        A :class:`~skyroute.CityMap` (checked against its blocking footprints
        exactly as read, and its restrictions), a saved build (anything with a
        ``field``; checked against the build's stored field geometry), or a
        :class:`~skyroute.RiskField` (its unit geometries).
    clearance_m
        Required distance [m] (>= 0) between the route and every obstacle.
        Default: the map's own ``clearance_m`` (the margin its field was
        grown by, see :func:`~skyroute.load_city`), else 0. Touching an
        obstacle is a violation even at 0.
    restrictions
        Extra no-fly geometry in the same local metres: shapely geometries,
        :class:`~skyroute.Unit`\\ s or a :class:`~skyroute.RiskField` (for
        example live geozones). Each is an obstacle of kind ``restriction``.
    check_area
        Also flag a route that leaves the area the map covers (its clip
        circle, else its extent): outside it, buildings are unknown.

    Returns
    -------
    RouteVerification
        The violations (empty when safe) and the route's exact minimum
        clearance. Call :meth:`RouteVerification.raise_for_violations` to
        turn a failure into an :class:`~skyroute.UnsafeRouteError`.

    Raises
    ------
    InvalidInputError
        For malformed waypoints, a negative or non-finite ``clearance_m``, or
        an object that is not a map.

    Notes
    -----
    Distances are shapely (GEOS) exact distances between the polyline and
    the obstacle geometries, found through an STRtree (cached per map, so
    repeated checks on one map cost a tree query each). The planner's
    decomposition is not consulted at all (BRIEF: "every route that leaves
    the library's user-facing paths has been checked against the exact
    blocking geometry of that map and airspace").

    Examples
    --------
    >>> import shapely
    >>> from skyroute import RiskField, Unit
    >>> field = RiskField([Unit(shapely.box(10, -5, 20, 5), 20.0, properties={"name": "Hall"})],
    ...                   extent=(0, -50, 50, 50))
    >>> verify_route([(0, 10), (30, 10)], field).min_clearance_m
    5.0
    >>> report = verify_route([(0, 0), (30, 0)], field)      # straight through the building
    >>> report.ok, report.violations[0].label, report.violations[0].distance_m
    (False, 'obstacle #0 (Hall)', 0.0)
    >>> verify_route([(0, 10), (30, 10)], field, clearance_m=6.0).ok
    False

    A 3D route over flight levels is checked by :func:`~skyroute.route.verify3d.verify_route_3d`
    (issue 24).
    """
    w, _ = as_xy(waypoints_xy, "waypoints_xy")
    if len(w) < 1:
        raise InvalidInputError("waypoints_xy must hold at least one point, got none")
    if clearance_m is None:
        clearance_m = float(getattr(city_or_field, "clearance_m", 0.0) or 0.0)
    if not is_number(clearance_m):
        raise InvalidInputError(f"clearance_m must be a number >= 0, got {clearance_m!r}")
    clearance = float(clearance_m)
    if not (math.isfinite(clearance) and clearance >= 0.0):
        raise InvalidInputError(f"clearance_m must be a finite number >= 0, got {clearance_m!r}")
    obs = _map_obstacles(city_or_field)
    geoms, kinds, labels = obs.geoms, obs.kinds, obs.labels
    tree = obs.tree
    extra_g, extra_k, extra_l = _extra_obstacles(restrictions)
    if extra_g:
        geoms = np.concatenate([geoms, np.array([*extra_g, None], dtype=object)[:-1]])
        kinds, labels = kinds + tuple(extra_k), labels + tuple(extra_l)
        tree = shapely.STRtree(geoms)
    line = _line(w)
    violations: list[Violation] = []
    min_clear, nearest = _nearest(line, geoms, labels, tree)
    if len(geoms):
        limit = max(0.0, clearance - CLEARANCE_TOLERANCE_M)
        if limit > 0.0:
            cand = tree.query(line, predicate="dwithin", distance=limit)
        else:
            cand = tree.query(line, predicate="intersects")
        if len(cand):
            cand = np.sort(cand)
            d = shapely.distance(line, geoms[cand])
            bad = (d <= 0.0) | (d < limit)
            for j, dj in zip(cand[bad], d[bad], strict=True):
                g = geoms[j]
                if dj <= 0.0:
                    inside = shapely.intersection(line, g)
                    p = shapely.get_coordinates(
                        shapely.point_on_surface(inside) if not inside.is_empty else line
                    )
                else:
                    p = shapely.get_coordinates(shapely.shortest_line(line, g))
                loc = np.asarray(p[0], dtype=float)
                violations.append(
                    Violation(
                        kinds[j],
                        int(j),
                        labels[j],
                        (float(loc[0]), float(loc[1])),
                        float(dj),
                        _segment_of(w, loc),
                    )
                )
            violations.sort(key=lambda v: (v.distance_m, v.index))
    if check_area:
        area = _area(city_or_field)
        if area is not None:
            out = _outside(w, area)
            if out is not None:
                violations.append(out)
    return RouteVerification(tuple(violations), min_clear, nearest, clearance, len(geoms))
