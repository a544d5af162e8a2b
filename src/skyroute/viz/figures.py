"""Static figures of fields, decompositions and routes (matplotlib, no pyplot).

Every function draws on a given :class:`matplotlib.axes.Axes` (``ax``) or, when
``ax`` is None, on a new :class:`matplotlib.figure.Figure`, and returns the
axes (the figure is ``ax.figure``). Geometry is in the map's local metric
frame [m] (x east, y north), so ``ax`` data coordinates are metres; when a map
with a geographic reference is given, tick labels show lon/lat instead.

Colour choices: risk uses ``viridis`` (perceptually uniform, colour-blind
safe; dark = safe, yellow = dangerous). Leaves of zone k >= 1 take the
``viridis`` colour of the middle of their zone's risk range, so a
decomposition reads like a quantised risk field; zone-0 (obstacle) leaves are
white, as in the paper's Fig. 2c. Buildings are grey, darker when taller;
routes use the Okabe-Ito palette. The paper's figures use a rainbow map
(blue safe, red dangerous); we do not, because rainbow maps are neither
perceptually uniform nor colour-blind safe.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection, PathCollection, PolyCollection
from matplotlib.colors import Colormap, Normalize, to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.path import Path as MplPath
from matplotlib.ticker import FixedLocator, MaxNLocator
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.atomic import atomic_write
from skyroute.decomposition.quadtree import DEFAULT_ZONES, Decomposition
from skyroute.field.risk_field import RiskField

__all__ = [
    "DOUBLE_COLUMN_IN",
    "FIGURE_FORMATS",
    "OKABE_ITO",
    "SINGLE_COLUMN_IN",
    "paper_style",
    "plot_decomposition",
    "plot_field",
    "plot_routes",
    "save_figure",
    "save_route_figure",
    "zone_colors",
]

log = logging.getLogger(__name__)

SINGLE_COLUMN_IN = 3.5
"""Width of one column of a two-column paper (IEEE: 88.9 mm = 3.5 in)."""
DOUBLE_COLUMN_IN = 7.16
"""Width of a figure spanning both columns (IEEE: 182 mm = 7.16 in)."""

FIGURE_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}
"""File extensions :func:`save_figure` writes, and their matplotlib format."""

OKABE_ITO = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442", "#000000")
"""Colour-blind-safe qualitative palette (Okabe & Ito 2008), used for routes."""

RISK_CMAP = "viridis"
_BUILDING_CMAP_RANGE = (0.25, 0.85)  # part of "Greys" used for building heights
_UNKNOWN_HEIGHT_COLOR = "#c8c8c8"
_ROUTE_LW = 1.4  # [pt]
_CBAR: dict[str, Any] = {"shrink": 0.8, "fraction": 0.05, "pad": 0.02, "aspect": 25}


# -- style ----------------------------------------------------------------------------------
@contextlib.contextmanager
def paper_style(*, columns: int = 1, height_in: float | None = None) -> Iterator[dict[str, Any]]:
    """Temporarily set matplotlib rcParams for figures of a two-column paper.

    8 pt sans-serif text (7 pt ticks and legends), thin lines, TrueType fonts
    embedded in PDF, text kept as text in SVG, 300 dpi output, constrained
    layout, and a default figure size of one column (89 mm = 3.5 in) or both
    columns (182 mm = 7.16 in) wide.

    Parameters
    ----------
    columns
        1 (single column, 3.5 in wide) or 2 (full width, 7.16 in).
    height_in
        Figure height [in]; default 0.8 x the width.

    Yields
    ------
    dict
        The rcParams set (for inspection).

    Notes
    -----
    Figures made inside the block (``plot_*`` with ``ax=None``, or
    ``Figure()``) take the size when they are created. Save them without
    ``bbox_inches="tight"``, which would crop the figure to a different width;
    constrained layout already fits labels, colour bars and legends inside.

    Examples
    --------
    >>> import skyroute
    >>> from skyroute.viz import paper_style, plot_field
    >>> with paper_style():
    ...     ax = plot_field(skyroute.synthetic_city(n_buildings=5, seed=0), resolution=50)
    >>> ax.figure.get_size_inches().round(2).tolist()
    [3.5, 2.8]
    """
    if columns not in (1, 2):
        raise InvalidInputError(f"columns must be 1 or 2, got {columns!r}")
    width = SINGLE_COLUMN_IN if columns == 1 else DOUBLE_COLUMN_IN
    height = 0.8 * width if height_in is None else float(height_in)
    if not (math.isfinite(height) and height > 0):
        raise InvalidInputError(f"height_in must be > 0, got {height_in!r}")
    rc: dict[str, Any] = {
        "font.family": "sans-serif",
        "font.size": 8,
        "axes.titlesize": 8,
        "axes.labelsize": 8,
        "xtick.labelsize": 7,
        "ytick.labelsize": 7,
        "legend.fontsize": 7,
        "legend.title_fontsize": 7,
        "figure.titlesize": 8,
        "figure.figsize": (width, height),
        "figure.dpi": 100,
        "savefig.dpi": 300,
        "savefig.bbox": None,
        "figure.constrained_layout.use": True,
        "figure.constrained_layout.h_pad": 0.02,
        "figure.constrained_layout.w_pad": 0.02,
        "lines.linewidth": 1.0,
        "lines.markersize": 4,
        "axes.linewidth": 0.6,
        "xtick.major.width": 0.6,
        "ytick.major.width": 0.6,
        "xtick.major.size": 2.5,
        "ytick.major.size": 2.5,
        "legend.frameon": False,
        "image.cmap": RISK_CMAP,
        "pdf.fonttype": 42,
        "ps.fonttype": 42,
        "svg.fonttype": "none",
    }
    import matplotlib

    with matplotlib.rc_context(rc):  # type: ignore[arg-type]
        yield rc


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


def _field_of(obj: Any) -> RiskField:
    if isinstance(obj, RiskField):
        return obj
    f = getattr(obj, "field", None)
    if isinstance(f, RiskField):
        return f
    raise InvalidInputError(
        f"expected a RiskField, a CityMap or a saved build (SavedBuild), got {type(obj).__name__}"
    )


def _extent_of(obj: Any) -> tuple[float, float, float, float]:
    ext = getattr(obj, "extent", None)
    if ext is None and isinstance(obj, RiskField):
        x0, y0, x1, y1 = obj.bounds
        pad = max(x1 - x0, y1 - y0, 1.0) * 0.05
        ext = (x0 - pad, y0 - pad, x1 + pad, y1 + pad)
    return _check_extent(ext, "extent")


def _check_extent(ext: Any, name: str) -> tuple[float, float, float, float]:
    try:
        x0, y0, x1, y1 = (float(v) for v in ext)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be (xmin, ymin, xmax, ymax) [m], got {ext!r}") from exc
    if not all(map(math.isfinite, (x0, y0, x1, y1))) or x1 <= x0 or y1 <= y0:
        raise InvalidInputError(f"{name} must be finite with xmin < xmax and ymin < ymax, got {ext!r}")
    return x0, y0, x1, y1


def _geo(obj: Any) -> Any | None:
    """The object if it converts local metres to lon/lat, else None."""
    if getattr(obj, "projection", None) is not None and callable(getattr(obj, "to_lonlat", None)):
        return obj
    return None


def _set_view(ax: Axes, extent: tuple[float, float, float, float]) -> None:
    ax.set_xlim(extent[0], extent[2])
    ax.set_ylim(extent[1], extent[3])
    ax.set_aspect("equal")


def _metre_labels(ax: Axes) -> None:
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def zone_colors(
    zone_bounds: Sequence[float] = DEFAULT_ZONES, *, cmap: str | Colormap = RISK_CMAP
) -> NDArray[np.float64]:
    """RGBA colour of each zone, (len(zone_bounds) + 2, 4).

    Zone 0 (obstacle) is white; zone k >= 1 takes the colour map's value at the
    middle of its risk range (zone 1: (b0, 1], zone k: (b_{k-1}, b_{k-2}],
    safest: [0, b_last]).

    Examples
    --------
    >>> zone_colors((0.5,)).shape
    (3, 4)
    >>> zone_colors((0.5,))[0].tolist()
    [1.0, 1.0, 1.0, 1.0]
    """
    b = [float(v) for v in zone_bounds]
    cm = colormaps[cmap] if isinstance(cmap, str) else cmap
    highs = np.array([1.0, *b])
    lows = np.array([*b, 0.0])
    out = np.ones((len(b) + 2, 4))
    out[1:] = cm(0.5 * (highs + lows))
    return out


def _zone_label(z: int, zone_bounds: Sequence[float]) -> str:
    b = list(zone_bounds)
    if z == 0:
        return "0 obstacle"
    highs, lows = [1.0, *b], [*b, 0.0]
    lo, hi = lows[z - 1], highs[z - 1]
    return f"{z}  r ≤ {hi:g}" if lo == 0.0 else f"{z}  {lo:g} < r ≤ {hi:g}"


def _nice_length(span: float) -> float:
    """A 1-2-5 round length near a fifth of ``span``."""
    target = max(span / 5.0, 1e-9)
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


def _buildings(obj: Any) -> tuple[list[Any], NDArray[np.float64], NDArray[np.bool_]]:
    """(footprints, heights [m] (nan unknown, inf obstacle), blocking) of a map or a field."""
    table = getattr(obj, "buildings", None)
    if table is not None and hasattr(table, "footprints"):
        return list(table.footprints), np.asarray(table.heights, float), np.asarray(table.blocking, bool)
    field = _field_of(obj)
    geoms = [u.geometry for u in field.units]
    heights = []
    for u in field.units:
        h = u.properties.get("height")
        heights.append(float(h) if isinstance(h, int | float) and not isinstance(h, bool) else np.nan)
    return geoms, np.array(heights, dtype=float), np.ones(len(geoms), dtype=bool)


# -- risk field -------------------------------------------------------------------------------
def plot_field(
    field: Any,
    *,
    ax: Axes | None = None,
    extent: ArrayLike | None = None,
    resolution: int = 400,
    zone_bounds: Sequence[float] = DEFAULT_ZONES,
    cmap: str | Colormap = RISK_CMAP,
    colorbar: bool = True,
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
        Colour map of risk in [0, 1].
    colorbar
        Whether to add the colour bar.

    Returns
    -------
    matplotlib.axes.Axes

    Raises
    ------
    InvalidInputError
        For a bad field, extent or resolution.

    Examples
    --------
    >>> import skyroute
    >>> field = skyroute.synthetic_city(n_buildings=5, seed=0)
    >>> ax = plot_field(field, resolution=64)
    >>> max(ax.images[0].get_array().shape)  # samples along the longer side
    64
    """
    f = _field_of(field)
    if (
        isinstance(resolution, bool)
        or not isinstance(resolution, int | np.integer)
        or not (2 <= resolution <= 4000)
    ):
        raise InvalidInputError(f"resolution must be an integer in [2, 4000], got {resolution!r}")
    ext = _check_extent(extent, "extent") if extent is not None else _extent_of(field)
    x0, y0, x1, y1 = ext
    scale = max(x1 - x0, y1 - y0) / int(resolution)
    nx = max(2, round((x1 - x0) / scale))
    ny = max(2, round((y1 - y0) / scale))
    xs = x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx
    ys = y0 + (np.arange(ny) + 0.5) * (y1 - y0) / ny
    gx, gy = np.meshgrid(xs, ys)
    risk = np.asarray(f.risk(np.column_stack([gx.ravel(), gy.ravel()])), dtype=float).reshape(ny, nx)
    ax = _axes(ax)
    im = ax.imshow(
        risk,
        origin="lower",
        extent=(x0, x1, y0, y1),
        cmap=cmap,
        vmin=0.0,
        vmax=1.0,
        interpolation="nearest",
        zorder=0,
    )
    _set_view(ax, ext)
    _metre_labels(ax)
    if colorbar:
        b = sorted(float(v) for v in zone_bounds)
        cb = ax.figure.colorbar(im, ax=ax, label="risk R", ticks=[0.0, *b, 1.0], **_CBAR)
        for v in b:
            cb.ax.axhline(v, color="white", linewidth=0.8)
    return ax


# -- decomposition ------------------------------------------------------------------------------
def _cell_vertices(dec: Decomposition) -> NDArray[np.float64]:
    corners = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    return dec.centers[:, None, :] + dec.sizes[:, None, None] * corners[None, :, :]


def plot_decomposition(
    decomposition: Decomposition,
    *,
    ax: Axes | None = None,
    edges: bool = True,
    legend: bool = True,
    cmap: str | Colormap = RISK_CMAP,
    edge_color: Any = (0.0, 0.0, 0.0, 0.35),
    edge_width: float = 0.15,
    fill: bool = True,
) -> Axes:
    """Draw the leaves of a decomposition coloured by zone, zone-0 leaves white.

    All leaves are one :class:`~matplotlib.collections.PolyCollection`, so a
    whole city (tens of thousands of leaves) draws in about a second.

    Parameters
    ----------
    decomposition
        From :func:`skyroute.decompose` or :func:`skyroute.grid` (local metres).
    ax
        Axes to draw on; None makes a new figure.
    edges
        Outline every leaf (``edge_color``, ``edge_width`` [pt]).
    legend
        Add a legend with the number of leaves per zone (outside, right).
    cmap
        Colour map of risk; see :func:`zone_colors`.
    fill
        Fill leaves with their zone's colour; ``False`` draws outlines only
        (to overlay on :func:`plot_field`).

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
    dec = decomposition
    ax = _axes(ax)
    colors = zone_colors(dec.zone_bounds, cmap=cmap)
    zones = dec.zones.astype(np.int64)
    face = colors[zones] if fill else "none"
    if edges:
        coll = PolyCollection(
            _cell_vertices(dec),  # type: ignore[arg-type]
            facecolors=face,
            edgecolors=np.where((zones == 0)[:, None], np.zeros((1, 4)), np.array([to_rgba(edge_color)])),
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
    ax.add_collection(coll, autolim=False)
    _set_view(ax, dec.extent)
    _metre_labels(ax)
    if legend:
        counts = np.bincount(zones, minlength=dec.n_zones)
        handles = [
            Patch(
                facecolor=colors[z],
                edgecolor="0.4",
                linewidth=0.5,
                label=f"{_zone_label(z, dec.zone_bounds)} ({counts[z]:,})",
            )
            for z in range(dec.n_zones)
        ]
        ax.legend(
            handles=handles,
            title=f"zone (leaves, {len(dec):,} in all)",
            loc="upper left",
            bbox_to_anchor=(1.02, 1.0),
            borderaxespad=0.0,
            frameon=False,
        )
    return ax


# -- buildings and routes ----------------------------------------------------------------------
def _draw_buildings(ax: Axes, obj: Any, *, colorbar: bool) -> None:
    geoms, heights, blocking = _buildings(obj)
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
    idx = np.array(poly_idx, dtype=np.int64)
    h = heights[idx] if len(idx) else np.zeros(0)
    finite = np.isfinite(h)
    hmax = float(h[finite].max()) if finite.any() else 1.0
    norm = Normalize(0.0, max(hmax, 1.0))
    lo, hi = _BUILDING_CMAP_RANGE
    greys = colormaps["Greys"]
    face = np.empty((len(idx), 4))
    face[:] = to_rgba(_UNKNOWN_HEIGHT_COLOR)
    face[finite] = greys(lo + (hi - lo) * norm(h[finite]))
    face[np.isposinf(h)] = greys(hi)
    blk = blocking[idx] if len(idx) else np.zeros(0, dtype=bool)
    edge = np.where(blk[:, None], np.array([[0.0, 0.0, 0.0, 1.0]]), np.array([[0.3, 0.3, 0.3, 0.6]]))
    lw = np.where(blk, 0.5, 0.15)
    if polys:
        coll = PathCollection(polys, facecolors=face, edgecolors=edge, linewidths=lw, zorder=2)
        coll.set_transform(ax.transData)
        ax.add_collection(coll, autolim=False)
        if colorbar and finite.any():
            from matplotlib.cm import ScalarMappable
            from matplotlib.colors import ListedColormap

            part = ListedColormap(greys(np.linspace(lo, hi, 256)))
            sm = ScalarMappable(norm=norm, cmap=part)
            ax.figure.colorbar(sm, ax=ax, label="building height [m]", **_CBAR)
    if segs:
        ax.add_collection(LineCollection(segs, colors="k", linewidths=1.0, zorder=2), autolim=False)
    if points:
        pts = np.concatenate(points)
        ax.plot(pts[:, 0], pts[:, 1], "k.", markersize=3, zorder=2)


def _scale_bar(ax: Axes, extent: tuple[float, float, float, float]) -> None:
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    length = _nice_length(extent[2] - extent[0])
    label = f"{length / 1000:g} km" if length >= 1000 else f"{length:g} m"
    bar = AnchoredSizeBar(
        ax.transData,
        length,
        label,
        "lower left",
        pad=0.3,
        borderpad=0.4,
        sep=2,
        frameon=True,
        size_vertical=0.0,
        fontproperties={"size": "small"},
    )
    bar.patch.set_facecolor((1, 1, 1, 0.75))
    bar.patch.set_edgecolor("none")
    bar.set_zorder(5)
    ax.add_artist(bar)


def _north_arrow(ax: Axes) -> None:
    ax.annotate(
        "",
        xy=(0.95, 0.93),
        xytext=(0.95, 0.80),
        xycoords="axes fraction",
        arrowprops={"arrowstyle": "-|>", "color": "black", "linewidth": 1.0, "mutation_scale": 8},
        zorder=5,
    )
    ax.text(
        0.95,
        0.945,
        "N",
        transform=ax.transAxes,
        ha="center",
        va="bottom",
        fontweight="bold",
        fontsize="small",
        zorder=5,
    )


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
    lat_c = float(np.asarray(geo.to_lonlat(np.array([xc, yc])))[1])
    lon_c = float(np.asarray(geo.to_lonlat(np.array([xc, yc])))[0])
    if len(lon_ticks):
        xs = np.asarray(geo.to_local(np.column_stack([lon_ticks, np.full(len(lon_ticks), lat_c)])))[:, 0]
        nd = _decimals(lon_ticks)
        ax.xaxis.set_major_locator(FixedLocator(xs.tolist()))
        ax.set_xticklabels([f"{abs(v):.{nd}f}°{'E' if v >= 0 else 'W'}" for v in lon_ticks])
    if len(lat_ticks):
        ys = np.asarray(geo.to_local(np.column_stack([np.full(len(lat_ticks), lon_c), lat_ticks])))[:, 1]
        nd = _decimals(lat_ticks)
        ax.yaxis.set_major_locator(FixedLocator(ys.tolist()))
        ax.set_yticklabels([f"{abs(v):.{nd}f}°{'N' if v >= 0 else 'S'}" for v in lat_ticks])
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
    legend: bool = True,
    scale_bar: bool = True,
    north_arrow: bool = True,
    lonlat_ticks: bool = True,
    route_width: float = _ROUTE_LW,
) -> Axes:
    """Draw building footprints and routes, with start/goal markers, a scale bar and a north arrow.

    Parameters
    ----------
    city_or_field
        A CityMap (buildings shaded by height, blocking ones outlined; lon/lat
        ticks), a saved build (SavedBuild: its field's units, lon/lat ticks) or a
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
    buildings, colorbar, legend, scale_bar, north_arrow, lonlat_ticks
        Switch the parts off (``colorbar`` is the building-height bar).
    route_width
        Route line width [pt].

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
    ext = _check_extent(extent, "extent") if extent is not None else _extent_of(city_or_field)
    ax = _axes(ax)
    if buildings:
        _draw_buildings(ax, city_or_field, colorbar=colorbar)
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
    if arrays:
        starts = np.array([w[0] for w in arrays])
        goals = np.array([w[-1] for w in arrays])
        ms = 2.2 * route_width + 1.5
        ax.plot(starts[:, 0], starts[:, 1], "o", ms=ms, mfc="white", mec="black", mew=0.8, zorder=4)
        ax.plot(goals[:, 0], goals[:, 1], "s", ms=ms, mfc="black", mec="white", mew=0.5, zorder=4)
        handles += [
            Line2D([], [], ls="none", marker="o", ms=ms, mfc="white", mec="black", mew=0.8, label="start"),
            Line2D([], [], ls="none", marker="s", ms=ms, mfc="black", mec="white", mew=0.5, label="goal"),
        ]
    _set_view(ax, ext)
    geo = _geo(city_or_field)
    if lonlat_ticks and geo is not None:
        _lonlat_ticks(ax, geo, ext)
    else:
        _metre_labels(ax)
    if scale_bar:
        _scale_bar(ax, ext)
    if north_arrow:
        _north_arrow(ax)
    if legend and arrays:
        previous = ax.get_legend()
        leg = ax.legend(
            handles=handles,
            loc="upper left",
            fontsize="small",
            frameon=True,
            framealpha=0.85,
            edgecolor="none",
        )
        if previous is not None:  # keep e.g. the zone legend of plot_decomposition as the axes' legend
            ax.add_artist(leg)
            ax.legend_ = previous
    return ax


# -- files ----------------------------------------------------------------------------------
def save_figure(fig: Figure, path: str | os.PathLike[str], *, dpi: float | None = None) -> Path:
    """Write ``fig`` to ``path`` as PNG, SVG or PDF (by extension), atomically.

    The figure is saved to a temporary file in the same folder, then renamed
    over ``path`` (:func:`os.replace`), so a failure never leaves a partial
    file nor harms an existing one.

    Parameters
    ----------
    fig
        The figure.
    path
        Target file; its extension (``.png``, ``.svg``, ``.pdf``) picks the format.
    dpi
        Resolution of raster output [dots per inch]; default ``savefig.dpi``.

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
    metadata: dict[str, Any] = {
        "png": {"Software": None},
        "svg": {"Date": None},
        "pdf": {"CreationDate": None},
    }[fmt]
    kwargs: dict[str, Any] = {"format": fmt, "metadata": metadata}
    if dpi is not None:
        kwargs["dpi"] = dpi
    with atomic_write(target, "wb") as fh:
        fig.savefig(fh, **kwargs)
    log.info("wrote %s", target)
    return target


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
    fig = Figure(figsize=(7.5, 6.0), layout="constrained")
    ax = fig.add_subplot()
    if decomposition is not None:
        plot_decomposition(decomposition, ax=ax, edges=True, edge_width=0.1)
    plot_routes(city, routes, ax=ax, labels=labels, colorbar=decomposition is None)
    name = getattr(city, "name", None)
    alt = getattr(city, "altitude_m", None)
    title = (name or "routes") + (f" at {alt:g} m" if alt else "")
    ax.set_title(title)
    return save_figure(fig, path, dpi=200)
