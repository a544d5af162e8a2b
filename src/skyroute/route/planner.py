"""The planner: leaf graph + risk-scaled A* + line-of-sight smoothing.

All coordinates are the decomposition's local metric coordinates [m].
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import time
from collections.abc import Callable, Iterable, Sequence
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError, NoRouteError, SkyrouteError
from skyroute.common.validate import as_point, is_finite_number
from skyroute.decomposition.quadtree import IMPLICIT_GRAPH_MIN_LEAVES, Decomposition
from skyroute.field.risk_field import RiskField
from skyroute.graph.adjacency import Adjacency, implicit_adjacency
from skyroute.graph.adjacency import adjacency as build_adjacency
from skyroute.graph.astar import WorkspacePool, astar
from skyroute.graph.cost import (
    COST_NAMES,
    DEFAULT_RISK_WEIGHT,
    CostModel,
    EdgeCost,
    check_risk_weight,
    objective_scale,
    resolve_cost,
)
from skyroute.graph.landmarks import Landmarks, cost_fingerprint
from skyroute.graph.landmarks import landmarks as build_landmarks
from skyroute.graph.leaf_graph import LeafGraph
from skyroute.route._planner_kernels import nearest_free_point
from skyroute.route.refine import RefineOptions, auto_sample_m, refine_path
from skyroute.route.route import Route, Snap, polyline_length
from skyroute.route.smoothing import smooth_path, transition_points

__all__ = ["IMPLICIT_GRAPH_MIN_LEAVES", "STORED_WEIGHTS_MAX_EDGES", "Planner", "point_name"]


STORED_WEIGHTS_MAX_EDGES = 32_000_000
"""Above this many directed edges (256 MB of float64 weights) the planner does not store edge
weights and the search computes them (bit for bit the same, slower per query)."""

log = logging.getLogger(__name__)


class Planner:
    """Risk-aware route planner over a :class:`~skyroute.decomposition.Decomposition`.

    Parameters
    ----------
    decomposition
        The decomposition to plan over (local metric coordinates [m]).
    cost
        ``"objective"`` (default): routes minimise ``J = integral of (1 + w r) ds``, ``r`` the
        leaf's continuous risk bound (``max_risk``), ``w`` = ``risk_weight``; the edge between
        adjacent leaves is the objective of the two half-edges through their shared edge's
        midpoint, and smoothing never increases ``J``. ``"paper"``: the paper's
        ``d(q_a, q_b) = s(q_b) |c_a - c_b|`` with ``s = 1 + 2 * upper_risk`` and zone-only
        smoothing (Table I reproduction). A callable of each leaf's risk returning scales
        ``s >= 1`` uses the paper's edge form and smoothing.
    risk_weight
        ``w`` of the objective [m of detour per risk x m avoided], finite and >= 0; default
        :data:`~skyroute.graph.cost.DEFAULT_RISK_WEIGHT` (6). Ignored by the other cost models.
    risk
        Which per-leaf risk a *callable* cost sees: ``"zone"`` (default) passes the top of
        each leaf's zone range (``upper_risk``); ``"leaf"`` the leaf's own bound (``max_risk``).
    field
        The true risk field (same coordinates). When given, routes are refined against it
        (:func:`~skyroute.route.refine.refine_path`) unless ``refine=False``.
    refine
        Refine smoothed routes against ``field`` (default: when ``field`` is given and the cost
        is the objective). Refinement never increases ``J`` and keeps every segment in free
        leaves.
    store_weights
        Keep the float64 edge weights (8 bytes per directed edge) for the search, or let the
        search compute them from the per-leaf scale (no memory per edge, same bits, slower).
        Default: stored up to :data:`STORED_WEIGHTS_MAX_EDGES` edges.
    adjacency
        The decomposition's leaf graph when the caller already has it (the live airspace
        patches it after each change); default: built here
        (:func:`~skyroute.graph.adjacency.adjacency`).
    graph
        ``"csr"``: store the leaf graph (int32 CSR, ~38 B per free leaf); ``"implicit"``: store
        no edges, the search finds each expanded leaf's neighbours by Morton lookups (same
        routes, slower per expansion; for metro-size maps). Default: implicit from
        :data:`IMPLICIT_GRAPH_MIN_LEAVES` leaves, else CSR.
    landmarks
        ALT landmarks for optimal queries: a count (1 to 64; computed here from that many
        boundary leaves, :func:`~skyroute.graph.landmarks.landmarks`) or
        :class:`~skyroute.graph.landmarks.Landmarks` computed for this decomposition and risk
        weight (their fingerprint is checked). Objective cost only. Same optimal costs, far
        fewer expansions on long queries; 2 B per leaf and landmark.
    bidirectional
        Optimal queries search from both ends at once, meeting in the middle
        (:func:`~skyroute.graph.astar.astar` ``bidirectional=True``; objective cost only):
        the same optimal cost; on long queries with landmarks about a third of the one-way
        search's expansions. Default: with landmarks. Where several routes cost the same
        the two searches may return different ones. Weighted searches
        (``suboptimality > 0``) are always one-way. A bidirectional search uses a second
        16 B per leaf workspace and 8 B per leaf of potentials.

    Attributes
    ----------
    adjacency : Adjacency
        The leaf graph (int64 indptr, int32 indices); zone-0 leaves have no edges.
    weights : (E,) float array
        Edge costs aligned with ``adjacency.indices`` (built on first use when not stored).
    graph : scipy.sparse.csr_matrix
        (L, L) edge costs, built on first use.
    landmarks : Landmarks or None
        The ALT landmark distances optimal queries use (``landmarks=``).
    bidirectional : bool
        Whether optimal queries search from both ends (``bidirectional=``).
    build_s, landmarks_s : float
        Wall time [s] of the constructor, and of the landmark distances within it.

    Memory per leaf: the per-leaf scale (8 B) and, per concurrent search, a 16 B workspace;
    the adjacency ~38 B per free leaf; stored weights ~60 B per free leaf.

    Notes
    -----
    The objective and its default are documented in docs/design.md ("The route objective");
    the paper's zone scale is NOTES.md's Search section.

    Examples
    --------
    >>> from skyroute import synthetic_city, decompose, Planner
    >>> field = synthetic_city(n_buildings=10, size_m=300, seed=2)
    >>> planner = Planner(decompose(field, min_cell_m=2.0))
    >>> route = planner.plan((5.0, 5.0), (290.0, 290.0))
    >>> bool(route.length_m >= 399.0)     # at least the straight-line distance
    True
    >>> planner.plan((5.0, 5.0), (1e6, 0.0))
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: goal (1000000.0, 0.0) is outside the decomposition's extent ...
    """

    def __init__(
        self,
        decomposition: Decomposition,
        *,
        cost: CostModel | str = "objective",
        risk_weight: float = DEFAULT_RISK_WEIGHT,
        risk: Literal["zone", "leaf"] = "zone",
        field: RiskField | None = None,
        refine: bool | None = None,
        store_weights: bool | None = None,
        adjacency: Adjacency | None = None,
        graph: Literal["csr", "implicit"] | None = None,
        landmarks: int | Landmarks | None = None,
        bidirectional: bool | None = None,
    ) -> None:
        if not isinstance(decomposition, Decomposition):
            raise InvalidInputError(
                f"decomposition must be a Decomposition, got {type(decomposition).__name__}"
            )
        if risk not in ("zone", "leaf"):
            raise InvalidInputError(f"risk must be 'zone' or 'leaf', got {risk!r}")
        if isinstance(cost, str) and cost not in COST_NAMES:
            raise InvalidInputError(f"cost must be one of {COST_NAMES!r} or a callable, got {cost!r}")
        if field is not None and not isinstance(field, RiskField):
            raise InvalidInputError(f"field must be a RiskField, got {type(field).__name__}")
        if refine is not None and not isinstance(refine, bool):
            raise InvalidInputError(f"refine must be True, False or None, got {refine!r}")
        if store_weights is not None and not isinstance(store_weights, bool):
            raise InvalidInputError(f"store_weights must be True, False or None, got {store_weights!r}")
        if graph not in (None, "csr", "implicit"):
            raise InvalidInputError(f"graph must be 'csr', 'implicit' or None, got {graph!r}")
        if bidirectional is not None and not isinstance(bidirectional, bool):
            raise InvalidInputError(f"bidirectional must be True, False or None, got {bidirectional!r}")
        if bidirectional and cost != "objective":
            raise InvalidInputError(
                f"bidirectional search needs the 'objective' cost (symmetric edges), got cost {cost!r}"
            )
        if landmarks is not None:
            if cost != "objective":
                raise InvalidInputError(
                    f"landmarks need the 'objective' cost (symmetric edges), got cost {cost!r}"
                )
            if isinstance(landmarks, Landmarks):
                if landmarks.n_leaves != len(decomposition):
                    raise InvalidInputError(
                        f"landmarks cover {landmarks.n_leaves} leaves, "
                        f"the decomposition has {len(decomposition)}"
                    )
            elif isinstance(landmarks, bool) or not isinstance(landmarks, int) or not 1 <= landmarks <= 64:
                raise InvalidInputError(
                    f"landmarks must be None, an integer from 1 to 64 or a Landmarks, got {landmarks!r}"
                )
        if graph is None:
            small = adjacency is not None or len(decomposition) < IMPLICIT_GRAPH_MIN_LEAVES
            graph = "csr" if small else "implicit"
        t0 = time.perf_counter()
        self.decomposition = decomposition
        self.risk = risk
        self.cost = cost if isinstance(cost, str) else "callable"
        self.risk_weight = check_risk_weight(risk_weight)
        self.field = field
        objective = cost == "objective"
        if refine and (field is None or not objective):
            raise InvalidInputError("refine=True needs field= and the 'objective' cost")
        self.refine = bool(objective and field is not None) if refine is None else refine
        if adjacency is not None and (
            not isinstance(adjacency, Adjacency) or len(adjacency.indptr) != len(decomposition) + 1
        ):
            raise InvalidInputError("adjacency must be the Adjacency of this decomposition (a row per leaf)")
        self.graph_kind = graph
        self._implicit = implicit_adjacency(decomposition) if graph == "implicit" else None
        if adjacency is None and graph == "csr":
            adjacency = build_adjacency(decomposition)
        self._adjacency = adjacency
        if objective:
            self._scale = objective_scale(decomposition, risk_weight=self.risk_weight)
        else:
            leaf_risk = decomposition.upper_risk if risk == "zone" else decomposition.max_risk
            self._scale = resolve_cost(None if cost == "paper" else cost, leaf_risk)  # type: ignore[arg-type]
        self._refine_options = RefineOptions(sample_m=auto_sample_m(field)) if field is not None else None
        self._edge_cost = EdgeCost.of(decomposition, self._scale, form="objective" if objective else "paper")
        decomposition.centers  # noqa: B018 - computed once here, not in the first query
        self._workspaces = WorkspacePool(len(decomposition))
        if store_weights and graph == "implicit":
            raise InvalidInputError("store_weights=True needs the CSR graph (graph='csr')")
        if store_weights is None:
            n_edges = self._adjacency.n_edges if self._adjacency is not None else STORED_WEIGHTS_MAX_EDGES + 1
            store_weights = n_edges <= STORED_WEIGHTS_MAX_EDGES
        self._store_weights = bool(store_weights)
        edges = self._implicit if self._implicit is not None else self._adjacency
        assert edges is not None
        self._search_graph = LeafGraph.from_decomposition(
            decomposition, edges, weights=self.weights if self._store_weights else None
        )
        t_lm = time.perf_counter()
        if isinstance(landmarks, int):
            landmarks = self.compute_landmarks(landmarks)
        elif isinstance(landmarks, Landmarks) and landmarks.fingerprint != cost_fingerprint(
            decomposition, self._scale
        ):
            raise InvalidInputError(
                "landmarks were computed on another decomposition or cost (risk weight): "
                "their fingerprint differs; compute them for this planner (landmarks=K)"
            )
        self.landmarks: Landmarks | None = landmarks
        self.bidirectional = landmarks is not None if bidirectional is None else bidirectional
        self.landmarks_s = time.perf_counter() - t_lm if isinstance(landmarks, Landmarks) else 0.0
        self.build_s = time.perf_counter() - t0
        log.info(
            "graph (%s): %d leaves, %s edges, %.3f s",
            graph,
            len(decomposition),
            "implicit" if self._adjacency is None else self._adjacency.n_edges,
            self.build_s,
        )

    def compute_landmarks(
        self, count: int, *, progress: Callable[[int, int], None] | None = None
    ) -> Landmarks:
        """ALT landmarks for this planner's graph and objective cost (what ``landmarks=count`` computes).

        ``count`` boundary landmarks (1 to 64, :func:`~skyroute.graph.landmarks.landmarks`) over
        the planner's own graph (CSR or implicit) and stored weights, if any; ``progress(done,
        total)`` is called after each landmark. The result can be saved with a build
        (``skyroute build --landmarks``) and given to planners of the same decomposition and
        risk weight (``landmarks=``). Does not change this planner.
        """
        if self.cost != "objective":
            raise InvalidInputError(
                f"landmarks need the 'objective' cost (symmetric edges), got cost {self.cost!r}"
            )
        g_obj = self._implicit if self._implicit is not None else self.adjacency
        return build_landmarks(
            self.decomposition,
            self._scale,
            count=count,
            graph=g_obj,
            weights=self.weights if self._store_weights else None,
            progress=progress,
        )

    @property
    def adjacency(self) -> Adjacency:
        """The leaf graph as CSR arrays (built on first use by an implicit-graph planner)."""
        if self._adjacency is None:
            self._adjacency = build_adjacency(self.decomposition)
        return self._adjacency

    @property
    def _h_scale(self) -> float:
        """The admissible heuristic factor of the planner's cost (smallest free leaf's scale)."""
        return self._edge_cost.h_scale

    @property
    def scale(self) -> NDArray[np.float64]:
        """Cost per metre in every leaf: ``1 + w * max_risk`` (objective) or the risk scale ``s``."""
        return self._scale

    @functools.cached_property
    def weights(self) -> NDArray[np.float64]:
        """(E,) edge weights aligned with ``adjacency.indices`` [m], built on first use (8 bytes per edge)."""
        return self._edge_cost.edge_weights(self.decomposition, self.adjacency)

    @functools.cached_property
    def graph(self) -> Any:
        """(L, L) ``scipy.sparse.csr_matrix`` of the edge costs, built on first use."""
        import scipy.sparse

        adj = self.adjacency
        return scipy.sparse.csr_matrix(
            (self.weights, adj.indices, adj.indptr), shape=(len(self.decomposition),) * 2
        )

    # -- endpoints --------------------------------------------------------------
    def _endpoint(
        self, value: ArrayLike, name: str, snap_m: float | None
    ) -> tuple[NDArray[np.float64], int, float]:
        dec = self.decomposition
        p = as_point(value, name)
        xy = (float(p[0]), float(p[1]))
        index = 0 if name == "start" else 1
        xmin, ymin, xmax, ymax = dec.extent
        if not (xmin <= p[0] <= xmax and ymin <= p[1] <= ymax):
            detail = (
                f"({float(p[0])!r}, {float(p[1])!r}) is outside the decomposition's extent "
                f"({xmin:.6g}, {ymin:.6g}, {xmax:.6g}, {ymax:.6g}) [m]"
            )
            raise InvalidInputError(
                f"{name} {detail}", point=name, point_index=index, reason="outside", detail=detail, xy=xy
            )
        leaf = int(dec.locate(p))
        if leaf >= 0 and dec.zones[leaf] > 0:
            return p, leaf, 0.0
        if snap_m is None or snap_m <= 0:
            detail = (
                f"({float(p[0])!r}, {float(p[1])!r}) lies in an obstacle cell (zone 0); "
                "move it out of the building, or give snap_m (a distance [m]) to move it to the "
                "nearest free cell"
            )
            raise InvalidInputError(
                f"{name} {detail}", point=name, point_index=index, reason="obstacle", detail=detail, xy=xy
            )
        # nearest point of each free closed square, pulled slightly inside it (and kept
        # inside the extent: the root square may reach beyond it); one pass, no temporaries
        k, qx, qy, d = nearest_free_point(
            float(p[0]),
            float(p[1]),
            dec.ix,
            dec.iy,
            dec.level,
            dec.zones,
            dec.depth,
            dec.origin[0],
            dec.origin[1],
            dec.unit_m,
            xmin,
            ymin,
            xmax,
            ymax,
        )
        if k < 0 or d > snap_m:
            detail = (
                f"({float(p[0])!r}, {float(p[1])!r}) lies in an obstacle cell and no free cell "
                f"is within snap_m = {snap_m:g} m"
            )
            raise InvalidInputError(
                f"{name} {detail}",
                point=name,
                point_index=index,
                reason="no_free_cell",
                detail=detail,
                xy=xy,
                snap_m=snap_m,
            )
        return np.array([qx, qy]), int(k), float(d)

    # -- planning -----------------------------------------------------------------
    def plan(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        *,
        smooth: bool = True,
        snap_m: float | None = None,
        refine: bool | None = None,
        suboptimality: float = 0.0,
    ) -> Route:
        """Plan a route from ``start`` to ``goal`` (x, y) [m].

        ``smooth`` applies line-of-sight smoothing; ``refine`` (default: the planner's
        :attr:`refine`) then refines the smoothed route against the field.
        ``suboptimality`` = e > 0 runs weighted A* (heuristic scaled by ``1 + e``): the leaf
        path costs at most ``(1 + e)`` times the optimum and long queries expand far fewer
        cells; the default 0 gives the optimal path. Routes stay inside free cells either way.

        Raises
        ------
        InvalidInputError
            If an endpoint is outside the extent, or in a zone-0 leaf and no
            free leaf is within ``snap_m`` [m], or ``snap_m`` is not None or a
            finite number >= 0, or ``suboptimality`` is not a finite number >= 0.
        NoRouteError
            If no path of free leaves joins them.

        Notes
        -----
        Every endpoint moved by ``snap_m`` is recorded in :attr:`Route.snaps`
        (where from, where to, how far) and logged at WARNING level.
        """
        t0 = time.perf_counter()
        snap_m = _check_snap(snap_m)
        if not (is_finite_number(suboptimality) and suboptimality >= 0):
            raise InvalidInputError(f"suboptimality must be a finite number >= 0, got {suboptimality!r}")
        (s, s_leaf, s_snap), (g, g_leaf, g_snap) = self._endpoints(start, goal, snap_m)
        cells, cost, expanded = self._search(s, s_leaf, g, g_leaf, float(suboptimality))
        t1 = time.perf_counter()
        way, refined, t2 = self._waypoints(s, g, cells, smooth=smooth, refine=refine)
        t3 = time.perf_counter()
        return Route(
            waypoints=way,
            length_m=polyline_length(way),
            cost=cost,
            cells=cells,
            smoothed=smooth,
            search_s=t1 - t0,
            smooth_s=t2 - t1,
            start=s,
            goal=g,
            snapped_m=(s_snap, g_snap),
            expanded=expanded,
            refined=refined,
            refine_s=t3 - t2,
            snaps=_snaps(start, s, s_snap, goal, g, g_snap),
        )

    def _endpoints(
        self, start: ArrayLike, goal: ArrayLike, snap_m: float | None
    ) -> tuple[tuple[NDArray[np.float64], int, float], tuple[NDArray[np.float64], int, float]]:
        """Both endpoints located (and snapped); each snap logged."""
        ends = self._endpoint(start, "start", snap_m), self._endpoint(goal, "goal", snap_m)
        for name, (p, _, d), given in zip(("start", "goal"), ends, (start, goal), strict=True):
            if d > 0:
                a = np.asarray(given, dtype=float).reshape(2)
                log.info(
                    "%s (%.6g, %.6g) lies in an obstacle cell: moved %.2f m to (%.6g, %.6g)",
                    name,
                    a[0],
                    a[1],
                    d,
                    float(p[0]),
                    float(p[1]),
                )
        return ends

    def _search(
        self, s: NDArray[np.float64], s_leaf: int, g: NDArray[np.float64], g_leaf: int, suboptimality: float
    ) -> tuple[NDArray[np.int64], float, int]:
        """``(cells, cost, expanded)`` of the leaf path from ``s`` to ``g``, or NoRouteError."""
        if s_leaf == g_leaf:
            return np.array([s_leaf], dtype=np.int64), float(self._scale[s_leaf] * np.hypot(*(g - s))), 0
        optimal = suboptimality == 0  # weighted searches are one-way, without landmarks
        ws = self._workspaces.acquire()
        try:
            cells, cost, expanded = astar(
                self._search_graph,
                s_leaf,
                g_leaf,
                cost=self._edge_cost,
                landmarks=self.landmarks if optimal else None,
                workspace=ws,
                bidirectional=self.bidirectional and optimal,
                suboptimality=suboptimality,
            )
        finally:
            self._workspaces.release(ws)
        if len(cells) == 0:
            raise NoRouteError(
                f"no route from start ({s[0]:.6g}, {s[1]:.6g}) to goal ({g[0]:.6g}, {g[1]:.6g}): "
                f"no chain of free cells joins them ({expanded} cells searched)"
            )
        return cells, cost, expanded

    def _waypoints(
        self,
        s: NDArray[np.float64],
        g: NDArray[np.float64],
        cells: NDArray[np.int64],
        *,
        smooth: bool,
        refine: bool | None,
    ) -> tuple[NDArray[np.float64], bool, float]:
        """``(waypoints, refined, t_smoothed)``: the leaf path's transition points, smoothed and
        refined; ``t_smoothed`` is the ``perf_counter`` time when smoothing ended."""
        dec = self.decomposition
        raw = np.vstack([s, transition_points(dec, cells), g]) if len(cells) > 1 else np.vstack([s, g])
        scale = self._scale if self.cost == "objective" else None
        way = smooth_path(dec, raw, cells, scale=scale) if smooth else raw
        t2 = time.perf_counter()
        do_refine = self.refine if refine is None else refine
        if do_refine and not (self.field is not None and self.cost == "objective"):
            raise InvalidInputError("refine=True needs a planner with field= and the 'objective' cost")
        if do_refine and smooth:
            assert self.field is not None
            way = refine_path(
                dec, way, self.field, risk_weight=self.risk_weight, options=self._refine_options
            )
            return way, True, t2
        return way, False, t2

    def plan_many(
        self,
        pairs: Iterable[tuple[ArrayLike, ArrayLike]],
        *,
        smooth: bool = True,
        snap_m: float | None = None,
        errors: Literal["raise", "return"] = "raise",
        refine: bool | None = None,
        suboptimality: float = 0.0,
    ) -> list[Route | SkyrouteError]:
        """Plan many (start, goal) pairs over the same graph (no per-query rebuild).

        With ``errors="return"`` a failed query yields its exception object in
        the list instead of raising.
        """
        if errors not in ("raise", "return"):
            raise InvalidInputError(f"errors must be 'raise' or 'return', got {errors!r}")
        out: list[Route | SkyrouteError] = []
        for start, goal in pairs:
            try:
                out.append(
                    self.plan(
                        start, goal, smooth=smooth, snap_m=snap_m, refine=refine, suboptimality=suboptimality
                    )
                )
            except SkyrouteError as exc:
                if errors == "raise":
                    raise
                out.append(exc)
        return out

    def plan_via(
        self,
        points: Sequence[ArrayLike],
        *,
        smooth: bool = True,
        snap_m: float | None = None,
        refine: bool | None = None,
        suboptimality: float = 0.0,
    ) -> Route:
        """A route through ``points`` in order (start, vias..., goal), legs joined.

        Raises
        ------
        InvalidInputError
            As :meth:`plan`; for a bad point, ``point_index`` is its index in ``points``
            and ``point`` its name (``"from"``, ``"via.0"``, ..., ``"to"``: :func:`point_name`).
        NoRouteError
            As :meth:`plan`, with ``leg`` (the index of the leg without a route) and
            ``from_point`` / ``to_point`` (its ends' names).
        """
        if len(points) < 2:
            raise InvalidInputError(f"plan_via needs at least 2 points, got {len(points)}")
        snap_m = _check_snap(snap_m)
        legs = []
        for i, (a, b) in enumerate(zip(points[:-1], points[1:], strict=True)):
            try:
                legs.append(
                    self.plan(a, b, smooth=smooth, snap_m=snap_m, refine=refine, suboptimality=suboptimality)
                )
            except InvalidInputError as exc:  # which point: an index among all the points, and its name
                if exc.point_index is not None:
                    exc.point_index += i
                    exc.point = point_name(exc.point_index, len(points))
                raise
            except NoRouteError as exc:
                exc.leg = i
                exc.from_point, exc.to_point = point_name(i, len(points)), point_name(i + 1, len(points))
                raise
        way = np.vstack([legs[0].waypoints] + [leg.waypoints[1:] for leg in legs[1:]])
        cells = np.concatenate([legs[0].cells] + [leg.cells[1:] for leg in legs[1:]])
        return Route(
            waypoints=way,
            length_m=polyline_length(way),
            cost=float(sum(leg.cost for leg in legs)),
            cells=cells,
            smoothed=smooth,
            search_s=sum(leg.search_s for leg in legs),
            smooth_s=sum(leg.smooth_s for leg in legs),
            start=legs[0].start,
            goal=legs[-1].goal,
            snapped_m=(legs[0].snapped_m[0], legs[-1].snapped_m[1]),
            expanded=sum(leg.expanded for leg in legs),
            refined=all(leg.refined for leg in legs),
            refine_s=sum(leg.refine_s for leg in legs),
            snaps=tuple(
                {
                    i + sn.point: dataclasses.replace(sn, point=i + sn.point)
                    for i, leg in enumerate(legs)
                    for sn in leg.snaps
                }.values()
            ),
        )

    def __repr__(self) -> str:
        edges = "implicit graph" if self._adjacency is None else f"{self._adjacency.n_edges} edges"
        return f"Planner({len(self.decomposition)} leaves, {edges})"


def point_name(index: int, count: int) -> str:
    """The name of point ``index`` of ``count`` route points: ``"from"``, ``"via.0"``, ..., ``"to"``.

    The service's request fields: vias count from 0 (``via.0`` is the first via, point 1).

    Examples
    --------
    >>> [point_name(i, 4) for i in range(4)]
    ['from', 'via.0', 'via.1', 'to']
    """
    if index == 0:
        return "from"
    return "to" if index == count - 1 else f"via.{index - 1}"


def _snaps(
    start: ArrayLike,
    s: NDArray[np.float64],
    s_snap: float,
    goal: ArrayLike,
    g: NDArray[np.float64],
    g_snap: float,
) -> tuple[Snap, ...]:
    """The :class:`Snap` of each endpoint moved off an obstacle (point 0 start, 1 goal)."""
    return tuple(
        Snap(i, tuple(np.asarray(a, dtype=float).reshape(2).tolist()), (float(b[0]), float(b[1])), d)
        for i, (a, b, d) in enumerate(((start, s, s_snap), (goal, g, g_snap)))
        if d > 0
    )


def _check_snap(snap_m: Any) -> float | None:
    """``snap_m`` validated: None, or a finite distance >= 0 [m] (NaN and inf refused)."""
    if snap_m is None:
        return None
    if not (is_finite_number(snap_m) and snap_m >= 0):
        raise InvalidInputError(f"snap_m must be None or a finite distance >= 0 [m], got {snap_m!r}")
    return float(snap_m)
