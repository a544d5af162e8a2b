"""The airspace store's schema, as ordered migrations per SQL dialect.

A store records the schema it holds in ``schema_version`` (one row per migration applied);
opening a store applies the missing migrations in order, in one transaction (on PostgreSQL
under an advisory lock, so replicas starting together migrate once). Migrations are only ever
appended: a released one is never edited.

Tables (both dialects):

- ``flight_plans``: id, priority, state (F3548), usage_state (InterUSS), owner, manager,
  version, document (the request as submitted, JSON), updated_s.
- ``volumes``: one row per 4D volume: plan_id, ordinal, off_nominal, counted (occupies
  airspace in the plan's state), priority, the outline's bounding box (minx, maxx, miny, maxy:
  lon/lat degrees), alt_lo, alt_hi (W84 metres), t0, t1 (seconds since the epoch, UTC), the
  outline (JSON).
- ``zones``: map_id, zone_id, document (JSON), updated_s.
- ``store_settings`` (migration 2): key, value; ``lock`` records the PostgreSQL locking design
  the replicas use (every replica must use the same one).

4D index: SQLite, an R*Tree virtual table ``volumes_rtree`` over (x, y, altitude, time);
PostgreSQL, a GiST index over two boxes: (lon, lat) and (time, altitude).
"""

from __future__ import annotations

__all__ = ["MIGRATIONS", "SCHEMA_VERSION"]

_PLANS = """CREATE TABLE flight_plans (
    id TEXT PRIMARY KEY, priority INTEGER NOT NULL, state TEXT NOT NULL, usage_state TEXT NOT NULL,
    owner TEXT NOT NULL, manager TEXT NOT NULL, version INTEGER NOT NULL, document TEXT,
    updated_s DOUBLE PRECISION NOT NULL)"""
_ZONES = """CREATE TABLE zones (
    map_id TEXT NOT NULL, zone_id TEXT NOT NULL, document TEXT NOT NULL,
    updated_s DOUBLE PRECISION NOT NULL, PRIMARY KEY (map_id, zone_id))"""
_SETTINGS = "CREATE TABLE store_settings (key TEXT PRIMARY KEY, value TEXT NOT NULL)"
_VOLUME_COLS = """plan_id TEXT NOT NULL REFERENCES flight_plans (id) ON DELETE CASCADE,
    ordinal INTEGER NOT NULL, off_nominal SMALLINT NOT NULL, counted SMALLINT NOT NULL,
    priority INTEGER NOT NULL,
    minx DOUBLE PRECISION NOT NULL, maxx DOUBLE PRECISION NOT NULL,
    miny DOUBLE PRECISION NOT NULL, maxy DOUBLE PRECISION NOT NULL,
    alt_lo DOUBLE PRECISION NOT NULL, alt_hi DOUBLE PRECISION NOT NULL,
    t0 DOUBLE PRECISION NOT NULL, t1 DOUBLE PRECISION NOT NULL, outline TEXT NOT NULL"""

MIGRATIONS: dict[str, tuple[tuple[str, ...], ...]] = {
    "sqlite": (
        (
            _PLANS,
            f"CREATE TABLE volumes (id INTEGER PRIMARY KEY, {_VOLUME_COLS})",
            "CREATE INDEX volumes_plan ON volumes (plan_id)",
            "CREATE VIRTUAL TABLE volumes_rtree USING rtree "
            "(id, minx, maxx, miny, maxy, alt_lo, alt_hi, t0, t1)",
            _ZONES,
        ),
        (_SETTINGS,),
    ),
    "postgresql": (
        (
            _PLANS,
            f"""CREATE TABLE volumes (id BIGSERIAL PRIMARY KEY, {_VOLUME_COLS},
                area BOX GENERATED ALWAYS AS (box(point(minx, miny), point(maxx, maxy))) STORED,
                span BOX GENERATED ALWAYS AS (box(point(t0, alt_lo), point(t1, alt_hi))) STORED)""",
            "CREATE INDEX volumes_plan ON volumes (plan_id)",
            "CREATE INDEX volumes_4d ON volumes USING gist (area, span)",
            _ZONES,
        ),
        (_SETTINGS,),
    ),
}
"""Per dialect, the migrations in order; migration ``k`` (1-based) is a tuple of statements."""

SCHEMA_VERSION = 2
"""The schema version this release writes (the number of migrations)."""

assert all(len(m) == SCHEMA_VERSION for m in MIGRATIONS.values())
