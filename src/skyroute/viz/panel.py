"""The map axes every figure kind draws on: a new axes, the metric view, labels and colour bars.

Shared by :mod:`~skyroute.viz.field_plot`, :mod:`~skyroute.viz.decomposition_plot`,
:mod:`~skyroute.viz.route_plot` and the decoration placement (:mod:`~skyroute.viz.placement`):
a figure with constrained layout when no axes is given, equal aspect over an extent
(xmin, ymin, xmax, ymax) in local metres, colour bars beside the map (right or bottom, the
``key_side`` of every plotting function), and font sizes that never fall below
:data:`~skyroute.viz.style.MIN_FONT_PT`.
"""

from __future__ import annotations

from typing import Any

from matplotlib.axes import Axes
from matplotlib.figure import Figure

from skyroute._errors import InvalidInputError
from skyroute.viz.style import MIN_FONT_PT

__all__ = ["KEY_SIDES"]

KEY_SIDES = ("right", "bottom")


def _font_pt(key: str, scale: float = 1.0) -> float:
    """rcParams font size ``key`` [pt] times ``scale``, never below :data:`MIN_FONT_PT`."""
    import matplotlib
    from matplotlib.font_manager import FontProperties

    size = FontProperties(size=matplotlib.rcParams[key]).get_size_in_points()  # type: ignore[index]
    return max(MIN_FONT_PT, float(size) * scale)


def _check_side(key_side: str) -> str:
    if key_side not in KEY_SIDES:
        raise InvalidInputError(f"key_side must be one of {', '.join(KEY_SIDES)}, got {key_side!r}")
    return key_side


# -- helpers --------------------------------------------------------------------------------
def _axes(ax: Axes | None) -> Axes:
    if ax is None:
        import matplotlib

        fig = (
            Figure() if matplotlib.rcParams["figure.constrained_layout.use"] else Figure(layout="constrained")
        )
        return fig.add_subplot()
    if not isinstance(ax, Axes):
        raise InvalidInputError(f"ax must be a matplotlib Axes or None, got {type(ax).__name__}")
    return ax


def _set_view(ax: Axes, extent: tuple[float, float, float, float]) -> None:
    ax.set_xlim(extent[0], extent[2])
    ax.set_ylim(extent[1], extent[3])
    ax.set_aspect("equal")


def _metre_labels(ax: Axes) -> None:
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _colorbar(ax: Axes, mappable: Any, side: str, label: str, **kwargs: Any) -> Any:
    """A colour bar beside the map: right, as tall as the map box (it follows the map when
    equal aspect shrinks it), or bottom, in the layout below the axes."""
    fig = _root(ax)
    if side == "right":
        n_before = len(ax.child_axes)  # a second colour bar goes beyond the first one's labels
        cax = ax.inset_axes((1.03 + 0.3 * n_before, 0.0, 0.035, 1.0))
        cb = fig.colorbar(mappable, cax=cax, label=label, **kwargs)
    else:
        opts: dict[str, Any] = {"shrink": 0.85, "fraction": 0.05, "pad": 0.02, "aspect": 35}
        opts.update(kwargs)
        cb = fig.colorbar(mappable, ax=ax, location="bottom", label=label, **opts)
    cb.ax.tick_params(labelsize=_font_pt("xtick.labelsize"))
    return cb


def _root(ax: Axes) -> Figure:
    fig = ax.get_figure(root=True)
    assert isinstance(fig, Figure)
    return fig
