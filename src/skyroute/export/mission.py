"""QGroundControl ``.plan`` missions (MAVLink): :class:`MissionOptions` and :func:`route_plan`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from numpy.typing import ArrayLike

from skyroute._errors import InvalidInputError
from skyroute.export._document import (
    _DEFAULT_NAME,
    _check_positive,
    _one_route,
    _raise_if,
    _Route,
)

__all__ = ["Firmware", "MissionOptions", "route_plan"]

Firmware = Literal["px4", "ardupilot"]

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


@dataclass(frozen=True)
class MissionOptions:
    """How a route becomes a MAVLink mission (QGroundControl ``.plan``); validated on creation.

    Parameters
    ----------
    firmware
        ``"px4"`` (``firmwareType`` 12, MAV_AUTOPILOT_PX4) or ``"ardupilot"``
        (3, MAV_AUTOPILOT_ARDUPILOTMEGA).
    takeoff
        Start with MAV_CMD_NAV_TAKEOFF (22) at the first waypoint.
    land
        End with MAV_CMD_NAV_LAND (21) at the last waypoint.
    return_to_launch
        End with MAV_CMD_NAV_RETURN_TO_LAUNCH (20) instead; needs ``land=False``.
        The return flight is *not* risk-planned.
    cruise_speed_m_s, hover_speed_m_s
        Speeds [m/s] QGroundControl uses for time estimates, finite and > 0.

    Raises
    ------
    InvalidInputError
        With every problem listed (unknown firmware, non-bool flags, land together
        with return_to_launch, non-positive speeds).

    Examples
    --------
    >>> MissionOptions(firmware="ardupilot", land=False, return_to_launch=True).firmware_type
    3
    >>> MissionOptions(land=True, return_to_launch=True)
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: invalid mission options: 1 problem
      - land and return_to_launch cannot both be True; choose one final item
    """

    firmware: Firmware = "px4"
    takeoff: bool = True
    land: bool = True
    return_to_launch: bool = False
    cruise_speed_m_s: float = 15.0
    hover_speed_m_s: float = 5.0

    def __post_init__(self) -> None:
        problems: list[str] = []
        if not isinstance(self.firmware, str) or self.firmware not in _MAV_AUTOPILOT:
            choices = ", ".join(map(repr, _MAV_AUTOPILOT))
            problems.append(f"firmware must be one of {choices}, got {self.firmware!r}")
        for what in ("takeoff", "land", "return_to_launch"):
            flag = getattr(self, what)
            if not isinstance(flag, bool):
                problems.append(f"{what} must be True or False, got {flag!r}")
        if self.land is True and self.return_to_launch is True:
            problems.append("land and return_to_launch cannot both be True; choose one final item")
        cruise = _check_positive(self.cruise_speed_m_s, "cruise_speed_m_s", "", problems)
        hover = _check_positive(self.hover_speed_m_s, "hover_speed_m_s", "", problems)
        _raise_if(problems, "invalid mission options")
        object.__setattr__(self, "cruise_speed_m_s", cruise)
        object.__setattr__(self, "hover_speed_m_s", hover)

    @property
    def firmware_type(self) -> int:
        """MAV_AUTOPILOT value of :attr:`firmware` (the plan's ``firmwareType``)."""
        return _MAV_AUTOPILOT[self.firmware]


def _plan(route: _Route, options: MissionOptions) -> dict[str, Any]:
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
    try:
        options = MissionOptions(
            firmware=firmware,
            takeoff=takeoff,
            land=land,
            return_to_launch=return_to_launch,
            cruise_speed_m_s=cruise_speed_m_s,
            hover_speed_m_s=hover_speed_m_s,
        )
    except InvalidInputError as exc:
        _raise_if(list(exc.problems), context)
        raise
    route = _one_route(waypoints_lonlat, altitude_m, None, _DEFAULT_NAME, xml=False, context=context)
    return _plan(route, options)
