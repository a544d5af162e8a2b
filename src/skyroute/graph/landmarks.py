"""Landmark (ALT) lower bounds for exact A* on large maps.

ALT = A*, Landmarks and the Triangle inequality (Goldberg and Harrelson, "Computing the
shortest path: A* search meets graph theory", SODA 2005). A few landmark leaves ``L`` on
the boundary of the map get their objective-cost distance ``d(L, n)`` to every leaf ``n``
(one Dijkstra each, compiled, in threads). The objective edge weight is symmetric
(:func:`~skyroute.graph.cost.objective_edge_weights`: the two half-edges are the same
whichever way they are walked), so ``d(n, g) >= |d(L, g) - d(L, n)|`` for every leaf and
the search's heuristic becomes the largest of these bounds and the Euclidean one: still a
lower bound, so A* stays optimal, and on long queries it expands far fewer leaves.

Distances are stored as uint16 levels per landmark, floored: level ``q`` means
``q * step <= d < (q + 1) * step`` with ``step`` the landmark's largest distance / 65534,
and the bound drops one step, so rounding never makes it exceed the true cost. The
floored bound may be inconsistent by up to one step per edge; the optimal search reopens
a node when it finds a cheaper path to it, so the cost stays the optimum (tested against
plain A* and Dijkstra).

Landmarks belong to one decomposition and cost: :func:`cost_fingerprint` (SHA-256 of the
leaves and their cost scale) is stored with them and checked by the planner, so the
distances of another map or risk weight are refused instead of silently breaking
optimality. :func:`save_landmarks` / :func:`load_landmarks` keep them in a ``.npz`` file
(plain arrays, no pickle), so the preprocessing runs once per build.

Memory: ``2 * count`` bytes per leaf (all leaves, zone 0 included, so lookups index by
leaf), e.g. 32 B per leaf with 16 landmarks; building adds one float64 distance array
(8 B per leaf) and a heap per thread. The paper cost (``s(b) |c_a - c_b|``) is not
symmetric: landmarks serve the objective cost only.
"""

from __future__ import annotations

import hashlib
import logging
import os
import threading
import time
import zipfile
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.atomic import atomic_write
from skyroute.decomposition.quadtree import Decomposition
from skyroute.graph._landmarks_kernel import (
    UNREACHED,
    dijkstra_kernel,
    nearest_free_leaf,
    quantise_kernel,
)
from skyroute.graph.adjacency import Adjacency, ImplicitAdjacency
from skyroute.kernel_cache import readonly

__all__ = [
    "UNREACHED",
    "Landmarks",
    "boundary_landmarks",
    "cost_fingerprint",
    "landmarks",
    "load_landmarks",
    "save_landmarks",
]

log = logging.getLogger(__name__)

_CHUNK = 1 << 16
# read-only like the graph's arrays: the kernels' calls of the neighbour routine (compiled once,
# skyroute.graph._adjacency_kernel.free_neighbours) then have the search's argument types
_EMPTY_F = readonly(np.empty(0), np.float64)
_EMPTY_I4 = readonly(np.empty(0), np.int32)
_EMPTY_I8 = readonly(np.empty(0), np.int8)
_EMPTY_I64 = readonly(np.empty(0), np.int64)


@dataclass(frozen=True, eq=False)
class Landmarks:
    """Floored objective-cost distances from a few landmark leaves to every leaf (read-only).

    Attributes
    ----------
    leaves : (K,) int64
        Leaf index of each landmark.
    levels : (L, K) uint16
        ``floor(d(leaves[k], n) / step_m[k])`` for leaf ``n``; :data:`UNREACHED` (65535) where
        landmark ``k`` cannot reach ``n`` (zone 0, another component).
    step_m : (K,) float64
        Distance per level of each landmark [m of objective cost].
    fingerprint : str
        :func:`cost_fingerprint` of the decomposition and cost scale they were computed on.
    """

    leaves: NDArray[np.int64]
    levels: NDArray[np.uint16]
    step_m: NDArray[np.float64]
    fingerprint: str

    def __post_init__(self) -> None:
        k = len(self.leaves)
        if self.levels.ndim != 2 or self.levels.shape[1] != k or self.levels.dtype != np.uint16:
            raise InvalidInputError(
                f"levels must be a (leaves, {k}) uint16 array, got {self.levels.dtype} {self.levels.shape}"
            )
        if self.step_m.shape != (k,) or not (np.isfinite(self.step_m).all() and (self.step_m > 0).all()):
            raise InvalidInputError(f"step_m must be {k} finite values > 0, got {self.step_m!r}")
        if self.leaves.ndim != 1 or ((self.leaves < 0) | (self.leaves >= self.levels.shape[0])).any():
            raise InvalidInputError("leaves must be leaf indices below the number of rows of levels")
        if not isinstance(self.fingerprint, str):
            raise InvalidInputError(f"fingerprint must be a str, got {type(self.fingerprint).__name__}")

    @property
    def count(self) -> int:
        """Number of landmarks ``K``."""
        return len(self.leaves)

    @property
    def n_leaves(self) -> int:
        """Number of leaves ``L`` the distances cover."""
        return int(self.levels.shape[0])

    @property
    def nbytes(self) -> int:
        """Memory held [bytes] (2 per leaf and landmark)."""
        return int(self.levels.nbytes + self.step_m.nbytes + self.leaves.nbytes)

    def lower_bound(self, goal: int) -> NDArray[np.float64]:
        """(L,) landmark lower bound on the cost from every leaf to leaf ``goal`` [m].

        ``inf`` where a landmark proves the leaf cannot reach ``goal``; what the A* kernel
        uses (before taking the larger of it and the Euclidean bound), vectorised.
        """
        if not (0 <= int(goal) < self.n_leaves):
            raise InvalidInputError(f"goal must be a leaf index in [0, {self.n_leaves}), got {goal!r}")
        out = np.zeros(self.n_leaves)
        gl = self.levels[int(goal)].astype(np.int64)
        for i in range(0, self.n_leaves, _CHUNK):  # bounded temporaries on metro-size maps
            lv = self.levels[i : i + _CHUNK].astype(np.int64)
            bound = np.maximum(np.abs(lv - gl) - 1, 0) * self.step_m
            cut = (lv == UNREACHED) != (gl == UNREACHED)
            bound[(lv == UNREACHED) | (gl == UNREACHED)] = 0.0
            bound[cut] = np.inf
            if self.count:
                out[i : i + _CHUNK] = bound.max(axis=1)
        return out

    def best(self, start: int, goal: int, count: int) -> NDArray[np.int64]:
        """Columns of the ``count`` landmarks with the largest bound between ``start`` and ``goal``.

        A query that uses only these ("active landmarks", Goldberg and Harrelson) reads fewer
        levels per expansion; the bound stays admissible whichever are used.
        """
        a = self.levels[int(start)].astype(np.int64)
        b = self.levels[int(goal)].astype(np.int64)
        v = np.maximum(np.abs(a - b) - 1, 0) * self.step_m
        v[(a == UNREACHED) | (b == UNREACHED)] = -1.0
        return np.sort(np.argsort(-v, kind="stable")[: max(1, int(count))]).astype(np.int64)


def cost_fingerprint(dec: Decomposition, scale: NDArray[np.float64]) -> str:
    """SHA-256 (hex) of the leaves (``ix``, ``iy``, ``level``, ``zones``, depth) and their cost ``scale``.

    Equal fingerprints mean the same leaf graph with the same edge costs, so the same landmark
    distances.
    """
    h = hashlib.sha256(f"skyroute-landmarks-v1 depth={int(dec.depth)} leaves={len(dec)}".encode())
    for a in (dec.ix, dec.iy, dec.level, dec.zones, np.asarray(scale, dtype=np.float64)):
        h.update(np.ascontiguousarray(a).data)
    return h.hexdigest()


def save_landmarks(path: str | os.PathLike[str], lm: Landmarks) -> None:
    """Write ``lm`` to ``path`` (an uncompressed ``.npz`` of plain arrays), atomically."""
    if not isinstance(lm, Landmarks):
        raise InvalidInputError(f"lm must be a Landmarks, got {type(lm).__name__}")
    with atomic_write(path, "wb") as fh:
        np.savez(
            fh,
            leaves=lm.leaves,
            levels=lm.levels,
            step_m=lm.step_m,
            fingerprint=np.frombuffer(lm.fingerprint.encode("ascii"), dtype=np.uint8),
        )


def load_landmarks(path: str | os.PathLike[str]) -> Landmarks:
    """Read a file written by :func:`save_landmarks` (no pickle; every array's type is checked).

    Raises
    ------
    InvalidInputError
        If the file is missing or is not such a file (names the file and the problem).
    """
    want = {"leaves": np.int64, "levels": np.uint16, "step_m": np.float64, "fingerprint": np.uint8}
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = sorted(set(want) - set(z.files))
            if missing:
                raise InvalidInputError(f"{path}: not a landmarks file (missing {', '.join(missing)})")
            arrays = {k: z[k] for k in want}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        if isinstance(exc, InvalidInputError):
            raise
        raise InvalidInputError(f"{path}: cannot read landmarks: {exc}") from exc
    for k, dt in want.items():
        if arrays[k].dtype != dt:
            raise InvalidInputError(f"{path}: {k} must be {np.dtype(dt)}, got {arrays[k].dtype}")
    try:
        lm = Landmarks(
            leaves=arrays["leaves"],
            levels=arrays["levels"],
            step_m=arrays["step_m"],
            fingerprint=arrays["fingerprint"].tobytes().decode("ascii"),
        )
    except (InvalidInputError, UnicodeDecodeError) as exc:
        raise InvalidInputError(f"{path}: {exc}") from exc
    for a in (lm.leaves, lm.levels, lm.step_m):
        a.setflags(write=False)
    return lm


def boundary_landmarks(dec: Decomposition, count: int) -> NDArray[np.int64]:
    """``count`` free leaves spread evenly along the boundary of ``dec.extent``.

    The leaf containing each of ``count`` points at equal steps around the extent's
    perimeter (slightly inside it), or, if that leaf is an obstacle or missing, the free
    leaf whose centre is nearest. Distinct leaves, in perimeter order (planar selection:
    far landmarks in every direction give tight bounds for long queries through the map).
    """
    count = _check_count(count)
    if not (dec.zones > 0).any():
        raise InvalidInputError("the decomposition has no free leaf to put a landmark on")
    xmin, ymin, xmax, ymax = (float(v) for v in dec.extent)
    w, h = xmax - xmin, ymax - ymin
    inset = 1e-6 * max(w, h)
    per = 2.0 * (w + h)
    out: list[int] = []
    for i in range(count):
        t = per * (i + 0.5) / count
        if t < w:
            p = (xmin + t, ymin + inset)
        elif t < w + h:
            p = (xmax - inset, ymin + (t - w))
        elif t < 2 * w + h:
            p = (xmax - (t - w - h), ymax - inset)
        else:
            p = (xmin + inset, ymax - (t - 2 * w - h))
        leaf = int(dec.locate(np.array(p)))
        if leaf < 0 or dec.zones[leaf] == 0:
            leaf = int(nearest_free_leaf(p[0], p[1], dec.centers, dec.zones))
        if leaf not in out:
            out.append(leaf)
    return np.array(out, dtype=np.int64)


def landmarks(
    dec: Decomposition,
    scale: NDArray[np.float64],
    *,
    count: int = 16,
    graph: Adjacency | ImplicitAdjacency,
    weights: NDArray[np.float64] | None = None,
    sources: NDArray[np.integer] | None = None,
    threads: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Landmarks:
    """Distances from ``count`` boundary landmarks to every leaf under the objective cost.

    Parameters
    ----------
    dec
        The decomposition (local metric coordinates [m]).
    scale
        (L,) objective cost per metre of each leaf (:func:`~skyroute.graph.cost.objective_scale`).
    count
        Number of landmarks (1 to 64); ignored when ``sources`` is given.
    graph
        The leaf graph: CSR :class:`~skyroute.graph.adjacency.Adjacency`, or an
        :class:`~skyroute.graph.adjacency.ImplicitAdjacency` (no stored edges).
    weights
        The objective edge weights aligned with the CSR indices when the caller stores them
        (faster); default: computed with the same compiled formula.
    sources
        Landmark leaves (free); default :func:`boundary_landmarks`.
    threads
        Worker threads (the Dijkstra kernel releases the GIL); default one per CPU. The
        result does not depend on it.
    progress
        Called as ``progress(done, total)`` in the calling thread after each landmark's
        distances (for a progress bar).

    Returns
    -------
    Landmarks

    Examples
    --------
    >>> from skyroute import synthetic_city, decompose
    >>> from skyroute.graph.adjacency import adjacency
    >>> from skyroute.graph.cost import objective_scale
    >>> dec = decompose(synthetic_city(n_buildings=10, size_m=300, seed=2), min_cell_m=4.0)
    >>> lm = landmarks(dec, objective_scale(dec), count=4, graph=adjacency(dec))
    >>> lm.count, lm.levels.shape == (len(dec), 4)
    (4, True)
    >>> bool(lm.lower_bound(int(lm.leaves[0]))[lm.leaves[0]] == 0.0)   # no cost to itself
    True
    """
    n = len(dec)
    scale = np.ascontiguousarray(scale, dtype=np.float64)
    if scale.shape != (n,):
        raise InvalidInputError(f"scale must have one value per leaf ({n}), got shape {scale.shape}")
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
        raise InvalidInputError(f"threads must be None or an integer >= 1, got {threads!r}")
    if progress is not None and not callable(progress):
        raise InvalidInputError(f"progress must be None or a callable (done, total), got {progress!r}")
    if sources is None:
        src = boundary_landmarks(dec, count)
    else:
        src = np.asarray(sources, dtype=np.int64).reshape(-1)
        _check_count(len(src))
        bad = (src < 0) | (src >= n)
        if not bad.any():
            bad = dec.zones[src] == 0
        if bad.any():
            raise InvalidInputError(f"sources must be free leaves of the decomposition, got {sources!r}")
    if isinstance(graph, ImplicitAdjacency):
        if graph.decomposition is not dec:
            raise InvalidInputError("graph must be the ImplicitAdjacency of this decomposition")
        if weights is not None:
            raise InvalidInputError("weights need the CSR graph (an implicit graph stores no edges)")
        indptr: NDArray[np.int64] = readonly(np.zeros(1), np.int64)  # read-only as a CSR graph's
        indices: NDArray[np.integer] = _EMPTY_I4
        codes = np.ascontiguousarray(dec.codes)
        extra = (True, dec.ix, dec.iy, dec.zones, codes, graph.table, np.int64(graph.shift2))
    elif isinstance(graph, Adjacency):
        if len(graph.indptr) != n + 1:
            raise InvalidInputError("graph must be the Adjacency of this decomposition (a row per leaf)")
        indptr, indices = graph.indptr, graph.indices
        extra = (False, _EMPTY_I4, _EMPTY_I4, _EMPTY_I8, _EMPTY_I64, _EMPTY_I64, np.int64(0))
    else:
        raise InvalidInputError(
            f"graph must be an Adjacency or ImplicitAdjacency, got {type(graph).__name__}"
        )
    w = _EMPTY_F if weights is None else readonly(weights, np.float64)  # one kernel signature
    if weights is not None and w.shape != (len(indices),):
        raise InvalidInputError(f"weights must align with the graph's {len(indices)} edges, got {w.shape}")
    k = len(src)
    levels = np.empty((n, k), dtype=np.uint16)
    steps = np.empty(k, dtype=np.float64)
    centers, level, depth, unit = dec.centers, dec.level, np.int64(dec.depth), float(dec.unit_m)
    t0 = time.perf_counter()

    local = threading.local()

    def work(c: int) -> None:
        dist = getattr(local, "dist", None)
        if dist is None:  # one distance buffer per worker thread
            dist = local.dist = np.empty(n, dtype=np.float64)
        reached = dijkstra_kernel(
            indptr, indices, w, scale, level, depth, unit, centers, np.int64(src[c]), dist, *extra
        )
        steps[c] = quantise_kernel(dist, levels, np.int64(c))
        log.debug("landmark %d (leaf %d): %d leaves reached", c, src[c], reached)

    n_threads = max(1, min(k, threads if threads is not None else (os.cpu_count() or 1)))
    with ThreadPoolExecutor(max_workers=n_threads) as pool:
        futures = [pool.submit(work, c) for c in range(k)]
        for done, fut in enumerate(as_completed(futures), start=1):
            fut.result()
            if progress is not None:
                progress(done, k)
    levels.setflags(write=False)
    steps.setflags(write=False)
    src.setflags(write=False)
    log.info(
        "landmarks: %d over %d leaves, %.1f s, %.1f MiB",
        k,
        n,
        time.perf_counter() - t0,
        levels.nbytes / 2**20,
    )
    return Landmarks(leaves=src, levels=levels, step_m=steps, fingerprint=cost_fingerprint(dec, scale))


def _check_count(count: object) -> int:
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or not (1 <= int(count) <= 64):
        raise InvalidInputError(f"count must be an integer from 1 to 64, got {count!r}")
    return int(count)
