"""The leaves of a decomposition coloured by zone (:func:`plot_decomposition`), zone-0 leaves white."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.colors import BoundaryNorm, Colormap, ListedColormap, to_rgba
from matplotlib.patches import Patch
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.decomposition.quadtree import Decomposition
from skyroute.viz.panel import _axes, _check_side, _colorbar, _metre_labels, _set_view
from skyroute.viz.placement import _plan
from skyroute.viz.style import RISK_CMAP, zone_colors, zone_label

__all__ = ["plot_decomposition"]


# -- decomposition ------------------------------------------------------------------------------
def _cell_vertices(dec: Decomposition) -> NDArray[np.float64]:
    corners = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    return dec.centers[:, None, :] + dec.sizes[:, None, None] * corners[None, :, :]


def _edge_colors(colors: NDArray[np.float64], alpha: float) -> NDArray[np.float64]:
    """Per-zone outline colours that show on the zone's fill: lighter on dark fills, darker on light."""
    lum = 0.2126 * colors[:, 0] + 0.7152 * colors[:, 1] + 0.0722 * colors[:, 2]
    out = colors.copy()
    dark = lum < 0.45
    out[dark, :3] = colors[dark, :3] + (1.0 - colors[dark, :3]) * 0.45
    out[~dark, :3] = colors[~dark, :3] * 0.6
    out[:, 3] = alpha
    out[0, 3] = 0.0  # no outlines on obstacle cells
    return out


def plot_decomposition(
    decomposition: Decomposition,
    *,
    ax: Axes | None = None,
    edges: bool = True,
    legend: bool | str = True,
    cmap: str | Colormap = RISK_CMAP,
    edge_color: Any = None,
    edge_width: float = 0.15,
    fill: bool = True,
    key_side: str = "right",
) -> Axes:
    """Draw the leaves of a decomposition coloured by zone, zone-0 leaves white.

    All leaves are one :class:`~matplotlib.collections.PolyCollection`,
    rasterised in SVG/PDF output (a city has tens of thousands of leaves), so
    a whole city draws in about a second and a vector file stays small.

    Parameters
    ----------
    decomposition
        From :func:`skyroute.decompose` or :func:`skyroute.grid` (local metres).
    ax
        Axes to draw on; None makes a new figure.
    edges
        Outline every leaf (``edge_width`` [pt]).
    legend
        True or ``"key"``: the zones (risk range, number of leaves) in the
        figure key, outside the map on ``key_side``; ``"colorbar"``: a
        discrete colour bar of the zones' risk ranges beside the map (lines
        up with the colour bars of neighbouring panels); False: none.
    cmap
        Colour map of risk; see :func:`zone_colors`.
    edge_color
        One outline colour for all leaves; default a shade of each zone's
        colour that shows on it.
    fill
        Fill leaves with their zone's colour; ``False`` draws outlines only
        (to overlay on :func:`~skyroute.viz.field_plot.plot_field`).
    key_side
        ``"right"`` or ``"bottom"``: where the figure key goes.

    Returns
    -------
    matplotlib.axes.Axes

    Examples
    --------
    >>> import skyroute
    >>> dec = skyroute.decompose(skyroute.synthetic_city(n_buildings=5, seed=0), min_cell_m=20.0)
    >>> ax = plot_decomposition(dec)
    >>> len(ax.collections[0].get_paths()) == len(dec)
    True
    """
    if not isinstance(decomposition, Decomposition):
        raise InvalidInputError(f"expected a Decomposition, got {type(decomposition).__name__}")
    if not (math.isfinite(edge_width) and edge_width >= 0):
        raise InvalidInputError(f"edge_width must be >= 0 [pt], got {edge_width!r}")
    side = _check_side(key_side)
    if legend not in (True, False, "key", "colorbar"):
        raise InvalidInputError(f"legend must be True, False, 'key' or 'colorbar', got {legend!r}")
    dec = decomposition
    ax = _axes(ax)
    colors = zone_colors(dec.zone_bounds, cmap=cmap)
    zones = dec.zones.astype(np.int64)
    face: Any = colors[zones] if fill else "none"
    if edges:
        if edge_color is not None:
            zone_edges = np.repeat(np.array([to_rgba(edge_color)]), len(colors), axis=0)
            zone_edges[0, 3] = 0.0
        else:
            zone_edges = _edge_colors(colors, 0.8 if fill else 0.6)
            if not fill:
                zone_edges[1:, :3] = 1.0  # outlines over a field: white
        coll = PolyCollection(
            _cell_vertices(dec),  # type: ignore[arg-type]
            facecolors=face,
            edgecolors=zone_edges[zones],
            linewidths=edge_width,
            zorder=1,
        )
    else:  # no anti-aliasing: neighbouring cells meet without hairline seams
        coll = PolyCollection(
            _cell_vertices(dec),  # type: ignore[arg-type]
            facecolors=face,
            edgecolors="none",
            linewidths=0.0,
            antialiaseds=False,
            zorder=1,
        )
    coll.set_rasterized(True)
    ax.add_collection(coll, autolim=False)
    _set_view(ax, dec.extent)
    _metre_labels(ax)
    plan = _plan(ax)
    plan.extent = tuple(float(v) for v in dec.extent)  # type: ignore[assignment]
    plan.key_side = side
    if legend == "colorbar":
        from matplotlib.cm import ScalarMappable

        bounds = [0.0, *sorted(float(v) for v in dec.zone_bounds), 1.0]
        ramp = ListedColormap(colors[1:][::-1])  # safest zone first, as risk rises
        sm = ScalarMappable(norm=BoundaryNorm(bounds, len(bounds) - 1), cmap=ramp)
        cb = _colorbar(ax, sm, side, "cell zone by risk r (white: obstacle)", ticks=bounds, spacing="uniform")
        cb.set_ticklabels([f"{v:g}" for v in bounds])
    elif legend:
        counts = np.bincount(zones, minlength=dec.n_zones)
        plan.key_handles = [
            Patch(
                facecolor=colors[z],
                edgecolor="0.4",
                linewidth=0.5,
                label=f"{zone_label(z, dec.zone_bounds)}  ({counts[z]:,})",
            )
            for z in range(dec.n_zones)
        ]
        plan.key_title = f"zone: risk r (leaves; {len(dec):,} in all)"
    return ax
