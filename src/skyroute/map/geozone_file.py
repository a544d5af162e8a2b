"""Readers of zone files: plain GeoJSON no-fly areas, EUROCAE ED-269 and ED-318.

:func:`read_zone_file` detects the format from the content:

- **ED-269** (JSON): an object with a ``UASZoneList`` array (or, as some
  published files do, a ``features`` array of ED-269 zones instead of GeoJSON
  Features). Each zone has ``identifier``, ``restriction``, ``applicability``
  and a ``geometry`` array of volumes (``uomDimensions``, ``lowerLimit`` /
  ``upperLimit`` with their vertical references, ``horizontalProjection``
  Polygon or ``Circle`` with ``center`` [lon, lat] and ``radius`` in
  ``uomDimensions``).
- **ED-318** (GeoJSON): a FeatureCollection whose geometries carry a ``layer``
  (``upper``, ``upperReference``, ``lower``, ``lowerReference``, ``uom``,
  metres by default) and whose properties hold ``identifier``, ``type``
  (``PROHIBITED``, ``REQ_AUTHORIZATION``, ...), ``variant``, ``reason``,
  ``zoneAuthority`` and ``limitedApplicability``. A circle is a Point geometry
  with ``extent: {"subType": "Circle", "radius": r}``.
- **GeoJSON** no-fly areas: Polygon / MultiPolygon features, or circles as a
  Point with a ``radius_m`` property; optional ``lower_m`` / ``upper_m``
  (above ground), ``start`` / ``end`` (ISO 8601), ``restriction`` (default
  ``PROHIBITED``), ``name``, ``id`` and ``repulsion``.

Quirks of real files that are accepted: a UTF-8 byte-order mark, limits given as
strings (``"0"``), null limits (lower: the ground; upper: unlimited), upper
limits of 99999 (unlimited), both ``REQ_AUTHORISATION`` and
``REQ_AUTHORIZATION``, ``dailyPeriod`` or ``schedule``, the ``features``
wrapper. Everything else that is wrong is collected and raised once as an
:class:`~skyroute._errors.InvalidInputError` naming each zone (identifier or
index) and the reason; a bad zone never silently disappears.

All shapes are WGS84 (lon, lat) degrees. The geometry parsing is the project's
one GeoJSON parser (:mod:`skyroute.common.geojson`).

The readers live beside this module: :mod:`skyroute.map.ed269`, :mod:`skyroute.map.ed318`
(ED-318 and plain GeoJSON), :mod:`skyroute.map.geozone_time` (time periods) and
:mod:`skyroute.map.zone_reader` (what the formats share).
"""

from __future__ import annotations

import logging
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from skyroute._errors import InvalidInputError
from skyroute.common.geojson import Context, describe, load_document
from skyroute.map.ed269 import _read_ed269
from skyroute.map.ed318 import _read_features
from skyroute.map.geozone import Zone
from skyroute.map.zone_reader import circle_polygon

__all__ = ["ZONE_FORMATS", "ZoneFile", "circle_polygon", "read_zone_file", "read_zones"]

log = logging.getLogger(__name__)

ZONE_FORMATS = ("geojson", "ed269", "ed318")

_ZONE_KEYS_318 = ("identifier", "type")
_ZONE_TYPES = ("Point", "Polygon", "MultiPolygon")
_STATIC_TYPES = ("Point", "LineString", "Polygon", "MultiPoint", "MultiLineString", "MultiPolygon")


@dataclass(frozen=True)
class ZoneFile:
    """The zones of one file, with its detected format (one of :data:`ZONE_FORMATS`)."""

    zones: tuple[Zone, ...]
    format: str
    source: str
    metadata: Mapping[str, Any]

    def __len__(self) -> int:
        return len(self.zones)


# -- entry points -----------------------------------------------------------------


def _sniff(doc: Any) -> str | None:
    if not isinstance(doc, Mapping):
        return "ed269" if isinstance(doc, list) else None
    if "UASZoneList" in doc:
        return "ed269"
    feats = doc.get("features")
    if isinstance(feats, list):
        first = next((f for f in feats if isinstance(f, Mapping)), None)
        if (
            first is not None
            and first.get("type") != "Feature"
            and "geometry" in first
            and (isinstance(first.get("geometry"), list) or "restriction" in first)
        ):
            return "ed269"  # the `features` wrapper some published ED-269 files use
        for f in feats:
            if not isinstance(f, Mapping):
                continue
            g = f.get("geometry")
            p = f.get("properties")
            if (isinstance(g, Mapping) and "layer" in g) or (
                isinstance(p, Mapping) and all(k in p for k in _ZONE_KEYS_318) and "restriction" not in p
            ):
                return "ed318"
    return "geojson"


def read_zone_file(
    source: str | os.PathLike[str] | Mapping[str, Any], *, format: str | None = None, static: bool = False
) -> ZoneFile:
    """Read every zone of a GeoJSON, ED-269 or ED-318 document.

    Parameters
    ----------
    source
        A file path, or an already parsed JSON mapping.
    format
        One of :data:`ZONE_FORMATS`; default: detected from the content.
    static
        Read a plain GeoJSON file as :func:`skyroute.load_city`'s ``restrictions``:
        every feature is a PROHIBITED zone in force at all times and heights (its
        time and band properties are not read), any geometry but a
        GeometryCollection is accepted (lines and points are obstacles without
        area; a Point with ``radius_m`` is a circle), and problems are named
        ``feature <index>``.

    Returns
    -------
    ZoneFile
        The zones (in file order), the format and the source name.

    Raises
    ------
    InvalidInputError
        If the file cannot be read, or any zone is malformed: every problem is
        listed, each with the zone's identifier (or index), where in the file, and why.

    Examples
    --------
    >>> doc = {"type": "FeatureCollection", "features": [{"type": "Feature",
    ...     "properties": {"id": "fire-1", "radius_m": 200, "upper_m": 120},
    ...     "geometry": {"type": "Point", "coordinates": [103.85, 1.29]}}]}
    >>> zf = read_zone_file(doc)
    >>> zf.format, zf.zones[0].identifier, zf.zones[0].restriction
    ('geojson', 'fire-1', 'PROHIBITED')
    >>> read_zone_file({"UASZoneList": [{"identifier": "X1", "restriction": "BANNED"}]})
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: <dict>: invalid zone file (2 problems)
      - zone 'X1' (UASZoneList[0].restriction): unknown restriction 'BANNED'; ...
      - zone 'X1' (UASZoneList[0].geometry): expected a non-empty array of volumes, got nothing
    """
    doc, name = load_document(source, "restrictions file" if static else "zone file")
    if static and format not in (None, "geojson"):
        raise InvalidInputError(f"static restrictions are plain GeoJSON, got format={format!r}")
    fmt = "geojson" if static else format if format is not None else _sniff(doc)
    ctx = Context(
        source=name,
        fmt="zone file",
        strict=False,
        log=log,
        geometry_types=_STATIC_TYPES if static else _ZONE_TYPES,
        read_repulsion=False,
    )
    if fmt not in ZONE_FORMATS:
        if format is not None:
            raise InvalidInputError(f"format must be one of {ZONE_FORMATS}, got {format!r}")
        raise InvalidInputError(
            f"{name}: not a zone file (expected a GeoJSON FeatureCollection, an ED-269 UASZoneList "
            f"or an ED-318 FeatureCollection), got {describe(doc)}"
        )
    metadata: dict[str, Any] = {}
    if fmt == "ed269":
        if isinstance(doc, list):
            items, key = doc, "top level"
        else:
            key = "UASZoneList" if "UASZoneList" in doc else "features"
            items = doc.get(key)
            metadata = {k: v for k, v in doc.items() if k != key}
        if not isinstance(items, list):
            ctx.add(key, f"expected an array of zones, got {describe(items)}")
            zones: list[Zone] = []
        else:
            zones = _read_ed269(items, key, ctx)
    else:
        if not isinstance(doc, Mapping):
            ctx.add("", f"expected a GeoJSON object, got {describe(doc)}")
            zones = []
        else:
            zones = _read_features(doc, ctx, ed318=fmt == "ed318", static=static)
            metadata = {k: v for k, v in doc.items() if k not in ("features", "type")}
    if ctx.problems:
        if static:  # in feature order
            ctx.problems.sort(key=lambda p: int(m.group(1)) if (m := re.match(r"feature (\d+)", p)) else -1)
        raise ctx.fail()
    log.info("%s: %d zones (%s)", name, len(zones), fmt)
    return ZoneFile(tuple(zones), fmt, name, metadata)


def read_zones(
    source: str | os.PathLike[str] | Mapping[str, Any], *, format: str | None = None
) -> tuple[Zone, ...]:
    """The zones of a file (see :func:`read_zone_file`)."""
    return read_zone_file(source, format=format).zones
