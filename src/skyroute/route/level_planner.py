"""The level planner: one search over a stack of flight levels, then per-level smoothing (issue 24).

:class:`LevelPlanner` decomposes the field of every level of a
:class:`~skyroute.map.level_airspace.LevelAirspace` over one root square, joins the levels into
a :class:`~skyroute.graph.level_graph.LevelGraph`, and plans :class:`~skyroute.route.route3d.Route3D`
routes that take off at the start, may change level on the way, and land at the goal, minimising
``J = integral of (1 + w r) ds`` plus the climb and descent costs
(:class:`~skyroute.graph.vertical.VerticalCost`). Each level stretch is smoothed by the
single-level line-of-sight smoothing (:func:`~skyroute.route.smoothing.smooth_path`) between its
two vertical legs, which stay where the search put them: legs stay horizontal or vertical, no
corner is cut through a building, and smoothing never raises ``J``. With ``refine=True`` each
smoothed stretch is then refined against its level's continuous field
(:func:`~skyroute.route.refine.refine_path`: its ends fixed, every segment in free leaves), which
lowers ``J`` on the true field but may raise it on the leaves' bounds a little.

Coordinates: the map's local metres [m]; altitudes above ground [m].
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError, NoRouteError
from skyroute.common.validate import as_point
from skyroute.decomposition.open_sky import one_cell_decomposition
from skyroute.decomposition.quadtree import (
    DEFAULT_MAX_MEMORY_BYTES,
    DEFAULT_SPLIT_RISK,
    DEFAULT_ZONES,
    Decomposition,
    decompose,
)
from skyroute.graph.astar import WorkspacePool
from skyroute.graph.cost import DEFAULT_RISK_WEIGHT
from skyroute.graph.level_graph import (
    EndpointEdges,
    LevelGraph,
    endpoint_edges,
    level_graph,
    level_search,
)
from skyroute.graph.vertical import DEFAULT_VERTICAL_COST, VerticalCost
from skyroute.map.level_airspace import LevelAirspace
from skyroute.route.refine import RefineOptions, auto_sample_m, refine_path
from skyroute.route.route3d import Route3D
from skyroute.route.smoothing import path_cost, smooth_path, transition_points

__all__ = ["LevelPlanner", "LevelPlannerCache", "tidy_waypoints"]

log = logging.getLogger(__name__)


def tidy_waypoints(w: NDArray[np.float64]) -> NDArray[np.float64]:
    """A 3D polyline without repeated points and with consecutive vertical legs in one direction merged."""
    keep = [0]
    for i in range(1, len(w)):
        if not np.array_equal(w[i], w[keep[-1]]):
            keep.append(i)
    v = w[keep]
    out = [v[0]]
    for i in range(1, len(v) - 1):
        a, b, c = out[-1], v[i], v[i + 1]
        vertical = a[0] == b[0] == c[0] and a[1] == b[1] == c[1]
        if vertical and (b[2] - a[2]) * (c[2] - b[2]) > 0:
            continue
        out.append(b)
    out.append(v[-1])
    return np.array(out, dtype=np.float64)


class LevelPlanner:
    """Plans 3D routes over every level of a :class:`~skyroute.map.level_airspace.LevelAirspace`.

    Parameters
    ----------
    airspace
        The levels' fields and the exact solids (:func:`~skyroute.map.level_airspace.level_airspace`).
    min_cell_m
        Smallest cell [m] of every level's decomposition (as :func:`~skyroute.decompose`).
    bound, zones, split_risk, max_memory_bytes
        As :func:`~skyroute.decompose` (every level is decomposed the same way).
    risk_weight
        ``w`` of the objective [m per risk x m], finite and >= 0.
    vertical
        Climb and descent costs (default: the documented multirotor energy model).
    decompositions
        Prebuilt decompositions, one per level (a saved build), instead of decomposing here.
    progress
        Called as ``progress(levels_done, levels_total)`` after each level's decomposition.

    Attributes
    ----------
    graph : LevelGraph
        The multi-level graph.
    decompositions : tuple of Decomposition
        One per level (an open level has one free leaf).
    build_s : float
        Wall time of the constructor [s].

    Examples
    --------
    >>> import shapely
    >>> from skyroute.map.level import FlightLevels
    >>> from skyroute.map.level_airspace import level_airspace
    >>> from skyroute.map.city_map import BuildingTable, CityMap
    >>> from skyroute.field.risk_field import RiskField
    >>> from skyroute.field.unit import Unit
    >>> from pathlib import Path
    >>> hall = shapely.box(40, -100, 60, 100)     # 40 m tall, across the whole map
    >>> table = BuildingTable([hall], [40.0], [0.0], [True], ["hall"], [None], ["tagged"], [False])
    >>> field = RiskField([Unit(hall, 20.0, properties={"osm_id": "hall", "height_source": "tagged"})],
    ...                   extent=(0, -100, 100, 100))
    >>> city = CityMap(field, table, None, None, (0, -100, 100, 100), 1e-3, 50.0, None, Path("x"), "geojson")
    >>> planner = LevelPlanner(level_airspace(city, FlightLevels((30.0, 60.0))), min_cell_m=2.0)
    >>> route = planner.plan((10.0, 0.0), (90.0, 0.0))
    >>> route.levels_m, route.length_m, route.climb_m      # straight over the hall at 60 m
    ((60.0,), 80.0, 60.0)
    >>> planner.plan((50.0, 0.0), (90.0, 0.0))                # on the roof
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: start (50, 0): no flight level can be reached ... hall at 0.0 m ...
    """

    def __init__(
        self,
        airspace: LevelAirspace,
        *,
        min_cell_m: float,
        bound: str = "exact",
        zones: Sequence[float] = DEFAULT_ZONES,
        split_risk: float | None = DEFAULT_SPLIT_RISK,
        risk_weight: float = DEFAULT_RISK_WEIGHT,
        vertical: VerticalCost = DEFAULT_VERTICAL_COST,
        decompositions: Sequence[Decomposition] | None = None,
        max_memory_bytes: int | None = DEFAULT_MAX_MEMORY_BYTES,
        progress: Callable[[int, int], None] | None = None,
    ) -> None:
        if not isinstance(airspace, LevelAirspace):
            raise InvalidInputError(f"airspace must be a LevelAirspace, got {type(airspace).__name__}")
        if progress is not None and not callable(progress):
            raise InvalidInputError(f"progress must be callable or None, got {progress!r}")
        t0 = time.perf_counter()
        self.airspace = airspace
        n = len(airspace.levels)
        if decompositions is not None:
            decs = list(decompositions)
            if len(decs) != n:
                raise InvalidInputError(f"decompositions: {len(decs)} given for {n} levels")
        else:
            built: list[Decomposition | None] = []
            for k, f in enumerate(airspace.fields):
                built.append(
                    None
                    if f is None
                    else decompose(
                        f,
                        extent=airspace.extent,
                        zones=zones,
                        min_cell_m=min_cell_m,
                        bound=bound,  # type: ignore[arg-type]
                        split_risk=split_risk,
                        max_memory_bytes=max_memory_bytes,
                    )
                )
                if progress is not None:
                    progress(k + 1, n)
            like = next((d for d in built if d is not None), None)
            decs = [
                d
                if d is not None
                else one_cell_decomposition(
                    like, airspace.extent, min_cell_m=float(min_cell_m), zone_bounds=zones, bound=bound
                )
                for d in built
            ]
        self.decompositions: tuple[Decomposition, ...] = tuple(decs)
        self.graph: LevelGraph = level_graph(
            self.decompositions,
            airspace.levels.altitudes_m,
            airspace.solids,
            clearance_m=airspace.clearance_m,
            risk_weight=risk_weight,
            vertical=vertical,
        )
        self.risk_weight = self.graph.risk_weight
        self.vertical = vertical
        self._workspaces = WorkspacePool(len(self.graph))
        self.build_s = time.perf_counter() - t0

    def __repr__(self) -> str:
        return f"LevelPlanner({self.graph!r})"

    # -- endpoints -------------------------------------------------------------------
    def _ground_risk(self, p: NDArray[np.float64]) -> float:
        return float(np.atleast_1d(self.airspace.city.field.risk(p.reshape(1, 2)))[0])

    def endpoint(self, value: ArrayLike, name: str) -> EndpointEdges:
        """The take-off (``name="start"``) or landing (``"goal"``) legs at a point (x, y) [m], checked.

        Raises
        ------
        InvalidInputError
            When the point is outside the map's extent, or no level can be reached from the ground
            there (the message says what blocks).
        """
        p = as_point(value, name)
        x0, y0, x1, y1 = self.airspace.extent
        if not (x0 <= p[0] <= x1 and y0 <= p[1] <= y1):
            detail = f"is outside the map's extent ({x0:.6g}, {y0:.6g}, {x1:.6g}, {y1:.6g}) [m]"
            raise InvalidInputError(
                f"{name} ({float(p[0])!r}, {float(p[1])!r}) {detail}",
                point=name,
                point_index=0 if name == "start" else 1,
                reason="outside",
                detail=detail,
                xy=(float(p[0]), float(p[1])),
            )
        side = "start" if name == "start" else "goal"
        risk = self._ground_risk(p)
        edges = endpoint_edges(self.graph, p, self.airspace.solids, side=side, ground_risk=risk)
        if not len(edges.nodes):
            detail, obstacle = self._why_blocked(p, edges)
            raise InvalidInputError(
                f"{name} ({float(p[0]):.6g}, {float(p[1]):.6g}): {detail}",
                point=name,
                point_index=0 if name == "start" else 1,
                reason="obstacle",
                detail=detail,
                xy=(float(p[0]), float(p[1])),
                obstacle=obstacle,
            )
        return edges

    def _why_blocked(self, p: NDArray[np.float64], edges: EndpointEdges) -> tuple[str, str | None]:
        """Why no level can be reached from the ground at ``p``, and the solid in the way (if one is)."""
        solids = self.airspace.solids
        c = self.airspace.clearance_m
        top = float(self.graph.altitudes_m[-1])
        hits = solids.segment_hits(np.array([[p[0], p[1], 0.0], [p[0], p[1], top]]), clearance_m=c)
        if hits:
            _, j, (_, _, z), _ = hits[0]
            return (
                f"no flight level can be reached from the ground there: the column meets "
                f"{solids.labels[j]} at {z:.1f} m (clearance {c:g} m)",
                solids.labels[j],
            )
        return (
            "no flight level can be reached from the ground there: at every level its cell touches an "
            "obstacle (a smaller min_cell_m, or move the point)",
            None,
        )

    # -- planning ---------------------------------------------------------------------
    def plan(
        self, start: ArrayLike, goal: ArrayLike, *, smooth: bool = True, refine: bool = False
    ) -> Route3D:
        """Plan a 3D route from the ground at ``start`` to the ground at ``goal`` (x, y) [m].

        ``smooth`` smooths each level stretch; ``refine`` (with ``smooth``) then refines it against
        its level's field (module notes). :attr:`Route3D.objective` is never above
        :attr:`Route3D.cost` without refinement.

        Raises
        ------
        InvalidInputError
            For an endpoint outside the extent or from which no level can be reached.
        NoRouteError
            If no chain of free cells and free columns joins them.
        """
        for name, flag in (("smooth", smooth), ("refine", refine)):
            if not isinstance(flag, bool):
                raise InvalidInputError(f"{name} must be True or False, got {flag!r}")
        t0 = time.perf_counter()
        src = self.endpoint(start, "start")
        dst = self.endpoint(goal, "goal")
        ws = self._workspaces.acquire()
        try:
            nodes, cost, expanded = level_search(self.graph, src, dst, workspace=ws)
        finally:
            self._workspaces.release(ws)
        if not len(nodes):
            raise NoRouteError(
                f"no route from start ({src.point[0]:.6g}, {src.point[1]:.6g}) to goal ({dst.point[0]:.6g}, "
                f"{dst.point[1]:.6g}) at levels {self.airspace.levels.text()} m: no chain of free cells and "
                f"free columns joins them ({expanded} cells searched)",
                leg=0,
                from_point="start",
                to_point="goal",
            )
        t1 = time.perf_counter()
        way, objective, levels = self._waypoints(nodes, src, dst, smooth=smooth, refine=refine and smooth)
        t2 = time.perf_counter()
        if not refine:
            if objective > cost * (1 + 1e-9) + 1e-9:  # smoothing never raises J: a bug if it did
                log.warning("route objective %.6g above its search cost %.6g", objective, cost)
            objective = min(objective, cost)
        return Route3D(
            waypoints=way,
            cost=cost,
            objective=objective,
            nodes=nodes,
            levels_m=levels,
            smoothed=smooth,
            start=np.array(src.point),
            goal=np.array(dst.point),
            search_s=t1 - t0,
            smooth_s=t2 - t1,
            expanded=expanded,
        )

    def _waypoints(
        self,
        nodes: NDArray[np.int64],
        src: EndpointEdges,
        dst: EndpointEdges,
        *,
        smooth: bool,
        refine: bool = False,
    ) -> tuple[NDArray[np.float64], float, tuple[float, ...]]:
        """The 3D waypoints of a node path, each level stretch smoothed; their ``J``; the levels flown."""
        g = self.graph
        lv = g.level_of(nodes)
        cut = np.flatnonzero(np.diff(lv)) + 1
        bounds = [0, *cut.tolist(), len(nodes)]
        p_s, p_g = np.array(src.point), np.array(dst.point)
        pts: list[NDArray[np.float64]] = [np.array([p_s[0], p_s[1], 0.0])]
        objective = float(src.vertical[int(np.flatnonzero(src.nodes == nodes[0])[0])])
        objective += float(dst.vertical[int(np.flatnonzero(dst.nodes == nodes[-1])[0])])
        levels = []
        for i in range(len(bounds) - 1):
            a, b = bounds[i], bounds[i + 1]
            k = int(lv[a])
            dec = self.decompositions[k]
            z = float(g.altitudes_m[k])
            leaves = (nodes[a:b] - g.offsets[k]).astype(np.int64)
            entry = p_s if a == 0 else g.transition_point(int(nodes[a - 1]), int(nodes[a]))
            exit_ = p_g if b == len(nodes) else g.transition_point(int(nodes[b - 1]), int(nodes[b]))
            if len(leaves) > 1:
                raw = np.vstack([entry, transition_points(dec, leaves), exit_])
            else:
                raw = np.vstack([entry, exit_])
            scale = g.scale[g.offsets[k] : g.offsets[k + 1]]
            way = smooth_path(dec, raw, leaves, scale=scale) if smooth else raw
            field = self.airspace.fields[k]
            if refine and field is not None and len(way) > 1:
                opts = RefineOptions(sample_m=auto_sample_m(field))
                way = refine_path(dec, way, field, risk_weight=g.risk_weight, options=opts)
            objective += path_cost(dec, way, scale)
            pts.extend(np.column_stack([way, np.full(len(way), z)]))
            levels.append(z)
            if b < len(nodes):  # the transition to the next stretch
                na, nb = int(nodes[b - 1]), int(nodes[b])
                dz = float(g.node_z[nb] - g.node_z[na])
                objective += g.vertical.of(dz) + g.risk_weight * abs(dz) * g.column_risk(na, nb)
        pts.append(np.array([p_g[0], p_g[1], 0.0]))
        return tidy_waypoints(np.array(pts)), objective, tuple(levels)

    def plan_single_level(
        self, start: ArrayLike, goal: ArrayLike, level_m: float, *, smooth: bool = True
    ) -> Route3D:
        """The best route that cruises at the one level ``level_m`` (take-off and landing included).

        The same search over the graph restricted to that level's leaves (the multi-level
        optimum is never worse: every such route is a path of the full graph).
        """
        z = np.asarray(self.graph.altitudes_m)
        k = np.flatnonzero(z == float(level_m))
        if not len(k):
            raise InvalidInputError(f"level_m {level_m!r} is not a level of {self.airspace.levels.text()}")
        kk = int(k[0])
        src, dst = self.endpoint(start, "start"), self.endpoint(goal, "goal")
        lo, hi = int(self.graph.offsets[kk]), int(self.graph.offsets[kk + 1])
        src1, dst1 = _only(src, lo, hi), _only(dst, lo, hi)
        t0 = time.perf_counter()
        if not len(src1.nodes) or not len(dst1.nodes):
            raise NoRouteError(f"level {level_m:g} m cannot be reached at the start or the goal")
        sub = _level_subgraph(self.graph, kk)
        ws = self._workspaces.acquire()
        try:
            nodes, cost, expanded = level_search(sub, src1, dst1, workspace=ws)
        finally:
            self._workspaces.release(ws)
        if not len(nodes):
            raise NoRouteError(f"no route at level {level_m:g} m")
        t1 = time.perf_counter()
        way, objective, levels = self._waypoints(nodes, src1, dst1, smooth=smooth)
        return Route3D(
            waypoints=way,
            cost=cost,
            objective=min(objective, cost),
            nodes=nodes,
            levels_m=levels,
            smoothed=smooth,
            start=np.array(src.point),
            goal=np.array(dst.point),
            search_s=t1 - t0,
            smooth_s=time.perf_counter() - t1,
            expanded=expanded,
        )


def _only(e: EndpointEdges, lo: int, hi: int) -> EndpointEdges:
    keep = (e.nodes >= lo) & (e.nodes < hi)
    return EndpointEdges(e.point, e.nodes[keep], e.costs[keep], e.vertical[keep], e.blocked)


def _level_subgraph(g: LevelGraph, k: int) -> Any:
    """The graph with only level ``k``'s own edges (the transitions dropped), cached on the graph."""
    cache = g.__dict__.setdefault("_single", {})
    if k not in cache:
        import dataclasses

        lo, hi = int(g.offsets[k]), int(g.offsets[k + 1])
        rows = np.repeat(np.arange(len(g), dtype=np.int64), np.diff(g.indptr))
        keep = (rows >= lo) & (rows < hi) & (g.indices >= lo) & (g.indices < hi)
        indptr = np.zeros(len(g) + 1, dtype=np.int64)
        np.cumsum(np.bincount(rows[keep], minlength=len(g)), out=indptr[1:])
        cache[k] = dataclasses.replace(g, indptr=indptr, indices=g.indices[keep], weights=g.weights[keep])
    return cache[k]


class LevelPlannerCache:
    """Level planners of one map for any stack: each level's decomposition is built once (thread-safe).

    For a service that takes the levels per request: the airspace of a level depends only on
    its altitude (the map, zones and time fixed here), so a request for ``30,60`` after one for
    ``30,45,60`` decomposes nothing new; each stack's graph is kept (at most ``max_stacks``, the
    least recently used dropped).

    Parameters
    ----------
    city
        The map (every building in its table; :func:`~skyroute.map.level_airspace.load_city_levels`
        or :func:`~skyroute.map.load.load_city`).
    min_cell_m, bound
        As :class:`LevelPlanner`.
    zones, at, ground, authorisations
        As :func:`~skyroute.map.level_airspace.level_airspace`.
    max_stacks
        Stacks (graphs) kept.
    """

    def __init__(
        self,
        city: Any,
        *,
        min_cell_m: float,
        bound: str = "exact",
        zones: Sequence[Any] = (),
        at: Any = None,
        ground: Any = None,
        authorisations: Sequence[str] = (),
        max_stacks: int = 4,
    ) -> None:
        import threading
        from collections import OrderedDict

        if not (isinstance(max_stacks, int) and max_stacks >= 1):
            raise InvalidInputError(f"max_stacks must be an integer >= 1, got {max_stacks!r}")
        self.city = city
        self.min_cell_m = float(min_cell_m)
        self.bound = bound
        self._air = {
            "zones": tuple(zones),
            "at": at,
            "ground": ground,
            "authorisations": tuple(authorisations),
        }
        self._decs: dict[float, Decomposition | None] = {}
        self._planners: OrderedDict[tuple[Any, ...], LevelPlanner] = OrderedDict()
        self._max = max_stacks
        self._lock = threading.Lock()

    def planner(
        self,
        levels: Any,
        *,
        risk_weight: float = DEFAULT_RISK_WEIGHT,
        vertical: VerticalCost = DEFAULT_VERTICAL_COST,
    ) -> LevelPlanner:
        """The :class:`LevelPlanner` of ``levels`` (FlightLevels or a list of altitudes [m])."""
        from skyroute.map.level import FlightLevels
        from skyroute.map.level_airspace import level_airspace

        stack = levels if isinstance(levels, FlightLevels) else FlightLevels(tuple(levels))
        key = (stack.altitudes_m, float(risk_weight), vertical)
        with self._lock:
            hit = self._planners.get(key)
            if hit is not None:
                self._planners.move_to_end(key)
                return hit
            air = level_airspace(self.city, stack, **self._air)
            for z, f in zip(stack, air.fields, strict=True):
                if z not in self._decs:
                    self._decs[z] = (
                        None
                        if f is None
                        else decompose(
                            f,
                            extent=air.extent,
                            min_cell_m=self.min_cell_m,
                            bound=self.bound,  # type: ignore[arg-type]
                        )
                    )
            built = [self._decs[z] for z in stack]
            like = next((d for d in self._decs.values() if d is not None), None)
            decs = [
                d
                if d is not None
                else one_cell_decomposition(
                    like, air.extent, min_cell_m=self.min_cell_m, zone_bounds=DEFAULT_ZONES, bound=self.bound
                )
                for d in built
            ]
            planner = LevelPlanner(
                air,
                min_cell_m=self.min_cell_m,
                bound=self.bound,
                risk_weight=risk_weight,
                vertical=vertical,
                decompositions=decs,
            )
            self._planners[key] = planner
            while len(self._planners) > self._max:
                self._planners.popitem(last=False)
            return planner
