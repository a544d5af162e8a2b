"""The risk field as a heat map (:func:`plot_field`), its colour bar marking the zone boundaries."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import Colormap, FuncNorm, LogNorm, Normalize
from numpy.typing import ArrayLike

from skyroute._errors import InvalidInputError
from skyroute.decomposition.quadtree import DEFAULT_ZONES
from skyroute.field.risk_field import RiskField
from skyroute.viz.panel import _axes, _check_side, _colorbar, _metre_labels, _set_view
from skyroute.viz.placement import _add_obstacles, _plan
from skyroute.viz.style import RISK_CMAP, check_extent, extent_of, field_of

__all__ = ["FIELD_SCALES", "plot_field"]

FIELD_SCALES = ("auto", "linear", "log", "distance")
"""Colour scales of :func:`plot_field`."""


def _repulsion_length_m(field: RiskField) -> float:
    """Typical repulsion length sqrt(a) [m] of the field's units: median of sqrt(trace(A) / 2)."""
    mats = field.repulsion_matrices()
    if not mats:
        return 1.0
    lengths = [math.sqrt(max((a[0] + c[1]) / 2.0, 1e-12)) for a, c, _ in mats]
    return float(np.median(np.repeat(lengths, [n for _, _, n in mats])))


def plot_field(
    field: Any,
    *,
    ax: Axes | None = None,
    extent: ArrayLike | None = None,
    resolution: int = 400,
    zone_bounds: Sequence[float] = DEFAULT_ZONES,
    cmap: str | Colormap = RISK_CMAP,
    colorbar: bool = True,
    scale: str = "auto",
    key_side: str = "right",
) -> Axes:
    """Draw the risk R(x) of a field as a heat map, with a colour bar marking the zones.

    Parameters
    ----------
    field
        A :class:`~skyroute.RiskField` (local metres), or a CityMap / saved
        build (its ``field`` is drawn).
    ax
        Axes to draw on; None makes a new figure.
    extent
        (xmin, ymin, xmax, ymax) [m] to sample; default the field's extent
        (else its bounds plus 5 %).
    resolution
        Samples along the longer side of ``extent`` (2 to 4000); the risk is
        evaluated at the centre of each pixel.
    zone_bounds
        Risk levels drawn as lines (and ticks) on the colour bar.
    cmap
        Colour map of risk (yellow = R near 1 for viridis).
    colorbar
        Whether to add the colour bar.
    scale
        ``"linear"`` (R from 0 to 1), ``"log"`` (log10 R from the floor
        R_min to 1), ``"distance"`` (colour linear in sqrt(-ln R), the
        distance from a hazard in units of its repulsion length, down to
        R_min), or ``"auto"``: linear when the halo from R = 1 to R = 0.2 is at
        least 1 % of the view, else distance. R_min = exp(-(d/sqrt(a))^2)
        with d = 4 % of the view (at most 26 repulsion lengths), so the halos
        show at any map size. The colour bar's label names the scale.
    key_side
        ``"right"`` (vertical colour bar) or ``"bottom"`` (horizontal).

    Returns
    -------
    matplotlib.axes.Axes

    Raises
    ------
    InvalidInputError
        For a bad field, extent, resolution or scale.

    Notes
    -----
    The risk is ``R = max_u exp(-d~_u^2)`` (paper Sec. III-A); the log and
    distance scales evaluate a copy of the field with its tolerance lowered
    to R_min, so the halos are not cut off at the planner's 1e-12.

    Examples
    --------
    >>> import skyroute
    >>> field = skyroute.synthetic_city(n_buildings=5, seed=0)
    >>> ax = plot_field(field, resolution=64)
    >>> max(ax.images[0].get_array().shape)  # samples along the longer side
    64
    >>> ax.child_axes[0].get_ylabel()  # the colour bar: a 2 km view's 6 m halos need the distance scale
    'risk R (distance scale: √(−ln R))'
    """
    f = field_of(field)
    if (
        isinstance(resolution, bool)
        or not isinstance(resolution, int | np.integer)
        or not (2 <= resolution <= 4000)
    ):
        raise InvalidInputError(f"resolution must be an integer in [2, 4000], got {resolution!r}")
    if scale not in FIELD_SCALES:
        raise InvalidInputError(f"scale must be one of {', '.join(FIELD_SCALES)}, got {scale!r}")
    side = _check_side(key_side)
    ext = check_extent(extent, "extent") if extent is not None else extent_of(field)
    x0, y0, x1, y1 = ext
    span = max(x1 - x0, y1 - y0)
    length = _repulsion_length_m(f)
    halo = length * math.sqrt(math.log(5.0))  # distance from R = 1 to R = 0.2 [m]
    if scale == "auto":
        scale = "linear" if halo >= 0.01 * span else "distance"
    d_max = min(max(0.04 * span / length, 3.0), 26.0)  # [repulsion lengths]
    r_min = math.exp(-(d_max**2))
    if scale != "linear" and f.tolerance > r_min:
        f = RiskField(f.units, extent=f.extent, tolerance=r_min, metadata=f.metadata)
    step = span / int(resolution)
    nx = max(2, round((x1 - x0) / step))
    ny = max(2, round((y1 - y0) / step))
    xs = x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx
    ys = y0 + (np.arange(ny) + 0.5) * (y1 - y0) / ny
    gx, gy = np.meshgrid(xs, ys)
    risk = np.asarray(f.risk(np.column_stack([gx.ravel(), gy.ravel()])), dtype=float).reshape(ny, nx)
    norm: Normalize
    if scale == "linear":
        norm, label = Normalize(0.0, 1.0), "risk R"
    elif scale == "log":
        norm, label = LogNorm(r_min, 1.0), "risk R (log scale)"
        risk = np.maximum(risk, r_min)
    else:

        def forward(r: Any) -> Any:
            return -np.sqrt(-np.log(np.clip(r, r_min, 1.0)))

        def inverse(v: Any) -> Any:
            return np.exp(-np.square(v))

        norm, label = FuncNorm((forward, inverse), vmin=r_min, vmax=1.0), "risk R (distance scale: √(−ln R))"
        risk = np.maximum(risk, r_min)
    ax = _axes(ax)
    im = ax.imshow(
        risk, origin="lower", extent=(x0, x1, y0, y1), cmap=cmap, norm=norm, interpolation="nearest", zorder=0
    )
    im.set_rasterized(True)
    _set_view(ax, ext)
    _metre_labels(ax)
    _plan(ax).extent = ext
    _plan(ax).key_side = side
    _add_obstacles(ax, [u.geometry for u in f.units])
    if colorbar:
        b = sorted(float(v) for v in zone_bounds)
        cb = _colorbar(ax, im, side, label)
        if scale == "linear":
            cb.set_ticks([0.0, *b, 1.0])
        else:
            decades = [10.0**-k for k in (1, 2, 4, 8, 16, 32, 64, 128, 256) if 10.0**-k > r_min * 1.0001]
            low = b[0] if b else 0.2  # the lowest zone bound
            ticks = [1.0, low, *[v for v in decades if v < low / 2]]
            cb.set_ticks(ticks)
            cb.set_ticklabels([f"{v:g}" if v >= 1e-3 else f"1e{round(math.log10(v))}" for v in ticks])
        for v in b:
            if side == "right":
                cb.ax.axhline(v, color="white", linewidth=0.8)
            else:
                cb.ax.axvline(v, color="white", linewidth=0.8)
    return ax
