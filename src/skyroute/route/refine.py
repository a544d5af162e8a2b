"""Continuous refinement of a smoothed route against the true risk field.

The route's objective is ``J = integral of (1 + w R(x)) ds`` (docs/design.md). The planner
minimises it over the leaf graph with each leaf's risk bound; refinement then moves the
interior waypoints (after inserting a few where the field is not negligible) by projected
gradient descent on ``J`` evaluated against the *true* field ``R``, accepting a step only when
``J`` decreases and every segment still crosses only free leaves (the exact leaf walk of
:func:`skyroute.route.smoothing.segment_allowed`), so a refined route never enters a leaf that may
hold an obstacle.

Coordinates are the decomposition's local metric coordinates [m].
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.validate import as_waypoints
from skyroute.decomposition.quadtree import Decomposition
from skyroute.field.risk_field import RiskField
from skyroute.route.smoothing import segments_free

__all__ = ["RefineOptions", "auto_sample_m", "refine_path", "risk_gradient", "route_objective"]

_FD_STEP_M = 1e-3
"""Central-difference step of the fallback gradient [m]."""

GradientFn = Callable[[RiskField, NDArray[np.float64]], NDArray[np.float64]]


def risk_gradient(field: RiskField, xy: NDArray[np.float64]) -> NDArray[np.float64]:
    """Gradient of the field's risk ``R`` at points ``xy`` (N, 2) [m]: (N, 2) [1/m].

    Uses the field's analytic ``gradient`` (:meth:`RiskField.gradient`) when it has one, else
    central differences
    with a 1 mm step (``R`` is smooth outside obstacles).
    """
    grad = getattr(field, "gradient", None)
    if callable(grad):
        return np.asarray(grad(xy), dtype=np.float64).reshape(-1, 2)
    h = _FD_STEP_M
    pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    n = len(pts)
    dx = np.array([h, 0.0])
    dy = np.array([0.0, h])
    probe = np.concatenate([pts + dx, pts - dx, pts + dy, pts - dy])
    r = np.asarray(field.risk(probe), dtype=np.float64)
    return np.column_stack([(r[:n] - r[n : 2 * n]) / (2 * h), (r[2 * n : 3 * n] - r[3 * n :]) / (2 * h)])


@dataclass(frozen=True)
class RefineOptions:
    """Options of :func:`refine_path` (validated).

    Attributes
    ----------
    iterations : int
        Gradient steps at most.
    sample_m : float
        Spacing of the quadrature samples along each segment [m].
    insert_m : float
        Segments where the sampled risk exceeds ``insert_risk`` are cut into pieces of at most
        this length [m] before descent (0 disables insertion).
    insert_risk : float
        Risk above which a segment gets extra waypoints.
    active_risk : float
        Only waypoints next to a segment whose sampled risk exceeds this move (elsewhere the
        route is already straight in negligible risk, and its samples are not re-evaluated).
    """

    iterations: int = 6
    sample_m: float = 1.0
    insert_m: float = 12.0
    insert_risk: float = 0.02
    active_risk: float = 1e-4

    def __post_init__(self) -> None:
        if isinstance(self.iterations, bool) or not (
            isinstance(self.iterations, int) and self.iterations >= 0
        ):
            raise InvalidInputError(f"iterations must be an integer >= 0, got {self.iterations!r}")
        for name in ("sample_m", "insert_risk", "active_risk"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise InvalidInputError(f"{name} must be > 0, got {v!r}")
        v = self.insert_m
        if isinstance(v, bool) or not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
            raise InvalidInputError(f"insert_m must be >= 0, got {self.insert_m!r}")


def auto_sample_m(field: RiskField) -> float:
    """Quadrature spacing for ``field`` [m]: a fifth of the narrowest unit's length scale
    ``sqrt(lambda_min(A))``, within [0.25, 2] m (0.89 m for A = 20 I, 2 m for A = 100 I)."""
    mats = field.repulsion_matrices()
    lam = min(float(np.linalg.eigvalsh(np.array([r0, r1], dtype=np.float64))[0]) for r0, r1, _ in mats)
    return float(min(2.0, max(0.25, 0.2 * math.sqrt(max(lam, 0.0)))))


def _samples(a: NDArray[np.float64], b: NDArray[np.float64], sample_m: float):  # type: ignore[no-untyped-def]
    """Midpoint-rule samples of segments a[k] -> b[k]: (points, segment of each, t, lengths, counts)."""
    d = b - a
    seg_len = np.hypot(d[:, 0], d[:, 1])
    n_sub = np.maximum(1, np.ceil(seg_len / sample_m).astype(np.int64))
    seg = np.repeat(np.arange(len(seg_len)), n_sub)
    local = np.arange(len(seg)) - np.repeat(np.cumsum(n_sub) - n_sub, n_sub)
    t = (local + 0.5) / n_sub[seg]
    pts = a[seg] + t[:, None] * d[seg]
    return pts, seg, t, seg_len, n_sub


def route_objective(
    waypoints: ArrayLike, field: RiskField, *, risk_weight: float, sample_m: float = 1.0
) -> float:
    """``J = integral of (1 + risk_weight * R) ds`` of a polyline [m] (midpoint rule, samples
    at most ``sample_m`` [m] apart), the objective :func:`refine_path` lowers."""
    w = np.asarray(waypoints, dtype=np.float64)
    if len(w) < 2:
        return 0.0
    pts, seg, _, seg_len, n_sub = _samples(w[:-1], w[1:], sample_m)
    r = np.asarray(field.risk(pts), dtype=np.float64)
    ds = (seg_len / n_sub)[seg]
    return float(np.sum((1.0 + risk_weight * r) * ds))


def _risk_and_gradient(field, pts, gradient):  # type: ignore[no-untyped-def]
    """Risk and its gradient at ``pts``; one field call for both with the default gradient."""
    if gradient is risk_gradient and callable(getattr(field, "risk_and_gradient", None)):
        r, g = field.risk_and_gradient(pts)
        return np.asarray(r, dtype=np.float64), np.asarray(g, dtype=np.float64).reshape(-1, 2)
    if gradient is risk_gradient and not callable(getattr(field, "gradient", None)):
        # forward differences: the risk at the samples is needed anyway
        h = _FD_STEP_M
        n = len(pts)
        probe = np.concatenate([pts, pts + np.array([h, 0.0]), pts + np.array([0.0, h])])
        r = np.asarray(field.risk(probe), dtype=np.float64)
        g = np.column_stack([(r[n : 2 * n] - r[:n]) / h, (r[2 * n :] - r[:n]) / h])
        return r[:n], g
    return np.asarray(field.risk(pts), dtype=np.float64), np.asarray(gradient(field, pts), dtype=np.float64)


def _objective_and_gradient(w, segs, field, risk_weight, sample_m, gradient):  # type: ignore[no-untyped-def]
    """J over the segments ``segs`` (k -> k + 1) of ``w``, and its gradient w.r.t. every waypoint.

    For a segment a -> b of length L and f = 1 + w R: dJ/da = -u int f dt + L int (1 - t) grad f dt,
    dJ/db = u int f dt + L int t grad f dt (u the unit direction, t in [0, 1]).
    """
    a = w[segs]
    b = w[segs + 1]
    pts, seg, t, seg_len, n_sub = _samples(a, b, sample_m)
    r, gr = _risk_and_gradient(field, pts, gradient)
    gr = gr * risk_weight
    f = 1.0 + risk_weight * r
    ds = (seg_len / n_sub)[seg]
    j = float(np.sum(f * ds))
    n_seg = len(segs)
    mean_f = np.bincount(seg, weights=f / n_sub[seg], minlength=n_seg)
    u = (b - a) / np.maximum(seg_len, 1e-12)[:, None]
    wa = ((1.0 - t) * ds)[:, None] * gr
    wb = (t * ds)[:, None] * gr
    ga = -u * mean_f[:, None] + np.column_stack(
        [np.bincount(seg, weights=wa[:, k], minlength=n_seg) for k in range(2)]
    )
    gb = u * mean_f[:, None] + np.column_stack(
        [np.bincount(seg, weights=wb[:, k], minlength=n_seg) for k in range(2)]
    )
    g = np.zeros_like(w)
    np.add.at(g, segs, ga)
    np.add.at(g, segs + 1, gb)
    return j, g


def _insert(w: NDArray[np.float64], peak: NDArray[np.float64], options: RefineOptions) -> NDArray[np.float64]:
    """Cut segments whose sampled peak risk exceeds ``insert_risk`` into pieces <= insert_m [m]."""
    if options.insert_m <= 0:
        return w
    seg_len = np.hypot(*np.diff(w, axis=0).T)
    m = np.where(peak > options.insert_risk, np.ceil(seg_len / options.insert_m), 1).astype(np.int64)
    if (m <= 1).all():
        return w
    out = [w[:1]]
    for k in range(len(seg_len)):
        if m[k] > 1:
            t = np.arange(1, m[k])[:, None] / m[k]
            out.append(w[k] + t * (w[k + 1] - w[k]))
        out.append(w[k + 1 : k + 2])
    return np.vstack(out)


def _segment_peaks(w: NDArray[np.float64], field: RiskField, sample_m: float) -> NDArray[np.float64]:
    pts, seg, _, seg_len, _ = _samples(w[:-1], w[1:], sample_m)
    r = np.asarray(field.risk(pts), dtype=np.float64)
    peak = np.zeros(len(seg_len))
    np.maximum.at(peak, seg, r)
    return peak


def refine_path(
    dec: Decomposition,
    waypoints: ArrayLike,
    field: RiskField,
    *,
    risk_weight: float,
    options: RefineOptions | None = None,
    gradient: GradientFn = risk_gradient,
) -> NDArray[np.float64]:
    """Lower ``J = integral of (1 + risk_weight R) ds`` of a route against the true field ``R``,
    keeping every segment in free leaves.

    Parameters
    ----------
    dec
        The decomposition the route was planned on (local metric coordinates [m]); its free
        leaves bound where segments may go.
    waypoints
        (K, 2) route [m]; start and goal stay fixed. Its segments should cross only free leaves
        (true of a planned route); refinement never moves a segment out of them.
    field
        The true risk field (same coordinates).
    risk_weight
        ``w`` of the objective, >= 0.
    options
        :class:`RefineOptions` (default ``RefineOptions()``).
    gradient
        ``gradient(field, xy) -> (N, 2)`` [1/m], the risk gradient (default
        :func:`risk_gradient`: the field's own when it has one, else central differences).

    Returns
    -------
    (K', 2) float array
        The refined waypoints, the same start and goal; :func:`route_objective` (at
        ``options.sample_m``) is never above the input's, and every segment crosses only free
        leaves (exact leaf walk). The input itself when nothing improved.

    Raises
    ------
    InvalidInputError
        On a bad ``risk_weight`` or waypoint array.

    Notes
    -----
    Segments whose sampled risk exceeds ``insert_risk`` get waypoints every ``insert_m``; the
    waypoints next to segments with risk above ``active_risk`` then take up to ``iterations``
    projected gradient steps: the step length starts at a quarter of the smallest leaf for the
    waypoint with the largest gradient, grows by 1.5 after an accepted step and halves after a
    rejected one; a step is accepted only when ``J`` falls; a waypoint whose segments would leave
    the free leaves stays where it was. Issue 11; docs/design.md "The route objective".
    """
    opts = options or RefineOptions()
    return _refine(dec, waypoints, field, risk_weight=risk_weight, opts=opts, gradient=gradient)


def _refine(dec, waypoints, field, *, risk_weight, opts, gradient):  # type: ignore[no-untyped-def]
    if isinstance(risk_weight, bool) or not (
        isinstance(risk_weight, int | float) and math.isfinite(risk_weight) and risk_weight >= 0
    ):
        raise InvalidInputError(f"risk_weight must be a finite number >= 0, got {risk_weight!r}")
    w_in = as_waypoints(waypoints)
    if len(w_in) < 2 or opts.iterations == 0 or risk_weight == 0:
        return w_in
    peak = _segment_peaks(w_in, field, opts.sample_m)
    w = _insert(w_in, peak, opts)
    if len(w) > len(w_in):
        peak = _segment_peaks(w, field, opts.sample_m)
    hot = peak > opts.active_risk
    movable = np.zeros(len(w), dtype=bool)
    movable[:-1] |= hot
    movable[1:] |= hot
    movable[0] = movable[-1] = False
    if not movable.any():
        return w_in
    segs = np.flatnonzero(movable[:-1] | movable[1:]).astype(np.int64)
    j, g = _objective_and_gradient(w, segs, field, risk_weight, opts.sample_m, gradient)
    j_start = j
    g[~movable] = 0.0
    max_step = 0.25 * float(dec.sizes.min())
    alpha = None
    for _ in range(opts.iterations):
        gn = np.hypot(g[:, 0], g[:, 1])
        top = float(gn.max())
        if not top > 0:
            break
        if alpha is None:
            alpha = max_step / top
        step = -alpha * g
        sn = np.hypot(step[:, 0], step[:, 1])
        step *= np.minimum(1.0, max_step / np.maximum(sn, 1e-300))[:, None]
        cand = w + step
        ok = segments_free(dec, cand, segs)
        if not ok.all():
            # pin the waypoints at both ends of each blocked segment, then check again
            bad = segs[~ok]
            cand[bad] = w[bad]
            cand[bad + 1] = w[bad + 1]
            if not segments_free(dec, cand, segs).all():
                alpha *= 0.5
                continue
        j_new, g_new = _objective_and_gradient(cand, segs, field, risk_weight, opts.sample_m, gradient)
        if j_new < j:
            w, j, g = cand, j_new, g_new
            g[~movable] = 0.0
            alpha *= 1.5
        else:
            alpha *= 0.5
    if j >= j_start:
        return w_in
    # accepted steps lower J; the inserted waypoints shift the quadrature samples, so check
    # against the input at its own samples
    sm = opts.sample_m
    if route_objective(w, field, risk_weight=risk_weight, sample_m=sm) > route_objective(
        w_in, field, risk_weight=risk_weight, sample_m=sm
    ):
        return w_in
    return w
