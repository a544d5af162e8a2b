"""Zones of an EUROCAE ED-269 document (``UASZoneList``, or the ``features`` wrapper).

Each zone has ``identifier``, ``restriction``, ``applicability`` and a ``geometry`` array of
volumes (``uomDimensions``, ``lowerLimit`` / ``upperLimit`` with their vertical references,
``horizontalProjection`` Polygon or ``Circle``); see :mod:`skyroute.map.geozone_file`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import shapely

from skyroute.common.geojson import Context, describe
from skyroute.map.geozone import Volume, Zone
from skyroute.map.geozone_time import _periods
from skyroute.map.zone_reader import (
    _MISSING,
    _band,
    _circle,
    _finish,
    _geometry,
    _identifier,
    _restriction,
    _text,
    _units,
    _Zone,
    circle_polygon,
)

__all__: list[str] = []  # internal to skyroute.map (see skyroute.map.geozone_file)


def _read_ed269(items: Sequence[Any], key: str, ctx: Context) -> list[Zone]:
    out: list[Zone] = []
    seen: dict[str, str] = {}
    for i, raw in enumerate(items):
        path = f"{key}[{i}]"
        label = (
            repr(raw.get("identifier"))
            if isinstance(raw, Mapping) and isinstance(raw.get("identifier"), str)
            else f"#{i}"
        )
        z = _Zone(ctx, path, label)
        if not isinstance(raw, Mapping):
            z.add("", f"expected a zone object, got {describe(raw)}")
            continue
        ident = _identifier(raw.get("identifier", _MISSING), z, fallback=None)
        restriction = _restriction(raw.get("restriction", _MISSING), "restriction", z)
        periods = _periods(raw.get("applicability"), "applicability", z, ed269=True)
        geoms = raw.get("geometry", _MISSING)
        volumes: list[Volume] = []
        if not isinstance(geoms, list) or not geoms:
            z.add(
                "geometry",
                "expected a non-empty array of volumes, got "
                + (describe(geoms) if geoms is not _MISSING else "nothing"),
            )
        else:
            for k, g in enumerate(geoms):
                w = f"geometry[{k}]"
                if not isinstance(g, Mapping):
                    z.add(w, f"expected a volume object, got {describe(g)}")
                    continue
                scale = _units(g.get("uomDimensions", _MISSING), f"{w}.uomDimensions", z, default=None)
                if scale is None:
                    continue
                band = _band(
                    g.get("lowerLimit"),
                    g.get("lowerVerticalReference", _MISSING),
                    g.get("upperLimit"),
                    g.get("upperVerticalReference", _MISSING),
                    f"{w}.",
                    z,
                    scale=scale,
                    names=("lowerLimit", "lowerVerticalReference", "upperLimit", "upperVerticalReference"),
                )
                hp = g.get("horizontalProjection", _MISSING)
                hw = f"{w}.horizontalProjection"
                shape: shapely.Geometry | None = None
                circle = None
                if isinstance(hp, Mapping) and hp.get("type") == "Circle":
                    c = _circle(hp.get("center", _MISSING), hp.get("radius", _MISSING), hw, z, scale=scale)
                    if isinstance(c, tuple):
                        circle = c
                        shape = circle_polygon(*c)
                elif hp is _MISSING:
                    z.add(hw, "missing (a volume needs a horizontal projection)")
                else:
                    shape = _geometry(hp, f"{path}.{hw}", z, ctx)
                if band is not None and shape is not None:
                    volumes.append(Volume(shape, band[0], band[1], circle))
        extra = {
            "name": _text(raw.get("name")),
            "message": _text(raw.get("message")),
            "country": _text(raw.get("country")),
            "kind": _text(raw.get("type")),
            "reasons": tuple(str(r) for r in raw.get("reason") or () if isinstance(raw.get("reason"), list)),
            "source": f"{ctx.source} {path}",
            "properties": {k: v for k, v in raw.items() if k not in ("geometry", "applicability")},
        }
        _finish(z, ident, restriction, volumes, periods, extra, seen, out)
    return out
