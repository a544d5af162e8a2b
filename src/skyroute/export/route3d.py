"""Exports of 3D routes (flight levels, issue 24): an altitude per waypoint, in each format's reference.

The waypoints are WGS 84 ``(lon, lat)`` [deg] with one altitude each [m above the take-off
ground], as a :class:`~skyroute.route.route3d.Route3D` gives them (projected): the first and
last on the ground (0), vertical legs as two waypoints at the same position.

========  ====================================================  ============================
format    per-waypoint altitude                                 reference
========  ====================================================  ============================
geojson   ``[lon, lat, z]``, ``z = ground.wgs84_m + altitude``  RFC 7946 ellipsoid; without
          (needs ``ground.wgs84_m``); always                    it no z, the altitudes are in
          ``properties["altitudes_m"]``                         the properties only
plan      one ``SimpleItem`` per airborne waypoint, its own     ``MAV_FRAME_GLOBAL_RELATIVE_
          ``params[6]`` / ``Altitude``; take-off to the first   ALT`` (above home)
          cruise altitude, land at the goal
kml       ``lon,lat,alt`` per coordinate                        ``relativeToGround``
gpx       ``<ele>`` = ``ground.amsl_m + altitude`` (needs it);  ``<ele>`` above sea level;
          ``skyroute:altitude_above_takeoff_m`` per point       extension above take-off
========  ====================================================  ============================

A timed route (``properties["times"]``, one ETA per waypoint) keeps its times in the GeoJSON
and KML properties and writes them as GPX ``<time>``; the ``.plan`` mission has no times.
"""

from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.atomic import atomic_write_text
from skyroute.export._document import (
    _DEFAULT_NAME,
    _GPX_NS,
    _KML_NS,
    _check_waypoints,
    _fmt,
    _ground,
    _json_ready,
    _raise_if,
    _summary,
    _text,
    _xml,
)
from skyroute.export.gpx import SKYROUTE_GPX_NS
from skyroute.export.mission import MissionOptions
from skyroute.map.geozone import Ground

__all__ = [
    "route3d_document",
    "route3d_geojson",
    "route3d_gpx",
    "route3d_kml",
    "route3d_plan",
    "write_route_3d",
]

_MAV_CMD_NAV_WAYPOINT = 16
_MAV_CMD_NAV_LAND = 21
_MAV_CMD_NAV_TAKEOFF = 22
_MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
_MAV_TYPE_QUADROTOR = 2
_QGC_ALTITUDE_MODE_RELATIVE = 1
_FORMATS = ("geojson", "plan", "kml", "gpx")
_EXT = {".geojson": "geojson", ".json": "geojson", ".plan": "plan", ".kml": "kml", ".gpx": "gpx"}


def _check(
    waypoints_lonlat: Any, altitudes_m: Any, properties: Any, *, context: str, xml: bool = False
) -> tuple[NDArray[np.float64], NDArray[np.float64], dict[str, Any]]:
    problems: list[str] = []
    lonlat = _check_waypoints(waypoints_lonlat, "", problems)
    try:
        alt = np.array(altitudes_m, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        problems.append(f"altitudes_m must be (K,) numbers [m above take-off], got {altitudes_m!r}")
        alt = np.zeros(0)
    if len(lonlat) and len(alt) != len(lonlat):
        problems.append(f"altitudes_m needs one altitude per waypoint: {len(alt)} for {len(lonlat)}")
    elif not (np.isfinite(alt).all() and (alt >= 0).all()):
        problems.append("altitudes_m must be finite and >= 0 [m above take-off]")
    elif len(alt) and not (alt > 0).any():
        problems.append("altitudes_m: the route never leaves the ground")
    props: dict[str, Any] = {}
    if properties is not None:
        if not isinstance(properties, Mapping):
            problems.append(f"properties must be a mapping (dict) or None, got {properties!r}")
        else:
            props = _json_ready(properties, "properties", problems)
    _raise_if(problems, context)
    props["altitudes_m"] = [float(a) for a in alt]
    return lonlat, alt, props


def route3d_geojson(
    waypoints_lonlat: ArrayLike,
    altitudes_m: ArrayLike,
    *,
    properties: Mapping[str, Any] | None = None,
    name: str = _DEFAULT_NAME,
    ground: Ground | None = None,
) -> dict[str, Any]:
    """An RFC 7946 ``Feature`` of the 3D route (table in the module notes).

    Examples
    --------
    >>> doc = route3d_geojson([(24.9, 60.1), (24.9, 60.1), (24.91, 60.1), (24.91, 60.1)], [0, 45, 45, 0],
    ...                       ground=Ground(wgs84_m=20.0))
    >>> [c[2] for c in doc["geometry"]["coordinates"]]
    [20.0, 65.0, 65.0, 20.0]
    """
    lonlat, alt, props = _check(
        waypoints_lonlat, altitudes_m, properties, context="cannot build GeoJSON route"
    )
    g = _ground(ground, "cannot build GeoJSON route")
    props["name"] = name
    if g.wgs84_m is None:
        coords = [[float(lon), float(lat)] for lon, lat in lonlat]
    else:
        coords = [
            [float(lon), float(lat), g.wgs84_m + float(a)] for (lon, lat), a in zip(lonlat, alt, strict=True)
        ]
        props["ground_wgs84_m"] = g.wgs84_m
    return {"type": "Feature", "properties": props, "geometry": {"type": "LineString", "coordinates": coords}}


def route3d_plan(
    waypoints_lonlat: ArrayLike, altitudes_m: ArrayLike, *, mission: MissionOptions | None = None
) -> dict[str, Any]:
    """A QGroundControl ``.plan`` of the 3D route: per-item altitudes above home (module notes).

    Examples
    --------
    >>> plan = route3d_plan([(24.9, 60.1), (24.9, 60.1), (24.91, 60.1), (24.91, 60.1), (24.91, 60.1)],
    ...                     [0, 30, 30, 60, 0])
    >>> [(i["command"], i["Altitude"]) for i in plan["mission"]["items"]]
    [(22, 30.0), (16, 30.0), (16, 30.0), (16, 60.0), (21, 0.0)]
    """
    lonlat, alt, _ = _check(waypoints_lonlat, altitudes_m, None, context="cannot build plan route")
    options = mission or MissionOptions()
    if not isinstance(options, MissionOptions):
        raise InvalidInputError(f"mission must be MissionOptions or None, got {type(options).__name__}")

    def item(command: int, lon: float, lat: float, z: float) -> dict[str, Any]:
        return {
            "type": "SimpleItem",
            "autoContinue": True,
            "command": command,
            "doJumpId": 0,
            "frame": _MAV_FRAME_GLOBAL_RELATIVE_ALT,
            "params": [0, 0, 0, None, float(lat), float(lon), float(z)],
            "AMSLAltAboveTerrain": None,
            "Altitude": float(z),
            "AltitudeMode": _QGC_ALTITUDE_MODE_RELATIVE,
        }

    air = np.flatnonzero(alt > 0)
    items = []
    if options.takeoff:
        items.append(item(_MAV_CMD_NAV_TAKEOFF, *lonlat[air[0]], alt[air[0]]))
    items.extend(item(_MAV_CMD_NAV_WAYPOINT, *lonlat[i], alt[i]) for i in air)
    if options.land:
        items.append(item(_MAV_CMD_NAV_LAND, *lonlat[-1], 0.0))
    for seq, it in enumerate(items, start=1):
        it["doJumpId"] = seq
    home_lon, home_lat = (float(v) for v in lonlat[0])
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


def route3d_kml(
    waypoints_lonlat: ArrayLike,
    altitudes_m: ArrayLike,
    *,
    properties: Mapping[str, Any] | None = None,
    name: str = _DEFAULT_NAME,
) -> str:
    """A KML 2.2 document of the 3D route: ``relativeToGround`` coordinates ``lon,lat,alt`` per waypoint."""
    lonlat, alt, props = _check(waypoints_lonlat, altitudes_m, properties, context="cannot build KML route")
    root = ET.Element("kml", {"xmlns": _KML_NS})
    document = ET.SubElement(root, "Document")
    ET.SubElement(document, "name").text = name
    placemark = ET.SubElement(document, "Placemark")
    ET.SubElement(placemark, "name").text = name
    ET.SubElement(placemark, "description").text = _summary(props, "\n")
    depart, arrive = props.get("depart"), props.get("arrive")
    if isinstance(depart, str) and isinstance(arrive, str):  # a timed route: KML 2.2 TimeSpan
        span = ET.SubElement(placemark, "TimeSpan")  # after <description>, before <ExtendedData>
        ET.SubElement(span, "begin").text = depart
        ET.SubElement(span, "end").text = arrive
    extended = ET.SubElement(placemark, "ExtendedData")
    for key, value in props.items():
        data = ET.SubElement(extended, "Data", {"name": key})
        ET.SubElement(data, "value").text = _text(value)
    line = ET.SubElement(placemark, "LineString")
    ET.SubElement(line, "altitudeMode").text = "relativeToGround"
    ET.SubElement(line, "coordinates").text = " ".join(
        f"{_fmt(lon)},{_fmt(lat)},{_fmt(a)}" for (lon, lat), a in zip(lonlat, alt, strict=True)
    )
    return _xml(root)


def route3d_gpx(
    waypoints_lonlat: ArrayLike,
    altitudes_m: ArrayLike,
    *,
    properties: Mapping[str, Any] | None = None,
    name: str = _DEFAULT_NAME,
    ground: Ground | None = None,
) -> str:
    """A GPX 1.1 ``<rte>`` of the 3D route: ``<ele>`` above sea level per point with ``ground.amsl_m``.

    A timed route's ``properties["times"]`` (one RFC 3339 ETA per waypoint, ground points
    included: :func:`skyroute.route.checked.schedule_properties`) becomes each point's ``<time>``.
    """
    lonlat, alt, props = _check(waypoints_lonlat, altitudes_m, properties, context="cannot build GPX route")
    g = _ground(ground, "cannot build GPX route")
    root = ET.Element(
        "gpx", {"version": "1.1", "creator": "skyroute", "xmlns": _GPX_NS, "xmlns:skyroute": SKYROUTE_GPX_NS}
    )
    times = props.get("times")
    if not (isinstance(times, list) and len(times) == len(lonlat)):
        times = None  # a timed route: one RFC 3339 ETA per waypoint, written as each point's <time>
    rte = ET.SubElement(root, "rte")
    ET.SubElement(rte, "name").text = name
    hidden = ("altitudes_m", "times") if times is not None else ("altitudes_m",)
    ET.SubElement(rte, "desc").text = _summary({k: v for k, v in props.items() if k not in hidden}, "; ")
    if g.amsl_m is not None:
        ext = ET.SubElement(rte, "extensions")
        ET.SubElement(ext, "skyroute:ground_amsl_m").text = _fmt(g.amsl_m)
    for i, ((lon, lat), a) in enumerate(zip(lonlat, alt, strict=True)):
        point = ET.SubElement(rte, "rtept", {"lat": _fmt(lat), "lon": _fmt(-180.0 if lon == 180.0 else lon)})
        if g.amsl_m is not None:
            ET.SubElement(point, "ele").text = _fmt(g.amsl_m + float(a))
        if times is not None:  # GPX 1.1 wptType order: ele, time, ..., extensions
            ET.SubElement(point, "time").text = str(times[i])
        pext = ET.SubElement(point, "extensions")
        ET.SubElement(pext, "skyroute:altitude_above_takeoff_m").text = _fmt(float(a))
    return _xml(root)


def route3d_document(
    fmt: str,
    waypoints_lonlat: ArrayLike,
    altitudes_m: ArrayLike,
    *,
    properties: Mapping[str, Any] | None = None,
    name: str = _DEFAULT_NAME,
    mission: MissionOptions | None = None,
    ground: Ground | None = None,
) -> str:
    """The text of a 3D route in format ``fmt`` (``geojson``, ``plan``, ``kml`` or ``gpx``)."""
    if fmt == "geojson":
        doc = route3d_geojson(waypoints_lonlat, altitudes_m, properties=properties, name=name, ground=ground)
        return json.dumps(doc, indent=2, allow_nan=False, ensure_ascii=False) + "\n"
    if fmt == "plan":
        return json.dumps(route3d_plan(waypoints_lonlat, altitudes_m, mission=mission), indent=2) + "\n"
    if fmt == "kml":
        return route3d_kml(waypoints_lonlat, altitudes_m, properties=properties, name=name)
    if fmt == "gpx":
        return route3d_gpx(waypoints_lonlat, altitudes_m, properties=properties, name=name, ground=ground)
    raise InvalidInputError(f"format must be one of {', '.join(_FORMATS)}, got {fmt!r}")


def write_route_3d(
    path: str | os.PathLike[str],
    waypoints_lonlat: ArrayLike,
    altitudes_m: ArrayLike,
    *,
    format: str | None = None,
    properties: Mapping[str, Any] | None = None,
    name: str = _DEFAULT_NAME,
    mission: MissionOptions | None = None,
    ground: Ground | None = None,
) -> None:
    """Write a 3D route atomically (format from ``format`` or the extension; module notes)."""
    fmt = format
    if fmt is None:
        suffix = os.path.splitext(os.fspath(path))[1].lower()
        fmt = _EXT.get(suffix)
        if fmt is None:
            raise InvalidInputError(
                f"cannot tell the export format of {os.fspath(path)!r}: name it "
                f"{', '.join(_EXT)}, or give format="
            )
    text = route3d_document(
        fmt, waypoints_lonlat, altitudes_m, properties=properties, name=name, mission=mission, ground=ground
    )
    atomic_write_text(path, text)
