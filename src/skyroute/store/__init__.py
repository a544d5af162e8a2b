"""The airspace store: flight plans, their operational intents' 4D volumes, and zones.

One interface (:class:`AirspaceStore`), two backends: :class:`~skyroute.store.sqlite.SQLiteStore`
(a file; the default) and :class:`~skyroute.store.postgres.PostgresStore` (PostgreSQL through
psycopg 3, ``pip install 'skyroute[uss]'``), shared by every replica of a service.
:func:`open_store` opens either from a URL (``sqlite:///path.db``, ``postgresql://...``).
Accepting a plan is one transaction that checks F3548 strategic conflicts and writes
(:meth:`AirspaceStore.accept`).
"""

from __future__ import annotations

from pathlib import Path

from skyroute._errors import InvalidInputError
from skyroute.store.base import AcceptResult, AirspaceStore, FlightPlanRecord, StoredConflict, StoredZone
from skyroute.store.volume import Volume4, format_rfc3339, parse_time, parse_volumes, volumes_meet

__all__ = [
    "AcceptResult",
    "AirspaceStore",
    "FlightPlanRecord",
    "StoredConflict",
    "StoredZone",
    "Volume4",
    "format_rfc3339",
    "open_store",
    "parse_time",
    "parse_volumes",
    "volumes_meet",
]


def open_store(url: str) -> AirspaceStore:
    """The store at ``url``: ``sqlite:///relative.db``, ``sqlite:////abs/path.db``, a plain file
    path (SQLite), or ``postgresql://user@host:port/db`` (``postgres://`` too; the extra query
    parameter ``skyroute_lock=serializable`` picks the SERIALIZABLE design instead of advisory
    locks, :class:`~skyroute.store.postgres.PostgresStore`).

    Raises
    ------
    InvalidInputError
        For a URL of another scheme.
    StoreUnavailableError
        If the database cannot be opened or migrated.
    MissingDependencyError
        For a PostgreSQL URL without psycopg installed (the ``uss`` extra).

    Examples
    --------
    >>> import tempfile, os
    >>> with tempfile.TemporaryDirectory() as d:
    ...     with open_store(f"sqlite:///{d}/airspace.db") as store:
    ...         store.count()
    0
    >>> open_store("mysql://x")
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: --store: 'sqlite:///PATH' or 'postgresql://...' expected, got 'mysql://x'
    """
    if not isinstance(url, str) or not url:
        raise InvalidInputError(f"--store: a URL expected, got {url!r}")
    if url.startswith(("postgresql://", "postgres://")):
        from skyroute.store.postgres import PostgresStore

        base, _, query = url.partition("?")
        params = [p for p in query.split("&") if p]
        lock = [p.split("=", 1)[1] for p in params if p.startswith("skyroute_lock=")]
        rest = "&".join(p for p in params if not p.startswith("skyroute_lock="))
        return PostgresStore(base + (f"?{rest}" if rest else ""), lock=lock[-1] if lock else "advisory")
    if url.startswith("sqlite:///"):
        path = url[len("sqlite:///") :]
    elif "://" in url:
        raise InvalidInputError(f"--store: 'sqlite:///PATH' or 'postgresql://...' expected, got {url!r}")
    else:
        path = url
    from skyroute.store.sqlite import SQLiteStore

    return SQLiteStore(Path(path))
