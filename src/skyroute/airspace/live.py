"""Live airspace: zones added and removed at run time without rebuilding the map.

:class:`LiveAirspace` holds a city map's static obstacles and a set of zones
(:class:`~skyroute.map.geozone.Zone`), a planned time and the operator's
authorisations. The zones that apply at that time and flight band are units of
the current risk field; every change (``add``, ``remove``, ``set_time``,
``set_authorisations``) patches the decomposition and the leaf graph in place of
a rebuild (:mod:`skyroute.decomposition.update`), and the result is identical to
a full rebuild of the same field (:meth:`LiveAirspace.rebuild` computes one, the
property tests compare them).

Coordinates: zones are WGS84 (lon, lat); the map, the decomposition, planning
and :meth:`LiveAirspace.check_route` use the map's local metres.

The API is small on purpose (the HTTP service builds on it)::

    live = LiveAirspace(city, min_cell_m=2.0, at="2026-12-20T10:00Z")
    live.add(zone)                      # -> the zone's identifier
    route = live.plan(start_xy, goal_xy)
    live.remove("TFR-42")
    live.check_route(route)             # -> RouteCheck: clear?, which zones, where

A LiveAirspace is not thread-safe: callers serialise updates (plans may run on a
:meth:`planner` obtained earlier; each update makes new immutable objects).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import logging
import math
import time
from collections.abc import Collection, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError, NoRouteError
from skyroute.decomposition.quadtree import DEFAULT_ZONES, Decomposition, decompose
from skyroute.decomposition.update import update_decomposition
from skyroute.field.risk_field import RiskField
from skyroute.field.unit import Unit, validate_repulsion
from skyroute.graph.adjacency import Adjacency, adjacency
from skyroute.graph.update import patch_adjacency
from skyroute.map.city_map import CityMap
from skyroute.map.geozone import Ground, Zone, parse_time
from skyroute.map.restriction import applicable_zones, local_shape, zone_unit
from skyroute.route.planner import Planner
from skyroute.route.route import Route

__all__ = ["LiveAirspace", "RouteCheck", "UpdateStats", "ZoneViolation"]

log = logging.getLogger(__name__)

_REBUILD_AFTER = 16
"""A time or authorisation change that switches more zones than this rebuilds instead of patching."""


@dataclass(frozen=True)
class ZoneViolation:
    """Where a route meets a zone.

    Attributes
    ----------
    zone
        The zone's identifier.
    restriction
        Its restriction; ``blocking`` says whether it closes the airspace for this operator.
    blocking
        True for PROHIBITED and unauthorised REQ_AUTHORISATION zones (a violation);
        False for CONDITIONAL zones (an advisory).
    entry_m
        (x, y) [m] of the first point of the route inside the zone.
    segment
        Index of the route segment (waypoint ``segment`` to ``segment + 1``) where it enters.
    length_m
        Length of the route inside the zone [m] (0 when it only touches the boundary).
    """

    zone: str
    restriction: str
    blocking: bool
    entry_m: tuple[float, float]
    segment: int
    length_m: float


@dataclass(frozen=True)
class RouteCheck:
    """Result of :meth:`LiveAirspace.check_route`: ``clear`` is False when a blocking zone is met."""

    clear: bool
    violations: tuple[ZoneViolation, ...]
    advisories: tuple[ZoneViolation, ...]
    at: dt.datetime

    @property
    def zones(self) -> tuple[str, ...]:
        """Identifiers of the blocking zones the route violates."""
        return tuple(v.zone for v in self.violations)

    def summary(self) -> str:
        if self.clear and not self.advisories:
            return f"route clears the airspace at {self.at.isoformat()}"
        lines = [f"route {'clears' if self.clear else 'VIOLATES'} the airspace at {self.at.isoformat()}"]
        for v in (*self.violations, *self.advisories):
            kind = "violates" if v.blocking else "crosses (conditional)"
            lines.append(
                f"  {kind} zone {v.zone!r} ({v.restriction}): enters at ({v.entry_m[0]:.1f}, "
                f"{v.entry_m[1]:.1f}) m on segment {v.segment}, {v.length_m:.1f} m inside"
            )
        return "\n".join(lines)


@dataclass(frozen=True)
class UpdateStats:
    """What the last update did: ``mode`` is "patch", "rebuild" or "none"."""

    mode: str
    changed: tuple[str, ...]
    seconds: float
    leaves_added: int
    leaves_removed: int
    cells_visited: int


def _first_entry(
    line: shapely.LineString, part: shapely.Geometry, w: NDArray[np.float64]
) -> tuple[float, float, int]:
    """(x, y, segment) of the first point of ``line`` that lies in ``part``."""
    coords = shapely.get_coordinates(part)
    if len(coords) == 0:
        return float(w[0, 0]), float(w[0, 1]), 0
    d = np.asarray(shapely.line_locate_point(line, shapely.points(coords)))
    j = int(np.argmin(d))
    s = float(d[j])
    seg_len = np.hypot(*np.diff(w, axis=0).T)
    seg = int(np.searchsorted(np.cumsum(seg_len), s, side="left")) if len(seg_len) else 0
    p = line.interpolate(s)
    return float(p.x), float(p.y), min(seg, max(len(w) - 2, 0))


class LiveAirspace:
    """A map with zones that come and go; plans against the current airspace.

    Parameters
    ----------
    city
        The map (its static buildings and restrictions). Needs a projection
        (not an RGeoJSON map): zones are placed with it.
    zones
        Initial zones (identifiers must be unique).
    at
        The planned time (ISO 8601 string or datetime; default: now, UTC).
    authorisations
        Identifiers of the REQ_AUTHORISATION zones the operator may enter.
    ground_amsl_m, ground_wgs84_m
        Ground elevation [m] above mean sea level / the WGS84 ellipsoid, needed by
        zones whose limits use those references.
    min_cell_m, max_cell_m, zone_bounds, bound
        Decomposition options (see :func:`skyroute.decompose`).
    repulsion
        Repulsion ``A`` [m^2] of obstacle zones (default 20, the building default).
    conditional_repulsion
        Repulsion [m^2] of CONDITIONAL zones (default: see :mod:`skyroute.map.restriction`).
    cost, risk
        Planner options (see :class:`skyroute.Planner`).

    Examples
    --------
    >>> import skyroute
    >>> from skyroute.airspace import LiveAirspace, read_zones
    >>> city = skyroute.load_city(skyroute.default_map_path(), altitude_m=20.0, radius_m=300.0)
    >>> live = LiveAirspace(city, min_cell_m=4.0, at="2026-12-20T10:00Z")
    >>> zone = read_zones({"type": "FeatureCollection", "features": [{"type": "Feature",
    ...     "properties": {"id": "crane", "radius_m": 40},
    ...     "geometry": {"type": "Point", "coordinates": [24.9445, 60.1716]}}]})[0]
    >>> live.add(zone)
    'crane'
    >>> live.active
    ('crane',)
    >>> live.check_route([(-100.0, 0.0), (100.0, 0.0)]).zones     # straight through the crane
    ('crane',)
    >>> live.remove("crane").identifier
    'crane'
    """

    def __init__(
        self,
        city: CityMap,
        *,
        zones: Iterable[Zone] = (),
        at: dt.datetime | str | None = None,
        authorisations: Collection[str] = (),
        ground_amsl_m: float | None = None,
        ground_wgs84_m: float | None = None,
        min_cell_m: float,
        max_cell_m: float = math.inf,
        zone_bounds: Sequence[float] = DEFAULT_ZONES,
        bound: Literal["exact", "paper"] = "exact",
        repulsion: ArrayLike = 20.0,
        conditional_repulsion: ArrayLike | None = None,
        cost: Any = "objective",
        risk: Literal["zone", "leaf"] = "zone",
    ) -> None:
        if not isinstance(city, CityMap):
            raise InvalidInputError(f"city must be a CityMap (from load_city), got {type(city).__name__}")
        if city.projection is None:
            raise InvalidInputError(
                f"{city.source}: an RGeoJSON map has no geographic reference, so zones cannot be placed on it"
            )
        if not (isinstance(min_cell_m, int | float) and math.isfinite(min_cell_m) and min_cell_m > 0):
            raise InvalidInputError(f"min_cell_m must be > 0, got {min_cell_m!r}")
        if not (isinstance(max_cell_m, int | float) and max_cell_m >= min_cell_m):
            raise InvalidInputError(f"max_cell_m must be >= min_cell_m ({min_cell_m!r}), got {max_cell_m!r}")
        self.city = city
        self._projection = city.projection
        self._ground = Ground(amsl_m=ground_amsl_m, wgs84_m=ground_wgs84_m)
        self._at = parse_time(at if at is not None else dt.datetime.now(dt.UTC), what="at")
        self._auth = frozenset(str(a) for a in authorisations)
        self._repulsion = validate_repulsion(repulsion)
        self._conditional = (
            None if conditional_repulsion is None else validate_repulsion(conditional_repulsion)
        )
        self._cost = cost
        self._risk = risk
        self._static = tuple(city.field.units)
        b = city.field.flat.origin
        self._origin = (float(b[0]), float(b[1]))
        self._opts: dict[str, Any] = {
            "extent": city.extent,
            "zones": tuple(zone_bounds),
            "min_cell_m": float(min_cell_m),
            "max_cell_m": float(max_cell_m),
            "bound": bound,
        }
        self._zones: dict[str, Zone] = {}
        self._units: dict[str, Unit] = {}  # active zones' units, in activation order
        self._shapes: dict[str, shapely.Geometry] = {}
        self.last_update = UpdateStats("none", (), 0.0, 0, 0, 0)
        self.version = 0
        self._planner: Planner | None = None
        for z in zones:
            self._register(z)
        for z in self._zones.values():
            u = self._unit_now(z)
            if u is not None:
                self._units[z.identifier] = u
        self._static_field = RiskField(
            self._static,
            extent=city.field.extent,
            metadata=city.field.metadata,
            origin=self._origin,
            tolerance=city.field.tolerance,
        )
        self._field = self._make_field()
        self._dec, self._adj = self._full()

    # -- state ---------------------------------------------------------------------
    @property
    def at(self) -> dt.datetime:
        """The planned time (UTC)."""
        return self._at

    @property
    def zones(self) -> tuple[Zone, ...]:
        """Every zone held, in order of addition (applying or not)."""
        return tuple(self._zones.values())

    @property
    def active(self) -> tuple[str, ...]:
        """Identifiers of the zones that are units of the current field (in force, in band, unauthorised)."""
        return tuple(self._units)

    @property
    def authorisations(self) -> frozenset[str]:
        return self._auth

    @property
    def field(self) -> RiskField:
        """The current risk field: the map's units, then one unit per active zone."""
        return self._field

    @property
    def decomposition(self) -> Decomposition:
        return self._dec

    @property
    def adjacency(self) -> Adjacency:
        return self._adj

    def zone(self, identifier: str) -> Zone:
        try:
            return self._zones[identifier]
        except KeyError:
            raise InvalidInputError(
                f"no zone {identifier!r} in this airspace (it holds {len(self._zones)} zones)"
            ) from None

    # -- helpers -------------------------------------------------------------------
    def _register(self, zone: Zone) -> None:
        if not isinstance(zone, Zone):
            raise InvalidInputError(f"expected a Zone, got {type(zone).__name__}")
        if zone.identifier in self._zones:
            raise InvalidInputError(f"zone {zone.identifier!r} is already in this airspace; remove it first")
        self._zones[zone.identifier] = zone

    def _unit_now(self, zone: Zone) -> Unit | None:
        band = self.city.band_m or 0.0
        hit = applicable_zones(
            [zone], at=self._at, altitude_m=self.city.altitude_m, band_m=band, ground=self._ground
        )
        if not hit:
            return None
        return zone_unit(
            zone,
            self._projection,
            volumes=hit[0][1],
            authorisations=self._auth,
            repulsion=self._repulsion,
            conditional_repulsion=self._conditional,
        )

    def _make_field(self) -> RiskField:
        # the map's units are flattened once; each change flattens only the zones' units
        return self._static_field.extended(list(self._units.values()))

    def _full(self) -> tuple[Decomposition, Adjacency]:
        dec = decompose(self._field, **self._opts)
        return dec, adjacency(dec)

    def rebuild(self) -> tuple[Decomposition, Adjacency]:
        """A full rebuild of the current field (the reference the patches must equal); state unchanged."""
        return self._full()

    def _apply(self, target: dict[str, Unit], changed: list[str]) -> None:
        """Move from the current active units to ``target``, by patches (or a rebuild if many)."""
        t0 = time.perf_counter()
        removals = [i for i in self._units if i not in target]
        additions = [i for i in target if i not in self._units]
        n = len(removals) + len(additions)
        if n == 0:
            self.last_update = UpdateStats("none", tuple(changed), time.perf_counter() - t0, 0, 0, 0)
            return
        added_leaves = removed_leaves = visited = 0
        if n > _REBUILD_AFTER:
            self._units = dict(target)
            self._field = self._make_field()
            old = len(self._dec)
            self._dec, self._adj = self._full()
            mode = "rebuild"
            removed_leaves, added_leaves = old, len(self._dec)
        else:
            mode = "patch"
            for ident in removals:
                old_field = self._field
                idx = len(self._static) + list(self._units).index(ident)
                del self._units[ident]
                self._field = self._make_field()
                p = update_decomposition(self._dec, self._field, removed=idx, old_field=old_field)
                self._adj = patch_adjacency(self._adj, p)
                self._dec = p.decomposition
                added_leaves += len(p.added)
                removed_leaves += int((p.kept < 0).sum())
                visited += p.visited
            for ident in additions:
                self._units[ident] = target[ident]
                self._field = self._make_field()
                p = update_decomposition(self._dec, self._field, added=len(self._field) - 1)
                self._adj = patch_adjacency(self._adj, p)
                self._dec = p.decomposition
                added_leaves += len(p.added)
                removed_leaves += int((p.kept < 0).sum())
                visited += p.visited
            # keep the unit order of a fresh start (activation order = target order)
        self._shapes = {k: v for k, v in self._shapes.items() if k in self._units}
        self._planner = None
        self.version += 1
        self.last_update = UpdateStats(
            mode, tuple(changed), time.perf_counter() - t0, added_leaves, removed_leaves, visited
        )
        log.info(
            "airspace update (%s) %s: +%d/-%d leaves in %.1f ms",
            mode,
            ", ".join(changed),
            added_leaves,
            removed_leaves,
            1e3 * self.last_update.seconds,
        )

    def _target(self) -> dict[str, Unit]:
        """The active units for the current time and authorisations (current ones first, in order)."""
        want: dict[str, Unit] = {}
        for ident, z in self._zones.items():
            u = self._unit_now(z)
            if u is not None:
                want[ident] = self._units.get(ident, u)
        keep = {i: want[i] for i in self._units if i in want}
        keep.update({i: u for i, u in want.items() if i not in keep})
        return keep

    # -- updates -------------------------------------------------------------------
    def add(self, zone: Zone) -> str:
        """Add a zone; returns its identifier. If it applies now, the airspace is patched.

        Raises
        ------
        InvalidInputError
            If a zone with that identifier is already held, or it cannot be placed
            (an AMSL limit without ``ground_amsl_m``, a shape with no area).
        """
        self._register(zone)
        try:
            u = self._unit_now(zone)
        except InvalidInputError:
            del self._zones[zone.identifier]
            raise
        target = dict(self._units)
        if u is not None:
            target[zone.identifier] = u
        self._apply(target, [zone.identifier])
        return zone.identifier

    def add_many(self, zones: Iterable[Zone]) -> list[str]:
        """Add several zones in one update (patched in turn, or one rebuild if many); returns their ids.

        Raises
        ------
        InvalidInputError
            As :meth:`add`; then none of them is added.
        """
        zones = list(zones)
        registered: list[str] = []
        target = dict(self._units)
        try:
            for zone in zones:
                self._register(zone)
                registered.append(zone.identifier)
                u = self._unit_now(zone)
                if u is not None:
                    target[zone.identifier] = u
        except InvalidInputError:
            for ident in registered:
                del self._zones[ident]
            raise
        self._apply(target, registered)
        return registered

    @contextlib.contextmanager
    def trial(self) -> Iterator[LiveAirspace]:
        """Changes made inside ``with live.trial():`` are undone on leaving it, at no cost.

        The decomposition, graph and field are immutable values, so leaving restores the
        ones held on entering (no patch back); :attr:`version` is restored too. For what-if
        planning (deconfliction tries obstacles and drops them again).
        """
        saved = (
            dict(self._zones), dict(self._units), dict(self._shapes), self._field, self._dec, self._adj,
            self._planner, self.version, self.last_update, self._at, self._auth,
        )  # fmt: skip
        try:
            yield self
        finally:
            (
                self._zones,
                self._units,
                self._shapes,
                self._field,
                self._dec,
                self._adj,
                self._planner,
                self.version,
                self.last_update,
                self._at,
                self._auth,
            ) = saved

    def remove(self, identifier: str) -> Zone:
        """Remove a zone by identifier and return it.

        Raises
        ------
        InvalidInputError
            If no zone has that identifier.
        """
        zone = self.zone(identifier)
        target = {i: u for i, u in self._units.items() if i != identifier}
        del self._zones[identifier]
        self._apply(target, [identifier])
        return zone

    def set_time(self, at: dt.datetime | str) -> tuple[str, ...]:
        """Move the planned time; returns the identifiers of the zones that switched on or off."""
        self._at = parse_time(at, what="at")
        return self._switch()

    def set_authorisations(self, authorisations: Collection[str]) -> tuple[str, ...]:
        """Replace the operator's authorisations; returns the zones that switched on or off."""
        self._auth = frozenset(str(a) for a in authorisations)
        return self._switch()

    def _switch(self) -> tuple[str, ...]:
        target = self._target()
        changed = tuple(sorted(set(target) ^ set(self._units)))
        self._apply(target, list(changed))
        return changed

    # -- planning ------------------------------------------------------------------
    def planner(self) -> Planner:
        """A planner over the current decomposition (cached until the next update)."""
        if self._planner is None:
            self._planner = Planner(
                self._dec, cost=self._cost, risk=self._risk, field=self._field, adjacency=self._adj
            )
        return self._planner

    def plan(self, start: ArrayLike, goal: ArrayLike, **options: Any) -> Route:
        """Plan from ``start`` to ``goal`` (x, y) [m] against the current airspace, then check it.

        ``options`` go to :meth:`skyroute.Planner.plan`.

        Raises
        ------
        NoRouteError
            If no route exists, or (never expected) the planned route fails the
            exact zone check; the message names the zones.
        """
        route = self.planner().plan(start, goal, **options)
        check = self.check_route(route)
        if not check.clear:
            raise NoRouteError(f"planned route fails the zone check: {check.summary()}")
        return route

    def zone_shape(self, identifier: str) -> shapely.Geometry:
        """The local shape [m] of an active zone (the geometry of its obstacle)."""
        if identifier not in self._shapes:
            z = self.zone(identifier)
            band = self.city.band_m or 0.0
            hit = applicable_zones(
                [z], at=self._at, altitude_m=self.city.altitude_m, band_m=band, ground=self._ground
            )
            vols = hit[0][1] if hit else z.volumes
            self._shapes[identifier] = local_shape(z, self._projection, volumes=vols)
        return self._shapes[identifier]

    def check_route(self, route: Route | ArrayLike) -> RouteCheck:
        """Does a route (local metres) still clear the current airspace? Which zones does it meet, where?

        Exact (shapely) against the zones' local shapes; blocking zones are
        violations, CONDITIONAL zones advisories. Static buildings are not checked
        here (see :func:`skyroute.route_collides`).
        """
        w = np.asarray(route.waypoints if isinstance(route, Route) else route, dtype=np.float64)
        if w.ndim != 2 or w.shape[1] != 2 or len(w) < 1 or not np.isfinite(w).all():
            raise InvalidInputError(f"route must be (K, 2) finite waypoints [m], got shape {w.shape}")
        line = shapely.LineString(w) if len(w) > 1 else shapely.Point(w[0])
        violations: list[ZoneViolation] = []
        advisories: list[ZoneViolation] = []
        for ident, unit in self._units.items():
            z = self._zones[ident]
            shape = self.zone_shape(ident)
            if not shape.intersects(line):
                continue
            inside = shape.intersection(line)
            length = float(inside.length)
            if isinstance(line, shapely.LineString):
                x, y, seg = _first_entry(line, inside, w)
            else:
                x, y, seg = float(w[0, 0]), float(w[0, 1]), 0
            blocking = not unit.properties.get("soft", False)
            v = ZoneViolation(ident, z.restriction, blocking, (x, y), seg, length)
            (violations if blocking else advisories).append(v)
        return RouteCheck(not violations, tuple(violations), tuple(advisories), self._at)

    def __repr__(self) -> str:
        return (
            f"LiveAirspace({self.city.name or self.city.source.name!r}, {len(self._zones)} zones, "
            f"{len(self._units)} active at {self._at.isoformat()}, {len(self._dec)} leaves)"
        )
