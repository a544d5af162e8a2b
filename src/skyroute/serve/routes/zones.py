"""A map's live no-fly zones: ``GET``/``POST /v1/maps/{map_id}/zones`` and ``DELETE .../zones/{zone_id}``.

Plans that start after an answer avoid the zones it added and are verified
against their exact shapes (:mod:`skyroute.serve.zones`).
"""

from __future__ import annotations

import logging
from typing import Annotated, Any

from skyroute._errors import MissingDependencyError
from skyroute.serve.catalog import DEFAULT_RISK_WEIGHT, ServedMap
from skyroute.serve.deps import CatalogDep, PoolDep, served_map
from skyroute.serve.problem import ServiceProblem
from skyroute.serve.responses import json_response
from skyroute.serve.schemas import ZONE_RESPONSES
from skyroute.serve.zones import (
    LiveZones,
    UnknownZoneError,
    ZoneConflictError,
    ZoneInputError,
    ZonesUnavailableError,
)

try:
    from fastapi import APIRouter, Body
    from fastapi.responses import Response
except ImportError as exc:  # pragma: no cover - exercised when the extra is missing
    raise MissingDependencyError(getattr(exc, "name", None) or "fastapi", "serve", "skyroute serve") from exc

__all__ = ["router"]

log = logging.getLogger(__name__)

router = APIRouter()
"""``/v1/maps/{map_id}/zones`` and ``/v1/maps/{map_id}/zones/{zone_id}``."""

_ZONE_DOCUMENT = (
    "a zone document: GeoJSON no-fly areas (a Feature or FeatureCollection: "
    "Polygon, MultiPolygon, or Point with radius_m; optional id, name, restriction, "
    "lower_m, upper_m, start, end), an ED-269 UASZoneList or an ED-318 FeatureCollection; "
    "WGS84 [lon, lat]"
)


def _zones_of(m: ServedMap) -> LiveZones:
    try:
        return m.zones
    except ZonesUnavailableError as exc:
        raise ServiceProblem(409, "zones-unavailable", str(exc)) from exc


@router.get(
    "/v1/maps/{map_id}/zones",
    tags=["zones"],
    summary="the live no-fly zones (GeoJSON, lon/lat)",
    responses=ZONE_RESPONSES,
)
async def list_zones(map_id: str, catalog: CatalogDep, pool: PoolDep) -> Response:
    zones = _zones_of(served_map(catalog, map_id))
    return json_response(await pool.run(zones.listing), media_type="application/geo+json")


@router.post(
    "/v1/maps/{map_id}/zones",
    tags=["zones"],
    summary="add live no-fly zones",
    status_code=201,
    responses={201: {"description": "the zones added (GeoJSON Features, lon/lat)"}, **ZONE_RESPONSES},
)
async def add_zones(
    map_id: str, body: Annotated[Any, Body(description=_ZONE_DOCUMENT)], catalog: CatalogDep, pool: PoolDep
) -> Response:
    m = served_map(catalog, map_id)
    zones = _zones_of(m)
    try:
        out = await pool.run(lambda: zones.add(body, warm_risk_weight=DEFAULT_RISK_WEIGHT))
    except ZoneInputError as exc:
        raise ServiceProblem(422, "invalid-zone", str(exc), errors=exc.errors) from exc
    except ZoneConflictError as exc:
        raise ServiceProblem(409, "zone-exists", str(exc)) from exc
    log.info("map %s: zones added: %s", m.map_id, ", ".join(f["id"] for f in out["zones"]))
    return json_response({"map": m.map_id, **out}, status=201)


@router.delete(
    "/v1/maps/{map_id}/zones/{zone_id:path}",
    tags=["zones"],
    summary="remove a live zone",
    responses=ZONE_RESPONSES,
)
async def delete_zone(map_id: str, zone_id: str, catalog: CatalogDep, pool: PoolDep) -> Response:
    m = served_map(catalog, map_id)
    zones = _zones_of(m)
    try:
        out = await pool.run(lambda: zones.remove(zone_id, warm_risk_weight=DEFAULT_RISK_WEIGHT))
    except UnknownZoneError as exc:
        raise ServiceProblem(404, "unknown-zone", str(exc)) from exc
    log.info("map %s: zone removed: %s", m.map_id, zone_id)
    return json_response({"map": m.map_id, **out})
