"""``skyroute.viz.figures`` after its split into ``placement``, ``panel``, ``field_plot``,
``decomposition_plot`` and ``route_plot``: every name it exported before is still there, as the
very object of the module it moved to, and the new modules stay short."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")

from skyroute.viz import decomposition_plot, field_plot, figures, panel, placement, route_plot, style

# figures.__all__ before the split (plus KEY_SIDES, a public constant of the module), and where each lives now
BEFORE_SPLIT = {
    "DOUBLE_COLUMN_IN": style,
    "FIELD_SCALES": field_plot,
    "FIGURE_FORMATS": figures,
    "MAP_LAYERS": figures,
    "OKABE_ITO": style,
    "PAPER_SIZES": figures,
    "SINGLE_COLUMN_IN": style,
    "fit_map_height": placement,
    "map_figure": figures,
    "map_title": style,
    "paper_style": style,
    "place_decorations": placement,
    "plot_decomposition": decomposition_plot,
    "plot_field": field_plot,
    "plot_routes": route_plot,
    "save_figure": figures,
    "save_route_figure": figures,
    "zone_colors": style,
    "KEY_SIDES": panel,
}


@pytest.mark.parametrize("name", sorted(BEFORE_SPLIT))
def test_figures_still_exports_the_name(name):
    assert getattr(figures, name) is getattr(BEFORE_SPLIT[name], name)


def test_figures_all_is_unchanged():
    assert sorted(figures.__all__) == sorted(n for n in BEFORE_SPLIT if n != "KEY_SIDES")


def test_all_figure_kinds_share_one_layout_registry():
    # plot_field and plot_routes on one axes: one plan, holding both the hazards and the route
    import numpy as np

    import skyroute

    field = skyroute.synthetic_city(n_buildings=4, size_m=400.0, seed=0)
    ax = field_plot.plot_field(field, resolution=16, colorbar=False)
    route_plot.plot_routes(field, [np.array([[-150.0, -150.0], [150.0, 150.0]])], ax=ax, buildings=False)
    plan = placement._PLANS[ax]
    assert len(plan.routes) == 1 and plan.buildings is not None
    assert {i.kind for i in plan.items} >= {"scale_bar", "north_arrow"}


@pytest.mark.parametrize("module", [figures, placement, panel, field_plot, decomposition_plot, route_plot])
def test_the_split_modules_stay_short(module):
    path = Path(module.__file__)
    text = path.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 700
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.FunctionDef):
            assert node.end_lineno - node.lineno < 150, f"{path.name}: {node.name} is too long"
