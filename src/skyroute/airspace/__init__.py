"""Live airspace: no-fly zones and UAS geographical zones (ED-269, ED-318).

- :mod:`~skyroute.airspace.zone`: the zone model (shape, vertical band, time applicability);
- :mod:`~skyroute.airspace.reader`: readers of GeoJSON no-fly areas, ED-269 and ED-318 files;
- :mod:`~skyroute.airspace.units`: zones as risk-field units in a map's local frame.
"""

from skyroute.airspace.reader import ZONE_FORMATS, ZoneFile, read_zone_file, read_zones
from skyroute.airspace.units import applicable_zones, zone_unit, zone_units
from skyroute.airspace.zone import RESTRICTIONS, Ground, TimePeriod, VerticalLimit, Volume, Zone, parse_time

__all__ = [
    "RESTRICTIONS",
    "ZONE_FORMATS",
    "Ground",
    "TimePeriod",
    "VerticalLimit",
    "Volume",
    "Zone",
    "ZoneFile",
    "applicable_zones",
    "parse_time",
    "read_zone_file",
    "read_zones",
    "zone_unit",
    "zone_units",
]
