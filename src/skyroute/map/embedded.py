"""The embedded default map: central Helsinki buildings from OpenStreetMap.

© OpenStreetMap contributors, ODbL 1.0 (see ``skyroute/map/data/NOTICE.md``).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["DEFAULT_MAP_ALTITUDE_M", "DEFAULT_MAP_NAME", "DEFAULT_MAP_RADIUS_M", "default_map_path"]

DEFAULT_MAP_NAME = "helsinki_center.geojson"
DEFAULT_MAP_ALTITUDE_M = 20.0
"""Flight altitude [m] recommended for the embedded Helsinki map. Most central
Helsinki blocks have 6-7 levels (21-24.5 m with 3.5 m levels), so at 20 m they
block while low buildings do not: within :data:`DEFAULT_MAP_RADIUS_M`, 44 of the
146 buildings with a usable height block (22 at 25 m, 13 at 30 m, 3 at 40 m);
the other 146 have no usable height and, with the default unknown-height policy
(``"obstacle"``), block too (190 of 292 in all)."""
DEFAULT_MAP_RADIUS_M = 500.0
"""Clip radius [m] recommended for the embedded Helsinki map: the largest round
number whose circle fits in the extract (about 1.0 km x 1.7 km; the whole
extract holds 572 buildings, 88 blocking at 20 m)."""


def default_map_path() -> Path:
    """Path of the embedded map: central Helsinki buildings from OpenStreetMap.

    The file is a GeoJSON FeatureCollection in WGS84 (see
    ``skyroute/map/data/NOTICE.md`` for provenance; © OpenStreetMap contributors,
    ODbL 1.0). Load it with, for example,
    ``load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M,
    radius_m=DEFAULT_MAP_RADIUS_M)``.

    Examples
    --------
    >>> default_map_path().name
    'helsinki_center.geojson'
    """
    return Path(__file__).resolve().parent / "data" / DEFAULT_MAP_NAME
