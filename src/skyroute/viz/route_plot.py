"""Buildings in height classes and routes with start/goal markers (:func:`plot_routes`).

Buildings are grey in classes whose boundaries include the flight altitude (light: below it,
dark: reaching it, outlined: blocking), defaulted heights hatched; routes take the Okabe-Ito
palette. Tick labels show lon/lat when the map has a geographic reference. The route legend,
scale bar and north arrow are placed by :mod:`~skyroute.viz.placement`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import shapely
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection, PathCollection
from matplotlib.colors import BoundaryNorm, Colormap, ListedColormap, Normalize, to_rgba
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.path import Path as MplPath
from matplotlib.ticker import FixedFormatter, FixedLocator, MaxNLocator
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.viz.panel import _axes, _check_side, _colorbar, _metre_labels, _root, _set_view
from skyroute.viz.placement import _ROUTE_LW, _add_obstacles, _Item, _nice_length, _plan, place_decorations
from skyroute.viz.style import (
    OKABE_ITO,
    building_arrays,
    check_extent,
    extent_of,
    field_of,
    geo_of,
    height_classes,
)

__all__ = ["plot_routes"]

_GREYS = (0.12, 0.88)  # part of "Greys" used for the height classes, low to tall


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
            key.append(
                Patch(
                    facecolor="white",
                    edgecolor="0.2",
                    hatch="/////",
                    linewidth=0.5,
                    label=f"height defaulted{note}",
                )
            )
        if (src == "obstacle").any():
            key.append(
                Patch(
                    facecolor=cmap(cmap.N - 1),
                    edgecolor="0.2",
                    hatch="xxxx",
                    linewidth=0.5,
                    label="height unknown: obstacle",
                )
            )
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
    changing it, call :func:`place_decorations` (:func:`~skyroute.viz.figures.save_figure`
    does).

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
