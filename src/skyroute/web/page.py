"""The web planner page, on MapLibre GL JS: served at ``/`` or written as one self-contained file.

The page is plain HTML + JavaScript (``static/planner.js``, ``static/planner.css``)
over the vendored MapLibre GL JS (``static/vendor/maplibre-gl``, BSD-3-Clause,
version in ``VERSION.md``). It never loads anything from another host: the
service page links the package's static files, the file page (``skyroute
view``) inlines them together with the map data. No online tile layer is
drawn: the basemap (streets, water, parks, names) is a GeoJSON layer from
:mod:`skyroute.web.basemap`, served by ``GET /v1/maps/{id}/basemap`` or inlined.

Map data travel in one ``<script type="application/json" id="skyroute-data">``
block, with ``<``, ``>`` and ``&`` escaped, so no property (a building named
``<script>...``) can end the block; the script puts every property on the page
with ``textContent``, never as markup.
"""

from __future__ import annotations

import html
import json
import re
from collections.abc import Iterable, Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from skyroute.graph.cost import DEFAULT_RISK_WEIGHT
from skyroute.map.level import DEFAULT_LEVELS_M
from skyroute.web import layers

__all__ = [
    "SCRIPT_FILES", "STATIC_DIR", "STATIC_FILES", "display_name", "file_page", "page_html", "service_page",
]  # fmt: skip

STATIC_DIR = Path(__file__).resolve().parent / "static"
"""The folder of the page's static files (``skyroute/web/static``; the service serves it at ``/static``)."""

STATIC_FILES = (
    "vendor/maplibre-gl/maplibre-gl.js",
    "vendor/maplibre-gl/maplibre-gl.css",
    "vendor/maplibre-gl/LICENSE.txt",
    "levels.js",
    "airspace.js",
    "planner.js",
    "planner.css",
    "page.html",
)
"""The page's static files, relative to ``skyroute/web/static``."""

SCRIPT_FILES = ("levels.js", "airspace.js", "planner.js")
"""The page's own scripts in load order: the parts first (they register on
``window.skyrouteParts``), then ``planner.js``, which starts them."""


def _static(name: str) -> str:
    return resources.files("skyroute.web").joinpath("static", name).read_text(encoding="utf-8")


def _json_block(data: Any) -> str:
    text = json.dumps(data, ensure_ascii=False, allow_nan=False, separators=(",", ":"))
    return text.replace("&", "\\u0026").replace("<", "\\u003c").replace(">", "\\u003e")


def page_html(config: Mapping[str, Any], *, title: str, inline: bool) -> str:
    """The page's HTML around a configuration object.

    Parameters
    ----------
    config
        JSON-ready data read by ``planner.js`` (``mode`` ``"service"`` or
        ``"file"``, ``maps``, and for files the layers and routes).
    title
        Page title (escaped).
    inline
        Inline every script, style and datum (one self-contained file) instead of
        linking ``/static/...``.
    """
    t = html.escape(title)
    if inline:
        lib_css = _static("vendor/maplibre-gl/maplibre-gl.css")
        lib_js = _static("vendor/maplibre-gl/maplibre-gl.js")
        lib_js = lib_js.replace("//# sourceMappingURL=maplibre-gl.js.map", "")
        head = f"<style>{lib_css}</style>\n<style>{_static('planner.css')}</style>"
        scripts = [lib_js] + [_static(name) for name in SCRIPT_FILES]
        if any("</script" in text.lower() for text in scripts):  # pragma: no cover
            raise RuntimeError("a static script holds '</script'; it cannot be inlined")
        tail = "\n".join(f"<script>{text}</script>" for text in scripts)
    else:
        head = (
            '<link rel="stylesheet" href="/static/vendor/maplibre-gl/maplibre-gl.css">\n'
            '<link rel="stylesheet" href="/static/planner.css">'
        )
        tail = "\n".join(
            f'<script src="/static/{name}"></script>'
            for name in ("vendor/maplibre-gl/maplibre-gl.js", *SCRIPT_FILES)
        )
    notice = (
        "Map library: MapLibre GL JS (BSD-3-Clause), bundled; "
        "licence text in skyroute/web/static/vendor/maplibre-gl/LICENSE.txt"
    )
    # one pass over the template: a placeholder inside the filled-in text is never replaced again
    parts = {"@@TITLE@@": t, "@@HEAD@@": head, "@@TAIL@@": tail, "@@DATA@@": _json_block(config),
             "@@NOTICE@@": html.escape(notice), "@@WEIGHT@@": f"{DEFAULT_RISK_WEIGHT:g}"}  # fmt: skip
    template = _static("page.html").split("\n", 1)[1]
    return re.sub("@@[A-Z]+@@", lambda m: parts[m.group(0)], template)


def display_name(name: str) -> str:
    """A map's name for people: ``helsinki_center`` -> ``Helsinki center``."""
    text = re.sub(r"[_-]+", " ", str(name)).strip()
    return text[:1].upper() + text[1:] if text else "skyroute planner"


def _map_entry(served: Any) -> dict[str, Any]:
    info = served.info()
    info["height_legend"] = served.height_legend()
    return info


def service_page(catalog: Iterable[Any], *, api_key_required: bool, stored_intents: bool = False) -> str:
    """The page the service shows at ``/`` (links ``/static``; layers come from the API).

    ``stored_intents``: the service keeps an airspace store, so the page reads and draws the
    map's stored intents (``GET /v1/maps/{id}/intents``).
    """
    maps = [_map_entry(m) for m in catalog]
    config = {"mode": "service", "api": "/v1", "maps": maps, "apiKeyRequired": bool(api_key_required),
              "levels": list(DEFAULT_LEVELS_M), "storedIntents": bool(stored_intents)}  # fmt: skip
    title = display_name(maps[0]["name"]) if len(maps) == 1 else "skyroute planner"
    return page_html(config, title=str(title), inline=False)


def file_page(
    served: Any,
    *,
    routes: Sequence[Mapping[str, Any]] = (),
    title: str | None = None,
    cells: bool = True,
    georeferenced: bool = True,
    cells_note: str | None = None,
    basemap: Mapping[str, Any] | None = None,
) -> str:
    """One self-contained page of a map, its cells and routes (``skyroute view``).

    Parameters
    ----------
    served
        A :class:`~skyroute.web.layers.MapLayers` or a :class:`~skyroute.serve.catalog.ServedMap`
        (anything with their ``info``, ``height_legend``, ``buildings`` and ``cells_compact``).
    routes
        ``{"name", "waypoints_lonlat" (K, 2), "properties", "exports"}`` mappings;
        ``exports`` maps a format (``geojson``, ``plan``, ``kml``, ``gpx``) to the
        file's text, offered for download.
    title
        Page title (default: the map's name).
    cells
        Include the cells layer.
    georeferenced
        False for a map in local metres only (drawn around (0°, 0°); the page
        shows no longitude/latitude and no OpenStreetMap attribution).
    cells_note
        Shown in the legend (e.g. why the cells layer is left out).
    basemap
        Streets, water, parks and places drawn under the buildings (a GeoJSON
        FeatureCollection, :mod:`skyroute.web.basemap`); None for none.
    """
    entry = _map_entry(served)
    entry["georeferenced"] = bool(georeferenced)
    entry["cells_note"] = cells_note
    if not georeferenced:
        entry["attribution"] = None
    feats = []
    for i, r in enumerate(routes):
        ll = np.asarray(r["waypoints_lonlat"], dtype=np.float64)
        coords = np.round(ll, layers.LONLAT_DECIMALS).tolist()
        props = dict(r.get("properties") or {})
        props["name"] = str(r.get("name") or props.get("name") or f"route {i + 1}")
        feats.append(
            {
                "type": "Feature",
                "properties": props,
                "geometry": {"type": "LineString", "coordinates": coords},
                "exports": dict(r.get("exports") or {}),
            }
        )
    config = {
        "mode": "file",
        "maps": [entry],
        "layers": {
            entry["id"]: {
                "buildings": served.buildings(),
                "cells": served.cells_compact() if cells else None,
                "basemap": dict(basemap) if basemap and basemap.get("features") else None,
            }
        },
        "routes": feats,
    }
    return page_html(config, title=str(title or display_name(entry["name"])), inline=True)
