"""Live airspace: no-fly zones and UAS geographical zones (ED-269, ED-318) that come and go.

The zone model and its semantics live in the map stage (:mod:`skyroute.map.geozone`),
the file readers in :mod:`skyroute.map.geozone_file` and zones-as-units in
:mod:`skyroute.map.restriction`; this package adds :class:`LiveAirspace`
(:mod:`~skyroute.airspace.live`: add / remove / set_time without a rebuild, planning
against the current state, ``check_route``) and re-exports what its users need; others' ASTM F3548 operational
intents (:mod:`~skyroute.airspace.intent`), their 4D index (:mod:`~skyroute.airspace.conflict`),
deconfliction (:mod:`~skyroute.airspace.deconflict`) and a deconflicted, checked, timed flight
in one call (:func:`~skyroute.airspace.flight.plan_deconflicted`).
"""

from skyroute.airspace.flight import DeconflictedFlight, plan_deconflicted
from skyroute.airspace.live import LiveAirspace, RouteCheck, UpdateStats, ZoneViolation
from skyroute.map.geozone import RESTRICTIONS, Ground, TimePeriod, VerticalLimit, Volume, Zone, parse_time
from skyroute.map.geozone_file import ZONE_FORMATS, ZoneFile, read_zone_file, read_zones
from skyroute.map.restriction import applicable_zones, zone_unit, zone_units

__all__ = [
    "RESTRICTIONS",
    "ZONE_FORMATS",
    "DeconflictedFlight",
    "Ground",
    "LiveAirspace",
    "RouteCheck",
    "TimePeriod",
    "UpdateStats",
    "VerticalLimit",
    "Volume",
    "Zone",
    "ZoneFile",
    "ZoneViolation",
    "applicable_zones",
    "parse_time",
    "plan_deconflicted",
    "read_zone_file",
    "read_zones",
    "zone_unit",
    "zone_units",
]
