"""The service's routers, one module per resource.

- :mod:`~skyroute.serve.routes.ops`: ``/healthz``, ``/metrics`` and the web planner page at ``/``.
- :mod:`~skyroute.serve.routes.maps`: ``/v1/maps``, a map's buildings and cells.
- :mod:`~skyroute.serve.routes.routes`: route planning, one route or a batch.
- :mod:`~skyroute.serve.routes.zones`: a map's live no-fly zones.

Each module holds an ``APIRouter`` named ``router`` that
:func:`~skyroute.serve.app.create_app` includes; the endpoints take what they
need from :mod:`skyroute.serve.deps`.
"""
