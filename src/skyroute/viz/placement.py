"""The decoration layout engine: route legends, scale bars and north arrows placed where they hide nothing.

Each map axes drawn by :func:`~skyroute.viz.route_plot.plot_routes` (and the field and
decomposition plots) keeps a plan: its routes and start/goal markers (hard obstacles, never
covered), building and hazard footprints (soft obstacles, covered only when nothing else is
free), the route legend entries and the figure key's entries. :func:`place_decorations` lays
the figure out, then puts each in-map item at the emptiest free place (corners first, then edge
middles; the one with the most clearance wins): the route legend moves into the figure key when
no place is free of buildings, the scale bar tries shorter lengths and may cover buildings and
is left out, with a log message, when even that fails. The figure key is one figure legend
outside the axes (``key_side`` right or bottom); tick labels that would touch are thinned. The
placement needs the final layout, so it runs again when a figure is saved
(:func:`~skyroute.viz.figures.save_figure`); :func:`fit_map_height` sets a figure's height so
an equal-aspect map fills its width.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import weakref
from collections.abc import Sequence
from typing import Any

import numpy as np
import shapely
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.offsetbox import AnchoredOffsetbox, DrawingArea, TextArea, VPacker
from matplotlib.patches import FancyArrow
from matplotlib.ticker import FixedFormatter, FixedLocator
from matplotlib.transforms import Bbox
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.viz.panel import _font_pt, _root
from skyroute.viz.style import MIN_FONT_PT

__all__ = ["fit_map_height", "place_decorations"]

log = logging.getLogger(__name__)

_ROUTE_LW = 1.4  # [pt]
_CANDIDATES = (
    "upper left",
    "upper right",
    "lower left",
    "lower right",
    "upper center",
    "lower center",
    "center left",
    "center right",
)
_DECOR_PAD_PX = 3.0  # clearance kept around a placed legend / scale bar [px at figure dpi]


# -- layout bookkeeping ---------------------------------------------------------------------
@dataclasses.dataclass
class _Item:
    """A decoration placed inside the map: the route legend, the scale bar or the north arrow."""

    kind: str  # "legend", "scale_bar", "north_arrow"
    artist: Any = None
    loc: str | None = None  # None: not inside the map (legend in the figure key, or left out)
    lengths: tuple[float, ...] = ()  # scale bar lengths to try [m]
    length: float = 0.0


@dataclasses.dataclass
class _Plan:
    """What :func:`place_decorations` needs to know about one map axes."""

    routes: list[NDArray[np.float64]] = dataclasses.field(default_factory=list)
    route_width_pt: float = _ROUTE_LW
    markers: NDArray[np.float64] = dataclasses.field(default_factory=lambda: np.zeros((0, 2)))
    marker_pt: float = 5.0
    buildings: Any = None  # shapely STRtree of footprints (soft obstacles) or None
    handles: list[Any] = dataclasses.field(default_factory=list)  # route legend entries
    key_handles: list[Any] = dataclasses.field(default_factory=list)  # always in the figure key
    key_title: str | None = None
    key_side: str = "right"
    legend_mode: str = "auto"  # "auto" (inside if free, else key), "key", "none"
    items: list[_Item] = dataclasses.field(default_factory=list)
    extent: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0)
    legend_pt: float = 10.0  # legend / decoration text size [pt], fixed when the map is drawn


_PLANS: weakref.WeakKeyDictionary[Axes, _Plan] = weakref.WeakKeyDictionary()
_KEYS: weakref.WeakKeyDictionary[Figure, Legend] = weakref.WeakKeyDictionary()


def _plan(ax: Axes) -> _Plan:
    plan = _PLANS.get(ax)
    if plan is None:
        plan = _PLANS[ax] = _Plan(legend_pt=_font_pt("legend.fontsize"))
    return plan


def _nice_length(span: float, fraction: float = 0.2) -> float:
    """A 1-2-5 round length near ``fraction`` of ``span`` (not above it)."""
    target = max(span * fraction, 1e-9)
    exp = math.floor(math.log10(target))
    for m in (5.0, 2.0, 1.0):
        if m * 10**exp <= target:
            return m * 10**exp
    return 10**exp  # pragma: no cover


def _add_obstacles(ax: Axes, geoms: Sequence[Any]) -> None:
    """Register footprints the in-map decorations should not cover (merged with earlier ones)."""
    plan = _plan(ax)
    polys = [g for g in geoms if g is not None and not g.is_empty]
    if plan.buildings is not None:
        polys = [*plan.buildings.geometries, *polys]
    plan.buildings = shapely.STRtree(polys) if polys else None


def _scale_bar(ax: Axes, length: float, size_pt: float) -> Any:
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    label = f"{length / 1000:g} km" if length >= 1000 else f"{length:g} m"
    bar = AnchoredSizeBar(
        ax.transData,
        length,
        label,
        "lower left",
        pad=0.25,
        borderpad=0.5,
        sep=2,
        frameon=True,
        size_vertical=0.0,
        fontproperties={"size": max(MIN_FONT_PT, 0.9 * size_pt)},
    )
    bar.patch.set_facecolor((1, 1, 1, 0.8))
    bar.patch.set_edgecolor("none")
    bar.set_zorder(5)
    return bar


def _north_arrow(ax: Axes, size: float) -> Any:
    text = TextArea("N", textprops={"fontsize": size, "fontweight": "bold"})
    w, h = size * 0.9, size * 1.4
    area = DrawingArea(w, h)
    area.add_artist(
        FancyArrow(
            w / 2,
            0.0,
            0.0,
            h,
            width=0.8,
            head_width=w * 0.8,
            head_length=h * 0.4,
            length_includes_head=True,
            color="black",
        )
    )
    box = AnchoredOffsetbox(
        "upper right",
        child=VPacker(children=[text, area], align="center", pad=0, sep=1),
        pad=0.2,
        borderpad=0.5,
        frameon=True,
    )
    box.patch.set_facecolor((1, 1, 1, 0.8))
    box.patch.set_edgecolor("none")
    box.set_zorder(5)
    return box


# -- placement --------------------------------------------------------------------------------
def _renderer(fig: Figure) -> Any:
    get = getattr(fig.canvas, "get_renderer", None)
    if callable(get):
        return get()
    from matplotlib.backends.backend_agg import RendererAgg

    return RendererAgg(max(1, int(fig.bbox.width)), max(1, int(fig.bbox.height)), fig.dpi)


def _hard_obstacles(ax: Axes, plan: _Plan, px: float) -> Any:
    """Routes (buffered by half their width) and markers (by their radius), in data metres."""
    pt = ax.figure.dpi / 72.0  # px per pt
    geoms = [shapely.LineString(w).buffer((plan.route_width_pt / 2 + 1.0) * pt * px) for w in plan.routes]
    if len(plan.markers):
        geoms.append(shapely.MultiPoint(plan.markers).buffer((plan.marker_pt / 2 + 1.0) * pt * px))
    return shapely.union_all(geoms) if geoms else None


def _box(ax: Axes, bbox: Bbox, pad_px: float) -> Any:
    inv = ax.transData.inverted()
    (x0, y0), (x1, y1) = inv.transform(
        [[bbox.x0 - pad_px, bbox.y0 - pad_px], [bbox.x1 + pad_px, bbox.y1 + pad_px]]
    )
    return shapely.box(min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1))


def _choose(
    ax: Axes,
    artist: Any,
    set_loc: Any,
    hard: Any,
    soft: Any,
    taken: list[Any],
    px: float,
    prefer: str | None = None,
) -> tuple[str | None, Any, bool]:
    """(loc, box [m], covers buildings) of the best free place for ``artist``, or (None, None, True).

    A place is free when the artist's box (plus a few pixels) lies inside the
    axes and meets no route, marker or item placed before. Among free places,
    those that cover no building win, then the one farthest from everything;
    ``prefer`` (the place chosen before) is kept while it is free and as good
    on buildings, so repeated layouts settle.
    """
    renderer = _renderer(_root(ax))
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    inside = shapely.box(min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1)).buffer(
        1.05 * _DECOR_PAD_PX * px, join_style="mitre"
    )
    best: tuple[tuple[int, float], str, Any] | None = None
    kept: tuple[tuple[int, float], str, Any] | None = None
    for loc in _CANDIDATES:
        set_loc(loc)
        box = _box(ax, artist.get_window_extent(renderer), _DECOR_PAD_PX)
        if not inside.contains(box):
            continue
        if (hard is not None and box.intersects(hard)) or any(box.intersects(t) for t in taken):
            continue
        covers = soft is not None and len(soft.query(box, predicate="intersects")) > 0
        gaps = [float(box.distance(hard))] if hard is not None else []
        if soft is not None and not covers:
            _, dist = soft.query_nearest(box, return_distance=True)
            gaps.extend(float(d) for d in dist[:1])
        score = (int(covers), -min(gaps, default=0.0))
        if best is None or score < best[0]:
            best = (score, loc, box)
        if loc == prefer:
            kept = (score, loc, box)
    if best is None:
        return None, None, True
    if kept is not None and kept[0][0] == best[0][0]:
        best = kept
    return best[1], best[2], bool(best[0][0])


def _place_axes(ax: Axes, plan: _Plan) -> bool:
    """Place the plan's in-map items; True if the figure key must change (legend moved in or out)."""
    ax.apply_aspect()
    x0, x1 = ax.get_xlim()
    px = (x1 - x0) / max(ax.bbox.width, 1.0)  # data metres per pixel
    hard = _hard_obstacles(ax, plan, px)
    soft = plan.buildings
    taken: list[Any] = []
    key_changed = False
    for item in plan.items:
        if item.artist is not None:
            item.artist.remove()
            item.artist = None
        if item.kind == "legend":
            leg = Legend(
                ax,
                plan.handles,
                [h.get_label() for h in plan.handles],
                loc="upper left",
                frameon=True,
                framealpha=0.85,
                edgecolor="none",
                borderaxespad=0.5,
                fontsize=plan.legend_pt,
            )
            leg.set_zorder(6)
            ax.add_artist(leg)
            loc, box, covers = _choose(ax, leg, leg.set_loc, hard, soft, taken, px, item.loc)
            state = -1.0 if loc is None or covers else 1.0  # in the figure key / inside the map
            key_changed |= state != item.length
            item.length = state
            if state < 0:
                leg.remove()
                item.loc = None
                continue
            leg.set_loc(loc)  # type: ignore[arg-type]
            item.artist, item.loc = leg, loc
            taken.append(box)
        elif item.kind == "scale_bar":
            chosen = None
            for allow_cover in (False, True):
                for length in item.lengths:
                    bar = _scale_bar(ax, length, plan.legend_pt)
                    ax.add_artist(bar)

                    def set_loc(loc: str, bar: Any = bar) -> None:
                        bar.loc = AnchoredOffsetbox.codes[loc]

                    loc, box, covers = _choose(ax, bar, set_loc, hard, soft, taken, px, item.loc)
                    if loc is not None and (allow_cover or not covers):
                        set_loc(loc)
                        chosen = (bar, loc, box, length)
                        break
                    bar.remove()
                if chosen:
                    break
            if chosen is None:
                log.info("no free place for the scale bar on the map; left out")
                item.loc = None
                continue
            item.artist, item.loc, _, item.length = chosen
            taken.append(chosen[2])
        else:
            arrow = _north_arrow(ax, plan.legend_pt)
            ax.add_artist(arrow)

            def set_arrow(loc: str, arrow: Any = arrow) -> None:
                arrow.loc = AnchoredOffsetbox.codes[loc]

            loc, box, _covers = _choose(ax, arrow, set_arrow, hard, soft, taken, px, item.loc)
            if loc is None:
                arrow.remove()
                log.info("no free place for the north arrow on the map; left out (north is up)")
                item.loc = None
                continue
            set_arrow(loc)
            item.artist, item.loc = arrow, loc
            taken.append(box)
    return key_changed


def _key_entries(fig: Figure) -> tuple[list[Any], str | None, str, float]:
    handles: list[Any] = []
    titles: list[str] = []
    side, size = "right", MIN_FONT_PT
    for ax in fig.axes:
        plan = _PLANS.get(ax)
        if plan is None:
            continue
        side, size = plan.key_side, plan.legend_pt
        handles.extend(plan.key_handles)
        if plan.key_title:
            titles.append(plan.key_title)
        legend_item = next((i for i in plan.items if i.kind == "legend"), None)
        if plan.legend_mode == "key" or (legend_item is not None and legend_item.length < 0):
            handles.extend(plan.handles)
    return handles, (titles[0] if len(titles) == 1 else None), side, size


def _update_key(fig: Figure) -> None:
    old = _KEYS.pop(fig, None)
    if old is not None and old in fig.legends:
        old.remove()
    handles, title, side, size = _key_entries(fig)
    if not handles:
        return
    labels = [h.get_label() for h in handles]
    common = {"frameon": False, "fontsize": size, "title_fontsize": size, "title": title}
    if side == "right":
        leg = fig.legend(handles, labels, loc="outside right upper", **common)
    else:
        probe = fig.legend(handles, labels, loc="outside lower center", ncols=1, **common)
        renderer = _renderer(fig)
        text_w = max(t.get_window_extent(renderer).width for t in probe.get_texts())
        em = size * fig.dpi / 72.0  # [px]
        import matplotlib

        rc = matplotlib.rcParams
        column_w = text_w + em * (
            rc["legend.handlelength"] + rc["legend.handletextpad"] + rc["legend.columnspacing"]
        )
        probe.remove()
        ncols = max(1, min(len(handles), int(fig.bbox.width * 0.95 // max(column_w, 1.0))))
        if ncols < len(handles):
            rows = math.ceil(len(handles) / ncols)
            ncols = math.ceil(len(handles) / rows)  # balanced columns
        leg = fig.legend(handles, labels, loc="outside lower center", ncols=ncols, **common)
    _KEYS[fig] = leg


def _thin_ticks(ax: Any, renderer: Any) -> bool:
    """Drop every other tick label of an axis whose labels touch; True if something changed."""
    changed = False
    for axis, lo, hi in ((ax.xaxis, "x0", "x1"), (ax.yaxis, "y0", "y1")):
        ticks = [t for t in axis.get_major_ticks() if t.label1.get_visible() and t.label1.get_text()]
        lim = sorted(axis.get_view_interval())
        ticks = [t for t in ticks if lim[0] - 1e-9 <= t.get_loc() <= lim[1] + 1e-9]
        if len(ticks) < 2:
            continue
        boxes = [t.label1.get_window_extent(renderer) for t in ticks]
        gap = 0.4 * float(ticks[0].label1.get_fontsize()) * _root(ax).dpi / 72.0
        order = np.argsort([getattr(b, lo) for b in boxes])
        touching = any(
            getattr(boxes[order[k + 1]], lo) - getattr(boxes[order[k]], hi) < gap
            for k in range(len(boxes) - 1)
        )
        if not touching:
            continue
        locs = [ticks[k].get_loc() for k in order][::2]
        texts = [ticks[k].label1.get_text() for k in order][::2]
        axis.set_major_locator(FixedLocator(locs))
        axis.set_major_formatter(FixedFormatter(texts))
        changed = True
    return changed


def place_decorations(fig: Figure) -> Figure:
    """Lay the figure out, then place legends, scale bars and north arrows where they hide nothing.

    Runs the layout (``fig.draw_without_rendering``), places the in-map items
    of every axes drawn by :func:`~skyroute.viz.route_plot.plot_routes` on the emptiest free place,
    moves route legends that fit nowhere into the figure key, thins tick
    labels that touch, and repeats until nothing moves (at most 4 rounds).
    :func:`~skyroute.viz.figures.save_figure` calls it; call it yourself before showing a figure
    you changed after ``plot_routes``.

    Returns
    -------
    matplotlib.figure.Figure
        ``fig``.
    """
    if not isinstance(fig, Figure):
        raise InvalidInputError(f"expected a matplotlib Figure, got {type(fig).__name__}")
    plans = [(ax, _PLANS[ax]) for ax in fig.axes if ax in _PLANS]
    _update_key(fig)  # entries may have been added since the last call
    for _round in range(4):
        fig.draw_without_rendering()
        renderer = _renderer(fig)
        changed = False
        for ax in [a for top in fig.axes for a in (top, *top.child_axes)]:  # colour bars too
            changed |= _thin_ticks(ax, renderer)
        key_changed = False
        before = [[(i.loc, i.length) for i in plan.items] for _, plan in plans]
        for ax, plan in plans:
            key_changed |= _place_axes(ax, plan)
        after = [[(i.loc, i.length) for i in plan.items] for _, plan in plans]
        if key_changed or before != after:
            _update_key(fig)
            changed = True
        if not changed:
            break
    return fig


def fit_map_height(fig: Figure, ax: Axes, *, max_height_in: float = 11.0) -> Figure:
    """Set the figure's height so the map (equal-aspect ``ax``) fills the figure's width.

    With a fixed width (a paper column), the height is changed until the map
    is as wide as its layout slot: neither white bands beside it (the
    figure was too short) nor above and below it (too tall). Decorations are
    placed again at the new size.

    Parameters
    ----------
    fig, ax
        The figure and its map axes.
    max_height_in
        Upper bound of the height [in].

    Returns
    -------
    matplotlib.figure.Figure
        ``fig``.
    """
    engine = fig.get_layout_engine()
    h_pad = float(engine.get().get("h_pad", 0.04)) if engine is not None else 0.04  # [in]
    for _ in range(8):
        place_decorations(fig)
        ax.apply_aspect()
        slot = ax.get_position(original=True)
        w_in, h_in = (float(v) for v in fig.get_size_inches())
        x0, x1 = ax.get_xlim()
        y0, y1 = ax.get_ylim()
        aspect = abs((y1 - y0) / (x1 - x0))
        tight = fig.get_tightbbox(_renderer(fig))  # [in]: everything drawn
        other_in = tight.height - ax.get_position().height * h_in  # title, ticks, colour bar, key
        new_h = min(max(other_in + 2.5 * h_pad + slot.width * w_in * aspect, 0.5), max_height_in)
        if abs(new_h - h_in) < 0.01:
            break
        fig.set_size_inches(w_in, new_h)
    else:
        place_decorations(fig)
    return fig
