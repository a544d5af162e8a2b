"""Route exporters: GeoJSON, QGroundControl ``.plan``, KML 2.2 and GPX 1.1.

The planner works in local metres; exporters take *geographic* waypoints, so
the caller projects the route to WGS 84 longitude/latitude first (for example
with a pyproj ``Transformer`` built with ``always_xy=True``). Axis order is
always ``(lon, lat)`` on input, whatever order the target format uses.

Every format carries one cruise altitude ``altitude_m`` [m] *above the take-off
point / ground level*, not above sea level:

========  ==============================================  =====================
format    geometry                                        altitude reference
========  ==============================================  =====================
geojson   ``Feature`` / ``FeatureCollection`` of           third coordinate
          ``LineString`` ``[lon, lat, alt]``               (see note below)
plan      QGroundControl mission, ``SimpleItem`` per       ``MAV_FRAME_GLOBAL_
          waypoint, ``params[4:7] = lat, lon, alt``        RELATIVE_ALT`` (home)
kml       ``Placemark`` with a ``LineString``              ``relativeToGround``
gpx       ``<rte>`` of ``<rtept lat= lon=><ele>``          ``<ele>`` (relative)
========  ==============================================  =====================

Pure builders (:func:`route_geojson`, :func:`route_plan`, :func:`route_kml`,
:func:`route_gpx` and the several-route :func:`routes_geojson`,
:func:`routes_kml`, :func:`routes_gpx`) return the document and touch no file;
:func:`write_route` and :func:`write_routes` validate everything, build the
whole document in memory, then write it with
:func:`skyroute.common.atomic.atomic_write_text`, so a failed export never leaves a
partial file nor harms a file already at the path.
"""

from __future__ import annotations

import json
import logging
import math
import numbers
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.atomic import atomic_write_text
from skyroute.common.validate import is_number

__all__ = [
    "FORMATS",
    "ExportFormat",
    "Firmware",
    "route_geojson",
    "route_gpx",
    "route_kml",
    "route_plan",
    "routes_geojson",
    "routes_gpx",
    "routes_kml",
    "write_route",
    "write_routes",
]

logger = logging.getLogger(__name__)

ExportFormat = Literal["geojson", "plan", "kml", "gpx"]
Firmware = Literal["px4", "ardupilot"]

#: Export formats, in the order error messages list them.
FORMATS: tuple[str, ...] = ("geojson", "plan", "kml", "gpx")
_EXTENSIONS: dict[str, str] = {
    ".geojson": "geojson",
    ".json": "geojson",
    ".plan": "plan",
    ".kml": "kml",
    ".gpx": "gpx",
}

_DEFAULT_NAME = "skyroute route"
_ROUTE_KEYS = frozenset({"waypoints_lonlat", "altitude_m", "properties", "name"})

# MAVLink common message set, https://mavlink.io/en/messages/common.html
_MAV_CMD_NAV_WAYPOINT = 16
_MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
_MAV_CMD_NAV_LAND = 21
_MAV_CMD_NAV_TAKEOFF = 22
_MAV_FRAME_MISSION = 2  # not a coordinate frame: a mission command without position
_MAV_FRAME_GLOBAL_RELATIVE_ALT = 3  # WGS 84 lat/lon, altitude [m] above home
_MAV_TYPE_QUADROTOR = 2
_MAV_AUTOPILOT: dict[str, int] = {"px4": 12, "ardupilot": 3}  # _PX4, _ARDUPILOTMEGA
# QGroundControl altitude modes (QGroundControlQmlGlobal::AltMode): 1 = relative to home.
_QGC_ALTITUDE_MODE_RELATIVE = 1

_KML_NS = "http://www.opengis.net/kml/2.2"
_GPX_NS = "http://www.topografix.com/GPX/1/1"
_XML_DECLARATION = '<?xml version="1.0" encoding="UTF-8"?>\n'
# Characters XML 1.0 cannot hold at all, not even escaped (section 2.2, Char).
_XML_ILLEGAL = re.compile("[^\t\n\r\u0020-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")


@dataclass(frozen=True)
class _Route:
    """One validated route, ready to serialise."""

    lonlat: NDArray[np.float64]  # (K, 2) WGS 84 [deg], read-only copy
    altitude_m: float  # [m] above take-off / ground level
    properties: dict[str, Any]  # JSON-ready copy; holds "name" and "altitude_m"
    name: str


# --------------------------------------------------------------------------- validation


def _check_waypoints(waypoints_lonlat: Any, where: str, problems: list[str]) -> NDArray[np.float64]:
    """Return waypoints as a read-only ``(K, 2)`` float copy; append problems found."""
    empty = np.empty((0, 2))
    try:
        arr = np.asarray(waypoints_lonlat)
    except (TypeError, ValueError) as exc:
        problems.append(f"{where}waypoints_lonlat must be a (K, 2) array of numbers ({exc})")
        return empty
    if arr.dtype.kind == "O":  # e.g. Decimal or None entries: only real numbers pass
        if not all(is_number(v) for v in arr.ravel()):
            problems.append(f"{where}waypoints_lonlat must hold real numbers, got {waypoints_lonlat!r}")
            return empty
        arr = arr.astype(np.float64)
    if arr.dtype.kind not in "iuf":
        problems.append(
            f"{where}waypoints_lonlat must hold real numbers (lon, lat) [deg], got dtype {arr.dtype}"
        )
        return empty
    if arr.ndim != 2 or arr.shape[1] != 2:
        hint = (
            "; give the altitude with altitude_m, not as a third column"
            if arr.ndim == 2 and arr.shape[1] == 3
            else ""
        )
        problems.append(
            f"{where}waypoints_lonlat must have shape (K, 2) of (lon, lat) [deg], got shape {arr.shape}{hint}"
        )
        return empty
    if arr.shape[0] < 2:
        problems.append(f"{where}waypoints_lonlat needs at least 2 waypoints, got {arr.shape[0]}")
    out = np.array(arr, dtype=np.float64)  # a copy: never alias the caller's array
    out.setflags(write=False)

    lon, lat = out[:, 0], out[:, 1]
    finite: NDArray[np.bool_] = np.all(np.isfinite(out), axis=1)
    bad_lon = finite & ~((lon >= -180.0) & (lon <= 180.0))
    bad_lat = finite & ~((lat >= -90.0) & (lat <= 90.0))
    for i in np.flatnonzero(~finite | bad_lon | bad_lat):
        x, y = float(lon[i]), float(lat[i])
        head = f"{where}waypoints_lonlat[{i}] = ({x!r}, {y!r})"
        if not finite[i]:
            problems.append(f"{head}: lon and lat must be finite")
            continue
        issues = []
        if bad_lon[i]:
            issues.append(f"lon {x!r} is outside [-180, 180]")
        if bad_lat[i]:
            issues.append(f"lat {y!r} is outside [-90, 90]")
        message = f"{head}: {' and '.join(issues)}"
        if abs(x) <= 90.0 and 90.0 < abs(y) <= 180.0:
            message += " (looks like (lat, lon) order; waypoints_lonlat expects (lon, lat))"
        elif abs(x) > 180.0 and abs(y) > 90.0:
            message += " (looks like local metres; convert to WGS 84 lon/lat [deg] first)"
        problems.append(message)
    return out


def _check_positive(value: Any, what: str, where: str, problems: list[str]) -> float:
    """Return ``value`` as a float if it is a finite number > 0; else append a problem."""
    if not is_number(value):
        problems.append(f"{where}{what} must be a finite number > 0, got {value!r}")
        return math.nan
    number = float(value)
    if not (math.isfinite(number) and number > 0.0):
        problems.append(f"{where}{what} must be a finite number > 0, got {value!r}")
    return number


def _json_ready(value: Any, what: str, problems: list[str]) -> Any:
    """Return a JSON-ready copy of ``value`` (numpy scalars/arrays unwrapped)."""
    if isinstance(value, np.generic):
        return _json_ready(value.item(), what, problems)
    if isinstance(value, np.ndarray):
        return _json_ready(value.tolist(), what, problems)
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        number = float(value)
        if not math.isfinite(number):
            problems.append(f"{what} must be a finite number (JSON has no NaN/Infinity), got {value!r}")
            return None
        return number
    if isinstance(value, Mapping):
        out: dict[str, Any] = {}
        for key, item in value.items():
            if not isinstance(key, str):
                problems.append(f"{what} keys must be strings, got {key!r}")
                continue
            out[key] = _json_ready(item, f"{what}[{key!r}]", problems)
        return out
    if isinstance(value, list | tuple):
        return [_json_ready(item, f"{what}[{i}]", problems) for i, item in enumerate(value)]
    problems.append(
        f"{what} must be a JSON value (number, string, bool, None, list, dict), "
        f"got {type(value).__name__}: {value!r}"
    )
    return None


def _xml_strings(value: Any) -> list[str]:
    """Every string (keys included) inside a JSON-ready value."""
    if isinstance(value, str):
        return [value]
    if isinstance(value, dict):
        return [s for k, v in value.items() for s in (k, *_xml_strings(v))]
    if isinstance(value, list):
        return [s for v in value for s in _xml_strings(v)]
    return []


def _check_route(
    waypoints_lonlat: Any,
    altitude_m: Any,
    properties: Any,
    name: Any,
    *,
    xml: bool,
    where: str,
    problems: list[str],
) -> _Route:
    """Validate one route, appending every problem found (prefixed with ``where``)."""
    lonlat = _check_waypoints(waypoints_lonlat, where, problems)
    altitude = _check_positive(altitude_m, "altitude_m", where, problems)
    if not isinstance(name, str):
        problems.append(f"{where}name must be a string, got {name!r}")
        name = str(name)
    props: dict[str, Any] = {}
    if properties is not None:
        if not isinstance(properties, Mapping):
            problems.append(f"{where}properties must be a mapping (dict) or None, got {properties!r}")
        else:
            props = _json_ready(properties, f"{where}properties", problems)
    given_alt: Any = props.get("altitude_m")
    if "altitude_m" in props and not (
        is_number(given_alt)
        and math.isfinite(altitude)
        and math.isclose(float(given_alt), altitude, rel_tol=1e-9, abs_tol=1e-9)
    ):
        problems.append(
            f"{where}properties['altitude_m'] is {given_alt!r} but altitude_m is "
            f"{altitude_m!r}; they must agree"
        )
    if "name" in props and props["name"] != name:
        problems.append(
            f"{where}properties['name'] is {props['name']!r} but name is {name!r}; "
            f"pass name={props['name']!r} or drop the property"
        )
    props["name"] = name
    props["altitude_m"] = altitude
    if xml:
        for text in _xml_strings(props):
            bad = _XML_ILLEGAL.search(text)
            if bad:
                problems.append(
                    f"{where}text {text!r} holds the character {bad.group()!r}, which XML cannot represent"
                )
    return _Route(lonlat=lonlat, altitude_m=altitude, properties=props, name=name)


def _raise_if(problems: list[str], context: str) -> None:
    if problems:
        count = f"{len(problems)} problem" + ("s" if len(problems) > 1 else "")
        raise InvalidInputError(f"{context}: {count}", problems=problems)


def _one_route(
    waypoints_lonlat: Any,
    altitude_m: Any,
    properties: Any,
    name: Any,
    *,
    xml: bool,
    context: str,
) -> _Route:
    problems: list[str] = []
    route = _check_route(waypoints_lonlat, altitude_m, properties, name, xml=xml, where="", problems=problems)
    _raise_if(problems, context)
    return route


def _many_routes(routes: Any, *, xml: bool, context: str) -> list[_Route]:
    """Validate a sequence of route mappings/objects; raise once with every problem."""
    if isinstance(routes, str | bytes | Mapping) or not isinstance(routes, Sequence):
        raise InvalidInputError(
            f"{context}: routes must be a sequence of routes (use write_route for one), "
            f"got {type(routes).__name__}"
        )
    if len(routes) == 0:
        raise InvalidInputError(f"{context}: routes is empty; give at least one route")
    problems: list[str] = []
    out = []
    missing = object()
    for i, route in enumerate(routes):
        where = f"routes[{i}]: "
        if isinstance(route, Mapping):
            unknown = sorted(map(repr, set(route) - _ROUTE_KEYS))
            if unknown:
                problems.append(
                    f"{where}unknown key(s) {', '.join(unknown)}; expected {', '.join(sorted(_ROUTE_KEYS))}"
                )
            fields = {key: route.get(key, missing) for key in _ROUTE_KEYS}
        else:
            fields = {key: getattr(route, key, missing) for key in _ROUTE_KEYS}
        for key in ("waypoints_lonlat", "altitude_m"):
            if fields[key] is missing:
                problems.append(f"{where}{key} is missing")
        if fields["waypoints_lonlat"] is missing or fields["altitude_m"] is missing:
            continue
        properties = None if fields["properties"] is missing else fields["properties"]
        name = f"{_DEFAULT_NAME} {i + 1}" if fields["name"] is missing else fields["name"]
        out.append(
            _check_route(
                fields["waypoints_lonlat"],
                fields["altitude_m"],
                properties,
                name,
                xml=xml,
                where=where,
                problems=problems,
            )
        )
    _raise_if(problems, context)
    return out


@dataclass(frozen=True)
class _PlanOptions:
    firmware_type: int
    takeoff: bool
    land: bool
    return_to_launch: bool
    cruise_speed_m_s: float
    hover_speed_m_s: float


def _plan_options(
    *,
    firmware: Any,
    takeoff: Any,
    land: Any,
    return_to_launch: Any,
    cruise_speed_m_s: Any,
    hover_speed_m_s: Any,
    context: str,
) -> _PlanOptions:
    problems: list[str] = []
    if not isinstance(firmware, str) or firmware not in _MAV_AUTOPILOT:
        problems.append(f"firmware must be one of {', '.join(map(repr, _MAV_AUTOPILOT))}, got {firmware!r}")
    for what, flag in (
        ("takeoff", takeoff),
        ("land", land),
        ("return_to_launch", return_to_launch),
    ):
        if not isinstance(flag, bool):
            problems.append(f"{what} must be True or False, got {flag!r}")
    if land is True and return_to_launch is True:
        problems.append("land and return_to_launch cannot both be True; choose one final item")
    cruise = _check_positive(cruise_speed_m_s, "cruise_speed_m_s", "", problems)
    hover = _check_positive(hover_speed_m_s, "hover_speed_m_s", "", problems)
    _raise_if(problems, context)
    return _PlanOptions(
        firmware_type=_MAV_AUTOPILOT[firmware],
        takeoff=takeoff,
        land=land,
        return_to_launch=return_to_launch,
        cruise_speed_m_s=cruise,
        hover_speed_m_s=hover,
    )


# --------------------------------------------------------------------------- builders


def _fmt(value: float) -> str:
    """Shortest round-tripping decimal, never in exponent form (``xsd:decimal``)."""
    return np.format_float_positional(float(value) + 0.0, unique=True, trim="-")


def _text(value: Any) -> str:
    """A property value as text for XML: strings as they are, the rest as JSON."""
    return value if isinstance(value, str) else json.dumps(value, allow_nan=False)


def _summary(properties: Mapping[str, Any], sep: str) -> str:
    return sep.join(f"{key}: {_text(value)}" for key, value in properties.items() if key != "name")


def _feature(route: _Route) -> dict[str, Any]:
    alt = route.altitude_m
    return {
        "type": "Feature",
        "properties": dict(route.properties),
        "geometry": {
            "type": "LineString",
            "coordinates": [[float(lon), float(lat), alt] for lon, lat in route.lonlat],
        },
    }


def _feature_collection(routes: Sequence[_Route]) -> dict[str, Any]:
    return {"type": "FeatureCollection", "features": [_feature(r) for r in routes]}


def _plan(route: _Route, options: _PlanOptions) -> dict[str, Any]:
    alt = route.altitude_m
    lat_lon = [(float(lat), float(lon)) for lon, lat in route.lonlat]

    def positioned(command: int, lat: float, lon: float, z: float) -> dict[str, Any]:
        # params: [hold/pitch, acceptance radius, pass radius, yaw (null = NaN: keep), lat, lon, z]
        return {
            "type": "SimpleItem",
            "autoContinue": True,
            "command": command,
            "doJumpId": 0,
            "frame": _MAV_FRAME_GLOBAL_RELATIVE_ALT,
            "params": [0, 0, 0, None, lat, lon, z],
            "AMSLAltAboveTerrain": None,
            "Altitude": z,
            "AltitudeMode": _QGC_ALTITUDE_MODE_RELATIVE,
        }

    items = []
    if options.takeoff:
        items.append(positioned(_MAV_CMD_NAV_TAKEOFF, *lat_lon[0], alt))
    items.extend(positioned(_MAV_CMD_NAV_WAYPOINT, lat, lon, alt) for lat, lon in lat_lon)
    if options.land:
        items.append(positioned(_MAV_CMD_NAV_LAND, *lat_lon[-1], 0.0))
    if options.return_to_launch:
        items.append(
            {
                "type": "SimpleItem",
                "autoContinue": True,
                "command": _MAV_CMD_NAV_RETURN_TO_LAUNCH,
                "doJumpId": 0,
                "frame": _MAV_FRAME_MISSION,
                "params": [0, 0, 0, 0, 0, 0, 0],
            }
        )
    for seq, item in enumerate(items, start=1):
        item["doJumpId"] = seq
    home_lat, home_lon = lat_lon[0]
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "skyroute",
        "mission": {
            "version": 2,
            "firmwareType": options.firmware_type,
            "vehicleType": _MAV_TYPE_QUADROTOR,
            "cruiseSpeed": options.cruise_speed_m_s,
            "hoverSpeed": options.hover_speed_m_s,
            "globalPlanAltitudeMode": _QGC_ALTITUDE_MODE_RELATIVE,
            "plannedHomePosition": [home_lat, home_lon, 0],
            "items": items,
        },
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
    }


def _xml(root: ET.Element) -> str:
    ET.indent(root)
    return _XML_DECLARATION + ET.tostring(root, encoding="unicode") + "\n"


def _kml(routes: Sequence[_Route], document_name: str) -> str:
    # The default namespace is written as a plain attribute so that children serialise
    # unprefixed without ET.register_namespace (which changes process-wide state).
    root = ET.Element("kml", {"xmlns": _KML_NS})
    document = ET.SubElement(root, "Document")
    ET.SubElement(document, "name").text = document_name
    for route in routes:
        placemark = ET.SubElement(document, "Placemark")  # KML 2.2 child order kept
        ET.SubElement(placemark, "name").text = route.name
        ET.SubElement(placemark, "description").text = _summary(route.properties, "\n")
        extended = ET.SubElement(placemark, "ExtendedData")
        for key, value in route.properties.items():
            if key == "name":  # already the Placemark's <name>
                continue
            data = ET.SubElement(extended, "Data", {"name": key})
            ET.SubElement(data, "value").text = _text(value)
        line = ET.SubElement(placemark, "LineString")
        ET.SubElement(line, "altitudeMode").text = "relativeToGround"
        alt = _fmt(route.altitude_m)
        ET.SubElement(line, "coordinates").text = " ".join(
            f"{_fmt(lon)},{_fmt(lat)},{alt}" for lon, lat in route.lonlat
        )
    return _xml(root)


def _gpx(routes: Sequence[_Route]) -> str:
    root = ET.Element("gpx", {"version": "1.1", "creator": "skyroute", "xmlns": _GPX_NS})
    for route in routes:
        rte = ET.SubElement(root, "rte")  # GPX 1.1 rteType order: name, desc, ..., rtept
        ET.SubElement(rte, "name").text = route.name
        ET.SubElement(rte, "desc").text = _summary(route.properties, "; ")
        ele = _fmt(route.altitude_m)
        for lon, lat in route.lonlat:
            # GPX longitudeType is [-180, 180): the meridian 180 is written as -180.
            lon_text = _fmt(-180.0 if lon == 180.0 else lon)
            point = ET.SubElement(rte, "rtept", {"lat": _fmt(lat), "lon": lon_text})
            ET.SubElement(point, "ele").text = ele
    return _xml(root)


def _dumps(document: Mapping[str, Any]) -> str:
    return json.dumps(document, indent=2, allow_nan=False, ensure_ascii=False) + "\n"


# --------------------------------------------------------------------------- public API


def route_geojson(
    waypoints_lonlat: ArrayLike,
    *,
    altitude_m: float,
    properties: Mapping[str, Any] | None = None,
    name: str = _DEFAULT_NAME,
) -> dict[str, Any]:
    """Build an RFC 7946 GeoJSON ``Feature`` holding the route as a ``LineString``.

    Parameters
    ----------
    waypoints_lonlat
        ``(K, 2)`` waypoints, ``K >= 2``, as WGS 84 ``(lon, lat)`` [deg]; lon in
        [-180, 180], lat in [-90, 90], finite.
    altitude_m
        Cruise altitude [m] above the take-off point / ground level, finite and > 0.
    properties
        Metadata copied into the feature's ``properties`` (for example
        ``length_m``, ``peak_risk``, ``cumulative_risk``, ``altitude_m``,
        ``bound``, ``min_cell_m``, ``planner_version``). Values must be JSON
        values; numpy scalars and arrays are converted; NaN and infinities are
        rejected. The mapping is copied, never modified.
    name
        Route name, stored as ``properties["name"]``.

    Returns
    -------
    dict
        ``{"type": "Feature", "properties": {..., "name", "altitude_m"},
        "geometry": {"type": "LineString", "coordinates": [[lon, lat, alt], ...]}}``;
        ready for ``json.dumps(..., allow_nan=False)``.

    Raises
    ------
    InvalidInputError
        Listing every problem at once: bad waypoint (with its index and value, and
        a hint when the pair looks like ``(lat, lon)`` or metres), fewer than two
        waypoints, bad ``altitude_m``, non-JSON or non-finite property values,
        ``properties["altitude_m"]`` or ``properties["name"]`` disagreeing with the
        arguments.

    Notes
    -----
    No ``crs`` member is written: RFC 7946 §4 fixes the CRS to WGS 84
    (``urn:ogc:def:crs:OGC::CRS84``) lon/lat. RFC 7946 §4 defines an optional third
    coordinate as height above the WGS 84 *ellipsoid*; this exporter writes
    ``altitude_m`` there, a height above take-off / ground level. Consumers that
    need ellipsoidal heights must add the ground height themselves; the reference
    is also recorded as ``properties["altitude_m"]``. Routes crossing the
    antimeridian are not split (RFC 7946 §3.1.9).

    Examples
    --------
    >>> doc = route_geojson([(103.85, 1.29), (103.86, 1.30)], altitude_m=60.0)
    >>> doc["geometry"]["coordinates"][0]
    [103.85, 1.29, 60.0]
    >>> doc["properties"]
    {'name': 'skyroute route', 'altitude_m': 60.0}
    >>> route_geojson([(1.29, 103.85), (103.86, 1.30)], altitude_m=60.0)
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: cannot build GeoJSON route: 1 problem
      - waypoints_lonlat[0] = (1.29, 103.85): lat 103.85 is outside [-90, 90] (looks like (lat, lon) order; waypoints_lonlat expects (lon, lat))
    """  # noqa: E501
    route = _one_route(
        waypoints_lonlat,
        altitude_m,
        properties,
        name,
        xml=False,
        context="cannot build GeoJSON route",
    )
    return _feature(route)


def routes_geojson(routes: Sequence[Any]) -> dict[str, Any]:
    """Build a GeoJSON ``FeatureCollection`` with one ``LineString`` feature per route.

    Parameters
    ----------
    routes
        Non-empty sequence of routes, each a mapping or an object with
        ``waypoints_lonlat`` and ``altitude_m`` (required) and ``properties``,
        ``name`` (optional; a missing name becomes ``"skyroute route <i+1>"``),
        as in :func:`route_geojson`. Unknown mapping keys are rejected.

    Returns
    -------
    dict
        ``{"type": "FeatureCollection", "features": [...]}``, features in input order.

    Raises
    ------
    InvalidInputError
        Listing every problem of every route, each prefixed ``routes[i]:``.

    Examples
    --------
    >>> fc = routes_geojson([
    ...     {"waypoints_lonlat": [(103.85, 1.29), (103.86, 1.30)], "altitude_m": 60.0},
    ...     {"waypoints_lonlat": [(103.86, 1.30), (103.87, 1.31)], "altitude_m": 80.0},
    ... ])
    >>> [f["properties"]["name"] for f in fc["features"]]
    ['skyroute route 1', 'skyroute route 2']
    """
    return _feature_collection(_many_routes(routes, xml=False, context="cannot build GeoJSON routes"))


def route_plan(
    waypoints_lonlat: ArrayLike,
    *,
    altitude_m: float,
    firmware: Firmware = "px4",
    takeoff: bool = True,
    land: bool = True,
    return_to_launch: bool = False,
    cruise_speed_m_s: float = 15.0,
    hover_speed_m_s: float = 5.0,
) -> dict[str, Any]:
    """Build a QGroundControl ``.plan`` mission (JSON plan format, version 1).

    Parameters
    ----------
    waypoints_lonlat
        ``(K, 2)`` waypoints as WGS 84 ``(lon, lat)`` [deg], as in
        :func:`route_geojson`. The plan stores them ``lat`` first.
    altitude_m
        Cruise altitude [m] above the home (take-off) position, finite and > 0.
    firmware
        ``"px4"`` (``firmwareType`` 12, MAV_AUTOPILOT_PX4) or ``"ardupilot"``
        (3, MAV_AUTOPILOT_ARDUPILOTMEGA).
    takeoff
        Start with MAV_CMD_NAV_TAKEOFF (22) at the first waypoint: the vehicle
        climbs vertically to ``altitude_m`` before flying the route.
    land
        End with MAV_CMD_NAV_LAND (21) at the last waypoint: the vehicle descends
        vertically there.
    return_to_launch
        End with MAV_CMD_NAV_RETURN_TO_LAUNCH (20) instead; needs ``land=False``.
        The return flight is *not* risk-planned.
    cruise_speed_m_s, hover_speed_m_s
        Speeds [m/s] QGroundControl uses for time estimates.

    Returns
    -------
    dict
        The plan document: ``fileType``, ``version``, ``groundStation``,
        ``mission`` (``version`` 2, ``firmwareType``, ``vehicleType`` 2
        (MAV_TYPE_QUADROTOR), speeds, ``globalPlanAltitudeMode`` 1 (relative),
        ``plannedHomePosition`` ``[lat, lon, 0]`` at the first waypoint and
        ``items``), empty ``geoFence`` and ``rallyPoints``. Each waypoint is a
        ``SimpleItem`` with command 16 (MAV_CMD_NAV_WAYPOINT), frame 3
        (MAV_FRAME_GLOBAL_RELATIVE_ALT), ``params`` ``[0, 0, 0, None, lat, lon,
        alt]`` (``None`` is yaw = NaN, "keep heading"), ``Altitude`` = alt and
        ``AltitudeMode`` 1. ``doJumpId`` numbers all items from 1.

    Raises
    ------
    InvalidInputError
        For bad waypoints or altitude (as in :func:`route_geojson`), an unknown
        ``firmware``, non-bool flags, ``land`` together with
        ``return_to_launch``, or non-positive speeds.

    Notes
    -----
    Format: QGroundControl Developer Guide, "Plan File Format"; commands and frames:
    MAVLink common message set (MAV_CMD, MAV_FRAME). QGroundControl writes NaN
    parameters as JSON ``null``. With frame 3, altitudes are relative to the
    home position, so ``plannedHomePosition`` carries altitude 0 (the real home
    is set by the vehicle at arming). The waypoint list repeats the first
    waypoint after the take-off item so that the route itself is flown
    unchanged.

    Examples
    --------
    >>> plan = route_plan([(103.85, 1.29), (103.86, 1.30)], altitude_m=60.0)
    >>> [item["command"] for item in plan["mission"]["items"]]
    [22, 16, 16, 21]
    >>> plan["mission"]["items"][1]["params"]
    [0, 0, 0, None, 1.29, 103.85, 60.0]
    >>> route_plan([(103.85, 1.29), (103.86, 1.30)], altitude_m=60.0, firmware="apm")
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: cannot build QGroundControl plan: 1 problem
      - firmware must be one of 'px4', 'ardupilot', got 'apm'
    """
    context = "cannot build QGroundControl plan"
    options = _plan_options(
        firmware=firmware,
        takeoff=takeoff,
        land=land,
        return_to_launch=return_to_launch,
        cruise_speed_m_s=cruise_speed_m_s,
        hover_speed_m_s=hover_speed_m_s,
        context=context,
    )
    route = _one_route(waypoints_lonlat, altitude_m, None, _DEFAULT_NAME, xml=False, context=context)
    return _plan(route, options)


def route_kml(
    waypoints_lonlat: ArrayLike,
    *,
    altitude_m: float,
    properties: Mapping[str, Any] | None = None,
    name: str = _DEFAULT_NAME,
) -> str:
    """Build a KML 2.2 document with the route as a ``Placemark`` ``LineString``.

    Parameters
    ----------
    waypoints_lonlat, altitude_m, properties, name
        As in :func:`route_geojson`; ``name`` names both the ``Document`` and the
        ``Placemark``.

    Returns
    -------
    str
        UTF-8 XML text: ``<kml xmlns="http://www.opengis.net/kml/2.2"><Document>
        <name/><Placemark><name/><description/><ExtendedData><Data name=key>
        <value/></Data>...</ExtendedData><LineString><altitudeMode>relativeToGround
        </altitudeMode><coordinates>lon,lat,alt ...</coordinates></LineString>
        </Placemark></Document></kml>``. ``ExtendedData`` holds every property
        but ``name``; values are text: strings as given, others as JSON. Text
        is XML-escaped by ElementTree.

    Raises
    ------
    InvalidInputError
        As :func:`route_geojson`, and for text holding characters XML 1.0
        cannot represent (most control characters).

    Notes
    -----
    OGC KML 2.2 (OGC 07-147r2), §9.8 ``LineString`` and §16.1 ``altitudeModeEnumType``:
    ``relativeToGround`` is the height above the terrain *under each vertex*,
    which equals the height above take-off only over flat ground.

    Examples
    --------
    >>> text = route_kml([(103.85, 1.29), (103.86, 1.30)], altitude_m=60.0, name="A & B")
    >>> "<name>A &amp; B</name>" in text, "103.85,1.29,60 103.86,1.3,60" in text
    (True, True)
    """
    route = _one_route(
        waypoints_lonlat, altitude_m, properties, name, xml=True, context="cannot build KML route"
    )
    return _kml([route], route.name)


def routes_kml(routes: Sequence[Any], *, name: str = "skyroute routes") -> str:
    """Build a KML 2.2 document with one ``Placemark`` per route.

    Parameters
    ----------
    routes
        Non-empty sequence of routes, as in :func:`routes_geojson`.
    name
        Name of the KML ``Document``.

    Returns
    -------
    str
        UTF-8 XML text, placemarks in input order (see :func:`route_kml`).

    Raises
    ------
    InvalidInputError
        Listing every problem of every route, each prefixed ``routes[i]:``.
    """
    context = "cannot build KML routes"
    problems: list[str] = []
    if not isinstance(name, str) or _XML_ILLEGAL.search(name):
        problems.append(f"name must be a string XML can hold, got {name!r}")
    _raise_if(problems, context)
    return _kml(_many_routes(routes, xml=True, context=context), name)


def route_gpx(
    waypoints_lonlat: ArrayLike,
    *,
    altitude_m: float,
    properties: Mapping[str, Any] | None = None,
    name: str = _DEFAULT_NAME,
) -> str:
    """Build a GPX 1.1 document with the route as an ``<rte>`` of ``<rtept>``.

    Parameters
    ----------
    waypoints_lonlat, altitude_m, properties, name
        As in :func:`route_geojson`. ``name`` becomes ``<rte><name>``; the
        properties are summarised as ``key: value`` pairs in ``<rte><desc>``.

    Returns
    -------
    str
        UTF-8 XML text: ``<gpx version="1.1" creator="skyroute"
        xmlns="http://www.topografix.com/GPX/1/1"><rte><name/><desc/>
        <rtept lat=.. lon=..><ele>alt</ele></rtept>...</rte></gpx>``.

    Raises
    ------
    InvalidInputError
        As :func:`route_kml`.

    Notes
    -----
    GPX 1.1 schema (https://www.topografix.com/GPX/1/1/). ``<ele>`` is meant as
    elevation above mean sea level; this exporter writes ``altitude_m``, the
    height above take-off / ground level, as most drone tools expect - the
    ``desc`` records ``altitude_m`` too. GPX longitudes lie in [-180, 180), so
    lon 180 is written as -180 (the same meridian).

    Examples
    --------
    >>> text = route_gpx([(103.85, 1.29), (103.86, 1.30)], altitude_m=60.0)
    >>> '<rtept lat="1.29" lon="103.85">' in text
    True
    """
    route = _one_route(
        waypoints_lonlat, altitude_m, properties, name, xml=True, context="cannot build GPX route"
    )
    return _gpx([route])


def routes_gpx(routes: Sequence[Any]) -> str:
    """Build a GPX 1.1 document with one ``<rte>`` per route, in input order.

    Parameters
    ----------
    routes
        Non-empty sequence of routes, as in :func:`routes_geojson`.

    Returns
    -------
    str
        UTF-8 XML text (see :func:`route_gpx`).

    Raises
    ------
    InvalidInputError
        Listing every problem of every route, each prefixed ``routes[i]:``.
    """
    return _gpx(_many_routes(routes, xml=True, context="cannot build GPX routes"))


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
    firmware: Firmware = "px4",
    takeoff: bool = True,
    land: bool = True,
    return_to_launch: bool = False,
    cruise_speed_m_s: float = 15.0,
    hover_speed_m_s: float = 5.0,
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
    firmware, takeoff, land, return_to_launch, cruise_speed_m_s, hover_speed_m_s
        Mission options of :func:`route_plan`; validated always, used only by
        the plan format.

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
    options = _plan_options(
        firmware=firmware,
        takeoff=takeoff,
        land=land,
        return_to_launch=return_to_launch,
        cruise_speed_m_s=cruise_speed_m_s,
        hover_speed_m_s=hover_speed_m_s,
        context=context,
    )
    route = _one_route(
        waypoints_lonlat, altitude_m, properties, name, xml=fmt in ("kml", "gpx"), context=context
    )
    _write(path, fmt, [route], options, document_name=route.name, collection=False)


def write_routes(
    path: str | os.PathLike[str],
    routes: Sequence[Any],
    *,
    format: ExportFormat | None = None,
    firmware: Firmware = "px4",
    takeoff: bool = True,
    land: bool = True,
    return_to_launch: bool = False,
    cruise_speed_m_s: float = 15.0,
    hover_speed_m_s: float = 5.0,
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
    firmware, takeoff, land, return_to_launch, cruise_speed_m_s, hover_speed_m_s
        Mission options of :func:`route_plan`, used only by the plan format.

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
    options = _plan_options(
        firmware=firmware,
        takeoff=takeoff,
        land=land,
        return_to_launch=return_to_launch,
        cruise_speed_m_s=cruise_speed_m_s,
        hover_speed_m_s=hover_speed_m_s,
        context=context,
    )
    checked = _many_routes(routes, xml=fmt in ("kml", "gpx"), context=context)
    if fmt == "plan" and len(checked) > 1:
        raise InvalidInputError(
            f"{context}: a QGroundControl plan holds one mission, got {len(checked)} routes; "
            "write each route with write_route, or use the geojson, kml or gpx format"
        )
    _write(path, fmt, checked, options, document_name="skyroute routes", collection=True)


def _write(
    path: str | os.PathLike[str],
    fmt: str,
    routes: Sequence[_Route],
    options: _PlanOptions,
    *,
    document_name: str,
    collection: bool,
) -> None:
    """Serialise validated routes in full, then write the text atomically."""
    if fmt == "geojson":
        text = _dumps(_feature_collection(routes) if collection else _feature(routes[0]))
    elif fmt == "plan":
        if any(route.properties.keys() - {"name", "altitude_m"} for route in routes):
            logger.debug("the plan format has no place for route properties; dropped")
        text = _dumps(_plan(routes[0], options))
    elif fmt == "kml":
        text = _kml(routes, document_name)
    else:
        text = _gpx(routes)
    atomic_write_text(path, text)
    logger.debug("wrote %d route(s) as %s to %s", len(routes), fmt, os.fspath(path))
