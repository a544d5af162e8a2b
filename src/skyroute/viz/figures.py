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
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import weakref
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection, PathCollection, PolyCollection
from matplotlib.colors import BoundaryNorm, Colormap, FuncNorm, ListedColormap, LogNorm, Normalize, to_rgba
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.lines import Line2D
from matplotlib.offsetbox import AnchoredOffsetbox, DrawingArea, TextArea, VPacker
from matplotlib.patches import FancyArrow, Patch
from matplotlib.path import Path as MplPath
from matplotlib.ticker import FixedFormatter, FixedLocator, MaxNLocator
from matplotlib.transforms import Bbox
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.atomic import atomic_write
from skyroute.decomposition.quadtree import DEFAULT_ZONES, Decomposition
from skyroute.field.risk_field import RiskField
from skyroute.viz.style import (
    DOUBLE_COLUMN_IN,
    MIN_FONT_PT,
    OKABE_ITO,
    RISK_CMAP,
    SINGLE_COLUMN_IN,
    building_arrays,
    check_extent,
    extent_of,
    field_of,
    geo_of,
    height_classes,
    map_title,
    paper_style,
    zone_colors,
    zone_label,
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

FIELD_SCALES = ("auto", "linear", "log", "distance")
"""Colour scales of :func:`plot_field`."""

KEY_SIDES = ("right", "bottom")


_ROUTE_LW = 1.4  # [pt]
_GREYS = (0.12, 0.88)  # part of "Greys" used for the height classes, low to tall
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


def _nice_length(span: float, fraction: float = 0.2) -> float:
    """A 1-2-5 round length near ``fraction`` of ``span`` (not above it)."""
    target = max(span * fraction, 1e-9)
    exp = math.floor(math.log10(target))
    for m in (5.0, 2.0, 1.0):
        if m * 10**exp <= target:
            return m * 10**exp
    return 10**exp  # pragma: no cover


def _as_route_array(route: Any, i: int, problems: list[str]) -> NDArray[np.float64] | None:
    w = getattr(route, "waypoints", route)
    try:
        arr = np.asarray(w, dtype=np.float64)
    except (TypeError, ValueError):
        problems.append(f"routes[{i}]: not an array of (x, y) waypoints [m]")
        return None
    if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 2:
        problems.append(f"routes[{i}]: must be (K, 2) waypoints [m] with K >= 2, got shape {arr.shape}")
        return None
    if not np.isfinite(arr).all():
        problems.append(f"routes[{i}]: waypoints must be finite")
        return None
    return arr


def _routes(routes: Any, labels: Sequence[str] | None) -> tuple[list[NDArray[np.float64]], list[str]]:
    if routes is None:
        routes = []
    if isinstance(routes, np.ndarray) or hasattr(routes, "waypoints"):
        routes = [routes]
    routes = list(routes)
    problems: list[str] = []
    arrays = [_as_route_array(r, i, problems) for i, r in enumerate(routes)]
    if labels is not None:
        labels = [str(v) for v in labels]
        if len(labels) != len(routes):
            problems.append(f"labels: {len(labels)} labels for {len(routes)} routes")
    if problems:
        raise InvalidInputError("bad routes", problems=problems)
    names = labels if labels is not None else [f"route {i + 1}" for i in range(len(routes))]
    return [a for a in arrays if a is not None], list(names)


def _polygon_path(geom: Any) -> MplPath | None:
    """A compound matplotlib path of a (Multi)Polygon, exteriors CCW and holes CW (non-zero fill)."""
    parts = shapely.get_parts(geom)
    verts: list[NDArray[np.float64]] = []
    codes: list[NDArray[np.uint8]] = []
    for poly in parts:
        if poly.is_empty or poly.geom_type != "Polygon":
            continue
        poly = shapely.geometry.polygon.orient(poly, sign=1.0)
        for ring in (poly.exterior, *poly.interiors):
            xy = np.asarray(ring.coords, dtype=np.float64)
            if len(xy) < 4:
                continue
            c = np.full(len(xy), MplPath.LINETO, dtype=np.uint8)
            c[0], c[-1] = MplPath.MOVETO, MplPath.CLOSEPOLY
            verts.append(xy)
            codes.append(c)
    if not verts:
        return None
    return MplPath(np.concatenate(verts), np.concatenate(codes))


def _add_obstacles(ax: Axes, geoms: Sequence[Any]) -> None:
    """Register footprints the in-map decorations should not cover (merged with earlier ones)."""
    plan = _plan(ax)
    polys = [g for g in geoms if g is not None and not g.is_empty]
    if plan.buildings is not None:
        polys = [*plan.buildings.geometries, *polys]
    plan.buildings = shapely.STRtree(polys) if polys else None


# -- risk field -------------------------------------------------------------------------------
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
        (to overlay on :func:`plot_field`).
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


# -- buildings and routes ----------------------------------------------------------------------
def _height_styles(
    heights: NDArray[np.float64], altitude_m: float | None
) -> tuple[NDArray[np.float64] | None, Colormap, BoundaryNorm | Normalize]:
    finite = heights[np.isfinite(heights)]
    tallest = float(finite.max()) if len(finite) else None
    greys = colormaps["Greys"]
    lo, hi = _GREYS
    if altitude_m is not None and math.isfinite(altitude_m) and altitude_m > 0:
        edges = height_classes(altitude_m, tallest)
        n = len(edges) - 1
        below = int(np.searchsorted(edges, altitude_m))  # classes under the altitude
        # classes below the altitude are light; those reaching it step from mid to dark grey
        if n > below:
            levels = np.concatenate([np.linspace(lo, lo + 0.18, below), np.linspace(0.45, hi, n - below)])
        else:
            levels = np.linspace(lo, hi, n)
        return edges, ListedColormap(greys(levels)), BoundaryNorm(edges, n)
    part = ListedColormap(greys(np.linspace(0.25, hi, 256)))
    return None, part, Normalize(0.0, max(tallest or 1.0, 1.0))


def _draw_buildings(ax: Axes, obj: Any, *, colorbar: bool, side: str) -> list[Any]:
    """Draw the footprints; returns the key entries for hatched (defaulted / unknown) heights."""
    geoms, heights, blocking, sources = building_arrays(obj)
    altitude = getattr(obj, "altitude_m", None)
    if altitude is None:
        altitude = field_of(obj).metadata.get("altitude_m")
    if isinstance(altitude, bool) or not isinstance(altitude, int | float) or not 0 < altitude < math.inf:
        altitude = None
    polys: list[MplPath] = []
    poly_idx: list[int] = []
    segs: list[NDArray[np.float64]] = []
    points: list[NDArray[np.float64]] = []
    for i, g in enumerate(geoms):
        if g is None or g.is_empty:
            continue
        kind = g.geom_type
        if kind in ("Polygon", "MultiPolygon"):
            p = _polygon_path(g)
            if p is not None:
                polys.append(p)
                poly_idx.append(i)
        elif kind in ("LineString", "MultiLineString", "LinearRing"):
            segs.extend(np.asarray(part.coords) for part in shapely.get_parts(g))
        elif kind in ("Point", "MultiPoint"):
            points.append(shapely.get_coordinates(g))
        else:  # GeometryCollection
            for part in shapely.get_parts(g):
                if part.geom_type == "Polygon" and (p := _polygon_path(part)) is not None:
                    polys.append(p)
                    poly_idx.append(i)
    _add_obstacles(ax, [g for g in geoms if g is not None])
    idx = np.array(poly_idx, dtype=np.int64)
    h = heights[idx] if len(idx) else np.zeros(0)
    src = sources[idx] if len(idx) else np.zeros(0, dtype=str)
    blk = blocking[idx] if len(idx) else np.zeros(0, dtype=bool)
    finite = np.isfinite(h)
    edges, cmap, norm = _height_styles(h, altitude)
    face = np.empty((len(idx), 4))
    face[:] = to_rgba("#d9d9d9")  # unknown height (RGeoJSON units): light grey
    if finite.any():
        face[finite] = cmap(norm(np.minimum(h[finite], edges[-1] - 1e-9) if edges is not None else h[finite]))
    face[np.isposinf(h)] = cmap(cmap.N - 1)
    edge = np.where(blk[:, None], np.array([[0.0, 0.0, 0.0, 1.0]]), np.array([[0.3, 0.3, 0.3, 0.7]]))
    lw = np.where(blk, 0.5, 0.2)
    key: list[Any] = []
    hatches = {"default": "/////", "obstacle": "xxxx"}
    plain = ~np.isin(src, list(hatches))
    if polys:
        groups = [(plain, None)] + [(src == s, hatch) for s, hatch in hatches.items()]
        for sel, hatch in groups:
            if not sel.any():
                continue
            coll = PathCollection(
                [polys[k] for k in np.flatnonzero(sel)],
                facecolors=face[sel],
                edgecolors=edge[sel],
                linewidths=lw[sel],
                zorder=2,
            )
            if hatch is not None:
                coll.set_hatch(hatch)
                if hasattr(
                    coll, "set_hatchcolor"
                ):  # matplotlib >= 3.11; before, hatches take the edge colour
                    coll.set_hatchcolor((0.1, 0.1, 0.1, 0.8))
                    coll.set_hatch_linewidth(0.5)
            coll.set_transform(ax.transData)
            ax.add_collection(coll, autolim=False)
        if (src == "default").any():
            dflt = h[(src == "default") & finite]
            note = f" ({dflt[0]:g} m)" if len(dflt) and np.allclose(dflt, dflt[0]) else ""
            key.append(Patch(facecolor="white", edgecolor="0.2", hatch="/////", linewidth=0.5,
                             label=f"height defaulted{note}"))  # fmt: skip
        if (src == "obstacle").any():
            key.append(Patch(facecolor=cmap(cmap.N - 1), edgecolor="0.2", hatch="xxxx", linewidth=0.5,
                             label="height unknown: obstacle"))  # fmt: skip
        if colorbar and finite.any():
            from matplotlib.cm import ScalarMappable

            sm = ScalarMappable(norm=norm, cmap=cmap)
            if edges is not None and altitude is not None:
                label = f"building top [m]\nflight altitude {altitude:g} m"
                cb = _colorbar(ax, sm, side, label, ticks=edges, spacing="uniform")
                cb.set_ticklabels([f"{v:g}" for v in edges])
                mark = cb.ax.axhline if side == "right" else cb.ax.axvline
                mark(altitude, color=OKABE_ITO[1], linewidth=1.5)  # the class boundary at the altitude
            else:
                _colorbar(ax, sm, side, "building top [m]")
    if segs:
        ax.add_collection(LineCollection(segs, colors="k", linewidths=1.0, zorder=2), autolim=False)
    if points:
        pts = np.concatenate(points)
        ax.plot(pts[:, 0], pts[:, 1], "k.", markersize=3, zorder=2)
    return key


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


def _decimals(values: NDArray[np.float64]) -> int:
    """Fewest decimals (<= 6) that print every value exactly."""
    for nd in range(7):
        if np.allclose(np.round(values, nd), values, rtol=0.0, atol=1e-9):
            return nd
    return 6


def _lonlat_ticks(ax: Axes, geo: Any, extent: tuple[float, float, float, float]) -> None:
    """Label the axes with lon/lat of the map's centre lines (x: lon along y = centre; y: lat)."""
    x0, y0, x1, y1 = extent
    xc, yc = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    ll = np.asarray(geo.to_lonlat(np.array([[x0, yc], [x1, yc], [xc, y0], [xc, y1]])))
    lon_ticks = MaxNLocator(nbins=4, steps=[1, 2, 2.5, 5, 10]).tick_values(ll[0, 0], ll[1, 0])
    lat_ticks = MaxNLocator(nbins=4, steps=[1, 2, 2.5, 5, 10]).tick_values(ll[2, 1], ll[3, 1])
    lon_ticks = lon_ticks[(lon_ticks >= ll[0, 0]) & (lon_ticks <= ll[1, 0])]
    lat_ticks = lat_ticks[(lat_ticks >= ll[2, 1]) & (lat_ticks <= ll[3, 1])]
    lon_c, lat_c = (float(v) for v in np.asarray(geo.to_lonlat(np.array([xc, yc]))))
    if len(lon_ticks):
        xs = np.asarray(geo.to_local(np.column_stack([lon_ticks, np.full(len(lon_ticks), lat_c)])))[:, 0]
        nd = _decimals(lon_ticks)
        ax.xaxis.set_major_locator(FixedLocator(xs.tolist()))
        ax.xaxis.set_major_formatter(
            FixedFormatter([f"{abs(v):.{nd}f}°{'E' if v >= 0 else 'W'}" for v in lon_ticks])
        )
    if len(lat_ticks):
        ys = np.asarray(geo.to_local(np.column_stack([np.full(len(lat_ticks), lon_c), lat_ticks])))[:, 1]
        nd = _decimals(lat_ticks)
        ax.yaxis.set_major_locator(FixedLocator(ys.tolist()))
        ax.yaxis.set_major_formatter(
            FixedFormatter([f"{abs(v):.{nd}f}°{'N' if v >= 0 else 'S'}" for v in lat_ticks])
        )
    ax.set_xlabel("longitude")
    ax.set_ylabel("latitude")


def plot_routes(
    city_or_field: Any,
    routes: Any,
    *,
    ax: Axes | None = None,
    labels: Sequence[str] | None = None,
    extent: ArrayLike | None = None,
    buildings: bool = True,
    colorbar: bool = True,
    legend: bool | str = True,
    scale_bar: bool = True,
    north_arrow: bool = True,
    lonlat_ticks: bool = True,
    route_width: float = _ROUTE_LW,
    key_side: str = "right",
    title: str | None = None,
) -> Axes:
    """Draw building footprints and routes, with start/goal markers, a scale bar and a north arrow.

    Parameters
    ----------
    city_or_field
        A CityMap (buildings in height classes split at the flight altitude,
        blocking ones outlined, defaulted heights hatched; lon/lat ticks), a
        saved build (SavedBuild: its field's units, lon/lat ticks) or a
        :class:`~skyroute.RiskField` (its units; metre ticks).
    routes
        A :class:`~skyroute.Route`, a (K, 2) array of waypoints in local metres,
        or a sequence of them (may be empty).
    ax
        Axes to draw on; None makes a new figure.
    labels
        One legend label per route (default ``route 1``, ``route 2``, ...).
    extent
        (xmin, ymin, xmax, ymax) [m] shown; default the map's extent.
    buildings, colorbar, scale_bar, north_arrow, lonlat_ticks
        Switch the parts off (``colorbar`` is the building-height bar).
    legend
        True or ``"auto"``: the route legend goes inside the map where it
        covers no route, marker or building, else into the figure key
        outside; ``"key"``: always in the figure key; False: none.
    route_width
        Route line width [pt].
    key_side
        ``"right"`` or ``"bottom"``: where colour bars and the figure key go.
    title
        Axes title; default none (see :func:`skyroute.viz.style.map_title`).

    Returns
    -------
    matplotlib.axes.Axes

    Raises
    ------
    InvalidInputError
        For a malformed route (every problem listed) or a label count that
        does not match.

    Notes
    -----
    North is up: the local frame is an azimuthal equidistant projection
    centred on the map (:mod:`skyroute.map.projection`), whose y axis points to
    true north along the central meridian. Lon/lat tick labels are exact on
    the map's central lines and within metres elsewhere for city-sized maps.
    The in-map decorations are placed for the figure as it is now; after
    changing it, call :func:`place_decorations` (:func:`save_figure` does).

    Examples
    --------
    >>> import numpy as np, skyroute
    >>> field = skyroute.synthetic_city(n_buildings=5, seed=0)
    >>> ax = plot_routes(field, [np.array([[-900.0, -900.0], [900.0, 900.0]])])
    >>> plot_routes(field, [np.zeros((1, 2))])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: bad routes
      - routes[0]: must be (K, 2) waypoints [m] with K >= 2, got shape (1, 2)
    """
    arrays, names = _routes(routes, labels)
    side = _check_side(key_side)
    modes = {True: "auto", "auto": "auto", "key": "key", False: "none"}
    if legend not in modes:
        raise InvalidInputError(f"legend must be True, False, 'auto' or 'key', got {legend!r}")
    if not (isinstance(route_width, int | float) and math.isfinite(route_width) and route_width > 0):
        raise InvalidInputError(f"route_width must be > 0 [pt], got {route_width!r}")
    ext = check_extent(extent, "extent") if extent is not None else extent_of(city_or_field)
    ax = _axes(ax)
    plan = _plan(ax)
    plan.key_side = side
    plan.extent = ext
    hatch_key: list[Any] = []
    if buildings:
        hatch_key = _draw_buildings(ax, city_or_field, colorbar=colorbar, side=side)
    else:
        _add_obstacles(ax, [u.geometry for u in field_of(city_or_field).units])
    handles: list[Any] = []
    for i, (w, name) in enumerate(zip(arrays, names, strict=True)):
        c = OKABE_ITO[i % len(OKABE_ITO)]
        (line,) = ax.plot(
            w[:, 0],
            w[:, 1],
            color=c,
            linewidth=route_width,
            label=name,
            zorder=3,
            solid_capstyle="round",
            solid_joinstyle="round",
        )
        handles.append(line)
    ms = 2.2 * route_width + 1.5
    if arrays:
        starts = np.array([w[0] for w in arrays])
        goals = np.array([w[-1] for w in arrays])
        ax.plot(starts[:, 0], starts[:, 1], "o", ms=ms, mfc="white", mec="black", mew=0.8, zorder=4)
        ax.plot(goals[:, 0], goals[:, 1], "s", ms=ms, mfc="black", mec="white", mew=0.5, zorder=4)
        handles += [
            Line2D([], [], ls="none", marker="o", ms=ms, mfc="white", mec="black", mew=0.8, label="start"),
            Line2D([], [], ls="none", marker="s", ms=ms, mfc="black", mec="white", mew=0.5, label="goal"),
        ]
        plan.markers = np.concatenate([plan.markers, starts, goals])
    plan.routes.extend(arrays)
    plan.route_width_pt = route_width
    plan.marker_pt = ms
    plan.handles.extend(handles + hatch_key)
    plan.legend_mode = modes[legend]  # type: ignore[index]
    _set_view(ax, ext)
    geo = geo_of(city_or_field)
    if lonlat_ticks and geo is not None:
        _lonlat_ticks(ax, geo, ext)
    else:
        _metre_labels(ax)
    if title is not None:
        ax.set_title(title)
    span = ext[2] - ext[0]
    plan.items = [i for i in plan.items if i.kind not in ("scale_bar", "north_arrow", "legend")]
    if plan.legend_mode == "auto" and plan.handles:
        plan.items.append(_Item("legend"))
    if scale_bar:
        first = _nice_length(span, 0.2)
        lengths = tuple(v for v in (first, _nice_length(span, 0.1), _nice_length(span, 0.05)) if v > 0)
        plan.items.append(_Item("scale_bar", lengths=tuple(dict.fromkeys(lengths))))
    if north_arrow:
        plan.items.append(_Item("north_arrow"))
    place_decorations(_root(ax))
    return ax


# -- placement --------------------------------------------------------------------------------
def _root(ax: Axes) -> Figure:
    fig = ax.get_figure(root=True)
    assert isinstance(fig, Figure)
    return fig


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
            leg = Legend(ax, plan.handles, [h.get_label() for h in plan.handles], loc="upper left",
                         frameon=True, framealpha=0.85, edgecolor="none", borderaxespad=0.5,
                         fontsize=plan.legend_pt)  # fmt: skip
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
    of every axes drawn by :func:`plot_routes` on the emptiest free place,
    moves route legends that fit nowhere into the figure key, thins tick
    labels that touch, and repeats until nothing moves (at most 4 rounds).
    :func:`save_figure` calls it; call it yourself before showing a figure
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
    chosen = list(layers) if layers is not None else [
        *(["cells"] if decomposition is not None else []), "buildings", "routes"]  # fmt: skip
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
