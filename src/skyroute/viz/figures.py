"""Static figures of fields, decompositions and routes (matplotlib, no pyplot).

Every function draws on a given :class:`matplotlib.axes.Axes` (``ax``) or, when
``ax`` is None, on a new :class:`matplotlib.figure.Figure` with constrained
layout, and returns the axes (the figure is ``ax.figure``). Geometry is in the
map's local metric frame [m] (x east, y north), so ``ax`` data coordinates are
metres; when a map with a geographic reference is given, tick labels show
lon/lat instead.

Nothing is hidden and nothing is clipped
----------------------------------------
Keys (zone legends, colour bars) sit beside the map, never on it: colour
bars through constrained layout, legends as one figure legend outside the
axes (``key_side`` right or bottom). The route legend, the scale bar and the
north arrow go to the emptiest place inside the map where they cover no
route, no start/goal marker and no building (corners first, then edge
middles, the one with the most clearance wins); the route legend moves into
the figure key when no such place exists, the scale bar may cover buildings
(never routes or markers) and is left out, with a log message, when even
that fails. Tick labels that would touch are thinned. The placement needs
the final layout, so it runs again in :func:`place_decorations`, which
:func:`save_figure` calls: change a figure after ``plot_routes`` (titles,
more panels) and it is still right when saved.

Colour choices: risk uses ``viridis`` (perceptually uniform, colour-blind
safe; dark = safe, yellow = dangerous). Leaves of zone k >= 1 take the
``viridis`` colour of the middle of their zone's risk range, so a
decomposition reads like a quantised risk field; zone-0 (obstacle) leaves are
white, as in the paper's Fig. 2c; leaf outlines are a lighter (on dark
zones) or darker (on light zones) shade of the zone colour, so cells show on
every zone. Buildings are grey in height classes whose boundaries include the
flight altitude (light: below it, dark: reaching it, outlined: blocking);
defaulted heights are hatched. Routes use the Okabe-Ito palette. The paper's
figures use a rainbow map (blue safe, red dangerous); we do not, because
rainbow maps are neither perceptually uniform nor colour-blind safe.

Modules
-------
This module writes figures (:func:`save_figure`) and composes the map figure of
``skyroute render`` (:func:`map_figure`); the figure kinds and the layout engine are
modules of their own, re-exported here: :mod:`~skyroute.viz.field_plot`
(:func:`plot_field`), :mod:`~skyroute.viz.decomposition_plot` (:func:`plot_decomposition`),
:mod:`~skyroute.viz.route_plot` (:func:`plot_routes`), :mod:`~skyroute.viz.placement`
(:func:`place_decorations`, :func:`fit_map_height`) and :mod:`~skyroute.viz.panel` (the axes,
view and colour bars they share).
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure
from numpy.typing import ArrayLike

from skyroute._errors import InvalidInputError
from skyroute.common.atomic import atomic_write
from skyroute.decomposition.quadtree import Decomposition
from skyroute.viz.decomposition_plot import plot_decomposition
from skyroute.viz.field_plot import FIELD_SCALES, plot_field
from skyroute.viz.panel import KEY_SIDES  # noqa: F401  (importable from here, as before the split)
from skyroute.viz.placement import fit_map_height, place_decorations
from skyroute.viz.route_plot import _routes, plot_routes
from skyroute.viz.style import (
    DOUBLE_COLUMN_IN,
    OKABE_ITO,
    SINGLE_COLUMN_IN,
    map_title,
    paper_style,
    zone_colors,
)

__all__ = [
    "DOUBLE_COLUMN_IN",
    "FIELD_SCALES",
    "FIGURE_FORMATS",
    "MAP_LAYERS",
    "OKABE_ITO",
    "PAPER_SIZES",
    "SINGLE_COLUMN_IN",
    "fit_map_height",
    "map_figure",
    "map_title",
    "paper_style",
    "place_decorations",
    "plot_decomposition",
    "plot_field",
    "plot_routes",
    "save_figure",
    "save_route_figure",
    "zone_colors",
]

log = logging.getLogger(__name__)

FIGURE_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}
"""File extensions :func:`save_figure` writes, and their matplotlib format."""


# -- files ----------------------------------------------------------------------------------
def save_figure(fig: Figure, path: str | os.PathLike[str], *, dpi: float | None = None) -> Path:
    """Write ``fig`` to ``path`` as PNG, SVG or PDF (by extension), atomically.

    Decorations are placed for the final layout first (:func:`place_decorations`).
    Vector files keep text as text (SVG ``svg.fonttype`` none; PDF with
    embedded TrueType fonts) and hold the cell layer and heat map as images
    at ``dpi`` inside the vector file. The figure is saved to a temporary
    file in the same folder, then renamed over ``path`` (:func:`os.replace`),
    so a failure never leaves a partial file nor harms an existing one.

    Parameters
    ----------
    fig
        The figure.
    path
        Target file; its extension (``.png``, ``.svg``, ``.pdf``) picks the format.
    dpi
        Resolution of raster output and of the rasterised layers of vector
        output [dots per inch]; default ``savefig.dpi``.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    InvalidInputError
        For an unknown extension, a missing folder or a bad ``dpi``.
    """
    target = Path(path)
    fmt = FIGURE_FORMATS.get(target.suffix.lower())
    if fmt is None:
        raise InvalidInputError(
            f"{target}: unknown figure format {target.suffix!r}; use one of {', '.join(FIGURE_FORMATS)}"
        )
    if dpi is not None and not (isinstance(dpi, int | float) and math.isfinite(dpi) and dpi > 0):
        raise InvalidInputError(f"dpi must be > 0, got {dpi!r}")
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise InvalidInputError(f"{target}: the folder {folder} does not exist")
    import matplotlib

    metadata: dict[str, Any] = {
        "png": {"Software": None},
        "svg": {"Date": None},
        "pdf": {"CreationDate": None},
    }[fmt]
    kwargs: dict[str, Any] = {"format": fmt, "metadata": metadata}
    if dpi is not None:
        kwargs["dpi"] = dpi
    with matplotlib.rc_context({"svg.fonttype": "none", "pdf.fonttype": 42, "ps.fonttype": 42}):
        place_decorations(fig)
        with atomic_write(target, "wb") as fh:
            fig.savefig(fh, **kwargs)
    log.info("wrote %s", target)
    return target


PAPER_SIZES = {"single": 1, "double": 2}
"""``paper`` presets of :func:`map_figure`: one column (89 mm) or two columns (183 mm) wide."""
MAP_LAYERS = ("field", "cells", "buildings", "routes")
"""Layers of :func:`map_figure`, drawn bottom to top."""


def map_figure(
    city: Any,
    routes: Any = (),
    *,
    labels: Sequence[str] | None = None,
    decomposition: Decomposition | None = None,
    layers: Sequence[str] | None = None,
    extent: ArrayLike | None = None,
    paper: str | None = None,
    title: str | None = None,
    size_in: tuple[float, float] = (8.0, 6.5),
) -> Figure:
    """One map figure with the chosen layers: what ``skyroute render`` draws.

    Parameters
    ----------
    city
        CityMap, saved build or RiskField (local metres).
    routes
        Routes or (K, 2) waypoint arrays [m] (may be empty).
    labels
        Legend label of each route.
    decomposition
        The leaves drawn by the ``cells`` layer.
    layers
        Subset of :data:`MAP_LAYERS`; default cells (when ``decomposition``
        is given), buildings and routes. Cells over the field are outlines.
    extent
        (xmin, ymin, xmax, ymax) [m] shown; default the map's extent.
    paper
        None (a screen figure of ``size_in``, keys on the right), ``"single"``
        (89 mm wide) or ``"double"`` (183 mm): :func:`paper_style` fonts
        (>= 6 pt), keys below the map, and the height at which the map fills
        the width (:func:`fit_map_height`). Save inside ``paper_style`` or
        with :func:`save_figure` (fonts are fixed when drawn).
    title
        Default :func:`~skyroute.viz.style.map_title` (map name and altitude).
    size_in
        (width, height) [in] of a screen figure; the height shrinks to where
        the map fills the width (:func:`fit_map_height`), never grows.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    InvalidInputError
        For an unknown layer or preset, or ``cells`` without a decomposition.

    Examples
    --------
    >>> import numpy as np, skyroute
    >>> city = skyroute.synthetic_city(n_buildings=8, seed=1)
    >>> fig = map_figure(city, [np.array([[100.0, 100.0], [1800.0, 1800.0]])], paper="single")
    >>> round(fig.get_size_inches()[0] * 25.4)
    89
    """
    if paper is not None and paper not in PAPER_SIZES:
        raise InvalidInputError(f"paper must be one of {', '.join(PAPER_SIZES)} or None, got {paper!r}")
    chosen = (
        list(layers)
        if layers is not None
        else [*(["cells"] if decomposition is not None else []), "buildings", "routes"]
    )
    bad = [v for v in chosen if v not in MAP_LAYERS]
    if bad or not chosen:
        raise InvalidInputError(f"layers: unknown layer(s) {bad!r}; choose from {', '.join(MAP_LAYERS)}")
    if "cells" in chosen and decomposition is None:
        raise InvalidInputError("the cells layer needs a decomposition")
    arrays, _ = _routes(routes, labels)
    import contextlib

    style = paper_style(columns=PAPER_SIZES[paper]) if paper else contextlib.nullcontext()
    with style:
        if paper:  # start tall (keys below the map need room); fit_map_height then sets the height
            width = SINGLE_COLUMN_IN if paper == "single" else DOUBLE_COLUMN_IN
            fig = Figure(figsize=(width, width * 1.6))
        else:
            fig = Figure(figsize=size_in, layout="constrained")
        ax = fig.add_subplot()
        side = "bottom" if paper else "right"
        if "field" in chosen:
            plot_field(city, ax=ax, extent=extent, resolution=600 if paper else 900, key_side=side)
        if "cells" in chosen and decomposition is not None:
            plot_decomposition(
                decomposition,
                ax=ax,
                edges=True,
                edge_width=0.08 if paper else 0.12,
                fill="field" not in chosen,
                legend="field" not in chosen,
                key_side=side,
            )
        show = "routes" in chosen
        if title is None:
            n = len(arrays) if show else 0
            title = map_title(city, detail=f"{n} route{'s' if n != 1 else ''}" if n else None)
        plot_routes(
            city,
            routes if show else [],
            ax=ax,
            labels=labels if show else None,
            extent=extent,
            buildings="buildings" in chosen,
            colorbar="buildings" in chosen and "field" not in chosen and "cells" not in chosen,
            key_side=side,
            title=title,
        )
        fit_map_height(fig, ax, max_height_in=11.0 if paper else float(size_in[1]))
    return fig


def save_route_figure(
    city: Any,
    routes: Any,
    path: str | os.PathLike[str],
    *,
    decomposition: Decomposition | None = None,
    labels: Sequence[str] | None = None,
) -> Path:
    """Write the demo's figure: routes over the buildings (and the decomposition) of a map.

    Parameters
    ----------
    city
        CityMap, saved build or RiskField the routes were planned on.
    routes
        Sequence of (K, 2) waypoint arrays (or Routes) in local metres.
    path
        ``.png`` (200 dpi), ``.svg`` or ``.pdf``; written atomically.
    decomposition
        If given, its leaves are drawn under the buildings, coloured by zone.
    labels
        Legend label of each route.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    fig = map_figure(city, routes, labels=labels, decomposition=decomposition, size_in=(7.5, 6.0))
    return save_figure(fig, path, dpi=200)
