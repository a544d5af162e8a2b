"""Infrastructure every stage uses, knowing nothing of maps or fields.

- :mod:`~skyroute.common.validate`: numbers, points and waypoint arrays;
- :mod:`~skyroute.common.atomic`: atomic file writes (a failed write never
  leaves a partial or clobbered output);
- :mod:`~skyroute.common.geojson`: the one strict GeoJSON parser (JSON value
  checks, geometries, features, problems collected with their paths) that the
  field readers build on;
- :mod:`~skyroute.common.pool`: worker threads shared by short parallel steps.
"""

__all__: list[str] = []
