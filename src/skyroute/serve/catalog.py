"""The maps a service plans on, and verified planning on one of them.

A :class:`ServedMap` holds a loaded map (a CityMap or a saved build), its
decomposition and its planners (one per risk weight asked for, built once and
cached). :meth:`ServedMap.plan` takes WGS84 (lon, lat) points, plans in the
map's local metres with the library's default objective (the same
:class:`~skyroute.Planner` as ``skyroute plan``, so the service and the CLI give
the same route for the same request), verifies the route with
:func:`skyroute.route.verify.verify_route` against the exact blocking geometry
of the map (its blocking footprints and no-fly restrictions) and refuses a
route that fails, then returns the route in (lon, lat) with its metrics.
"""

from __future__ import annotations

import json
import logging
import math
import re
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

import skyroute
from skyroute._errors import InvalidInputError, NoRouteError, SkyrouteError
from skyroute.build import SavedBuild
from skyroute.decomposition import Decomposition
from skyroute.graph.cost import DEFAULT_RISK_WEIGHT
from skyroute.map.city_map import CityMap
from skyroute.map.level import FlightLevels
from skyroute.route.checked import LONLAT_DECIMALS, CheckedRoute, checked_route
from skyroute.route.verify import RouteVerification, verify_route
from skyroute.serve.zones import AirspaceView, LiveZones, ZoneStore, ZonesUnavailableError
from skyroute.web import layers

__all__ = [
    "DEFAULT_CRUISE_SPEED_M_S",
    "DEFAULT_RISK_WEIGHT",
    "ROUTE_DECIMALS",
    "MapCatalog",
    "PlannedRoute",
    "PointError",
    "RouteVerificationError",
    "ServedMap",
]

log = logging.getLogger(__name__)

ROUTE_DECIMALS = LONLAT_DECIMALS
"""Decimals of the (lon, lat) [degrees] of returned routes (about 1 mm, as ``skyroute plan`` writes);
the rounded waypoints are the ones verified."""
DEFAULT_CRUISE_SPEED_M_S = 15.0
"""Cruise speed [m/s] used for the flight time estimate (QGroundControl's default)."""
_PLANNER_CACHE = 8  # planners kept per map (one per distinct risk weight)
_ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


class PointError(InvalidInputError):
    """A request point is unusable; ``field`` names it (``from``, ``to``, ``via.2``).

    ``message`` is what is wrong with it; ``point`` is ``field`` too, and the other
    point fields of :class:`~skyroute.InvalidInputError` (``point_index``, ``reason``,
    ``obstacle``, ...) say more when known.
    """

    def __init__(self, field_name: str, message: str, **fields: Any) -> None:
        self.field = field_name
        super().__init__(f"{field_name}: {message}", point=field_name, detail=message, **fields)
        self.message = message


class RouteVerificationError(SkyrouteError):
    """A planned route touches the map's blocking geometry; it is never returned.

    ``report`` is the :class:`~skyroute.route.verify.RouteVerification` (which building,
    restriction or zone, where), when known.
    """

    def __init__(self, message: str, *, report: RouteVerification | None = None) -> None:
        self.report = report
        super().__init__(message)


@dataclass(frozen=True, eq=False)
class PlannedRoute:
    """A verified route: waypoints in local metres and in (lon, lat), metrics and properties.

    ``intent`` is, for a deconflicted route planned with the ground's W84 height, its own F3548
    ``OperationalIntentDetails`` (JSON: the volumes of the route as checked, W84 altitudes).
    """

    waypoints_m: NDArray[np.float64]
    waypoints_lonlat: NDArray[np.float64]
    altitude_m: float
    properties: dict[str, Any]
    intent: dict[str, Any] | None = None

    def feature(self) -> dict[str, Any]:
        """RFC 7946 GeoJSON Feature, as ``skyroute plan`` writes it (:func:`skyroute.export.route_geojson`).

        A LineString of [lon, lat] (RFC 7946's third coordinate is a height above the
        WGS 84 ellipsoid, unknown here); the altitude above ground is ``properties["altitude_m"]``.
        """
        from skyroute.export import route_geojson

        props = dict(self.properties)
        if math.isfinite(self.altitude_m) and self.altitude_m > 0:
            name = str(props.pop("name", "skyroute route"))
            return route_geojson(
                self.waypoints_lonlat, altitude_m=self.altitude_m, properties=props, name=name
            )
        coords = [[float(lon), float(lat)] for lon, lat in self.waypoints_lonlat]
        return {
            "type": "Feature",
            "properties": props,
            "geometry": {"type": "LineString", "coordinates": coords},
        }


@dataclass(eq=False)
class ServedMap:
    """One map of the service (mutable only in its planner cache, which is locked).

    Parameters
    ----------
    map_id
        URL-safe id (letters, digits, ``_.-``; at most 64 characters).
    geo
        A :class:`~skyroute.CityMap` or a saved build; must have a geographic
        reference (``to_local`` / ``to_lonlat``).
    decomposition
        Its decomposition (local metres).
    name
        Display name.
    zone_store
        Where live zones posted to this map are recorded (default: in this
        process; a file for several service processes). Live zones need a
        :class:`~skyroute.CityMap`; a saved build takes none.
    levels
        The map's flight levels [m above ground] (``skyroute serve --levels``), or None: a
        request that names no ``levels`` of its own is then a 3D route over these
        (:func:`skyroute.serve.levels.plan_levels`), not one at the map's altitude. Needs a
        :class:`~skyroute.CityMap` (a saved one-level build has no other level), its lowest level
        above the map's clearance.
    """

    map_id: str
    geo: Any
    decomposition: Decomposition
    name: str = ""
    zone_store: ZoneStore | None = field(default=None, repr=False)
    levels: FlightLevels | None = None
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)
    _cache: dict[str, Any] = field(default_factory=dict, repr=False)
    _static: AirspaceView | None = field(default=None, init=False, repr=False)
    _zones: LiveZones | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.map_id, str) or not _ID_RE.match(self.map_id):
            raise InvalidInputError(
                f"map id must be 1-64 letters, digits, '_', '.' or '-' (not starting with one of "
                f"the last three), got {self.map_id!r}"
            )
        if not isinstance(self.decomposition, Decomposition):
            raise InvalidInputError(
                f"map {self.map_id!r}: decomposition must be a Decomposition, "
                f"got {type(self.decomposition).__name__}"
            )
        if getattr(self.geo, "projection", None) is None:
            raise InvalidInputError(
                f"map {self.map_id!r} has no geographic reference (an RGeoJSON field in local metres); "
                "the service takes and returns (lon, lat), so it needs a building map or a build of one"
            )
        if not self.name:
            self.name = str(getattr(self.geo, "name", None) or self.map_id)
        if self.levels is not None:
            if not isinstance(self.levels, FlightLevels):
                raise InvalidInputError(
                    f"map {self.map_id!r}: levels must be FlightLevels, got {type(self.levels).__name__}"
                )
            if not isinstance(self.geo, CityMap):
                raise InvalidInputError(
                    f"map {self.map_id!r} is a saved build of one altitude: flight levels need the map "
                    "file (serve the map itself with --levels)"
                )
            self.levels.check_clearance(float(self.geo.clearance_m))
        build = (
            self.geo
            if isinstance(self.geo, SavedBuild) and self.geo.decomposition is self.decomposition
            else None
        )
        self._static = AirspaceView(0, self.decomposition, self.geo.field, build=build)
        if isinstance(self.geo, CityMap):
            self._zones = LiveZones(self.geo, self.decomposition, store=self.zone_store)

    @property
    def zones(self) -> LiveZones:
        """The map's live zones.

        Raises
        ------
        ZonesUnavailableError
            For a saved build (zones change the decomposition: serve the map file).
        """
        if self._zones is None:
            raise ZonesUnavailableError(
                f"map {self.map_id!r} is a saved build: live zones need the building map itself "
                "(serve the map file instead of its build)"
            )
        return self._zones

    def view(self) -> AirspaceView:
        """The airspace plans see now: the map with its live zones (see :mod:`skyroute.serve.zones`)."""
        if self._zones is not None:
            return self._zones.view()
        assert self._static is not None
        return self._static

    def warm(self) -> None:
        """Build the default planner and the verification index now, not on the first request."""
        self.planner(DEFAULT_RISK_WEIGHT)
        verify_route(np.zeros((1, 2)), self.geo, check_area=False)  # builds the cached obstacle index
        if self.levels is not None:  # every level's decomposition and the graph of the map's stack
            self.level_planners().planner(self.levels)

    def level_planners(self) -> Any:
        """The :class:`~skyroute.route.level_planner.LevelPlannerCache` of the map with its live zones now.

        Each flight level is decomposed once, with the map's ``min_cell_m`` and bound, whatever
        stacks ask for it (:mod:`skyroute.serve.levels`); the live zones held apply at the levels
        their vertical bands cover. A change of the zones makes a new cache (every level is
        decomposed again on the next 3D request).
        """
        from skyroute.route.level_planner import LevelPlannerCache

        view, zones, at = self._zones.held() if self._zones is not None else (self.view(), (), None)
        with self._lock:
            hit = self._cache.get("level_planners")
            if hit is None or hit[0] is not view:
                dec = self.decomposition
                cache = LevelPlannerCache(
                    self.geo, min_cell_m=dec.min_cell_m, bound=dec.bound, zones=zones, at=at
                )
                hit = self._cache["level_planners"] = (view, cache)
            return hit[1]

    def level_solids(self) -> Any:
        """The map's exact 3D obstacles now: buildings, restrictions, live zones (``map.solid.solids_of``)."""
        from skyroute.map.solid import solids_of

        view, zones, at = self._zones.held() if self._zones is not None else (self.view(), (), None)
        with self._lock:
            hit = self._cache.get("level_solids")
            if hit is None or hit[0] is not view:
                hit = self._cache["level_solids"] = (view, solids_of(self.geo, zones=zones, at=at))
            return hit[1]

    # -- facts --------------------------------------------------------------------------------
    @property
    def field(self) -> skyroute.RiskField:
        return self.geo.field  # type: ignore[no-any-return]

    @property
    def altitude_m(self) -> float:
        alt = getattr(self.geo, "altitude_m", None)
        return float(alt) if isinstance(alt, int | float) else math.nan

    def info(self) -> dict[str, Any]:
        """Id, name, altitude, (lon, lat) extent, leaf statistics, building counts and ``levels_m``.

        ``levels_m``: the map's flight levels [m above ground] (requests without ``levels`` plan
        over them), or None (they plan at ``altitude_m``).
        """
        if "info" not in self._cache:
            levels = None if self.levels is None else self.levels.altitudes_m
            self._cache["info"] = layers.map_info(
                self.map_id, self.name, self.geo, self.decomposition, levels_m=levels
            )
        return dict(self._cache["info"])

    def buildings(self) -> dict[str, Any]:
        """The buildings layer (see :func:`skyroute.web.layers.buildings_geojson`), built once."""
        with self._lock:
            if "buildings" not in self._cache:
                self._cache["buildings"] = layers.buildings_geojson(
                    self.geo, self.field, getattr(self.geo, "buildings", None)
                )
            return self._cache["buildings"]  # type: ignore[no-any-return]

    def cells_compact(self) -> dict[str, Any]:
        """Every leaf of the current airspace (compact form: :func:`~skyroute.web.layers.cells_compact`)."""
        view = self.view()
        with self._lock:
            cached = self._cache.get("cells")
            if cached is None or cached[0] is not view:  # the live zones changed the leaves
                cached = (view, layers.cells_compact(view.decomposition, self.geo))
                self._cache["cells"] = cached
            return cached[1]  # type: ignore[no-any-return]

    def height_legend(self) -> list[dict[str, Any]]:
        return layers.map_height_legend(self.geo)

    # -- planning -----------------------------------------------------------------------------
    def planner(self, risk_weight: float) -> skyroute.Planner:
        """The planner of the objective ``J = integral of (1 + risk_weight * r) ds`` on the current airspace.

        The same planner as ``skyroute plan --risk-weight W`` builds: the library's
        default objective, refined against the map's risk field (with its live zones).
        Built once per weight and airspace (LRU of 8 weights).
        """
        return self.view().planner(risk_weight)

    def to_local(self, lonlat: tuple[float, float], field_name: str) -> NDArray[np.float64]:
        """Project a (lon, lat) point and check it lies on the map."""
        lon, lat = lonlat
        xy = np.asarray(self.geo.to_local(np.array([lon, lat], dtype=np.float64)), dtype=np.float64)
        if not self._on_map(xy):
            hint = ""
            if -90 <= lon <= 90:
                swapped = np.asarray(self.geo.to_local(np.array([lat, lon])), dtype=np.float64)
                if self._on_map(swapped):
                    hint = f"; did you swap them? [{lat!r}, {lon!r}] is on the map (the order is [lon, lat])"
            raise PointError(
                field_name,
                f"[{lon!r}, {lat!r}] (lon, lat) is outside the map {self.map_id!r}{hint}",
                reason="outside",
            )
        return xy

    def _on_map(self, xy: NDArray[np.float64]) -> bool:
        x0, y0, x1, y1 = self.decomposition.extent
        if not (np.isfinite(xy).all() and x0 <= xy[0] <= x1 and y0 <= xy[1] <= y1):
            return False
        r = getattr(self.geo, "radius_m", None)
        return r is None or bool(np.hypot(*xy) <= float(r) * (1 + 1e-9) + 1e-6)

    def plan(
        self,
        points_lonlat: Sequence[tuple[float, float]],
        *,
        names: Sequence[str] | None = None,
        risk_weight: float = DEFAULT_RISK_WEIGHT,
        snap_m: float | None = None,
        suboptimality: float = 0.0,
        schedule: Any = None,
    ) -> PlannedRoute:
        """Plan through ``points_lonlat`` (start, vias..., goal; WGS84 (lon, lat) [degrees]).

        ``suboptimality`` = e > 0 plans each leg by weighted A* (leaf path cost at most
        ``1 + e`` times the optimum; :meth:`skyroute.Planner.plan`); 0 is optimal. With a
        ``schedule`` (:class:`~skyroute.route.schedule.Schedule`) the checked-route step times
        the route and the properties carry ``depart``, ``arrive``, ``times``...

        Raises
        ------
        PointError
            For a point off the map, in a building (without ``snap_m``) or with
            no free cell within ``snap_m`` [m]; ``field`` names the point.
        NoRouteError
            When no chain of free cells joins two consecutive points.
        RouteVerificationError
            When the route touches the exact blocking geometry (never returned).
        """
        t0 = time.perf_counter()
        names = (
            list(names)
            if names is not None
            else (["from"] + [f"via.{i}" for i in range(len(points_lonlat) - 2)] + ["to"])
        )
        if len(points_lonlat) < 2 or len(names) != len(points_lonlat):
            raise InvalidInputError(f"a route needs at least 2 points, got {len(points_lonlat)}")
        pts = [self.to_local(p, n) for p, n in zip(points_lonlat, names, strict=True)]
        view = self.view()  # one airspace for the whole request, even if a zone changes meanwhile
        for xy, n in zip(pts, names, strict=True):
            self.check_point(xy, n, view=view, zones_only=bool(snap_m))
        alt = self.altitude_m

        def tail(c: CheckedRoute) -> dict[str, Any]:
            m, report, route = c.metrics, c.report, c.route
            assert route is not None
            return {
                "verified_clearance_m": (
                    round(report.min_clearance_m, 3) if math.isfinite(report.min_clearance_m) else None
                ),
                "required_clearance_m": report.clearance_m,
                "flight_time_s": round(m.length_m / DEFAULT_CRUISE_SPEED_M_S, 1),
                "cruise_speed_m_s": DEFAULT_CRUISE_SPEED_M_S,
                "planning_time_s": round(time.perf_counter() - t0, 6),
                "search_time_s": round(route.time_s, 6),
                "waypoints": len(c.waypoints_m),
                "risk_weight": float(risk_weight),
                "suboptimality": float(suboptimality),
                "snapped_m": [round(route.snapped_m[0], 3), round(route.snapped_m[1], 3)],
                "verified": True,
                "airspace_version": view.version,
                "zones_applied": list(view.zones),
                "planner": f"skyroute {skyroute.__version__}",
            }

        try:
            # what is returned is what is verified: the waypoints as written, rounded to ~1 mm (as the
            # CLI); verified against the map's blocking geometry and the view's zones, risk from the
            # airspace's field, clearance to the map's exact obstacles (as `skyroute plan`)
            checked = checked_route(
                view.planner(risk_weight),
                pts,
                against=self.geo,
                names=names,
                snap_m=snap_m or None,
                suboptimality=suboptimality,
                decimals=ROUTE_DECIMALS,
                verify=lambda way: self.verify(way, view=view),
                metrics_map=view.metrics_map(self.geo),
                head={
                    "name": "skyroute route",
                    "map": self.map_id,
                    "altitude_m": alt if math.isfinite(alt) else None,
                },
                tail=tail,
                schedule=schedule,
                altitude_m=alt if math.isfinite(alt) else 0.0,
            )
        except NoRouteError as exc:
            if exc.leg is None:
                raise
            raise NoRouteError(
                f"no route from {exc.from_point} to {exc.to_point}: {exc}",
                leg=exc.leg,
                from_point=exc.from_point,
                to_point=exc.to_point,
            ) from exc
        except InvalidInputError as exc:
            if exc.point is None or exc.detail is None:
                raise
            raise PointError(
                exc.point,
                exc.detail,
                point_index=exc.point_index,
                reason=exc.reason,
                xy=exc.xy,
                snap_m=exc.snap_m,
            ) from exc
        assert checked.waypoints_lonlat is not None  # the map has a geographic reference
        return PlannedRoute(
            waypoints_m=checked.waypoints_m,
            waypoints_lonlat=checked.waypoints_lonlat,
            altitude_m=alt,
            properties=checked.properties,
        )

    def plan_deconflicted(
        self,
        points_lonlat: Sequence[tuple[float, float]],
        *,
        intents: Any,
        schedule: Any,
        priority: int = 0,
        depart_within_s: float = 0.0,
        risk_weight: float = DEFAULT_RISK_WEIGHT,
        snap_m: float | None = None,
        ground_wgs84_m: float | None = None,
    ) -> PlannedRoute:
        """Plan start -> goal free of others' F3548 intents (:func:`skyroute.airspace.plan_deconflicted`).

        Planned on the map's live airspace (its posted zones apply), held under the zones' lock
        for the search (deconfliction tries obstacles and drops them again); the route then goes
        through the checked-route step against the map and is verified against the current view
        as every route. The properties carry the schedule and ``deconfliction``.

        Raises
        ------
        ConflictError
            When no way out within ``depart_within_s`` exists (``conflicts`` names the intents).
        PointError, InvalidInputError
            For points off the map or in a building, or malformed intents.
        """
        from skyroute.airspace.flight import plan_deconflicted

        t0 = time.perf_counter()
        if len(points_lonlat) != 2:
            raise PointError("via", "a deconflicted route goes from `from` to `to`: drop `via`", reason="via")
        pts = [self.to_local(p, n) for p, n in zip(points_lonlat, ("from", "to"), strict=True)]
        for xy, n in zip(pts, ("from", "to"), strict=True):
            self.check_point(xy, n, zones_only=bool(snap_m))
        with self.zones.airspace() as live:
            flight = plan_deconflicted(
                self.geo,
                points_lonlat[0],
                points_lonlat[1],
                intents=intents,
                schedule=schedule,
                priority=priority,
                depart_within_s=depart_within_s,
                ground_wgs84_m=ground_wgs84_m,
                snap_m=snap_m or None,
                risk_weight=risk_weight,
                live=live,
            )
        view = self.view()
        checked = flight.checked
        report = self.verify(checked.waypoints_m, view=view)
        alt = self.altitude_m
        assert checked.waypoints_lonlat is not None
        props = {
            "name": "skyroute route", "map": self.map_id, "altitude_m": alt if math.isfinite(alt) else None,
            **checked.properties,
            "verified_clearance_m": (
                round(report.min_clearance_m, 3) if math.isfinite(report.min_clearance_m) else None
            ),
            "required_clearance_m": report.clearance_m, "planning_time_s": round(time.perf_counter() - t0, 6),
            "waypoints": len(checked.waypoints_m), "risk_weight": float(risk_weight), "verified": True,
            "airspace_version": view.version, "zones_applied": list(view.zones),
            "planner": f"skyroute {skyroute.__version__}",
        }  # fmt: skip
        intent = None
        if ground_wgs84_m is not None:
            from skyroute.export.intent import intent_details

            details = intent_details(
                flight.volumes, self.geo.projection, ground_wgs84_m=ground_wgs84_m, priority=priority
            )
            intent = json.loads(json.dumps(details))
        return PlannedRoute(
            waypoints_m=checked.waypoints_m,
            waypoints_lonlat=checked.waypoints_lonlat,
            altitude_m=alt,
            properties=props,
            intent=intent,
        )

    def check_point(
        self,
        xy: NDArray[np.float64],
        field_name: str,
        *,
        view: AirspaceView | None = None,
        zones_only: bool = False,
    ) -> None:
        """Refuse a point (local metres) inside an obstacle or its clearance margin, or inside a zone.

        The check of ``skyroute plan`` (:func:`~skyroute.route.verify.verify_route` on
        the point), plus the live zones of ``view`` (default: the current airspace).
        With ``zones_only`` (a request with ``snap_m``) only the zones are checked:
        the planner moves a point out of a building, never out of a no-fly zone.
        """
        view = view if view is not None else self.view()
        pt = np.asarray(xy, dtype=np.float64).reshape(1, 2)
        if not zones_only:
            report = view.verify(pt, self.geo, check_area=False)
        elif view.blocking is not None:
            report = verify_route(pt, view.blocking, clearance_m=0.0, check_area=False)
        else:
            return
        if report.ok:
            return
        v = report.violations[0]
        if v.distance_m > 0:
            where = f"within the {report.clearance_m:g} m clearance of {v.label}"
        else:
            where = f"inside {v.label}"
        hint = "" if zones_only else " or give snap_m"
        raise PointError(
            field_name,
            f"the point is {where}; pick a point in open air{hint}",
            reason="zone" if v.kind == "restriction" else "obstacle",
            xy=(float(pt[0, 0]), float(pt[0, 1])),
            obstacle=v.label,
        )

    def verify(
        self, waypoints_m: NDArray[np.float64], *, view: AirspaceView | None = None
    ) -> RouteVerification:
        """Verify a route exactly (:func:`~skyroute.route.verify.verify_route`); refuse it if it fails.

        Checked against the map's exact blocking geometry and the blocking live
        zones of ``view`` (default: the current airspace). Returns the report of a
        safe route.

        Raises
        ------
        RouteVerificationError
            With the report's violations, when the route touches a building,
            no-fly restriction or zone, comes closer than the map's clearance, or
            leaves the map.
        """
        view = view if view is not None else self.view()
        report = view.verify(waypoints_m, self.geo)
        if not report.ok:
            text = report.message(what="the planned route", to_lonlat=self.geo.to_lonlat)
            log.error("map %s: %s", self.map_id, text)
            raise RouteVerificationError(
                f"{text}\nit was refused (this is a planner defect: please report it with the request)",
                report=report,
            )
        return report


class MapCatalog:
    """The service's maps by id (fixed at start-up: requests never name files)."""

    def __init__(self, maps: Iterable[ServedMap]) -> None:
        self._maps: dict[str, ServedMap] = {}
        for m in maps:
            if not isinstance(m, ServedMap):
                raise InvalidInputError(f"expected ServedMap objects, got {type(m).__name__}")
            if m.map_id in self._maps:
                raise InvalidInputError(f"two maps have the id {m.map_id!r}")
            self._maps[m.map_id] = m
        if not self._maps:
            raise InvalidInputError("the service needs at least one map")

    def __iter__(self) -> Any:
        return iter(self._maps.values())

    def __len__(self) -> int:
        return len(self._maps)

    def get(self, map_id: str) -> ServedMap | None:
        return self._maps.get(map_id)

    @property
    def ids(self) -> list[str]:
        return list(self._maps)
