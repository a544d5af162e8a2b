"""Figures and the offline HTML map: the last stage of ``... -> route -> export/view``.

Static figures use matplotlib (the optional ``viz`` extra): importing this
package without it raises :class:`~skyroute.MissingDependencyError` naming the
extra. Figures are drawn on :class:`matplotlib.figure.Figure` objects directly
(never ``pyplot``), so no GUI backend is needed and nothing global changes.

Public functions
----------------
- :func:`plot_field`: risk heat map, colour bar marking the zone boundaries.
- :func:`plot_decomposition`: quadtree leaves coloured by zone (zone 0 white).
- :func:`plot_routes`: buildings shaded by height, routes, scale bar, north arrow.
- :func:`save_route_figure`: the demo's figure, written atomically.
- :func:`paper_style`: rcParams for a two-column paper (8 pt, 89 mm wide).
- :func:`write_html_map`: the self-contained interactive map (also in the ``viz`` extra).
"""

from __future__ import annotations

try:
    import matplotlib  # noqa: F401
except ImportError as exc:  # pragma: no cover - exercised in an environment without matplotlib
    from skyroute._errors import MissingDependencyError

    raise MissingDependencyError("matplotlib", "viz", "plotting") from exc

from skyroute.viz.figures import (
    DOUBLE_COLUMN_IN,
    SINGLE_COLUMN_IN,
    paper_style,
    plot_decomposition,
    plot_field,
    plot_routes,
    save_figure,
    save_route_figure,
    zone_colors,
)
from skyroute.viz.html import html_map, write_html_map

__all__ = [
    "DOUBLE_COLUMN_IN",
    "SINGLE_COLUMN_IN",
    "html_map",
    "paper_style",
    "plot_decomposition",
    "plot_field",
    "plot_routes",
    "save_figure",
    "save_route_figure",
    "write_html_map",
    "zone_colors",
]
