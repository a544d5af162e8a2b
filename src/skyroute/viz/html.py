"""A self-contained, offline, interactive HTML map of a city, its cells and routes.

One file, no network: the map is inline SVG (local metres, y flipped), the
script is ours (``assets/map.js``, inlined), the data (building facts, route
metrics, a lon/lat interpolation grid) sit in a JSON ``<script>`` block.
Pan with the mouse (drag), zoom with the wheel or the +/- buttons; toggle the
buildings (coloured by height), cells (by zone) and routes; hover or click a
route for its metrics; the mouse position is shown in lon/lat. An
OpenStreetMap tile background can be switched on (off by default); it is
the only thing that ever touches the network.

SVG element ids (stable, used by tests): ``map`` (the ``<svg>``),
``layer-tiles``, ``layer-cells``, ``layer-buildings``, ``layer-routes`` (the
groups), ``toggle-cells``, ``toggle-buildings``, ``toggle-routes``,
``toggle-tiles`` (the check boxes), ``route-<i>`` (route lines), ``coords``,
``info`` and ``legend``.
"""

from __future__ import annotations

import html as _html
import json
import logging
import math
import os
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.atomic import atomic_write_text
from skyroute.decomposition.quadtree import Decomposition
from skyroute.route.metrics import evaluate_route
from skyroute.viz.figures import (
    OKABE_ITO,
    _buildings,
    _extent_of,
    _field_of,
    _geo,
    _zone_label,
    zone_colors,
)

__all__ = ["DEFAULT_MAX_CELLS", "html_map", "write_html_map"]

log = logging.getLogger(__name__)

DEFAULT_MAX_CELLS = 20000
"""Above this many leaves, :func:`html_map` merges the cells of each zone into
polygons (the zones stay exact, the individual cell outlines are dropped)."""

# ColorBrewer YlOrBr (sequential, colour-blind safe), low to tall buildings
_HEIGHT_COLORS = ("#fff7bc", "#fee391", "#fec44f", "#fe9929", "#ec7014", "#cc4c02", "#8c2d04")
_UNKNOWN_COLOR = "#bdbdbd"
_GRID_N = 17  # lon/lat interpolation grid nodes per side
_METRIC_KEYS = ("length_m", "peak_risk", "cumulative_risk", "min_clearance_m")


def _num(v: float, nd: int) -> str:
    s = f"{v:.{nd}f}"
    if "." in s:
        s = s.rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _ring_d(xy: NDArray[np.float64], nd: int) -> str:
    """SVG path data of one closed ring, absolute first point then relative steps (y flipped)."""
    q = np.round(np.asarray(xy, dtype=np.float64)[:, :2] * 10**nd).astype(np.int64)
    if len(q) > 1 and (q[0] == q[-1]).all():
        q = q[:-1]
    keep = np.ones(len(q), dtype=bool)
    keep[1:] = (np.diff(q, axis=0) != 0).any(axis=1)  # drop repeated points after rounding
    q = q[keep]
    if len(q) < 3:
        return ""
    s = 10.0**nd
    parts = [f"M{_num(q[0, 0] / s, nd)} {_num(-q[0, 1] / s, nd)}l"]
    d = np.diff(q, axis=0)
    parts.append(" ".join(f"{_num(a / s, nd)} {_num(-b / s, nd)}" for a, b in d))
    parts.append("z")
    return "".join(parts)


def _geom_d(geom: Any, nd: int) -> str:
    out = []
    for poly in shapely.get_parts(geom):
        if poly.geom_type != "Polygon" or poly.is_empty:
            continue
        for ring in (poly.exterior, *poly.interiors):
            out.append(_ring_d(np.asarray(ring.coords), nd))
    return "".join(out)


def _height_classes(heights: NDArray[np.float64]) -> tuple[NDArray[np.int64], list[float]]:
    """Height bin (0..6, -1 unknown) of each building, and the bin edges [m]."""
    finite = np.isfinite(heights)
    top = float(heights[finite].max()) if finite.any() else 1.0
    edges = list(np.linspace(0.0, max(top, 1.0), len(_HEIGHT_COLORS) + 1))
    cls = np.full(len(heights), -1, dtype=np.int64)
    if finite.any():
        cls[finite] = np.clip(
            np.searchsorted(edges, heights[finite], side="right") - 1, 0, len(_HEIGHT_COLORS) - 1
        )
    cls[np.isposinf(heights)] = len(_HEIGHT_COLORS) - 1
    return cls, edges


def _cells_svg(dec: Decomposition, max_cells: int, nd: int) -> tuple[str, str, list[dict[str, Any]]]:
    """(SVG of the cell layer, a note for the legend, zone legend entries)."""
    colors = zone_colors(dec.zone_bounds)
    zones = dec.zones.astype(np.int64)
    counts = np.bincount(zones, minlength=dec.n_zones)
    merged = len(dec) > max_cells
    parts = []
    x0 = dec.centers[:, 0] - dec.sizes / 2
    y1 = dec.centers[:, 1] + dec.sizes / 2
    for z in range(dec.n_zones):
        sel = np.flatnonzero(zones == z)
        if not len(sel):
            continue
        rgb = "#" + "".join(f"{round(c * 255):02x}" for c in colors[z][:3])
        if merged:
            boxes = shapely.box(x0[sel], y1[sel] - dec.sizes[sel], x0[sel] + dec.sizes[sel], y1[sel])
            union = shapely.union_all(boxes)
            union = shapely.simplify(union, 0.0)  # drop collinear staircase vertices
            d = _geom_d(union, nd)
        else:
            d = "".join(
                f"M{_num(x, nd)} {_num(-y, nd)}h{_num(s, nd)}v{_num(s, nd)}h{_num(-s, nd)}z"
                for x, y, s in zip(x0[sel], y1[sel], dec.sizes[sel], strict=True)
            )
        parts.append(f'<path class="cell z{z}" data-zone="{z}" fill="{rgb}" fill-rule="evenodd" d="{d}"/>')
    note = (
        f"{len(dec):,} leaves, merged by zone into polygons (more than {max_cells:,} leaves)"
        if merged
        else f"{len(dec):,} leaves"
    )
    legend = [
        {
            "zone": z,
            "label": _zone_label(z, dec.zone_bounds),
            "count": int(counts[z]),
            "color": "#" + "".join(f"{round(c * 255):02x}" for c in colors[z][:3]),
        }
        for z in range(dec.n_zones)
    ]
    return "".join(parts), note, legend


def _route_items(routes: Any, field: Any) -> list[dict[str, Any]]:
    """Normalise routes to {"name", "waypoints" (K, 2) m, "metrics"} dicts, validating them."""
    if routes is None:
        return []
    if isinstance(routes, np.ndarray) or hasattr(routes, "waypoints") or isinstance(routes, Mapping):
        routes = [routes]
    problems: list[str] = []
    out = []
    for i, r in enumerate(routes):
        if isinstance(r, Mapping):
            w, name, props = r.get("waypoints"), r.get("name"), dict(r.get("properties") or {})
        else:
            w, name, props = getattr(r, "waypoints", r), None, {}
        try:
            arr = np.asarray(w, dtype=np.float64)
        except (TypeError, ValueError):
            problems.append(f"routes[{i}]: waypoints are not numbers")
            continue
        if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 2 or not np.isfinite(arr).all():
            problems.append(
                f"routes[{i}]: waypoints must be finite (K, 2) [m] with K >= 2, got shape {arr.shape}"
            )
            continue
        metrics = {k: props[k] for k in _METRIC_KEYS if isinstance(props.get(k), int | float)}
        if len(metrics) < len(_METRIC_KEYS):
            m = evaluate_route(arr, field)
            computed = {
                "length_m": m.length_m,
                "peak_risk": m.peak_risk,
                "cumulative_risk": m.cumulative_risk,
                "min_clearance_m": m.min_clearance_m,
            }
            metrics = {k: metrics.get(k, computed[k]) for k in _METRIC_KEYS}
        for k, v in props.items():
            if (
                k not in metrics
                and k != "name"
                and isinstance(v, str | int | float)
                and not isinstance(v, bool)
            ):
                metrics[k] = v
        metrics = {
            k: (round(v, 4) if isinstance(v, float) and math.isfinite(v) else v) for k, v in metrics.items()
        }
        metrics["waypoints"] = len(arr)
        out.append(
            {"name": str(name or props.get("name") or f"route {i + 1}"), "waypoints": arr, "metrics": metrics}
        )
    if problems:
        raise InvalidInputError("bad routes", problems=problems)
    return out


def _lonlat_grid(
    geo: Any, extent: tuple[float, float, float, float]
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The lon/lat interpolation grid (local -> lon/lat) and an affine fit of lon/lat -> local."""
    x0, y0, x1, y1 = extent
    xs = np.linspace(x0, x1, _GRID_N)
    ys = np.linspace(y0, y1, _GRID_N)
    gx, gy = np.meshgrid(xs, ys)
    xy = np.column_stack([gx.ravel(), gy.ravel()])
    ll = np.asarray(geo.to_lonlat(xy), dtype=np.float64)
    grid = {
        "x0": x0,
        "y0": y0,
        "dx": (x1 - x0) / (_GRID_N - 1),
        "dy": (y1 - y0) / (_GRID_N - 1),
        "nx": _GRID_N,
        "ny": _GRID_N,
        "lon": [round(float(v), 8) for v in ll[:, 0]],
        "lat": [round(float(v), 8) for v in ll[:, 1]],
    }
    lon0, lat0 = float(ll[:, 0].mean()), float(ll[:, 1].mean())
    a = np.column_stack([ll[:, 0] - lon0, ll[:, 1] - lat0, np.ones(len(ll))])
    coef, *_ = np.linalg.lstsq(a, xy, rcond=None)
    affine = {
        "lon0": lon0,
        "lat0": lat0,
        "m": [
            float(coef[0, 0]),
            float(coef[1, 0]),
            float(coef[2, 0]),
            float(coef[0, 1]),
            float(coef[1, 1]),
            float(coef[2, 1]),
        ],
    }
    return grid, affine


_CSS = """
html,body{margin:0;height:100%;font:13px/1.35 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;color:#222}
#wrap{display:flex;height:100%}
#map{flex:1;height:100%;background:#f4f4f2;cursor:grab;touch-action:none;user-select:none}
#map:active{cursor:grabbing}
#side{width:290px;overflow:auto;padding:10px 12px;border-left:1px solid #ccc;background:#fff}
h1{font-size:15px;margin:0 0 4px}
h2{font-size:13px;margin:12px 0 4px}
.sw{display:inline-block;width:14px;height:10px;border:1px solid #666;margin-right:6px;vertical-align:middle}
.row{margin:2px 0}
.note{color:#666;font-size:12px}
#coords{font-family:ui-monospace,monospace;font-size:12px;min-height:1.4em}
#tooltip{position:fixed;display:none;pointer-events:none;background:rgba(255,255,255,.95);
 border:1px solid #888;padding:4px 6px;font-size:12px;box-shadow:0 1px 4px rgba(0,0,0,.3);z-index:10}
table{border-collapse:collapse}td{padding:0 6px 0 0}td+td{text-align:right}
.btns button{width:30px;margin-right:4px}
.route-item{cursor:pointer}
#map .bld{stroke:#555;stroke-width:.4;vector-effect:non-scaling-stroke}
#map .bld.blk{stroke:#000;stroke-width:1.3}
#map .cell{stroke:rgba(0,0,0,.35);stroke-width:.3;vector-effect:non-scaling-stroke}
#map .route{fill:none;stroke-width:3;stroke-linejoin:round;stroke-linecap:round;
 vector-effect:non-scaling-stroke;pointer-events:none}
#map .route.selected{stroke-width:6}
#map .hit{fill:none;stroke:transparent;stroke-width:14;vector-effect:non-scaling-stroke;cursor:pointer}
#map .mk{vector-effect:non-scaling-stroke;stroke-width:1.5}
"""


def html_map(
    city: Any,
    *,
    routes: Any = None,
    decomposition: Decomposition | None = None,
    title: str | None = None,
    max_cells: int = DEFAULT_MAX_CELLS,
    precision_m: float = 0.1,
) -> str:
    """Build the offline interactive map of a city as one HTML document (a string).

    Parameters
    ----------
    city
        A CityMap (buildings coloured by height; lon/lat readout), a saved build
        (SavedBuild) or a :class:`~skyroute.RiskField` (its units as buildings).
    routes
        Routes to draw: Routes, (K, 2) arrays in local metres, or mappings
        ``{"waypoints": (K, 2) [m], "name": str, "properties": {...}}``
        (properties such as ``length_m``, ``peak_risk`` are shown; missing
        metrics are computed with :func:`skyroute.evaluate_route`).
    decomposition
        If given, the cells layer (by zone). With more than ``max_cells``
        leaves the cells of each zone are merged into polygons, and the legend
        says so.
    title
        Page title; default the map's name or source file name.
    max_cells
        See ``decomposition``.
    precision_m
        Coordinates are rounded to this [m] (0.1, 0.01 or 1; default 0.1).

    Returns
    -------
    str
        The HTML document (UTF-8 text).

    Raises
    ------
    InvalidInputError
        For malformed routes or options.

    Examples
    --------
    >>> import skyroute
    >>> page = html_map(skyroute.synthetic_city(n_buildings=5, seed=0))
    >>> page.startswith("<!DOCTYPE html>") and 'id="layer-buildings"' in page
    True
    >>> 'src="http' in page or "<link" in page
    False
    """
    if isinstance(max_cells, bool) or not isinstance(max_cells, int) or max_cells < 0:
        raise InvalidInputError(f"max_cells must be an integer >= 0, got {max_cells!r}")
    nd = {0.01: 2, 0.1: 1, 1.0: 0}.get(float(precision_m))
    if nd is None:
        raise InvalidInputError(f"precision_m must be 0.01, 0.1 or 1, got {precision_m!r}")
    if decomposition is not None and not isinstance(decomposition, Decomposition):
        raise InvalidInputError(f"decomposition must be a Decomposition, got {type(decomposition).__name__}")
    field = _field_of(city)
    items = _route_items(routes, field)
    ext = decomposition.extent if decomposition is not None else _extent_of(city)
    x0, y0, x1, y1 = (float(v) for v in ext)
    pad = 0.02 * max(x1 - x0, y1 - y0)
    view = [
        round(x0 - pad, nd),
        round(-y1 - pad, nd),
        round(x1 - x0 + 2 * pad, nd),
        round(y1 - y0 + 2 * pad, nd),
    ]
    geo = _geo(city)
    grid, affine = _lonlat_grid(geo, (x0, y0, x1, y1)) if geo is not None else (None, None)

    # buildings
    geoms, heights, blocking = _buildings(city)
    cls, edges = _height_classes(heights)
    bparts: list[str] = []
    binfo: list[list[Any]] = []
    names = getattr(getattr(city, "buildings", None), "names", None)
    ids = getattr(getattr(city, "buildings", None), "ids", None)
    units = field.units
    for i, g in enumerate(geoms):
        if g is None or g.is_empty or g.geom_type not in ("Polygon", "MultiPolygon"):
            continue
        d = _geom_d(g, nd)
        if not d:
            continue
        c = cls[i]
        fill = _UNKNOWN_COLOR if c < 0 else _HEIGHT_COLORS[c]
        k = len(binfo)
        css = "bld blk" if blocking[i] else "bld"
        bparts.append(f'<path class="{css}" fill="{fill}" data-b="{k}" d="{d}"/>')
        if names is None:
            nm, ident = units[i].properties.get("name"), units[i].properties.get("osm_id")
        else:
            nm, ident = names[i], (ids[i] if ids is not None else None)
        h = heights[i]
        binfo.append(
            [
                None if nm is None else str(nm),
                round(float(h), 1) if np.isfinite(h) else None,
                None if ident is None else str(ident),
                bool(blocking[i]),
            ]
        )
    # cells
    cells_svg, cells_note = "", ""
    zone_legend: list[dict[str, Any]] = []
    if decomposition is not None:
        cells_svg, cells_note, zone_legend = _cells_svg(decomposition, max_cells, nd)
    # routes
    rparts, hits, marks = [], [], []
    for i, r in enumerate(items):
        color = OKABE_ITO[i % len(OKABE_ITO)]
        w = r["waypoints"]
        pts = " ".join(f"{_num(x, nd)},{_num(-y, nd)}" for x, y in w)
        rparts.append(
            f'<polyline id="route-{i}" class="route" data-i="{i}" stroke="{color}" points="{pts}"/>'
        )
        hits.append(f'<polyline class="hit" data-i="{i}" points="{pts}"/>')
        for (x, y), fill in ((w[0], "#fff"), (w[-1], "#000")):
            marks.append(
                f'<circle class="mk" cx="{_num(x, nd)}" cy="{_num(-y, nd)}" r="{_num(0.004 * view[2], nd)}" '
                f'fill="{fill}" stroke="{color}"/>'
            )
    data = {
        "view": view,
        "minWidth": 5.0,
        "grid": grid,
        "affine": affine,
        "buildings": binfo,
        "routes": [{"name": r["name"], "metrics": r["metrics"]} for r in items],
    }
    name = (
        title or getattr(city, "name", None) or Path(str(getattr(city, "source", "") or "skyroute map")).name
    )
    alt = getattr(city, "altitude_m", None)
    subtitle = f"flight altitude {alt:g} m" if isinstance(alt, int | float) else ""
    esc = _html.escape
    # legend
    leg = ['<div id="legend"><h2>Buildings (height)</h2>']
    for j, col in enumerate(_HEIGHT_COLORS):
        leg.append(
            f'<div class="row"><span class="sw" style="background:{col}"></span>'
            f"{edges[j]:.0f}–{edges[j + 1]:.0f} m</div>"
        )
    if (cls < 0).any():
        leg.append(
            f'<div class="row"><span class="sw" style="background:{_UNKNOWN_COLOR}"></span>unknown</div>'
        )
    leg.append(
        '<div class="row"><span class="sw" style="border:2px solid #000"></span>blocks the flight level</div>'
    )
    if zone_legend:
        leg.append(f'<h2>Cells (zone, risk r)</h2><div class="note">{esc(cells_note)}</div>')
        for e in zone_legend:
            leg.append(
                f'<div class="row"><span class="sw" style="background:{e["color"]}"></span>'
                f"{esc(e['label'])} ({e['count']:,})</div>"
            )
    if items:
        leg.append("<h2>Routes</h2>")
        for i, r in enumerate(items):
            leg.append(
                f'<div class="row route-item" data-i="{i}"><span class="sw" '
                f'style="background:{OKABE_ITO[i % len(OKABE_ITO)]}"></span>{esc(r["name"])}</div>'
            )
        leg.append('<div class="note">○ start, ● goal</div>')
    leg.append("</div>")

    def toggle(layer: str, label: str, on: bool, present: bool) -> str:
        dis = "" if present else " disabled"
        chk = " checked" if on and present else ""
        box = f'<input type="checkbox" id="toggle-{layer}"{chk}{dis}>'
        return f'<label class="row" style="display:block">{box} {label}</label>'

    toggles = "".join(
        [
            toggle("buildings", "buildings", True, bool(bparts)),
            toggle("cells", "cells", True, bool(cells_svg)),
            toggle("routes", "routes", True, bool(items)),
            toggle("tiles", "OpenStreetMap background (online)", False, grid is not None),
        ]
    )
    script = resources.files("skyroute.viz").joinpath("assets/map.js").read_text(encoding="utf-8")
    blob = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    attribution = getattr(city, "attribution", None)
    svg = (
        f'<svg id="map" xmlns="http://www.w3.org/2000/svg" viewBox="{" ".join(map(str, view))}" '
        f'preserveAspectRatio="xMidYMid meet">'
        f'<g id="layer-tiles" style="display:none"></g>'
        f'<g id="layer-cells">{cells_svg}</g>'
        f'<g id="layer-buildings">{"".join(bparts)}</g>'
        f'<g id="layer-routes">{"".join(rparts)}{"".join(hits)}{"".join(marks)}</g>'
        "</svg>"
    )
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width,initial-scale=1">'
        f"<title>{esc(str(name))} – skyroute</title><style>{_CSS}</style></head>\n<body>"
        f'<div id="wrap">{svg}<div id="side"><h1>{esc(str(name))}</h1>'
        f'<div class="note">{esc(subtitle)}</div>'
        '<div class="btns" style="margin:8px 0"><button id="zoom-in" title="zoom in">+</button>'
        '<button id="zoom-out" title="zoom out">−</button><button id="zoom-reset" title="whole map"'
        ' style="width:auto">reset</button></div>'
        f'<div id="coords"></div><h2>Layers</h2>{toggles}'
        f'<h2>Selected route</h2><div id="info"></div>{"".join(leg)}'
        f'<p class="note">{esc(attribution or "")}'
        '<span id="osm-attribution" style="display:none"><br>Background: © OpenStreetMap contributors</span>'
        "<br>Drag to pan, wheel to zoom. Made by skyroute.</p>"
        '</div></div><div id="tooltip"></div>\n'
        f'<script type="application/json" id="skyroute-data">{blob}</script>\n'
        f"<script>\n{script}</script>\n</body></html>\n"
    )


def write_html_map(
    city: Any,
    path: str | os.PathLike[str],
    *,
    routes: Sequence[Any] | None = None,
    decomposition: Decomposition | None = None,
    title: str | None = None,
    max_cells: int = DEFAULT_MAX_CELLS,
) -> Path:
    """Write :func:`html_map` to ``path`` (UTF-8, atomically) and return the path."""
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise InvalidInputError(f"{target}: the folder {folder} does not exist")
    page = html_map(city, routes=routes, decomposition=decomposition, title=title, max_cells=max_cells)
    atomic_write_text(target, page)
    log.info("wrote %s (%.0f kB)", target, len(page.encode()) / 1e3)
    return target
