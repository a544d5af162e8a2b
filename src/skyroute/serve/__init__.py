"""The planning service and the web planner page.

- :mod:`skyroute.serve.catalog`: :class:`ServedMap` (a map, its decomposition,
  verified planning in WGS84 lon/lat) and :class:`MapCatalog`.
- :mod:`skyroute.serve.app`: :func:`create_app`, the FastAPI application
  (needs the ``serve`` extra: ``pip install 'skyroute[serve]'``), built from
  :mod:`skyroute.serve.routes` (one router per resource: ``ops``, ``maps``,
  ``routes``, ``zones``), :mod:`skyroute.serve.schemas` (request bodies),
  :mod:`skyroute.serve.deps` (the catalogue, settings, metrics and planning pool,
  injected with ``Depends``), :mod:`skyroute.serve.guard` (API key, body limit,
  request metrics), :mod:`skyroute.serve.handlers` and
  :mod:`skyroute.serve.responses` (problem details and response bodies).
- the web planner page it shows at ``/`` and its static files are :mod:`skyroute.web`
  (shared with ``skyroute view``); ``skyroute.serve.page`` and ``skyroute.serve.layers``
  are deprecated aliases of :mod:`skyroute.web.page` and :mod:`skyroute.web.layers`.
- :mod:`skyroute.serve.zones`: live no-fly zones of a served map
  (:class:`LiveZones` on :class:`~skyroute.airspace.LiveAirspace`, immutable
  airspace views, :class:`ZoneStore` shared by the service's processes).
- :mod:`skyroute.serve.limits`, :mod:`skyroute.serve.metrics`,
  :mod:`skyroute.serve.problem`: request limits, Prometheus metrics and
  RFC 9457 problem details.

Importing this package does not import FastAPI; :func:`create_app` does.
"""

from __future__ import annotations

from typing import Any

from skyroute.serve.catalog import MapCatalog, PlannedRoute, ServedMap
from skyroute.serve.limits import ServiceLimits
from skyroute.serve.zones import LiveZones, ZoneStore

__all__ = ["LiveZones", "MapCatalog", "PlannedRoute", "ServedMap", "ServiceLimits", "ZoneStore", "create_app"]


def __getattr__(name: str) -> Any:
    if name == "create_app":
        from skyroute.serve.app import create_app

        return create_app
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
