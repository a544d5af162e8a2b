"""Live no-fly zones of a served map: added and removed while the service runs.

A served building map holds a :class:`LiveZones`: the zones posted to the
service, applied to a :class:`~skyroute.airspace.LiveAirspace` (built on the
first change: it patches the decomposition instead of rebuilding it). Every
change makes a new immutable :class:`AirspaceView` (decomposition, risk field,
the exact shapes of the blocking zones, planners); a plan takes the current
view once and plans, verifies and measures against it alone, so a plan running
while a zone is added sees the airspace before the change or after it, never a
mix. Changes are serialised by a lock; a plan that starts after a change returns
plans around the new zone and is verified against its exact shape.

With several service processes (``skyroute serve --workers N``) the posted zone
documents live in a :class:`ZoneStore` file shared by the processes (written
atomically under an ``fcntl`` lock); each process brings its airspace up to date
with the file before it plans (one ``stat`` per plan when nothing changed).

Zones are documents :func:`skyroute.map.geozone_file.read_zones` reads (GeoJSON
no-fly areas, ED-269, ED-318), in WGS84 (lon, lat); planning uses the map's
local metres. Zones apply at the time of the last change (UTC), re-evaluated at
most once a second while zones with time limits are held.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as dt
import fcntl
import json
import logging
import os
import re
import threading
import time
from collections import OrderedDict
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError, SkyrouteError
from skyroute.build import SavedBuild
from skyroute.common.atomic import atomic_write_text
from skyroute.decomposition.quadtree import Decomposition
from skyroute.field.risk_field import RiskField
from skyroute.field.unit import Unit
from skyroute.graph.adjacency import Adjacency
from skyroute.map.city_map import CityMap
from skyroute.map.geozone import Zone
from skyroute.map.geozone_file import read_zones
from skyroute.route.planner import Planner
from skyroute.route.verify import RouteVerification, verify_route

__all__ = [
    "AirspaceView",
    "LiveZones",
    "UnknownZoneError",
    "ZoneConflictError",
    "ZoneInputError",
    "ZoneStore",
    "ZonesUnavailableError",
]

log = logging.getLogger(__name__)

_PLANNER_CACHE = 8  # planners kept per view (one per distinct risk weight)
_REFRESH_S = 1.0  # how often time-limited zones are re-evaluated [s]
_WHERE = re.compile(r"\(([A-Za-z_][\w.\[\] ]*)\)")


class ZoneInputError(InvalidInputError):
    """A posted zone document is unusable; ``errors`` holds ``(field, message)`` pairs."""

    def __init__(self, message: str, errors: Sequence[tuple[str, str]]) -> None:
        super().__init__(message)
        self.errors = list(errors)


class ZoneConflictError(SkyrouteError):
    """A posted zone has the identifier of a zone already held."""


class UnknownZoneError(SkyrouteError):
    """No zone has the identifier asked for."""


class ZonesUnavailableError(SkyrouteError):
    """The map cannot take live zones (a saved build, or a map without geographic reference)."""


# -- the shared record of posted zones ----------------------------------------------------------
class ZoneStore:
    """The zone documents posted to a service: in memory, or in a file shared by processes.

    Parameters
    ----------
    path
        JSON file ``{"version": n, "entries": [{"doc": <zone document>, "ids": [...]}]}``
        shared by the service's processes; None keeps the record in this process.

    Notes
    -----
    Writers hold an exclusive ``fcntl`` lock on ``PATH.lock`` while they read, check
    and replace the file (atomically); readers compare the file's identity
    (inode, size, modification time) with the one they last applied.

    Examples
    --------
    >>> store = ZoneStore("zones.json")
    >>> store.read(), store.stamp()                 # nothing recorded yet
    ((0, []), None)
    >>> with store.locked():
    ...     store.write(1, [{"doc": {"type": "FeatureCollection", "features": []}, "ids": ["crane"]}])
    >>> version, entries = ZoneStore("zones.json").read()   # as another process sees it
    >>> version, entries[0]["ids"]
    (1, ['crane'])
    """

    def __init__(self, path: str | os.PathLike[str] | None = None) -> None:
        self.path = None if path is None else Path(path)
        self._entries: list[dict[str, Any]] = []
        self._version = 0
        self._mutex = threading.Lock()
        if self.path is not None and not self.path.parent.is_dir():
            raise InvalidInputError(f"zone store {self.path}: the folder {self.path.parent} does not exist")

    def stamp(self) -> Any:
        """Changes whenever the record changes (cheap: one ``stat`` for a file)."""
        if self.path is None:
            return self._version
        try:
            st = os.stat(self.path)
        except FileNotFoundError:
            return None
        return (st.st_ino, st.st_size, st.st_mtime_ns)

    @contextlib.contextmanager
    def locked(self) -> Iterator[None]:
        """Exclusive access for a read-check-write sequence (across processes for a file)."""
        with self._mutex:
            if self.path is None:
                yield
                return
            with open(self.path.with_name(self.path.name + ".lock"), "a") as fh:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
                try:
                    yield
                finally:
                    fcntl.flock(fh.fileno(), fcntl.LOCK_UN)

    def read(self) -> tuple[int, list[dict[str, Any]]]:
        """(version, entries) as recorded now."""
        if self.path is None:
            return self._version, [dict(e) for e in self._entries]
        try:
            doc = json.loads(self.path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            return 0, []
        except (OSError, ValueError) as exc:
            raise SkyrouteError(f"zone store {self.path} cannot be read: {exc}") from exc
        return int(doc.get("version", 0)), list(doc.get("entries", []))

    def write(self, version: int, entries: list[dict[str, Any]]) -> None:
        """Record a new state (call inside :meth:`locked`)."""
        if self.path is None:
            self._version, self._entries = version, [dict(e) for e in entries]
            return
        text = json.dumps({"version": version, "entries": entries}, ensure_ascii=False, allow_nan=False)
        atomic_write_text(self.path, text)


# -- one immutable state of the airspace ---------------------------------------------------------
@dataclass(frozen=True, eq=False)
class AirspaceView:
    """The airspace a plan sees: decomposition, field and the exact shapes of the blocking zones.

    Attributes
    ----------
    version
        Number of zone changes applied (0: the map as loaded).
    decomposition, field
        What the planners search and measure (local metres); the field holds the
        map's units and one unit per applying zone.
    blocking
        The applying blocking zones as a field of their exact shapes (local
        metres; unit property ``id`` = the zone's identifier), or None.
    zones
        Identifiers of the zones that apply (blocking or conditional).
    at
        The time the zones were evaluated at (UTC), or None before any zone.
    adjacency
        The decomposition's leaf adjacency when already known (the live
        airspace patches it), else None (each planner builds it).
    build
        The saved build whose decomposition this view plans on, or None: its landmarks go to
        the planners they serve (:meth:`~skyroute.build.SavedBuild.landmarks_for`).
    """

    version: int
    decomposition: Decomposition
    field: RiskField
    blocking: RiskField | None = None
    zones: tuple[str, ...] = ()
    at: dt.datetime | None = None
    adjacency: Adjacency | None = None
    build: SavedBuild | None = dataclasses.field(default=None, repr=False)
    _planners: OrderedDict[float, Planner] = dataclasses.field(default_factory=OrderedDict, repr=False)
    _maps: dict[int, Any] = dataclasses.field(default_factory=dict, repr=False)
    _lock: threading.Lock = dataclasses.field(default_factory=threading.Lock, repr=False)

    def __post_init__(self) -> None:
        if self.build is not None and self.build.decomposition is not self.decomposition:
            raise InvalidInputError("build must be the saved build whose decomposition the view holds")

    def planner(self, risk_weight: float) -> Planner:
        """``Planner(decomposition, risk_weight=w, field=field)``, built once per weight (LRU of 8).

        With ``build``, its landmarks when they are for ``w``, as ``skyroute plan`` on the build.
        """
        w = float(risk_weight)
        with self._lock:
            p = self._planners.get(w)
            if p is not None:
                self._planners.move_to_end(w)
                return p
        lm = self.build.landmarks_for(w) if self.build is not None else None
        p = Planner(
            self.decomposition, risk_weight=w, field=self.field, adjacency=self.adjacency, landmarks=lm
        )
        with self._lock:
            self._planners[w] = p
            while len(self._planners) > _PLANNER_CACHE:
                self._planners.popitem(last=False)
        return p

    def metrics_map(self, geo: Any) -> Any:
        """What :func:`~skyroute.evaluate_route` measures a route on: the map, with this view's field.

        The map itself while no zone applies (its exact obstacles give the clearance, as
        ``skyroute plan``); with zones, a copy of a :class:`~skyroute.CityMap` holding the
        field with their units (built once per view).
        """
        if self.field is getattr(geo, "field", None) or not isinstance(geo, CityMap):
            return geo
        with self._lock:
            m = self._maps.get(id(geo))
            if m is None:
                m = self._maps[id(geo)] = dataclasses.replace(geo, field=self.field)
            return m

    def verify(
        self, waypoints_m: NDArray[np.float64], geo: Any, *, check_area: bool = True
    ) -> RouteVerification:
        """:func:`~skyroute.route.verify.verify_route` against the map, then against the blocking zones.

        The map's obstacles need its clearance; a zone must not be touched (its shape
        is the zone itself, as :meth:`skyroute.airspace.LiveAirspace.check_route` checks).
        """
        report = verify_route(waypoints_m, geo, check_area=check_area)
        if self.blocking is None:
            return report
        zones = verify_route(waypoints_m, self.blocking, clearance_m=0.0, check_area=False)
        violations = tuple(
            sorted(
                (*report.violations, *zones.violations), key=lambda v: (v.kind == "outside_map", v.distance_m)
            )
        )
        nearest = report if report.min_clearance_m <= zones.min_clearance_m else zones
        return RouteVerification(
            violations,
            nearest.min_clearance_m,
            nearest.nearest,
            report.clearance_m,
            report.obstacles + zones.obstacles,
        )


def _fields_of(exc: InvalidInputError) -> list[tuple[str, str]]:
    """``(field, message)`` pairs of a zone reader's problems: ``features[0].properties.start`` ->
    ``features.0.properties.start``."""
    out = []
    for p in exc.problems or (str(exc),):
        m = _WHERE.search(p)
        where = m.group(1).replace("top level.", "").replace("top level", "") if m else ""
        where = re.sub(r"\[(\d+)\]", r".\1", where).strip(". ") or "body"
        out.append((where, p))
    return out


def _volume(v: Any) -> dict[str, Any]:
    ground = v.lower.value_m in (None, 0.0) and v.lower.reference == "AGL"
    out: dict[str, Any] = {"lower": "ground" if ground else v.lower.describe(), "upper": v.upper.describe()}
    if v.circle:
        out["circle"] = {"center": [v.circle[0], v.circle[1]], "radius_m": v.circle[2]}
    return out


def _zone_feature(zone: Zone, *, applies: bool, blocking: bool) -> dict[str, Any]:
    """A zone as a GeoJSON Feature (lon, lat): the union of its volumes' shapes and its facts."""
    shape = shapely.union_all([v.shape for v in zone.volumes])
    props: dict[str, Any] = {
        "id": zone.identifier,
        "name": zone.name,
        "restriction": zone.restriction,
        "applies": applies,
        "blocking": blocking,
        "time": zone.describe_time(),
        "volumes": [_volume(v) for v in zone.volumes],
    }
    return {
        "type": "Feature",
        "id": zone.identifier,
        "properties": props,
        "geometry": shapely.geometry.mapping(shapely.set_precision(shape, 1e-7)),
    }


class LiveZones:
    """The live zones of one served building map (thread-safe).

    Parameters
    ----------
    city
        The map as loaded (a :class:`~skyroute.CityMap` with a projection).
    decomposition
        Its decomposition: the airspace until the first zone arrives; the live
        airspace is decomposed with the same options.
    store
        Where posted zones are recorded (default: in this process).
    """

    def __init__(self, city: Any, decomposition: Decomposition, *, store: ZoneStore | None = None) -> None:
        if not isinstance(city, CityMap) or city.projection is None:
            raise ZonesUnavailableError(
                "live zones need a building map with a geographic reference (not a saved build or an "
                "RGeoJSON field): serve the map file itself"
            )
        self.city = city
        self.store = store if store is not None else ZoneStore()
        self._base = decomposition
        self._lock = threading.RLock()
        self._live: Any = None  # LiveAirspace, built on the first change
        self._view = AirspaceView(0, decomposition, city.field)
        self._stamp: Any = self.store.stamp()
        self._version = 0
        self._refreshed = 0.0
        if self._stamp is not None and self.store.read()[1]:
            with self._lock:
                self._sync()

    # -- the current view ---------------------------------------------------------------------
    def view(self) -> AirspaceView:
        """The current airspace (brought up to date with the store and the clock first)."""
        if self.store.stamp() != self._stamp:
            with self._lock:
                self._sync()
        elif self._live is not None and time.monotonic() - self._refreshed > _REFRESH_S:
            with self._lock:
                if any(not z.permanent for z in self._live.zones):
                    self._retime()
                self._refreshed = time.monotonic()
        return self._view

    def held(self) -> tuple[AirspaceView, tuple[Any, ...], dt.datetime | None]:
        """(the current view, the zones held, the time they apply at): one consistent snapshot.

        For planners that apply the zones themselves (3D routes over flight levels, which take
        each zone's vertical band: :mod:`skyroute.serve.levels`); ``()`` and None before any zone.
        """
        with self._lock:
            view = self.view()
            if self._live is None:
                return view, (), None
            return view, tuple(self._live.zones), self._live.at

    @contextlib.contextmanager
    def airspace(self) -> Iterator[Any]:
        """The :class:`~skyroute.airspace.LiveAirspace` itself, up to date, held under the zones' lock.

        For what-if planning (deconfliction adds obstacles inside ``live.trial()`` and drops
        them again): views are made only under the lock, so no plan ever sees those obstacles.
        """
        with self._lock:
            live = self._ensure_live()
            self.view()
            yield live

    def _retime(self) -> None:
        before = self._live.version
        self._live.set_time(dt.datetime.now(dt.UTC))
        if self._live.version != before:
            self._view = self._make_view(self._version)

    def _ensure_live(self) -> Any:
        if self._live is None:
            from skyroute.airspace import LiveAirspace

            dec = self._base
            t0 = time.perf_counter()
            self._live = LiveAirspace(
                self.city,
                at=dt.datetime.now(dt.UTC),
                min_cell_m=dec.min_cell_m,
                max_cell_m=dec.max_cell_m,
                zone_bounds=dec.zone_bounds,
                bound=dec.bound,  # type: ignore[arg-type]
            )
            log.info(
                "live airspace ready in %.2f s (%d leaves)",
                time.perf_counter() - t0,
                len(self._live.decomposition),
            )
        return self._live

    def _make_view(self, version: int) -> AirspaceView:
        live = self._live
        units = []
        for ident in live.active:
            unit = live.field.units[len(self.city.field.units) + list(live.active).index(ident)]
            if unit.properties.get("soft"):
                continue
            z = live.zone(ident)
            props = {"restriction": True, "id": ident, "name": z.name, "zone_restriction": z.restriction}
            units.append(Unit(live.zone_shape(ident), unit.repulsion, properties=props))
        blocking = RiskField(units, extent=self.city.field.extent) if units else None
        return AirspaceView(
            version, live.decomposition, live.field, blocking, tuple(live.active), live.at, live.adjacency
        )

    def _sync(self) -> None:
        """Bring the live airspace to the store's record (call with the lock held)."""
        stamp = self.store.stamp()
        version, entries = self.store.read()
        if version != self._version:
            want = [i for e in entries for i in e["ids"]]
            if self._live is not None or want:
                live = self._ensure_live()
                live.set_time(dt.datetime.now(dt.UTC))
                have = {z.identifier for z in live.zones}
                for ident in have - set(want):
                    live.remove(ident)
                for e in entries:
                    missing = [i for i in e["ids"] if i not in have]
                    if missing:
                        for z in read_zones(e["doc"]):
                            if z.identifier in missing:
                                live.add(z)
                self._view = self._make_view(version)
                self._refreshed = time.monotonic()
                log.info(
                    "airspace synchronised with the zone store: version %d, %d zones", version, len(want)
                )
        self._version, self._stamp = version, stamp

    # -- changes ------------------------------------------------------------------------------
    def add(self, doc: Any, *, warm_risk_weight: float | None = None) -> dict[str, Any]:
        """Add the zones of a zone document (GeoJSON, ED-269 or ED-318; lon, lat).

        Returns ``{"version", "at", "zones": [Feature...]}`` describing each added zone.

        Raises
        ------
        ZoneInputError
            For an unreadable document or a zone that cannot be placed on the map;
            ``errors`` names each field.
        ZoneConflictError
            When a zone's identifier is already held (nothing is added).
        """
        if not isinstance(doc, Mapping | list):
            raise ZoneInputError(
                "the body must be a zone document (a JSON object)", [("body", "not an object")]
            )
        try:
            zones = read_zones(doc)  # type: ignore[arg-type]
        except InvalidInputError as exc:
            text = str(exc).replace("<dict>: invalid zone file", "invalid zone document", 1)
            raise ZoneInputError(text, _fields_of(exc)) from exc
        if not zones:
            raise ZoneInputError("the zone document holds no zone", [("features", "no zone given")])
        with self._lock, self.store.locked():
            self._sync()
            live = self._ensure_live()
            held = {z.identifier for z in live.zones}
            clash = [z.identifier for z in zones if z.identifier in held]
            if clash:
                raise ZoneConflictError(
                    f"zone {clash[0]!r} is already in the airspace; delete it first "
                    f"(DELETE .../zones/{clash[0]})"
                )
            added: list[str] = []
            try:
                for z in zones:
                    live.add(z)
                    added.append(z.identifier)
            except InvalidInputError as exc:
                for ident in added:
                    live.remove(ident)
                raise ZoneInputError(str(exc), [(f"zone {zones[len(added)].identifier}", str(exc))]) from exc
            version, entries = self.store.read()
            entries.append({"doc": doc, "ids": added})
            self.store.write(version + 1, entries)
            self._version, self._stamp = version + 1, self.store.stamp()
            self._view = self._make_view(self._version)
            if warm_risk_weight is not None:
                self._view.planner(warm_risk_weight)
            return self._describe(added)

    def remove(self, identifier: str, *, warm_risk_weight: float | None = None) -> dict[str, Any]:
        """Remove a zone by identifier; returns ``{"version", "at", "zones": [its Feature]}``.

        Raises
        ------
        UnknownZoneError
            When no zone has that identifier.
        """
        with self._lock, self.store.locked():
            self._sync()
            live = self._live
            if live is None or identifier not in {z.identifier for z in live.zones}:
                raise UnknownZoneError(f"no zone {identifier!r} in this map's airspace")
            desc = self._describe([identifier])
            live.remove(identifier)
            version, entries = self.store.read()
            for e in entries:
                e["ids"] = [i for i in e["ids"] if i != identifier]
            self.store.write(version + 1, [e for e in entries if e["ids"]])
            self._version, self._stamp = version + 1, self.store.stamp()
            self._view = self._make_view(self._version)
            if warm_risk_weight is not None:
                self._view.planner(warm_risk_weight)
            desc["version"] = self._version
            return desc

    def _describe(self, idents: Sequence[str]) -> dict[str, Any]:
        live = self._live
        active = set(live.active) if live is not None else set()
        feats = []
        for ident in idents:
            z = live.zone(ident)
            feats.append(_zone_feature(z, applies=ident in active, blocking=z.blocks(live.authorisations)))
        at = live.at.isoformat() if live is not None else None
        return {"version": self._version, "at": at, "zones": feats}

    def listing(self) -> dict[str, Any]:
        """Every zone held, as a GeoJSON FeatureCollection (lon, lat) with ``version`` and ``at``."""
        self.view()
        with self._lock:
            live = self._live
            idents = [z.identifier for z in live.zones] if live is not None else []
            d = self._describe(idents)
        return {"type": "FeatureCollection", "version": d["version"], "at": d["at"], "features": d["zones"]}
