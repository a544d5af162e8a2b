"""Edge costs of the leaf graph: the risk scale of each leaf and the CSR edge weights.

Two cost models (docs/design.md "The route objective"):

- ``"objective"`` (default, issue 11): routes minimise ``J = integral of (1 + w r) ds`` with
  ``r`` each leaf's continuous risk bound (``Decomposition.max_risk``) and ``w`` the risk
  weight (:data:`DEFAULT_RISK_WEIGHT`). The edge between adjacent leaves ``a`` and ``b``
  runs from centre to centre through the midpoint ``p`` of their shared edge (or corner) and
  weighs ``(1 + w r_a) |c_a - p| + (1 + w r_b) |p - c_b|``: each half inside its own leaf.
- ``"paper"``: ``d(q_a, q_b) = s(q_b) * |c_a - c_b|`` with the target leaf's zone scale
  ``s = 1 + 2 * upper_risk`` (paper Section III-B.2, NOTES.md); a callable cost model gives
  other scales ``s >= 1`` in the same form.

Every weight is at least the centre distance times the smallest scale of a free leaf, so
A* with that scale times the Euclidean heuristic is consistent.

Memory: the planner stores the float64 weights (8 bytes per directed edge, ~60 bytes per free
leaf) up to ``STORED_WEIGHTS_MAX_EDGES`` edges (:mod:`skyroute.route.planner`); above that the
A* kernel computes each weight during the search from the per-leaf scale (8 bytes per leaf),
with the same compiled formula as the stored weights (``skyroute.graph._cost_kernel``), so the
search is the same bit for bit (tested). float32 weights would change route costs and ties.

The search takes its cost as one :class:`EdgeCost`: the per-leaf scale, the edge form
(``"paper"`` or ``"objective"``) and the admissible heuristic factor that belongs to it. A new
cost (time-dependent obstacles, issue 25; per-level costs, issue 24) is a new ``EdgeCost`` form
or stored weights on a new :class:`~skyroute.graph.leaf_graph.LeafGraph`, not new arguments of
:func:`~skyroute.graph.astar.astar` or its callers.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.decomposition.quadtree import Decomposition
from skyroute.graph._cost_kernel import objective_weights_kernel, paper_weights_kernel
from skyroute.graph.adjacency import Adjacency
from skyroute.kernel_cache import readonly

__all__ = [
    "COST_NAMES",
    "DEFAULT_RISK_WEIGHT",
    "CostModel",
    "EdgeCost",
    "check_risk_weight",
    "default_cost",
    "edge_weights",
    "heuristic_scale",
    "objective_edge_weights",
    "objective_scale",
    "resolve_cost",
]

CostModel = Callable[[NDArray[np.float64]], NDArray[np.float64]]

DEFAULT_RISK_WEIGHT = 6.0
"""Default ``w`` of ``J = integral of (1 + w r) ds``: metres of detour accepted per risk x metre
avoided. Chosen from ``benchmarks/cost_resolution.py`` and ``benchmarks/peer_larp.py`` (issue 11:
the smallest weight whose routes carry <= 0.8x the authors' package's cumulative risk at <= 1.02x
its length on the synthetic and the three real-map settings)."""

COST_NAMES = ("objective", "paper")
"""Named cost models."""


def check_risk_weight(risk_weight: object) -> float:
    """``risk_weight`` as a float, or InvalidInputError unless it is a finite number >= 0."""
    if isinstance(risk_weight, bool) or not isinstance(risk_weight, int | float):
        raise InvalidInputError(f"risk_weight must be a finite number >= 0, got {risk_weight!r}")
    w = float(risk_weight)
    if not (math.isfinite(w) and w >= 0):
        raise InvalidInputError(f"risk_weight must be a finite number >= 0, got {risk_weight!r}")
    return w


def objective_scale(dec: Decomposition, *, risk_weight: float = DEFAULT_RISK_WEIGHT) -> NDArray[np.float64]:
    """Per-leaf ``1 + risk_weight * max_risk``: the objective's cost per metre in each leaf."""
    w = check_risk_weight(risk_weight)
    s = np.negative(np.asarray(dec.risk_m, dtype=np.float64))  # one (L,) array, updated in place:
    np.exp(s, out=s)  # the same bits as 1 + w * max_risk
    s *= w
    s += 1.0
    return s


def objective_edge_weights(
    dec: Decomposition, adj: Adjacency, scale: NDArray[np.float64]
) -> NDArray[np.float64]:
    """CSR edge weights ``scale[a] |c_a - p| + scale[b] |p - c_b|`` [m] (``p`` the midpoint of
    the shared edge or corner), aligned with ``adj.indices``; symmetric. Compiled kernel, no
    per-edge temporaries."""
    s = readonly(scale, np.float64)  # one kernel signature whether the caller's scale is frozen or not
    return objective_weights_kernel(  # type: ignore[no-any-return]
        adj.indptr, adj.indices, dec.centers, dec.level, np.int64(dec.depth), float(dec.unit_m), s
    )


def default_cost(upper_risk: NDArray[np.float64]) -> NDArray[np.float64]:
    """Risk scale ``s = 1 + 2 * upper_risk`` (1.4 in the safest zone, 3 next to obstacles)."""
    return 1.0 + 2.0 * np.asarray(upper_risk, dtype=np.float64)


def resolve_cost(cost: CostModel | None, upper_risk: NDArray[np.float64]) -> NDArray[np.float64]:
    """Evaluate a cost model once on every leaf's upper risk; validate ``s >= 1``."""
    fn = default_cost if cost is None else cost
    if not callable(fn):
        raise InvalidInputError(f"cost must be a callable of upper risk, got {cost!r}")
    try:
        s = np.asarray(fn(np.asarray(upper_risk, dtype=np.float64)), dtype=np.float64)
    except Exception as exc:
        raise InvalidInputError(f"cost callable failed on the leaves' upper risk: {exc}") from exc
    if s.shape == ():
        s = np.full(len(upper_risk), float(s))
    if s.shape != np.shape(upper_risk):
        raise InvalidInputError(f"cost must return one value per leaf, got shape {s.shape}")
    bad = ~(np.isfinite(s) & (s >= 1.0))  # NaN fails both tests
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InvalidInputError(
            f"cost must return finite values >= 1, got {float(s[i])!r} for leaf {i} "
            f"(upper risk {float(upper_risk[i])!r})"
        )
    return s


def edge_weights(dec: Decomposition, adj: Adjacency, scale: NDArray[np.float64]) -> NDArray[np.float64]:
    """CSR edge weights ``scale[target] * |c_source - c_target|`` [m], aligned with ``adj.indices``.

    Compiled kernel (no per-edge temporaries); float64, 8 bytes per edge.
    """
    s = readonly(scale, np.float64)  # one kernel signature whether the caller's scale is frozen or not
    return paper_weights_kernel(adj.indptr, adj.indices, dec.centers, s)  # type: ignore[no-any-return]


def heuristic_scale(dec: Decomposition, scale: NDArray[np.float64]) -> float:
    """Smallest risk scale of a free leaf: the admissible (and consistent) A* heuristic factor."""
    free = dec.zones > 0
    return float(np.min(scale, where=free, initial=np.inf)) if free.any() else 1.0


EDGE_FORMS = ("paper", "objective")
"""Edge forms of :class:`EdgeCost`."""


@dataclass(frozen=True, eq=False)
class EdgeCost:
    """The cost a search minimises: per-leaf scale, edge form and admissible heuristic factor.

    Parameters
    ----------
    scale
        (L,) cost per metre in each leaf (float64, read-only copy kept).
    form
        ``"objective"``: edge ``a -> b`` weighs ``scale[a] |c_a - p| + scale[b] |p - c_b|``
        (``p`` the midpoint of the shared edge or corner; symmetric). ``"paper"``:
        ``scale[b] |c_a - c_b|`` (the target leaf's scale; not symmetric).
    h_scale
        Heuristic factor: ``h_scale * |c_n - c_goal|`` must not exceed the cost of any path
        from ``n`` to the goal (true when every edge weighs at least ``h_scale`` times its
        centre distance, e.g. the smallest free leaf's scale, :func:`heuristic_scale`).
        ``0`` makes the search Dijkstra's.

    Examples
    --------
    >>> import numpy as np
    >>> c = EdgeCost(np.array([1.0, 2.0]), form="objective", h_scale=1.0)
    >>> c.symmetric, EdgeCost(c.scale, form="paper", h_scale=1.0).symmetric
    (True, False)
    >>> EdgeCost(c.scale, form="objective", h_scale=-1.0)
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: h_scale must be a finite number >= 0, got -1.0
    """

    scale: NDArray[np.float64]
    form: Literal["paper", "objective"]
    h_scale: float

    def __post_init__(self) -> None:
        if self.form not in EDGE_FORMS:
            raise InvalidInputError(f"form must be 'paper' or 'objective', got {self.form!r}")
        h = self.h_scale
        if isinstance(h, bool) or not isinstance(h, int | float) or not (math.isfinite(h) and h >= 0):
            raise InvalidInputError(f"h_scale must be a finite number >= 0, got {h!r}")
        s = np.ascontiguousarray(self.scale, dtype=np.float64)
        if s.ndim != 1:
            raise InvalidInputError(f"scale must be one value per leaf (L,), got shape {s.shape}")
        if s.flags.writeable:
            s = s.view()
            s.setflags(write=False)
        object.__setattr__(self, "scale", s)
        object.__setattr__(self, "h_scale", float(h))

    @classmethod
    def of(
        cls, dec: Decomposition, scale: NDArray[np.float64], *, form: Literal["paper", "objective"]
    ) -> EdgeCost:
        """The cost of per-leaf ``scale`` over ``dec`` with its consistent heuristic
        (:func:`heuristic_scale`)."""
        return cls(scale, form=form, h_scale=heuristic_scale(dec, scale))

    @property
    def symmetric(self) -> bool:
        """Whether edge ``a -> b`` weighs what ``b -> a`` does (what a bidirectional search needs)."""
        return self.form == "objective"

    def edge_weights(self, dec: Decomposition, adj: Adjacency) -> NDArray[np.float64]:
        """(E,) weights of this cost on ``adj``'s edges, aligned with ``adj.indices`` [m]."""
        if self.form == "objective":
            return objective_edge_weights(dec, adj, self.scale)
        return edge_weights(dec, adj, self.scale)
