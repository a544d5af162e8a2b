"""The offline interactive map: the web planner page as ONE self-contained HTML file.

``skyroute view`` and :func:`write_html_map` write the same page the service
shows at ``/`` (:mod:`skyroute.web.page`, on the vendored MapLibre GL JS),
with the library, our script, the styles and the map data inlined: the file
opens offline from disk and never touches the network. Layers: buildings
coloured by height with the blocking ones outlined, the decomposition's cells
by zone (optional), and routes with a light casing; a panel shows the selected
route's length, peak and cumulative risk, clearance and flight time, and
offers it for download as GeoJSON, QGroundControl ``.plan``, KML and GPX. Click
a route (on the map or in the list) to select it. Scale bar, zoom buttons
(limited to the map's zoom range), attribution, pinch zoom, keyboard pan and
zoom, tooltips with units, and a phone layout (full-screen map, collapsible
panel) come with the page. No online tile layer is drawn.

Every route drawn is verified against the map's exact blocking geometry
(:func:`skyroute.route.verify.verify_route`: blocking footprints, no-fly
restrictions, the map's clearance and its area): a route that fails is drawn
and flagged (``touches_obstacle``, with the first violation in ``safety``), and
its files are not offered.

Page element ids (stable, used by tests): ``map``, ``panel``, ``panel-toggle``,
``metrics``, ``downloads``, ``route-list``, ``toggle-cells``,
``toggle-buildings``, ``toggle-routes``, ``legend``, ``coords``, ``tooltip``,
``skyroute-data`` (the JSON data block).
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

import skyroute
from skyroute import export as route_export
from skyroute._errors import InvalidInputError
from skyroute.common.atomic import atomic_write_text
from skyroute.decomposition import Decomposition
from skyroute.map.projection import LocalProjection
from skyroute.route.checked import check_waypoints
from skyroute.viz.style import extent_of, field_of
from skyroute.web import basemap as web_basemap
from skyroute.web.layers import MapLayers
from skyroute.web.page import file_page

__all__ = ["DEFAULT_MAX_CELLS", "html_map", "write_html_map"]

log = logging.getLogger(__name__)

DEFAULT_MAX_CELLS = 300_000
"""Above this many leaves, :func:`html_map` leaves the cells layer out (the file would pass
~5 MB); the page says so. MapLibre draws every leaf as its own square on the GPU."""

_METRIC_KEYS = ("length_m", "peak_risk", "cumulative_risk", "min_clearance_m")
_DEFAULT_CELL_M = 5.0  # min cell [m] of the decomposition made for a field's layer when none is given


_ORIGIN = LocalProjection.from_center(0.0, 0.0)


@dataclass(frozen=True, eq=False)
class _LocalGeo:
    """A map without geographic reference, placed at (0°, 0°) for drawing (labelled as local metres)."""

    field: skyroute.RiskField
    extent: tuple[float, float, float, float]
    name: str | None = None
    altitude_m: float | None = None
    projection: LocalProjection = _ORIGIN
    attribution: str | None = None

    def to_local(self, lonlat: ArrayLike) -> NDArray[np.float64]:
        return self.projection.to_local(lonlat)

    def to_lonlat(self, xy: ArrayLike) -> NDArray[np.float64]:
        return self.projection.to_lonlat(xy)


def _route_items(routes: Any, city: Any, field: skyroute.RiskField) -> list[dict[str, Any]]:
    """Routes -> {"name", "waypoints" (K, 2) m, "properties"}: validated, with metrics and verification."""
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
        # the checked-route step on given waypoints (drawn as given: no rounding); a route that
        # fails the exact verification is drawn and flagged, not refused
        checked = check_waypoints(arr, city, decimals=None, refuse=False, metrics_map=field)
        m, report = checked.metrics, checked.report
        computed = {"length_m": m.length_m, "peak_risk": m.peak_risk, "cumulative_risk": m.cumulative_risk,
                    "min_clearance_m": m.min_clearance_m}  # fmt: skip
        shown: dict[str, Any] = {}
        for k, v in props.items():  # the file's own facts first (text and numbers only)
            if k != "name" and isinstance(v, str | int | float) and not isinstance(v, bool):
                shown[k] = v
        for k in _METRIC_KEYS:
            if not isinstance(shown.get(k), int | float):
                shown[k] = computed[k]
        shown = {
            k: (round(v, 4) if isinstance(v, float) else v)
            for k, v in shown.items()
            if not (isinstance(v, float) and not math.isfinite(v))
        }
        shown["waypoints"] = len(arr)
        shown["touches_obstacle"] = not report.ok
        if not report.ok:
            to_lonlat = city.to_lonlat if getattr(city, "projection", None) is not None else None
            shown["safety"] = report.violations[0].describe(to_lonlat)
        out.append(
            {
                "name": str(name or props.get("name") or f"route {i + 1}"),
                "waypoints": arr,
                "properties": shown,
            }
        )
    if problems:
        raise InvalidInputError("bad routes", problems=problems)
    return out


def _exports(
    lonlat: NDArray[np.float64], altitude_m: float, props: dict[str, Any], name: str
) -> dict[str, str]:
    """The route's files (GeoJSON, .plan, KML, GPX) as text."""
    clean = {k: v for k, v in props.items() if k not in ("name", "altitude_m")}
    return {
        "geojson": json.dumps(
            route_export.route_geojson(lonlat, altitude_m=altitude_m, properties=clean, name=name),
            ensure_ascii=False,
            indent=1,
        ),
        "plan": json.dumps(route_export.route_plan(lonlat, altitude_m=altitude_m), indent=1),
        "kml": route_export.route_kml(lonlat, altitude_m=altitude_m, properties=clean, name=name),
        "gpx": route_export.route_gpx(lonlat, altitude_m=altitude_m, properties=clean, name=name),
    }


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
        A CityMap (buildings coloured by height, lon/lat), a saved build
        (Bundle) or a :class:`~skyroute.RiskField` in local metres (its units
        drawn as buildings; the page then says it has no geographic reference).
    routes
        Routes to draw: Routes, (K, 2) arrays in local metres, or mappings
        ``{"waypoints": (K, 2) [m], "name": str, "properties": {...}}``
        (text and number properties are shown; missing metrics are computed
        with :func:`skyroute.evaluate_route`).
    decomposition
        If given, the cells layer (by zone), unless it has more than ``max_cells`` leaves.
    title
        Page title; default the map's name or source file name.
    max_cells
        See ``decomposition``.
    precision_m
        Written coordinates are rounded to about this [m] (0.01, 0.1 or 1).

    Returns
    -------
    str
        The HTML document (UTF-8 text), with every script, style and datum inlined.

    Raises
    ------
    InvalidInputError
        For malformed routes or options.

    Examples
    --------
    >>> import skyroute
    >>> page = html_map(skyroute.synthetic_city(n_buildings=5, seed=0))
    >>> page.startswith("<!DOCTYPE html>") and 'id="skyroute-data"' in page
    True
    >>> "<script src" in page or "<link rel=\\"stylesheet" in page
    False
    """
    if isinstance(max_cells, bool) or not isinstance(max_cells, int) or max_cells < 0:
        raise InvalidInputError(f"max_cells must be an integer >= 0, got {max_cells!r}")
    decimals = (
        {0.01: 7, 0.1: 6, 1.0: 5}.get(float(precision_m)) if isinstance(precision_m, int | float) else None
    )
    if decimals is None:
        raise InvalidInputError(f"precision_m must be 0.01, 0.1 or 1, got {precision_m!r}")
    if decomposition is not None and not isinstance(decomposition, Decomposition):
        raise InvalidInputError(f"decomposition must be a Decomposition, got {type(decomposition).__name__}")
    field = field_of(city)
    items = _route_items(routes, city, field)
    georeferenced = getattr(city, "projection", None) is not None
    geo = city if georeferenced else _LocalGeo(field, extent_of(city), name=None)
    name = (
        title or getattr(city, "name", None) or Path(str(getattr(city, "source", "") or "skyroute map")).name
    )
    with_cells = decomposition is not None and len(decomposition) <= max_cells
    dec = decomposition
    if dec is None:  # the page needs one for its zone legend; a coarse one is cheap
        dec = skyroute.decompose(field, extent=extent_of(geo), min_cell_m=_coarse_cell(geo, field))
    served = MapLayers("map", geo, dec, name=str(name))
    alt = getattr(city, "altitude_m", None)
    altitude = float(alt) if isinstance(alt, int | float) and alt > 0 else None
    page_routes = []
    for r in items:
        lonlat = np.asarray(geo.to_lonlat(r["waypoints"]), dtype=np.float64)
        props = dict(r["properties"])
        exports: dict[str, str] = {}
        if georeferenced and altitude is not None and not props["touches_obstacle"]:
            exports = _exports(lonlat, altitude, props, r["name"])
        page_routes.append(
            {
                "name": r["name"],
                "waypoints_lonlat": np.round(lonlat, decimals),
                "properties": props,
                "exports": exports,
            }
        )
    note = None
    if decomposition is not None and not with_cells:
        note = f"{len(decomposition):,} cells: more than {max_cells:,}, so the cells layer is left out"
    basemap = None
    if georeferenced:  # streets, water, parks and names: the embedded map's, or an OSM file's own
        source = getattr(city, "source", None)
        extent = tuple(served.info()["extent"])
        basemap = web_basemap.basemap_for(None if source is None else str(source), extent)
    return file_page(
        served,
        routes=page_routes,
        title=str(name),
        cells=with_cells,
        georeferenced=georeferenced,
        cells_note=note,
        basemap=basemap,
    )


def _coarse_cell(geo: Any, field: skyroute.RiskField) -> float:
    x0, y0, x1, y1 = extent_of(geo)
    return max(_DEFAULT_CELL_M, max(x1 - x0, y1 - y0) / 256.0)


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
