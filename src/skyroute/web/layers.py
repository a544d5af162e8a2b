"""The map layers the web planner draws, as plain JSON: buildings, cells, legend, map facts.

Used by the service (``GET /v1/maps``, ``.../buildings``, ``.../cells``) and by
``skyroute view`` (which inlines the same data in one HTML file; :class:`MapLayers` holds one
map's layers for :func:`skyroute.web.page.file_page`). Needs no web framework. Every
coordinate written here is WGS84 (lon, lat) [degrees]; the inputs are the map's local metric
coordinates [m] and its :class:`~skyroute.LocalProjection`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.decomposition import Decomposition
from skyroute.field import RiskField

__all__ = [
    "HEIGHT_COLORS",
    "LONLAT_DECIMALS",
    "MapLayers",
    "buildings_geojson",
    "cells_compact",
    "cells_geojson",
    "height_legend",
    "lonlat_bbox",
    "map_height_legend",
    "map_info",
    "zone_colors_hex",
    "zone_legend",
]

LONLAT_DECIMALS = 7
"""Decimals kept in written (lon, lat) [degrees]: 1e-7 degrees is about 1 cm."""

# ColorBrewer YlOrBr (sequential, colour-blind safe), low to tall buildings
HEIGHT_COLORS = ("#fff7bc", "#fee391", "#fec44f", "#fe9929", "#ec7014", "#cc4c02", "#8c2d04")
_UNKNOWN_COLOR = "#bdbdbd"
# viridis at 0, 1/8, ..., 1 (matplotlib's table), interpolated linearly for the zone colours
_VIRIDIS = (
    (0.267, 0.005, 0.329), (0.283, 0.141, 0.458), (0.254, 0.265, 0.530), (0.207, 0.372, 0.553),
    (0.164, 0.471, 0.558), (0.128, 0.567, 0.551), (0.135, 0.659, 0.518), (0.267, 0.749, 0.441),
    (0.478, 0.821, 0.318), (0.741, 0.873, 0.150), (0.993, 0.906, 0.144),
)  # fmt: skip


def _viridis(t: float) -> str:
    t = min(max(t, 0.0), 1.0) * (len(_VIRIDIS) - 1)
    i = min(int(t), len(_VIRIDIS) - 2)
    f = t - i
    rgb = [a + (b - a) * f for a, b in zip(_VIRIDIS[i], _VIRIDIS[i + 1], strict=True)]
    return "#" + "".join(f"{round(c * 255):02x}" for c in rgb)


def zone_colors_hex(zone_bounds: Sequence[float]) -> list[str]:
    """``#rrggbb`` colour of each zone (zone 0, obstacle: white; others: viridis at the range's middle).

    The same colours as :func:`skyroute.viz.figures.zone_colors` (to within the
    interpolation of the viridis table), without needing matplotlib.

    Examples
    --------
    >>> zone_colors_hex((0.5,))[0]
    '#ffffff'
    >>> len(zone_colors_hex((0.5, 0.1)))
    4
    """
    b = [float(v) for v in zone_bounds]
    highs, lows = [1.0, *b], [*b, 0.0]
    return ["#ffffff"] + [_viridis(0.5 * (h + lo)) for h, lo in zip(highs, lows, strict=True)]


def _zone_range(z: int, zone_bounds: Sequence[float]) -> tuple[float, float]:
    b = [float(v) for v in zone_bounds]
    if z == 0:
        return (1.0, 1.0)
    highs, lows = [1.0, *b], [*b, 0.0]
    return lows[z - 1], highs[z - 1]


def zone_legend(dec: Decomposition) -> list[dict[str, Any]]:
    """One legend entry per zone: ``zone``, ``label``, ``color``, ``count``, ``risk_low``, ``risk_high``."""
    colors = zone_colors_hex(dec.zone_bounds)
    counts = np.bincount(dec.zones.astype(np.int64), minlength=dec.n_zones)
    out = []
    for z in range(dec.n_zones):
        lo, hi = _zone_range(z, dec.zone_bounds)
        if z == 0:
            label = "0: may hold an obstacle (never entered)"
        elif lo == 0.0:
            label = f"{z}: risk ≤ {hi:g}"
        else:
            label = f"{z}: {lo:g} < risk ≤ {hi:g}"
        out.append(
            {
                "zone": z,
                "label": label,
                "color": colors[z],
                "count": int(counts[z]),
                "risk_low": lo,
                "risk_high": hi,
            }
        )
    return out


def _height_edges(heights: NDArray[np.float64]) -> list[float]:
    finite = np.isfinite(heights)
    top = float(heights[finite].max()) if finite.any() else 1.0
    return [float(v) for v in np.linspace(0.0, max(top, 1.0), len(HEIGHT_COLORS) + 1)]


def height_legend(heights: NDArray[np.float64]) -> list[dict[str, Any]]:
    """Legend entries (``label``, ``color``) of the building height classes [m]."""
    edges = _height_edges(np.asarray(heights, dtype=np.float64))
    out = [{"label": f"{edges[j]:.0f}–{edges[j + 1]:.0f} m", "color": c} for j, c in enumerate(HEIGHT_COLORS)]
    if (~np.isfinite(heights)).any():
        out.append({"label": "unknown height", "color": _UNKNOWN_COLOR})
    return out


def _round(a: NDArray[np.float64]) -> list[Any]:
    return np.round(a, LONLAT_DECIMALS).tolist()  # type: ignore[no-any-return]


def _ring_lonlat(geo: Any, ring: Any) -> list[Any]:
    return _round(np.asarray(geo.to_lonlat(np.asarray(ring.coords)[:, :2]), dtype=np.float64))


def _geometry_lonlat(geo: Any, geom: Any) -> dict[str, Any] | None:
    polys = []
    for part in shapely.get_parts(geom):
        if part.geom_type != "Polygon" or part.is_empty:
            continue
        polys.append([_ring_lonlat(geo, r) for r in (part.exterior, *part.interiors)])
    if not polys:
        return None
    if len(polys) == 1:
        return {"type": "Polygon", "coordinates": polys[0]}
    return {"type": "MultiPolygon", "coordinates": polys}


def _text(value: Any) -> str | None:
    return None if value is None else str(value)


def buildings_geojson(geo: Any, field: RiskField, buildings: Any = None) -> dict[str, Any]:
    """The map's buildings as a GeoJSON FeatureCollection in (lon, lat).

    Parameters
    ----------
    geo
        Converts local (x, y) [m] to (lon, lat): a CityMap or a saved build.
    field
        The map's risk field (its polygon units are drawn when ``buildings`` is None).
    buildings
        A :class:`~skyroute.BuildingTable` (every building, blocking or not), or None.

    Returns
    -------
    dict
        Features with properties ``name`` and ``id`` (text or null; shown as
        text, never as markup), ``height_m`` (number or null when unknown),
        ``height_note``, ``blocking`` (bool), ``restriction`` (bool) and
        ``color`` (the height class colour).
    """
    if buildings is not None:
        geoms = list(buildings.footprints)
        heights = np.asarray(buildings.heights, dtype=np.float64)
        blocking = np.asarray(buildings.blocking, dtype=bool)
        names = list(buildings.names)
        ids = list(buildings.ids)
        restriction = [False] * len(geoms)
    else:
        geoms, hs, names, ids, restriction = [], [], [], [], []
        for u in field.units:
            geoms.append(u.geometry)
            h = u.properties.get("height")
            hs.append(float(h) if isinstance(h, int | float) and not isinstance(h, bool) else math.nan)
            names.append(u.properties.get("name"))
            ids.append(u.properties.get("osm_id"))
            restriction.append(bool(u.properties.get("restriction", False)))
        heights = np.array(hs, dtype=np.float64)
        blocking = np.ones(len(geoms), dtype=bool)
    edges = _height_edges(heights)
    feats = []
    for i, g in enumerate(geoms):
        if g is None or g.is_empty:
            continue
        geometry = _geometry_lonlat(geo, g)
        if geometry is None:
            continue
        h = float(heights[i])
        if math.isfinite(h):
            k = int(np.clip(np.searchsorted(edges, h, side="right") - 1, 0, len(HEIGHT_COLORS) - 1))
            color, note = HEIGHT_COLORS[k], ""
        elif math.isinf(h):
            color, note = HEIGHT_COLORS[-1], "unknown, treated as an obstacle"
        else:
            color, note = _UNKNOWN_COLOR, "unknown"
        feats.append(
            {
                "type": "Feature",
                "properties": {
                    "name": _text(names[i]),
                    "id": _text(ids[i]),
                    "height_m": round(h, 1) if math.isfinite(h) else None,
                    "height_note": note,
                    "blocking": bool(blocking[i]),
                    "restriction": bool(restriction[i]),
                    "color": color,
                },
                "geometry": geometry,
            }
        )
    return {"type": "FeatureCollection", "features": feats}


def lonlat_bbox(geo: Any, extent_m: Sequence[float]) -> list[float]:
    """(min lon, min lat, max lon, max lat) [degrees] of a local extent (x0, y0, x1, y1) [m].

    The extent's edges are sampled (the projection bends them), so the box
    holds the whole extent.
    """
    x0, y0, x1, y1 = (float(v) for v in extent_m)
    t = np.linspace(0.0, 1.0, 17)
    xs = np.concatenate([x0 + (x1 - x0) * t, np.full(17, x1), x1 - (x1 - x0) * t, np.full(17, x0)])
    ys = np.concatenate([np.full(17, y0), y0 + (y1 - y0) * t, np.full(17, y1), y1 - (y1 - y0) * t])
    ll = np.asarray(geo.to_lonlat(np.column_stack([xs, ys])), dtype=np.float64)
    return [
        round(float(v), LONLAT_DECIMALS)
        for v in (ll[:, 0].min(), ll[:, 1].min(), ll[:, 0].max(), ll[:, 1].max())
    ]


def _leaves_in(dec: Decomposition, box_m: Sequence[float] | None) -> NDArray[np.int64]:
    if box_m is None:
        return np.arange(len(dec), dtype=np.int64)
    x0, y0, x1, y1 = box_m
    c, h = dec.centers, 0.5 * dec.sizes
    hit = (c[:, 0] + h >= x0) & (c[:, 0] - h <= x1) & (c[:, 1] + h >= y0) & (c[:, 1] - h <= y1)
    return np.flatnonzero(hit)


def cells_geojson(
    dec: Decomposition, geo: Any, *, box_m: Sequence[float] | None = None, max_cells: int
) -> dict[str, Any]:
    """The leaves meeting a local box (x0, y0, x1, y1) [m] as GeoJSON polygons in (lon, lat).

    Properties: ``zone``, ``size_m`` [m] and ``risk_high`` (top of the zone's
    risk range). Raises :class:`~skyroute.InvalidInputError` when more than
    ``max_cells`` leaves meet the box.
    """
    sel = _leaves_in(dec, box_m)
    if len(sel) > max_cells:
        raise InvalidInputError(
            f"the box holds {len(sel)} cells, more than the limit of {max_cells}; ask for a smaller box"
        )
    c, h = dec.centers[sel], 0.5 * dec.sizes[sel]
    corners = np.stack(
        [
            c + np.column_stack([-h, -h]),
            c + np.column_stack([h, -h]),
            c + np.column_stack([h, h]),
            c + np.column_stack([-h, h]),
        ],
        axis=1,
    )
    ll = np.round(np.asarray(geo.to_lonlat(corners.reshape(-1, 2)), dtype=np.float64), LONLAT_DECIMALS)
    ll = ll.reshape(-1, 4, 2)
    zones = dec.zones[sel].astype(int).tolist()
    sizes = dec.sizes[sel].tolist()
    upper = dec.upper_risk[sel].tolist()
    feats = []
    for k in range(len(sel)):
        ring = ll[k].tolist()
        ring.append(ring[0])
        feats.append(
            {
                "type": "Feature",
                "properties": {"zone": zones[k], "size_m": sizes[k], "risk_high": upper[k]},
                "geometry": {"type": "Polygon", "coordinates": [ring]},
            }
        )
    return {"type": "FeatureCollection", "features": feats}


def cells_compact(dec: Decomposition, geo: Any, *, grid_n: int = 33) -> dict[str, Any]:
    """Every leaf in a compact form for the page, with a lon/lat interpolation grid.

    Leaf corners are sent as integers in finest-grid units of ``unit_m`` [m]
    (``x``, ``y``: lower-left corner relative to ``origin`` [m]; ``s``: side)
    with ``zone``. The page turns local (x, y) [m] into (lon, lat) by bilinear
    interpolation in ``grid``: ``lon`` and ``lat`` at ``n`` x ``n`` nodes
    (row-major, y rows) spanning ``box`` = (x0, y0, x1, y1) [m]; its largest
    error at the cell centres of the grid is ``grid_error_m`` [m].
    """
    x0, y0, x1, y1 = (float(v) for v in dec.extent)
    gx, gy = np.meshgrid(np.linspace(x0, x1, grid_n), np.linspace(y0, y1, grid_n))
    ll = np.asarray(geo.to_lonlat(np.column_stack([gx.ravel(), gy.ravel()])), dtype=np.float64)
    lon, lat = ll[:, 0].reshape(grid_n, grid_n), ll[:, 1].reshape(grid_n, grid_n)
    # check: bilinear value at the middle of each grid square vs the true projection
    mid_ll = np.column_stack(
        [
            (0.25 * (lon[:-1, :-1] + lon[1:, :-1] + lon[:-1, 1:] + lon[1:, 1:])).ravel(),
            (0.25 * (lat[:-1, :-1] + lat[1:, :-1] + lat[:-1, 1:] + lat[1:, 1:])).ravel(),
        ]
    )
    mx, my = 0.5 * (gx[:-1, :-1] + gx[1:, 1:]), 0.5 * (gy[:-1, :-1] + gy[1:, 1:])
    back = np.asarray(geo.to_local(mid_ll), dtype=np.float64)
    err = float(np.hypot(back[:, 0] - mx.ravel(), back[:, 1] - my.ravel()).max())
    return {
        "unit_m": dec.unit_m,
        "origin": [float(dec.origin[0]), float(dec.origin[1])],
        "grid": {
            "box": [x0, y0, x1, y1],
            "n": grid_n,
            "lon": lon.ravel().tolist(),
            "lat": lat.ravel().tolist(),
        },
        "grid_error_m": round(err, 5),
        "x": dec.ix.astype(int).tolist(),
        "y": dec.iy.astype(int).tolist(),
        "s": dec.span.astype(int).tolist(),
        "zone": dec.zones.astype(int).tolist(),
    }


def _finite(v: Any) -> float | None:
    return round(float(v), 6) if isinstance(v, int | float) and math.isfinite(v) else None


def map_info(
    map_id: str, name: str, geo: Any, dec: Decomposition, *, levels_m: Sequence[float] | None = None
) -> dict[str, Any]:
    """A map's facts for the page: id, name, altitude, (lon, lat) extent, leaf statistics, buildings.

    Parameters
    ----------
    map_id, name
        The map's id and display name.
    geo
        A :class:`~skyroute.CityMap` or a saved build with a geographic reference.
    dec
        Its decomposition (local metres).
    levels_m
        The map's flight levels [m above ground] (3D routes over them, issue 24), or None
        (``levels_m`` null: routes at ``altitude_m``).
    """
    st = dec.stats()
    table = getattr(geo, "buildings", None)
    n_b = len(table) if table is not None else len(geo.field)
    n_block = int(np.asarray(table.blocking).sum()) if table is not None else len(geo.field)
    alt = getattr(geo, "altitude_m", None)
    return {
        "id": map_id,
        "name": name,
        "altitude_m": _finite(float(alt) if isinstance(alt, int | float) else math.nan),
        "band_m": _finite(getattr(geo, "band_m", None)),
        "extent": lonlat_bbox(geo, geo.extent),
        "extent_m": [float(v) for v in geo.extent],
        "center": [float(v) for v in geo.projection.center],
        "radius_m": _finite(getattr(geo, "radius_m", None)),
        "attribution": getattr(geo, "attribution", None),
        "buildings": n_b,
        "blocking_buildings": n_block,
        "leaves": {
            "count": st["leaves"],
            "per_zone": {str(z): n for z, n in st["leaves_per_zone"].items()},
            "min_leaf_m": st["min_leaf_m"],
            "max_leaf_m": st["max_leaf_m"],
            "bound": st["bound"],
        },
        "zones": zone_legend(dec),
        "levels_m": None if levels_m is None else [float(v) for v in levels_m],
    }


def map_height_legend(geo: Any) -> list[dict[str, Any]]:
    """:func:`height_legend` of a map's buildings (its building table, else its field's units)."""
    table = getattr(geo, "buildings", None)
    if table is not None:
        return height_legend(np.asarray(table.heights, dtype=np.float64))
    hs = [u.properties.get("height") for u in geo.field.units]
    return height_legend(np.array([h if isinstance(h, int | float) else np.nan for h in hs], float))


@dataclass(frozen=True, eq=False)
class MapLayers:
    """One map's layers for the page, computed when asked (what ``skyroute view`` draws).

    The service's :class:`~skyroute.serve.catalog.ServedMap` offers the same four methods, cached
    and on its live airspace; :func:`skyroute.web.page.file_page` takes either.

    Parameters
    ----------
    map_id
        The map's id on the page.
    geo
        A :class:`~skyroute.CityMap` or a saved build with a geographic reference
        (``to_lonlat`` / ``to_local``, ``projection``, ``extent``, ``field``).
    decomposition
        Its decomposition (local metres): the cells layer and the zone legend.
    name
        Display name.
    """

    map_id: str
    geo: Any
    decomposition: Decomposition
    name: str

    def __post_init__(self) -> None:
        if not isinstance(self.decomposition, Decomposition):
            raise InvalidInputError(
                f"decomposition must be a Decomposition, got {type(self.decomposition).__name__}"
            )
        if getattr(self.geo, "projection", None) is None:
            raise InvalidInputError(f"map {self.map_id!r} has no geographic reference (projection)")

    def info(self) -> dict[str, Any]:
        """:func:`map_info` of the map."""
        return map_info(self.map_id, self.name, self.geo, self.decomposition)

    def buildings(self) -> dict[str, Any]:
        """:func:`buildings_geojson` of the map (its building table, else its field's units)."""
        return buildings_geojson(self.geo, self.geo.field, getattr(self.geo, "buildings", None))

    def cells_compact(self) -> dict[str, Any]:
        """:func:`cells_compact` of the decomposition."""
        return cells_compact(self.decomposition, self.geo)

    def height_legend(self) -> list[dict[str, Any]]:
        """:func:`map_height_legend` of the map."""
        return map_height_legend(self.geo)
