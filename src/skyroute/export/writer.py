"""Writing routes to files: GeoJSON, QGroundControl ``.plan``, KML 2.2 and GPX 1.1.

The planner works in local metres; exporters take *geographic* waypoints, so
the caller projects the route to WGS 84 longitude/latitude first (for example
with a pyproj ``Transformer`` built with ``always_xy=True``). Axis order is
always ``(lon, lat)`` on input, whatever order the target format uses.

Every format carries one cruise altitude ``altitude_m`` [m] *above the take-off
point / ground level*, not above sea level:

========  ==============================================  =====================
format    geometry                                        altitude reference
========  ==============================================  =====================
geojson   ``Feature`` / ``FeatureCollection`` of           ``properties``; z only
          ``LineString`` ``[lon, lat(, z)]``               above the ellipsoid
plan      QGroundControl mission, ``SimpleItem`` per       ``MAV_FRAME_GLOBAL_
          waypoint, ``params[4:7] = lat, lon, alt``        RELATIVE_ALT`` (home)
kml       ``Placemark`` with a ``LineString``              ``relativeToGround``
gpx       ``<rte>`` of ``<rtept lat= lon=>[<ele>]``        extensions; ``<ele>``
                                                           only above sea level
========  ==============================================  =====================

GeoJSON's third coordinate (RFC 7946: above the WGS 84 ellipsoid) and GPX's
``<ele>`` (above mean sea level) are written only when the take-off ground's
elevation in that reference is known (``ground=``,
:class:`~skyroute.airspace.Ground`): then they hold ground + ``altitude_m``.

Pure builders (:func:`route_geojson`, :func:`route_plan`, :func:`route_kml`,
:func:`route_gpx` and the several-route :func:`routes_geojson`,
:func:`routes_kml`, :func:`routes_gpx`) return the document and touch no file;
:func:`write_route` and :func:`write_routes` validate everything, build the
whole document in memory, then write it with
:func:`skyroute.common.atomic.atomic_write_text`, so a failed export never leaves a
partial file nor harms a file already at the path.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

from numpy.typing import ArrayLike

from skyroute._errors import InvalidInputError
from skyroute.common.atomic import atomic_write_text
from skyroute.export._document import (
    _DEFAULT_NAME,
    _dumps,
    _ground,
    _many_routes,
    _one_route,
    _Route,
)
from skyroute.export.geojson import _feature, _feature_collection
from skyroute.export.gpx import _gpx
from skyroute.export.kml import _kml
from skyroute.export.mission import MissionOptions, _plan
from skyroute.map.geozone import Ground

__all__ = ["EXTENSIONS", "FORMATS", "ExportFormat", "write_route", "write_routes"]

logger = logging.getLogger(__name__)

ExportFormat = Literal["geojson", "plan", "kml", "gpx"]

#: Export formats, in the order error messages list them.
FORMATS: tuple[str, ...] = ("geojson", "plan", "kml", "gpx")
EXTENSIONS: Mapping[str, str] = MappingProxyType(
    {
        ".geojson": "geojson",
        ".json": "geojson",
        ".plan": "plan",
        ".kml": "kml",
        ".gpx": "gpx",
    }
)
"""File extension (lower case) -> the export format :func:`write_route` picks for it."""
_EXTENSIONS = EXTENSIONS


def _resolve_format(path: str | os.PathLike[str], format: str | None) -> str:
    allowed = ", ".join(map(repr, FORMATS))
    if format is not None:
        if format not in FORMATS:
            raise InvalidInputError(f"format must be one of {allowed} or None, got {format!r}")
        return format
    suffix = Path(path).suffix.lower()
    try:
        return _EXTENSIONS[suffix]
    except KeyError:
        raise InvalidInputError(
            f"cannot tell the export format of {os.fspath(path)!r} from its extension "
            f"{suffix!r}; use one of {', '.join(_EXTENSIONS)} or pass format= one of {allowed}"
        ) from None


def write_route(
    path: str | os.PathLike[str],
    waypoints_lonlat: ArrayLike,
    *,
    format: ExportFormat | None = None,
    altitude_m: float,
    properties: Mapping[str, Any] | None = None,
    name: str = _DEFAULT_NAME,
    mission: MissionOptions | None = None,
    ground: Ground | None = None,
) -> None:
    """Write one route to ``path`` as GeoJSON, QGroundControl plan, KML or GPX.

    Parameters
    ----------
    path
        Target file; replaced atomically (a failure leaves any existing file as
        it was).
    waypoints_lonlat
        ``(K, 2)`` waypoints as WGS 84 ``(lon, lat)`` [deg], ``K >= 2``.
    format
        ``"geojson"``, ``"plan"``, ``"kml"`` or ``"gpx"``; None picks it from the
        extension (``.geojson``/``.json``, ``.plan``, ``.kml``, ``.gpx``, any case).
    altitude_m
        Cruise altitude [m] above take-off / ground level, finite and > 0.
    properties, name
        Route metadata (see :func:`route_geojson`). Validated for every format;
        the plan format has no place for them and drops them.
    mission
        How the plan format makes a mission (:class:`~skyroute.export.MissionOptions`;
        default ``MissionOptions()``: PX4, take-off, land); used only by the plan format.
    ground
        Elevation of the take-off ground (:class:`~skyroute.airspace.Ground`), for
        GeoJSON's z (``wgs84_m``) and GPX's ``<ele>`` (``amsl_m``); see
        :func:`route_geojson` and :func:`route_gpx`.

    Raises
    ------
    InvalidInputError
        For an unknown format or extension (naming the path and the allowed
        formats) and for every problem :func:`route_geojson`, :func:`route_plan`,
        :func:`route_kml` or :func:`route_gpx` would report. Nothing is written.
    OSError
        If the file cannot be written (for example a missing directory).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "route.plan"
    >>> write_route(out, [(103.85, 1.29), (103.86, 1.30)], altitude_m=60.0)
    >>> write_route(out.with_suffix(".shp"), [(103.85, 1.29), (103.86, 1.30)], altitude_m=60.0)
    ... # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: cannot tell the export format of '...route.shp' ...
    """
    fmt = _resolve_format(path, format)
    context = f"cannot write {fmt} route to {os.fspath(path)!r}"
    options = _mission_options(mission, context)
    checked = _ground(ground, context)
    route = _one_route(
        waypoints_lonlat, altitude_m, properties, name, xml=fmt in ("kml", "gpx"), context=context
    )
    _write(path, fmt, [route], options, document_name=route.name, collection=False, ground=checked)


def write_routes(
    path: str | os.PathLike[str],
    routes: Sequence[Any],
    *,
    format: ExportFormat | None = None,
    mission: MissionOptions | None = None,
    ground: Ground | None = None,
) -> None:
    """Write several routes to one file: a FeatureCollection, KML Document or GPX.

    Parameters
    ----------
    path
        Target file; replaced atomically.
    routes
        Non-empty sequence of routes, each a mapping or an object with
        ``waypoints_lonlat``, ``altitude_m`` and optionally ``properties`` and
        ``name`` (see :func:`routes_geojson`).
    format
        As in :func:`write_route`.
    mission
        As in :func:`write_route`; used only by the plan format.
    ground
        As in :func:`write_route`, for every route.

    Raises
    ------
    InvalidInputError
        For an unknown format or extension; for more than one route in the plan
        format (a QGroundControl plan holds one mission); and for every problem
        of every route, each prefixed ``routes[i]:``. Nothing is written.
    OSError
        If the file cannot be written.
    """
    fmt = _resolve_format(path, format)
    context = f"cannot write {fmt} routes to {os.fspath(path)!r}"
    options = _mission_options(mission, context)
    elevation = _ground(ground, context)
    checked = _many_routes(routes, xml=fmt in ("kml", "gpx"), context=context)
    if fmt == "plan" and len(checked) > 1:
        raise InvalidInputError(
            f"{context}: a QGroundControl plan holds one mission, got {len(checked)} routes; "
            "write each route with write_route, or use the geojson, kml or gpx format"
        )
    _write(path, fmt, checked, options, document_name="skyroute routes", collection=True, ground=elevation)


def _write(
    path: str | os.PathLike[str],
    fmt: str,
    routes: Sequence[_Route],
    options: MissionOptions,
    *,
    document_name: str,
    collection: bool,
    ground: Ground,
) -> None:
    """Serialise validated routes in full, then write the text atomically."""
    if fmt == "geojson":
        text = _dumps(_feature_collection(routes, ground) if collection else _feature(routes[0], ground))
    elif fmt == "plan":
        if any(route.properties.keys() - {"name", "altitude_m"} for route in routes):
            logger.debug("the plan format has no place for route properties; dropped")
        text = _dumps(_plan(routes[0], options))
    elif fmt == "kml":
        text = _kml(routes, document_name)
    else:
        text = _gpx(routes, ground)
    atomic_write_text(path, text)
    logger.debug("wrote %d route(s) as %s to %s", len(routes), fmt, os.fspath(path))


def _mission_options(mission: Any, context: str) -> MissionOptions:
    if mission is None:
        return MissionOptions()
    if not isinstance(mission, MissionOptions):
        raise InvalidInputError(f"{context}: mission must be a MissionOptions, got {type(mission).__name__}")
    return mission
