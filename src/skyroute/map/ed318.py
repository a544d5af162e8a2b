"""Zones of a GeoJSON FeatureCollection: EUROCAE ED-318, plain no-fly areas, static restrictions.

One reader for the three, which share the FeatureCollection shape and the shared GeoJSON
parser (:func:`skyroute.common.geojson.parse_features`): ED-318 geometries carry a ``layer``
and their properties ``identifier``, ``type``, ``limitedApplicability``; plain GeoJSON zones
``lower_m`` / ``upper_m``, ``start`` / ``end``, ``restriction``; static restrictions (for
:func:`skyroute.load_city`) are PROHIBITED at all times and heights. See
:mod:`skyroute.map.geozone_file`.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

import shapely

from skyroute._errors import InvalidInputError
from skyroute.common.geojson import Context, describe, parse_features
from skyroute.field.unit import validate_repulsion
from skyroute.map.geozone import VerticalLimit, Volume, Zone
from skyroute.map.geozone_time import _geojson_periods, _periods
from skyroute.map.zone_reader import (
    _MISSING,
    _band,
    _circle,
    _finish,
    _identifier,
    _lonlat_ok,
    _polygonal,
    _restriction,
    _text,
    _units,
    _Zone,
    circle_polygon,
)

__all__: list[str] = []  # internal to skyroute.map (see skyroute.map.geozone_file)


def _read_features(doc: Mapping[str, Any], ctx: Context, *, ed318: bool, static: bool = False) -> list[Zone]:
    raw_features = doc.get("features")
    if isinstance(raw_features, list) and not raw_features:
        return []
    n0 = len(ctx.problems)
    features, _, _ = parse_features(doc, ctx, allow_single=not ed318)
    if static:  # name the feature first, as load_city's restriction messages always did
        for k in range(n0, len(ctx.problems)):
            m = re.match(r"features\[(\d+)\]", ctx.problems[k])
            if m:
                ctx.problems[k] = f"feature {m.group(1)}: {ctx.problems[k]}"
    parsed = {f.index: f for f in features}
    out: list[Zone] = []
    seen: dict[str, str] = {}
    n = len(raw_features) if isinstance(raw_features, list) else len(features)
    for i in range(n):
        path = f"features[{i}]" if isinstance(raw_features, list) else "top level"
        raw = raw_features[i] if isinstance(raw_features, list) else doc
        props = raw.get("properties") if isinstance(raw, Mapping) else None
        props = props if isinstance(props, Mapping) else {}
        fid = raw.get("id", _MISSING) if isinstance(raw, Mapping) else _MISSING
        ident_raw = props.get("identifier", props.get("id", fid)) if ed318 else props.get("id", fid)
        label = repr(ident_raw) if isinstance(ident_raw, str) else f"feature {i}"
        z = _Zone(ctx, path, f"feature {i}" if static else label, static=static)
        f = parsed.get(i)
        if f is None:  # the shared parser reported why
            continue
        if ed318:
            ident = _identifier(ident_raw, z, fallback=None)
            restriction = _restriction(props.get("type", _MISSING), "properties.type", z)
            periods = _periods(
                props.get("limitedApplicability"), "properties.limitedApplicability", z, ed269=False
            )
            geom_raw = raw["geometry"]
            layer = geom_raw.get("layer") if isinstance(geom_raw, Mapping) else None
            if layer is None:
                band = (VerticalLimit(None), VerticalLimit(None))
            elif not isinstance(layer, Mapping):
                z.add("geometry.layer", f"expected a layer object, got {describe(layer)}")
                band = None
            else:
                scale = _units(layer.get("uom", _MISSING), "geometry.layer.uom", z, default="m")
                band = (
                    None
                    if scale is None
                    else _band(
                        layer.get("lower"),
                        layer.get("lowerReference", _MISSING),
                        layer.get("upper"),
                        layer.get("upperReference", _MISSING),
                        "geometry.layer.",
                        z,
                        scale=scale,
                        names=("lower", "lowerReference", "upper", "upperReference"),
                    )
                )
            ext = geom_raw.get("extent") if isinstance(geom_raw, Mapping) else None
            radius = (
                ext.get("radius", _MISSING) if isinstance(ext, Mapping) else props.get("radius_m", _MISSING)
            )
            extra: dict[str, Any] = {
                "name": _text(props.get("name")),
                "message": _text(props.get("message")),
                "country": _text(props.get("country")),
                "kind": _text(props.get("variant")),
                "reasons": tuple(
                    str(r) for r in props.get("reason") or () if isinstance(props.get("reason"), list)
                ),
            }
        elif static:  # load_city restrictions: every feature is an obstacle, always
            ident = f"feature-{i}"
            restriction, periods = "PROHIBITED", ()
            band = (VerticalLimit(None), VerticalLimit(None))
            radius = props.get("radius_m", _MISSING)
            extra = {
                "name": _text(props.get("name")),
                "repulsion": _repulsion(props, f"feature {i} repulsion", z),
            }
        else:
            ident = _identifier(ident_raw, z, fallback=f"feature-{i}")
            restriction = _restriction(props.get("restriction", "PROHIBITED"), "properties.restriction", z)
            periods = _geojson_periods(props, z)
            band = _band(
                props.get("lower_m"),
                "AGL",
                props.get("upper_m"),
                "AGL",
                "properties.",
                z,
                scale=1.0,
                names=("lower_m", "", "upper_m", ""),
            )
            radius = props.get("radius_m", _MISSING)
            what = f"zone {label} ({path}.properties.repulsion)"
            extra = {"name": _text(props.get("name")), "repulsion": _repulsion(props, what, z)}
        geom = f.node.geometry
        circle = None
        shape: shapely.Geometry | None = None
        if geom.geom_type == "Point" and not (static and radius is _MISSING):
            c = _circle([geom.x, geom.y], radius, "geometry", z, scale=1.0)
            if isinstance(c, tuple):
                circle = c
                shape = circle_polygon(*c)
        elif static:
            shape = geom if _lonlat_ok(geom, "geometry", z) else None
        elif _polygonal(geom, "geometry", z):
            shape = geom
        volumes = [Volume(shape, band[0], band[1], circle)] if shape is not None and band is not None else []
        extra["source"] = f"{ctx.source} {path}"
        extra["properties"] = dict(props)
        _finish(z, ident, restriction, volumes, periods, extra, {} if static else seen, out)
    return out


def _repulsion(props: Mapping[str, Any], what: str, z: _Zone) -> Any:
    """The validated ``repulsion`` property (2x2 [m^2]), or None if absent or bad (problem added)."""
    value = props.get("repulsion")
    if value is None:
        return None
    try:
        return validate_repulsion(value, what=what)
    except InvalidInputError as exc:
        z.ctx.problems.append(str(exc))
        z.n0 -= 1  # the zone is bad even though the problem carries no zone prefix
        return None
