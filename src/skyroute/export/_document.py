"""Validated route documents shared by every exporter: waypoints in WGS 84 (lon, lat)
[deg], one cruise altitude [m] above take-off, JSON-ready properties, a name; and the
serialisation helpers (decimal numbers, XML text, JSON)."""

from __future__ import annotations

import json
import logging
import math
import numbers
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.validate import is_number
from skyroute.map.geozone import Ground

__all__: list[str] = []  # package-internal: the exporters share these

logger = logging.getLogger(__name__)

_DEFAULT_NAME = "skyroute route"
_ROUTE_KEYS = frozenset({"waypoints_lonlat", "altitude_m", "properties", "name"})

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


def _ground(ground: Any, context: str) -> Ground:
    """The :class:`~skyroute.map.geozone.Ground` of an export (None: elevation unknown)."""
    if ground is None:
        return Ground()
    if not isinstance(ground, Ground):
        raise InvalidInputError(
            f"{context}: ground must be a skyroute.airspace.Ground (elevation of the take-off "
            f"ground, amsl_m / wgs84_m [m]) or None, got {type(ground).__name__}"
        )
    return ground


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


def _fmt(value: float) -> str:
    """Shortest round-tripping decimal, never in exponent form (``xsd:decimal``)."""
    return np.format_float_positional(float(value) + 0.0, unique=True, trim="-")


def _text(value: Any) -> str:
    """A property value as text for XML: strings as they are, the rest as JSON."""
    return value if isinstance(value, str) else json.dumps(value, allow_nan=False)


def _summary(properties: Mapping[str, Any], sep: str) -> str:
    return sep.join(f"{key}: {_text(value)}" for key, value in properties.items() if key != "name")


def _xml(root: ET.Element) -> str:
    ET.indent(root)
    return _XML_DECLARATION + ET.tostring(root, encoding="unicode") + "\n"


def _dumps(document: Mapping[str, Any]) -> str:
    return json.dumps(document, indent=2, allow_nan=False, ensure_ascii=False) + "\n"
