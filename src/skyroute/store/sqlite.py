"""The SQLite airspace store: one file, no server (the default of ``skyroute serve``).

Writers are serialised by SQLite itself: every write transaction starts with ``BEGIN
IMMEDIATE`` (the database's one write lock, shared by every process that opens the file), so
the conflict check and the write of :meth:`~skyroute.store.base.AirspaceStore.accept` see and
change one state. The file is in WAL mode: readers never wait for the writer. Candidates come
from an R*Tree over (lon, lat, altitude, time); R*Tree keeps 32-bit boxes rounded outward, and
the exact values are checked after.
"""

from __future__ import annotations

import logging
import sqlite3
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from skyroute._errors import InvalidInputError, StoreUnavailableError
from skyroute.store.base import VOLUME_COLUMNS, AirspaceStore, FlightPlanRecord
from skyroute.store.schema import MIGRATIONS
from skyroute.store.volume import Volume4

__all__ = ["SQLiteStore"]

log = logging.getLogger(__name__)

_BUSY_TIMEOUT_MS = 30_000
_CANDIDATES = """SELECT v.plan_id, v.priority, v.off_nominal, v.outline, v.alt_lo, v.alt_hi, v.t0, v.t1
FROM volumes_rtree r JOIN volumes v ON v.id = r.id
WHERE r.maxx >= :minx AND r.minx <= :maxx AND r.maxy >= :miny AND r.miny <= :maxy
  AND r.alt_hi >= :alt_lo AND r.alt_lo <= :alt_hi AND r.t1 >= :t0 AND r.t0 <= :t1
  AND v.counted = 1 AND v.priority >= :min_priority AND v.plan_id <> :exclude"""
_INSERT = (
    f"INSERT INTO volumes ({', '.join(VOLUME_COLUMNS)}) VALUES ({', '.join(':' + c for c in VOLUME_COLUMNS)})"
)


class SQLiteStore(AirspaceStore):
    """An :class:`~skyroute.store.base.AirspaceStore` in an SQLite file.

    Parameters
    ----------
    path
        The database file (created, with its schema, if missing; its folder must exist).

    Raises
    ------
    StoreUnavailableError
        If the file cannot be opened or migrated.
    """

    backend = "sqlite"
    placeholder = ":"

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if str(path) != ":memory:" and not self.path.parent.is_dir():
            raise InvalidInputError(f"store: the folder of {str(path)!r} does not exist")
        self._local = threading.local()
        self._all: list[sqlite3.Connection] = []
        self._lock = threading.Lock()
        with self._transaction() as cur:
            cur.execute(
                "CREATE TABLE IF NOT EXISTS schema_version (version INTEGER PRIMARY KEY, applied_s REAL)"
            )
            cur.execute("SELECT coalesce(max(version), 0) FROM schema_version")
            have = int(cur.fetchone()[0])
            if have > len(MIGRATIONS["sqlite"]):
                raise StoreUnavailableError(
                    f"store {self.path}: schema version {have} is newer than this skyroute's "
                    f"({len(MIGRATIONS['sqlite'])}): upgrade skyroute",
                    backend="sqlite",
                )
            for k, statements in enumerate(MIGRATIONS["sqlite"], start=1):
                if k > have:
                    for stmt in statements:
                        cur.execute(stmt)
                    cur.execute("INSERT INTO schema_version VALUES (?, julianday('now'))", (k,))
                    log.info("store %s: schema migrated to version %d", self.path, k)

    def _conn(self) -> sqlite3.Connection:
        c = getattr(self._local, "conn", None)
        if c is None:
            try:
                c = sqlite3.connect(
                    self.path, timeout=_BUSY_TIMEOUT_MS / 1000, isolation_level=None, check_same_thread=False
                )
                c.execute("PRAGMA journal_mode=WAL")
                c.execute(f"PRAGMA busy_timeout={_BUSY_TIMEOUT_MS}")
                c.execute("PRAGMA foreign_keys=ON")
            except sqlite3.Error as exc:
                raise StoreUnavailableError(
                    f"store {self.path}: cannot open: {exc}", backend="sqlite"
                ) from exc
            self._local.conn = c
            with self._lock:
                self._all.append(c)
        return c

    @contextmanager
    def _begin(self, mode: str) -> Iterator[Any]:
        c = self._conn()
        cur = c.cursor()
        try:
            cur.execute(f"BEGIN {mode}")
        except sqlite3.Error as exc:
            raise StoreUnavailableError(f"store {self.path}: cannot begin: {exc}", backend="sqlite") from exc
        try:
            yield cur
        except sqlite3.Error as exc:
            c.rollback()
            raise StoreUnavailableError(f"store {self.path}: {exc}", backend="sqlite") from exc
        except BaseException:
            c.rollback()
            raise
        try:
            c.commit()
        except sqlite3.Error as exc:
            c.rollback()
            raise StoreUnavailableError(f"store {self.path}: commit failed: {exc}", backend="sqlite") from exc

    def _transaction(
        self,
        plan: FlightPlanRecord | None = None,
        *,
        plan_id: str | None = None,
        area: Sequence[Volume4] = (),
    ) -> Any:
        return self._begin("IMMEDIATE")  # the one write lock: covers every plan and area

    def _reader(self) -> Any:
        return self._begin("DEFERRED")

    def _candidate_sql(self) -> str:
        return _CANDIDATES

    def _insert_volume(self, cur: Any, row: dict[str, Any]) -> None:
        cur.execute(_INSERT, row)
        cur.execute(
            "INSERT INTO volumes_rtree VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (
                cur.lastrowid,
                row["minx"],
                row["maxx"],
                row["miny"],
                row["maxy"],
                row["alt_lo"],
                row["alt_hi"],
                row["t0"],
                row["t1"],
            ),
        )

    def _delete_volumes(self, cur: Any, plan_id: str) -> None:
        cur.execute(
            "DELETE FROM volumes_rtree WHERE id IN (SELECT id FROM volumes WHERE plan_id = ?)", (plan_id,)
        )
        cur.execute("DELETE FROM volumes WHERE plan_id = ?", (plan_id,))

    def close(self) -> None:
        with self._lock:
            conns, self._all = self._all, []
        for c in conns:
            c.close()
        self._local = threading.local()

    def __repr__(self) -> str:
        return f"SQLiteStore({str(self.path)!r})"
