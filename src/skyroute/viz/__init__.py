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
- :func:`map_figure`: a whole map figure of chosen layers (``skyroute render``), screen or paper size.
- :func:`save_route_figure`: the demo's figure, written atomically.
- :func:`place_decorations`: re-place legends, scale bar and north arrow after changing a figure.
- :func:`fit_map_height`: the figure height at which the map fills a paper column's width.
- :func:`paper_style`: rcParams for a two-column paper (8 pt; 89 mm or 183 mm wide).
- :func:`map_title`: "<map name>, flight altitude <a> m" for a title.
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
    fit_map_height,
    map_figure,
    map_title,
    paper_style,
    place_decorations,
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
    "fit_map_height",
    "html_map",
    "map_figure",
    "map_title",
    "paper_style",
    "place_decorations",
    "plot_decomposition",
    "plot_field",
    "plot_routes",
    "save_figure",
    "save_route_figure",
    "write_html_map",
    "zone_colors",
]
