"""The service's request bodies as pydantic models (WGS84 [lon, lat] degrees).

The models are the OpenAPI document's ``RouteRequest``, ``RoutePair`` and
``BatchRequest`` schemas; responses are GeoJSON or JSON documents built by the
routers (:mod:`skyroute.serve.routes`), described in the document by the
``responses`` tables here.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from skyroute._errors import MissingDependencyError
from skyroute.serve.catalog import DEFAULT_RISK_WEIGHT

try:
    from pydantic import BaseModel, ConfigDict, Field
except ImportError as exc:  # pragma: no cover - exercised when the extra is missing
    raise MissingDependencyError(getattr(exc, "name", None) or "pydantic", "serve", "skyroute serve") from exc

__all__ = [
    "ROUTE_RESPONSES",
    "ZONE_RESPONSES",
    "BatchRequest",
    "FlightRequest",
    "Lat",
    "Lon",
    "LonLat",
    "RouteExport",
    "RouteGeometry",
    "RoutePair",
    "RouteRequest",
]

Lon = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-180.0, le=180.0)]
"""A longitude [degrees, WGS84]."""
Lat = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-90.0, le=90.0)]
"""A latitude [degrees, WGS84]."""
LonLat = tuple[Lon, Lat]
"""A point as [lon, lat] [degrees, WGS84]."""

_WEIGHT = Field(
    default=None,
    strict=True,
    allow_inf_nan=False,
    ge=0.0,
    description="risk weight w of the objective J = integral of (1 + w r) ds, as "
    f"`skyroute plan --risk-weight` (default {DEFAULT_RISK_WEIGHT:g})",
)
_SNAP = Field(
    default=None,
    strict=True,
    allow_inf_nan=False,
    ge=0.0,
    description="move endpoints in obstacle cells this far at most [m]",
)
_SUBOPT = Field(
    default=None,
    strict=True,
    allow_inf_nan=False,
    ge=0.0,
    description="weighted A* for long routes on large maps: the leaf path costs at "
    "most (1 + e) times the optimum, as `skyroute plan --suboptimality` "
    "(default 0: optimal)",
)


class RouteRequest(BaseModel):
    """A route from ``from`` to ``to`` through ``via`` (all WGS84 [lon, lat] degrees).

    The schedule (``depart``, ``speed_m_s``) times the route (every response carries
    ``depart``, ``arrive``, ``times``); ``intents`` (others' ASTM F3548 ``OperationalIntent``
    objects, ``reference`` + ``details``) deconflict it: ``priority``, ``depart_within_s`` and
    ``ground_wgs84_m`` (intent altitudes are W84) as ``skyroute plan --intents``.
    """

    model_config = ConfigDict(extra="forbid", populate_by_name=True)

    from_: LonLat = Field(alias="from", description="start [lon, lat] (WGS84 degrees)")
    to: LonLat = Field(description="goal [lon, lat] (WGS84 degrees)")
    via: list[LonLat] = Field(default_factory=list, description="points to pass, in order")
    risk_weight: float | None = _WEIGHT
    snap_m: float | None = _SNAP
    suboptimality: float | None = _SUBOPT
    levels: list[float] | None = Field(
        default=None,
        description="flight levels [m above ground], e.g. [30, 60, 90]: a 3D route over this stack that "
        "takes off at from, may change level and lands at to (issue 24); altitudes per waypoint in "
        "properties.altitudes_m. Default: the map's levels (GET /v1/maps: levels_m) when it is served "
        "with levels, else a route at the map's altitude",
    )
    depart: str | None = Field(
        default=None, description="departure (take-off) time, RFC 3339 with a time zone (default: now, UTC)"
    )
    speed_m_s: float | None = Field(
        default=None,
        strict=True,
        allow_inf_nan=False,
        gt=0.0,
        le=200.0,
        description="horizontal cruise speed [m/s] (default 15, as `skyroute plan --speed`)",
    )
    priority: int = Field(default=0, strict=True, description="this flight's F3548 priority (default 0)")
    depart_within_s: float = Field(
        default=0.0,
        strict=True,
        allow_inf_nan=False,
        ge=0.0,
        le=7 * 86400.0,
        description="how much later [s] the flight may leave to avoid intents (default 0)",
    )
    ground_wgs84_m: float | None = Field(
        default=None,
        strict=True,
        allow_inf_nan=False,
        description="ground height above the WGS84 ellipsoid [m] (default: intents span every altitude)",
    )
    intents: list[dict[str, Any]] | None = Field(
        default=None, description="others' F3548 OperationalIntent objects (reference + details) to avoid"
    )


class FlightRequest(BaseModel):
    """A flight from ``from`` to ``to`` (WGS84 [lon, lat] degrees) deconflicted against the airspace
    store, and stored there when ``submit`` is true (``POST /v1/maps/{id}/flights``).

    ``ground_wgs84_m`` (the ground's height above the WGS84 ellipsoid [m]) is required: stored
    intents and the one published are in W84 altitudes. ``depart``, ``speed_m_s``, ``priority``,
    ``depart_within_s``, ``risk_weight`` and ``snap_m`` as for a route with intents.
    """

    model_config = ConfigDict(extra="forbid", populate_by_name=True)

    from_: LonLat = Field(alias="from", description="start [lon, lat] (WGS84 degrees)")
    to: LonLat = Field(description="goal [lon, lat] (WGS84 degrees)")
    ground_wgs84_m: float = Field(
        strict=True,
        allow_inf_nan=False,
        ge=-500.0,
        le=9000.0,
        description="ground height above the WGS84 ellipsoid [m] (F3548 altitudes are W84)",
    )
    depart: str | None = Field(
        default=None, description="departure (take-off) time, RFC 3339 with a time zone (default: now, UTC)"
    )
    speed_m_s: float | None = Field(
        default=None,
        strict=True,
        allow_inf_nan=False,
        gt=0.0,
        le=200.0,
        description="horizontal cruise speed [m/s] (default 15)",
    )
    priority: int = Field(
        default=0,
        strict=True,
        ge=-(2**31),
        le=2**31 - 1,
        description="this flight's F3548 priority (default 0)",
    )
    depart_within_s: float = Field(
        default=0.0,
        strict=True,
        allow_inf_nan=False,
        ge=0.0,
        le=86400.0,
        description="how much later [s] the flight may leave to avoid stored intents (default 0)",
    )
    risk_weight: float | None = _WEIGHT
    snap_m: float | None = _SNAP
    submit: bool = Field(
        default=False,
        strict=True,
        description="store the flight's intent, in the transaction that read the airspace it was planned on",
    )
    flight_plan_id: str | None = Field(
        default=None,
        min_length=1,
        max_length=200,
        pattern=r"^[A-Za-z0-9_.:-]+$",
        description="the stored plan's id (default: a new skyroute-<uuid>); an existing id is updated",
    )


class RoutePair(BaseModel):
    """One pair of a batch."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True)

    from_: LonLat = Field(alias="from")
    to: LonLat
    via: list[LonLat] = Field(default_factory=list)


class BatchRequest(BaseModel):
    """Many routes on one map, with shared options."""

    model_config = ConfigDict(extra="forbid")

    pairs: list[RoutePair] = Field(min_length=1)
    risk_weight: float | None = _WEIGHT
    snap_m: float | None = _SNAP
    suboptimality: float | None = _SUBOPT
    levels: list[float] | None = Field(
        default=None,
        description="flight levels [m above ground] of every pair's 3D route, as in a route request "
        "(default: the map's levels, if it is served with any)",
    )


class RouteGeometry(BaseModel):
    """A route's GeoJSON LineString (WGS84 [lon, lat] degrees; a third coordinate is ignored)."""

    type: Literal["LineString"]
    coordinates: list[Annotated[list[float], Field(min_length=2, max_length=3)]] = Field(
        min_length=2, max_length=20_000
    )


class RouteExport(BaseModel):
    """A route as the service returned it (a GeoJSON Feature), to be written as a file."""

    type: Literal["Feature"]
    geometry: RouteGeometry
    properties: dict[str, Any] = Field(default_factory=dict)


ROUTE_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {"description": "the route: a GeoJSON Feature (or the file asked for with ?format=)"},
    400: {"description": "malformed JSON"}, 401: {"description": "API key missing or wrong"},
    404: {"description": "unknown map"},
    409: {"description": "no route joins the points, or others' intents block every way out (conflicts[])"},
    413: {"description": "body too large"}, 422: {"description": "invalid input (see errors[].field)"},
}  # fmt: skip
"""The OpenAPI responses of the route-planning endpoints."""

ZONE_RESPONSES: dict[int | str, dict[str, Any]] = {
    400: {"description": "malformed JSON"}, 401: {"description": "API key missing or wrong"},
    404: {"description": "unknown map or zone"},
    409: {"description": "a zone with that identifier is held, or the map takes no live zones"},
    413: {"description": "body too large"}, 422: {"description": "invalid zone (see errors[].field)"},
}  # fmt: skip
"""The OpenAPI responses of the live-zone endpoints."""
