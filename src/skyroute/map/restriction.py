"""No-fly restrictions: GeoJSON areas (WGS84 lon/lat) turned into obstacle units."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.field.unit import Unit, validate_repulsion
from skyroute.map.footprint import GEOMETRY_TYPES, feature_list, geojson_geometry, polygonal_part
from skyroute.map.projection import LocalProjection

__all__ = ["restriction_units"]


def restriction_units(
    restrictions: str | os.PathLike[str] | Mapping[str, Any],
    projection: LocalProjection,
    repulsion: NDArray[np.float64],
) -> list[Unit]:
    """No-fly units from a GeoJSON (path or mapping) in WGS84 lon/lat."""
    import json

    if isinstance(restrictions, Mapping):
        data: Any = restrictions
        name = "restrictions"
    else:
        path = Path(restrictions)
        name = f"restrictions file {str(path)!r}"
        if not path.is_file():
            raise InvalidInputError(f"{name} not found")
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InvalidInputError(f"{name}: not valid GeoJSON ({exc})") from exc
    features = feature_list(data, name)
    problems: list[str] = []
    parts: list[tuple[shapely.Geometry, NDArray[np.float64], dict[str, Any]]] = []
    for i, feat in enumerate(features):
        if not isinstance(feat, Mapping):
            problems.append(f"feature {i}: not a GeoJSON Feature")
            continue
        props = feat.get("properties") or {}
        geometry = feat.get("geometry")
        if not isinstance(props, Mapping) or not isinstance(geometry, Mapping):
            problems.append(f"feature {i}: needs a geometry and object properties")
            continue
        kind = geometry.get("type")
        if kind == "GeometryCollection" or kind not in GEOMETRY_TYPES:
            problems.append(f"feature {i}: unsupported geometry type {kind!r}")
            continue
        try:
            geom = geojson_geometry(geometry)
        except (ValueError, TypeError, shapely.errors.GEOSException) as exc:
            problems.append(f"feature {i}: bad {kind} coordinates ({exc})")
            continue
        if geom.is_empty:
            problems.append(f"feature {i}: empty geometry")
            continue
        b = geom.bounds
        if not (-180 <= b[0] <= b[2] <= 180 and -90 <= b[1] <= b[3] <= 90):
            problems.append(f"feature {i}: coordinates {b!r} are not (lon, lat) degrees")
            continue
        a = repulsion
        if props.get("repulsion") is not None:
            try:
                a = validate_repulsion(props["repulsion"], what=f"feature {i} repulsion")
            except InvalidInputError as exc:
                problems.append(str(exc))
                continue
        local = projection.project_geometries(geom)
        if not local.is_valid:
            local = polygonal_part(shapely.make_valid(local)) if kind.endswith("Polygon") else local
            if local is None or local.is_empty:
                problems.append(f"feature {i}: the polygon has no area")
                continue
        kept = {k: v for k, v in props.items() if k != "repulsion"}
        kept["restriction"] = True
        parts.append((local, a, kept))
    if problems:
        raise InvalidInputError(f"{name}: {len(problems)} bad feature(s)", problems=problems)
    return [Unit(g, a, properties=p) for g, a, p in parts]
