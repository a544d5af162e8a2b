"""Edge costs of the leaf graph: the risk scale of each leaf and the CSR edge weights.

Edge cost ``d(q_a, q_b) = s(q_b) * |c_a - c_b|`` with the risk scale ``s >= 1``
of the target leaf (paper Section III-B.2). The default cost model is
``s = 1 + 2 * upper_risk`` (NOTES.md).

The planner does not store the weights: a float64 per-leaf ``s`` (8 bytes per leaf)
is all the search needs, and its kernel computes each weight as :func:`edge_weights`
does, bit for bit (a test checks it on every edge), so A* is identical to a search
over stored float64 weights. Storing them would cost 8 bytes per directed edge
(~60 bytes per free leaf); float32 weights would change route costs and ties.
A cost model whose weights are not ``s(target) * length`` must change both
:func:`edge_weights` and the kernel (``skyroute.graph._astar_kernel``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.decomposition.quadtree import Decomposition
from skyroute.graph._adjacency_kernel import edge_weights_kernel
from skyroute.graph.adjacency import Adjacency

__all__ = ["CostModel", "default_cost", "edge_weights", "heuristic_scale", "resolve_cost"]

CostModel = Callable[[NDArray[np.float64]], NDArray[np.float64]]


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

    Computed by a compiled kernel (no per-edge temporaries); float64, 8 bytes per edge.
    """
    s = np.ascontiguousarray(scale, dtype=np.float64)
    return edge_weights_kernel(adj.indptr, adj.indices, dec.centers, s)  # type: ignore[no-any-return]


def heuristic_scale(dec: Decomposition, scale: NDArray[np.float64]) -> float:
    """Smallest risk scale of a free leaf: the admissible (and consistent) A* heuristic factor."""
    free = dec.zones > 0
    return float(scale[free].min()) if free.any() else 1.0
