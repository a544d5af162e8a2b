"""No-fly restrictions and geographical zones as risk-field units in a map's local metres.

:func:`restriction_units` turns a static GeoJSON no-fly file (``load_city(...,
restrictions=)``) into obstacle units; :func:`zone_units` turns the zones of
:mod:`~skyroute.map.geozone_file` that apply at a time and flight band into units.
Both read the file through the one zone reader (:func:`read_zone_file`), which
parses GeoJSON with the project's GeoJSON parser (:mod:`skyroute.common.geojson`).

Which zones count, and as what (issue 13):

- a zone counts when it applies at the planned time and flight band
  (:meth:`~skyroute.map.geozone.Zone.applies`);
- ``PROHIBITED`` and unauthorised ``REQ_AUTHORISATION`` zones become obstacle
  units: the union of their applying volumes, projected to local metres, with
  the map's building repulsion (or the zone's own). Circles are built in
  metres around the projected centre as a circumscribed 64-gon, so the
  obstacle always contains the true circle;
- ``CONDITIONAL`` zones become *soft* units: a Point unit at a point inside the
  zone with an isotropic repulsion ``a I`` (default: the risk falls to 0.2, the
  default safest-zone boundary, on the zone boundary farthest from that point, so
  the zone's influence stays about its own size); the field then raises the cost
  of flying through the zone without closing it (only the finest cell holding
  the point itself is impassable);
- ``NO_RESTRICTION`` zones, and zones out of time or band, add nothing.

Every unit carries ``zone`` (the identifier) and ``zone_restriction`` in its
properties (and ``restriction: True`` like the static no-fly units of
:func:`skyroute.load_city`), so a refused or diverted route can name its zone.
"""

from __future__ import annotations

import datetime as dt
import math
import os
from collections.abc import Collection, Iterable, Mapping
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.field.unit import Unit, validate_repulsion
from skyroute.map.geozone import Ground, Volume, Zone, parse_time
from skyroute.map.geozone_file import read_zone_file
from skyroute.map.projection import LocalProjection

__all__ = ["applicable_zones", "local_shape", "restriction_units", "zone_unit", "zone_units"]

_CIRCLE_QUAD_SEGS = 16  # 64-gon
_CIRCUMSCRIBE = 1.0 / math.cos(math.pi / (4 * _CIRCLE_QUAD_SEGS))
_CONDITIONAL_RISK_AT_EDGE = 0.2


def restriction_units(
    restrictions: str | os.PathLike[str] | Mapping[str, Any],
    projection: LocalProjection,
    repulsion: NDArray[np.float64],
) -> list[Unit]:
    """No-fly units from a static GeoJSON no-fly file (path or mapping) in WGS84 lon/lat.

    Every feature is an obstacle unit (property ``restriction: True``, the feature's
    other properties kept) with its own ``repulsion`` property (number or 2x2) or
    ``repulsion``; a Point with ``radius_m`` is a circle. Problems name the file and
    the feature index (see :func:`read_zone_file` with ``static=True``).
    """
    zf = read_zone_file(restrictions, static=True)
    units = []
    problems = []
    for i, z in enumerate(zf.zones):
        shape = local_shape(z, projection)
        if shape.is_empty or (z.volumes[0].shape.geom_type.endswith("Polygon") and shape.area <= 0.0):
            problems.append(f"feature {i}: the polygon has no area")
            continue
        props = {k: v for k, v in z.properties.items() if k != "repulsion"}
        props["restriction"] = True
        a = z.repulsion if z.repulsion is not None else repulsion
        units.append(Unit(shape, a, properties=props))
    if problems:
        raise InvalidInputError(f"{zf.source}: {len(problems)} bad feature(s)", problems=problems)
    return units


def _local_volume(volume: Volume, projection: LocalProjection) -> shapely.Geometry:
    if volume.circle is not None:
        lon, lat, r = volume.circle
        x, y = projection.to_local([lon, lat])
        return shapely.Point(float(x), float(y)).buffer(r * _CIRCUMSCRIBE, quad_segs=_CIRCLE_QUAD_SEGS)
    geom = projection.project_geometries(volume.shape)
    if not geom.is_valid and geom.geom_type.endswith("Polygon"):
        geom = shapely.make_valid(geom)
        parts = [g for g in getattr(geom, "geoms", [geom]) if g.geom_type in ("Polygon", "MultiPolygon")]
        geom = shapely.union_all(parts) if parts else shapely.Polygon()
    return geom


def local_shape(
    zone: Zone, projection: LocalProjection, *, volumes: Iterable[Volume] | None = None
) -> shapely.Geometry:
    """The union of a zone's volumes (default: all) in the projection's local metres."""
    vols = zone.volumes if volumes is None else tuple(volumes)
    return shapely.union_all([_local_volume(v, projection) for v in vols])


def applicable_zones(
    zones: Iterable[Zone],
    *,
    at: dt.datetime | str | None = None,
    altitude_m: float,
    band_m: float = 0.0,
    ground: Ground | None = None,
) -> list[tuple[Zone, tuple[Volume, ...]]]:
    """The zones in force at ``at`` (default now, UTC) that meet the flight band, with their volumes.

    Raises
    ------
    InvalidInputError
        If zones are given above MSL or the ellipsoid and ``ground`` lacks that
        elevation (every such zone is listed).
    """
    t = parse_time(at if at is not None else dt.datetime.now(dt.UTC), what="at")
    out = []
    problems = []
    for z in zones:
        if z.restriction == "NO_RESTRICTION" or not z.active_at(t):
            continue
        try:
            vols = z.volumes_in_band(altitude_m, band_m=band_m, ground=ground)
        except InvalidInputError as exc:
            problems.append(str(exc))
            continue
        if vols:
            out.append((z, vols))
    if problems:
        raise InvalidInputError(
            f"{len(problems)} zone(s) cannot be placed vertically without the ground elevation",
            problems=problems,
        )
    return out


def zone_unit(
    zone: Zone,
    projection: LocalProjection,
    *,
    volumes: Iterable[Volume] | None = None,
    authorisations: Collection[str] = (),
    repulsion: ArrayLike = 20.0,
    conditional_repulsion: ArrayLike | None = None,
) -> Unit | None:
    """The unit of one zone (obstacle or soft), or None for NO_RESTRICTION / authorised zones.

    Parameters
    ----------
    zone
        The zone.
    projection
        The map's local frame; the unit's geometry is in its metres.
    volumes
        The volumes that apply (default all, see :func:`applicable_zones`).
    authorisations
        Identifiers of the REQ_AUTHORISATION zones the operator may enter.
    repulsion
        Repulsion ``A`` [m^2] of obstacle zones (the map's building repulsion);
        a zone's own ``repulsion`` wins.
    conditional_repulsion
        Repulsion [m^2] of CONDITIONAL zones' soft units; default: risk 0.2 on the
        zone's farthest boundary point.
    """
    if zone.restriction == "NO_RESTRICTION":
        return None
    shape = local_shape(zone, projection, volumes=volumes)
    if shape.is_empty:
        raise InvalidInputError(f"zone {zone.identifier!r}: its shape has no area in the map's frame")
    props: dict[str, Any] = {
        "zone": zone.identifier,
        "zone_restriction": zone.restriction,
        "restriction": True,
        "name": zone.name,
    }
    if zone.blocks(authorisations):
        a = validate_repulsion(
            zone.repulsion if zone.repulsion is not None else repulsion,
            what=f"zone {zone.identifier!r} repulsion",
        )
        return Unit(shape, a, properties=props)
    if zone.restriction != "CONDITIONAL":
        return None  # an authorised REQ_AUTHORISATION zone
    p = shape.point_on_surface()
    if conditional_repulsion is None and zone.repulsion is None:
        far = float(shapely.hausdorff_distance(p, shape.boundary)) if not shape.boundary.is_empty else 1.0
        a = validate_repulsion(max(far, 1.0) ** 2 / math.log(1.0 / _CONDITIONAL_RISK_AT_EDGE))
    else:
        own: Any = zone.repulsion if zone.repulsion is not None else conditional_repulsion
        a = validate_repulsion(
            own,
            what=f"zone {zone.identifier!r} conditional repulsion",
        )
    props["soft"] = True
    return Unit(p, a, properties=props)


def zone_units(
    zones: Iterable[Zone],
    projection: LocalProjection,
    *,
    at: dt.datetime | str | None = None,
    altitude_m: float,
    band_m: float = 0.0,
    ground: Ground | None = None,
    authorisations: Collection[str] = (),
    repulsion: ArrayLike = 20.0,
    conditional_repulsion: ArrayLike | None = None,
) -> list[Unit]:
    """Units of the zones that apply at ``at`` and in the flight band (see the module notes).

    Examples
    --------
    >>> from skyroute.map.geozone_file import read_zones
    >>> from skyroute.map.projection import LocalProjection
    >>> zones = read_zones({"type": "FeatureCollection", "features": [{"type": "Feature",
    ...     "properties": {"id": "event", "radius_m": 100, "start": "2026-12-20T08:00Z",
    ...                    "end": "2026-12-20T12:00Z"},
    ...     "geometry": {"type": "Point", "coordinates": [24.94, 60.17]}}]})
    >>> proj = LocalProjection.from_center(24.94, 60.17)
    >>> [u.properties["zone"] for u in zone_units(zones, proj, at="2026-12-20T10:00Z", altitude_m=50)]
    ['event']
    >>> zone_units(zones, proj, at="2026-12-20T13:00Z", altitude_m=50)   # expired
    []
    """
    units = []
    for zone, vols in applicable_zones(zones, at=at, altitude_m=altitude_m, band_m=band_m, ground=ground):
        u = zone_unit(
            zone,
            projection,
            volumes=vols,
            authorisations=authorisations,
            repulsion=repulsion,
            conditional_repulsion=conditional_repulsion,
        )
        if u is not None:
            units.append(u)
    return units
