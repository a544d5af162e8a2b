"""The web planner page and its map layers, shared by the service and ``skyroute view``.

- :mod:`skyroute.web.page`: the page (plain HTML + JavaScript over the vendored MapLibre GL
  JS, BSD-3-Clause, under ``static/vendor/maplibre-gl`` with its licence), linked to
  ``/static`` by the service (:mod:`skyroute.serve`) or inlined into one self-contained file
  (:mod:`skyroute.viz.html`).
- :mod:`skyroute.web.layers`: the page's map layers as GeoJSON / JSON (buildings, cells,
  legends, map facts) and :class:`~skyroute.web.layers.MapLayers`, one map's layers.

Needs no web framework; sits above ``route`` and below ``serve`` and ``viz``.
"""

from __future__ import annotations

from skyroute.web.layers import MapLayers
from skyroute.web.page import STATIC_DIR, file_page, service_page

__all__ = ["STATIC_DIR", "MapLayers", "file_page", "service_page"]
