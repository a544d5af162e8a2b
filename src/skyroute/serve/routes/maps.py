"""The maps: ``GET /v1/maps``, a map's buildings and its leaves (cells) as GeoJSON."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from skyroute._errors import InvalidInputError, MissingDependencyError
from skyroute.serve.catalog import ServedMap
from skyroute.serve.deps import CatalogDep, LimitsDep, PoolDep, served_map
from skyroute.serve.problem import ServiceProblem
from skyroute.serve.responses import json_response
from skyroute.web import basemap as web_basemap
from skyroute.web import layers

try:
    from fastapi import APIRouter, Query
    from fastapi.responses import Response
except ImportError as exc:  # pragma: no cover - exercised when the extra is missing
    raise MissingDependencyError(getattr(exc, "name", None) or "fastapi", "serve", "skyroute serve") from exc

__all__ = ["parse_bbox", "router"]

router = APIRouter()
"""``/v1/maps`` and ``/v1/maps/{map_id}/{buildings,cells}``."""


@router.get("/v1/maps", tags=["maps"], summary="the maps served")
async def list_maps(catalog: CatalogDep) -> Response:
    return json_response({"maps": [m.info() for m in catalog]})


@router.get("/v1/maps/{map_id}/buildings", tags=["maps"], summary="buildings (GeoJSON, lon/lat)")
async def buildings(map_id: str, catalog: CatalogDep, pool: PoolDep) -> Response:
    m = served_map(catalog, map_id)
    doc = await pool.run(m.buildings)
    return json_response(doc, media_type="application/geo+json")


@router.get(
    "/v1/maps/{map_id}/basemap", tags=["maps"], summary="streets, water, parks, places (GeoJSON, lon/lat)"
)
async def basemap(map_id: str, catalog: CatalogDep, pool: PoolDep) -> Response:
    """The offline basemap the page draws under the buildings (:mod:`skyroute.web.basemap`).

    The embedded map's committed basemap, an OpenStreetMap file's own streets,
    water, parks and places, or an empty FeatureCollection for other formats.
    """
    m = served_map(catalog, map_id)
    source = getattr(m.geo, "source", None)
    extent = tuple(float(v) for v in m.info()["extent"])
    doc = await pool.run(lambda: web_basemap.cached_basemap(None if source is None else str(source), extent))
    return json_response(doc, media_type="application/geo+json")


@router.get("/v1/maps/{map_id}/cells", tags=["maps"], summary="the leaves in a box (GeoJSON, lon/lat)")
async def cells(
    map_id: str,
    catalog: CatalogDep,
    limits: LimitsDep,
    pool: PoolDep,
    bbox: Annotated[
        str | None, Query(description="min lon,min lat,max lon,max lat [degrees]; default the whole map")
    ] = None,
    format: Annotated[
        Literal["geojson", "compact"],
        Query(description="geojson (default) or compact: every leaf as integer arrays, for the web page"),
    ] = "geojson",
) -> Response:
    m = served_map(catalog, map_id)
    box_m = None
    if bbox is not None:
        box_m = parse_bbox(m, bbox)
    if format == "compact":
        if bbox is not None:
            raise ServiceProblem(
                422,
                "invalid-input",
                "bbox: the compact format is always the whole map",
                errors=[("bbox", "not allowed with format=compact")],
            )
        return json_response(await pool.run(m.cells_compact))

    def work() -> dict[str, Any]:
        dec = m.view().decomposition  # with the live zones
        return layers.cells_geojson(dec, m.geo, box_m=box_m, max_cells=limits.max_cells)

    try:
        doc = await pool.run(work)
    except InvalidInputError as exc:
        raise ServiceProblem(422, "invalid-input", f"bbox: {exc}", errors=[("bbox", str(exc))]) from exc
    return json_response(doc, media_type="application/geo+json")


def parse_bbox(m: ServedMap, text: str) -> tuple[float, float, float, float]:
    """``min lon,min lat,max lon,max lat`` [degrees] -> the local box (x0, y0, x1, y1) [m] it covers.

    Raises a 422 problem (field ``bbox``) for text that is not such a box.
    """
    import numpy as np

    def bad(msg: str) -> ServiceProblem:
        return ServiceProblem(422, "invalid-input", f"bbox: {msg}", errors=[("bbox", msg)])

    parts = [p.strip() for p in text.split(",")]
    try:
        v = [float(p) for p in parts]
    except ValueError as exc:
        raise bad(f"must be 4 numbers min lon,min lat,max lon,max lat, got {text!r}") from exc
    if len(v) != 4 or not all(np.isfinite(v)):
        raise bad(f"must be 4 finite numbers min lon,min lat,max lon,max lat, got {text!r}")
    lon0, lat0, lon1, lat1 = v
    if not (-180 <= lon0 < lon1 <= 180 and -90 <= lat0 < lat1 <= 90):
        raise bad(f"needs -180 <= min lon < max lon <= 180 and -90 <= min lat < max lat <= 90, got {text!r}")
    t = np.linspace(0.0, 1.0, 9)
    lons = np.concatenate(
        [lon0 + (lon1 - lon0) * t, np.full(9, lon1), lon0 + (lon1 - lon0) * t, np.full(9, lon0)]
    )
    lats = np.concatenate(
        [np.full(9, lat0), lat0 + (lat1 - lat0) * t, np.full(9, lat1), lat0 + (lat1 - lat0) * t]
    )
    xy = np.asarray(m.geo.to_local(np.column_stack([lons, lats])), dtype=np.float64)
    return float(xy[:, 0].min()), float(xy[:, 1].min()), float(xy[:, 0].max()), float(xy[:, 1].max())
