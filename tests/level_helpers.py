"""Shared scenes of the flight-level tests: small cities of boxes with heights, in local metres."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import shapely

from skyroute.field.risk_field import RiskField
from skyroute.field.unit import Unit
from skyroute.map.city_map import BuildingTable, CityMap
from skyroute.map.repair import grow_by_clearance

EXTENT = (0.0, 0.0, 200.0, 200.0)


def box_city(
    boxes,
    heights,
    *,
    clearance_m=0.0,
    extent=EXTENT,
    bottoms=None,  # type: ignore[no-untyped-def]
    projection=None,
):
    """A CityMap of axis-aligned boxes (x0, y0, x1, y1) [m] with tops ``heights`` [m], all in its field.

    ``projection`` (a LocalProjection) gives it a geographic reference (zones need one).
    """
    geoms = [shapely.box(*b) for b in boxes]
    n = len(geoms)
    bottoms = [0.0] * n if bottoms is None else list(bottoms)
    ids = [f"b{i}" for i in range(n)]
    table = BuildingTable(
        geoms, list(map(float, heights)), bottoms, [True] * n, ids, [None] * n, ["tagged"] * n, [False] * n
    )
    units = [
        Unit(
            grow_by_clearance(g, clearance_m), 20.0, properties={"osm_id": ids[i], "height_source": "tagged"}
        )
        for i, g in enumerate(geoms)
    ]
    field = RiskField(units, extent=extent)
    center = None if projection is None else tuple(float(v) for v in projection.to_lonlat([0.0, 0.0]))
    return CityMap(
        field,
        table,
        center,
        projection,
        extent,
        1e-3,
        500.0,
        None,
        Path("boxes"),
        "geojson",
        clearance_m=clearance_m,
    )


def local_zone(projection, box, *, lower_m=0.0, upper_m=None, ident="Z1", restriction="PROHIBITED"):  # type: ignore[no-untyped-def]
    """A Zone over a local box (x0, y0, x1, y1) [m], between two limits above ground [m]."""
    from skyroute.map.geozone import VerticalLimit, Volume, Zone

    shape = shapely.transform(shapely.box(*box), lambda xy: projection.to_lonlat(xy))
    vol = Volume(shape, lower=VerticalLimit(lower_m), upper=VerticalLimit(upper_m))
    return Zone(ident, restriction, (vol,))


def violates_3d(waypoints, boxes, heights, clearance_m, bottoms=None):  # type: ignore[no-untyped-def]
    """Independent 3D check of a polyline of horizontal and vertical legs against extruded boxes.

    Returns the first (leg, box) where the route comes within the clearance of a box (horizontally,
    while within [bottom - c, top + c] vertically), else None. Plain shapely 2D distances per leg.
    """
    w = np.asarray(waypoints, dtype=float)
    bottoms = [0.0] * len(boxes) if bottoms is None else bottoms
    c = clearance_m
    for i in range(len(w) - 1):
        a, b = w[i], w[i + 1]
        horizontal = a[2] == b[2]
        vertical = a[0] == b[0] and a[1] == b[1]
        assert horizontal or vertical, f"leg {i} is sloped: {a} -> {b}"
        for j, (bx, top, bot) in enumerate(zip(boxes, heights, bottoms, strict=True)):
            lo, hi = bot - c, top + c
            if horizontal:
                if not lo <= a[2] <= hi:
                    continue
                geom = shapely.LineString([a[:2], b[:2]]) if not vertical else shapely.Point(a[:2])
            else:
                z0, z1 = sorted((a[2], b[2]))
                if z1 < lo or z0 > hi:
                    continue
                geom = shapely.Point(a[:2])
            d = shapely.box(*bx).distance(geom)
            if d <= 0.0 or d < c - 1e-6:
                return i, j
    return None
