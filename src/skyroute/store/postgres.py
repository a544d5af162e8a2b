"""The PostgreSQL airspace store (psycopg 3), shared by every replica of a service.

Accept is one ``READ COMMITTED`` transaction that first takes transaction-level advisory locks
(``pg_advisory_xact_lock``) on the area/time *cells* the plan covers: a grid of
:data:`CELL_DEG` degrees x :data:`CELL_S` seconds, each cell one 64-bit key. Two plans that
meet share a point, so they share the cell holding it: the second transaction waits until
the first commits, and its conflict query (a new snapshot per statement in ``READ
COMMITTED``) then sees the first plan. A plan covering more than :data:`MAX_CELLS` cells
takes the one global key exclusively instead; every other writer holds that key shared, so it
also excludes them all. Keys are taken in ascending order (no deadlocks). The plan's id is one
more key, so two writes of one id never interleave. :meth:`~PostgresStore.accept_planned`
(plan against the stored plans, then accept, in one transaction) locks the cells of its whole
area before it reads, so nothing can be accepted there between the read and the write.

Why locks and not ``SERIALIZABLE``: the conflict query reads index ranges, and PostgreSQL's
predicate locks on GiST pages turn concurrent accepts in one area into serialization failures
that must be retried (latency and wasted work under load); advisory locks make the waiting
explicit and never fail. An exclusion constraint cannot express the priority rule (a higher
priority plan may overlap lower ones).

Connections come from a small pool; a connection idle for a second or more is checked (an
empty query) before it is used, so a server restart is noticed before a transaction starts. A
connection that fails is dropped with every idle one, and the failure is a
:class:`~skyroute._errors.StoreUnavailableError` (the service answers 503); the next request
connects again, so the service resumes by itself when the server is back. A failure during
COMMIT leaves the outcome unknown to the caller (the 503 says "retry"; a retried upsert of the
same id is an update, so nothing is booked twice).
"""

from __future__ import annotations

import hashlib
import logging
import math
import queue
import random
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from skyroute._errors import InvalidInputError, MissingDependencyError, StoreUnavailableError
from skyroute.store.base import VOLUME_COLUMNS, AcceptResult, AirspaceStore, FlightPlanRecord
from skyroute.store.schema import MIGRATIONS
from skyroute.store.volume import Volume4

try:
    import psycopg
except ImportError as exc:  # pragma: no cover - exercised when the extra is missing
    raise MissingDependencyError(
        getattr(exc, "name", None) or "psycopg", "uss", "the PostgreSQL store"
    ) from exc

__all__ = ["CELL_DEG", "CELL_S", "LOCK_MODES", "MAX_CELLS", "PostgresStore", "area_keys", "lock_keys"]

log = logging.getLogger(__name__)

CELL_DEG = 0.01
"""Lock cell size [deg] in longitude and latitude (about 1.1 km x 0.6 km at 60 N)."""
CELL_S = 3600.0
"""Lock cell length in time [s]."""
MAX_CELLS = 256
"""A plan covering more cells than this locks the whole store (the global key, exclusively)."""
_GLOBAL_KEY = 0x5C7_0000_0001
_MIGRATION_KEY = 0x5C7_0000_0002
_CONNECT_TIMEOUT_S = 5
_PING_AFTER_S = 1.0  # [s] an idle pooled connection is checked before use after this long
_MAX_RETRIES = 50
LOCK_MODES = ("advisory", "serializable")
"""How accepts exclude each other (see :class:`PostgresStore`)."""

_CANDIDATES = """SELECT plan_id, priority, off_nominal, outline, alt_lo, alt_hi, t0, t1 FROM volumes
WHERE area && box(point(:minx, :miny), point(:maxx, :maxy))
  AND span && box(point(:t0, :alt_lo), point(:t1, :alt_hi))
  AND counted = 1 AND priority >= :min_priority AND plan_id <> :exclude"""
_INSERT = (
    f"INSERT INTO volumes ({', '.join(VOLUME_COLUMNS)}) "
    f"VALUES ({', '.join(f'%({c})s' for c in VOLUME_COLUMNS)})"
)


def _one_line(exc: BaseException) -> str:
    """libpq's message on one line (it wraps hints onto indented lines)."""
    return " ".join(str(exc).split())


def _key(*parts: object) -> int:
    h = hashlib.blake2b(repr(parts).encode(), digest_size=8).digest()
    return int.from_bytes(h, "big", signed=True)


def lock_keys(plan: FlightPlanRecord) -> tuple[list[int], bool]:
    """(sorted advisory keys of ``plan``'s cells and id, whether it takes the global key exclusively)."""
    return area_keys(plan.counted_volumes, plan.id)


def area_keys(
    volumes: Sequence[Volume4], plan_id: str, *, max_cells: int = MAX_CELLS
) -> tuple[list[int], bool]:
    """(sorted advisory keys of the cells of ``volumes`` and of ``plan_id``, whether they are more
    than ``max_cells`` cells: then only the id's key, and the global key is taken exclusively)."""
    cells: set[tuple[int, int, int]] = set()
    for v in volumes:
        x0, y0, x1, y1 = v.bbox
        e = 2e-7  # [deg] the conflict test's tolerance
        xs = range(math.floor((x0 - e) / CELL_DEG), math.floor((x1 + e) / CELL_DEG) + 1)
        ys = range(math.floor((y0 - e) / CELL_DEG), math.floor((y1 + e) / CELL_DEG) + 1)
        ts = range(math.floor(v.time_s[0] / CELL_S), math.floor(v.time_s[1] / CELL_S) + 1)
        if len(xs) * len(ys) * len(ts) + len(cells) > max_cells:
            return sorted({_key("plan", plan_id)}), True
        cells.update((x, y, t) for x in xs for y in ys for t in ts)
    return sorted({_key("cell", *c) for c in cells} | {_key("plan", plan_id)}), False


class PostgresStore(AirspaceStore):
    """An :class:`~skyroute.store.base.AirspaceStore` on a PostgreSQL server.

    Parameters
    ----------
    dsn
        A libpq connection string or ``postgresql://`` URL.
    pool_size
        Connections kept open (default 8).
    lock
        ``"advisory"`` (default: cell locks, see the module notes) or ``"serializable"``
        (``SERIALIZABLE`` transactions without locks, retried on serialization failures: the
        design the benchmark compares against).

    Raises
    ------
    StoreUnavailableError
        If the server cannot be reached or the schema cannot be migrated.
    """

    backend = "postgresql"
    placeholder = "%s"

    def __init__(self, dsn: str, *, pool_size: int = 8, lock: str = "advisory") -> None:
        if lock not in LOCK_MODES:
            raise InvalidInputError(f"lock must be one of {', '.join(LOCK_MODES)}, got {lock!r}")
        self.dsn = dsn
        self.lock = lock
        self.retries = 0  # serialization failures retried (lock="serializable")
        self._idle: queue.LifoQueue[tuple[Any, float]] = queue.LifoQueue()
        self._slots = threading.BoundedSemaphore(pool_size)
        self._held = threading.local()
        with self._begin() as cur:
            cur.execute("SELECT pg_advisory_xact_lock(%s)", (_MIGRATION_KEY,))
            cur.execute(
                "CREATE TABLE IF NOT EXISTS schema_version "
                "(version INTEGER PRIMARY KEY, applied_at TIMESTAMPTZ)"
            )
            cur.execute("SELECT coalesce(max(version), 0) FROM schema_version")
            have = int(cur.fetchone()[0])
            if have > len(MIGRATIONS["postgresql"]):
                raise StoreUnavailableError(
                    f"store {self._safe_dsn()}: schema version {have} is newer than this skyroute's "
                    f"({len(MIGRATIONS['postgresql'])}): upgrade skyroute",
                    backend="postgresql",
                )
            for k, statements in enumerate(MIGRATIONS["postgresql"], start=1):
                if k > have:
                    for stmt in statements:
                        cur.execute(stmt)
                    cur.execute("INSERT INTO schema_version VALUES (%s, now())", (k,))
                    log.info("store %s: schema migrated to version %d", self._safe_dsn(), k)
            cur.execute(
                "INSERT INTO store_settings VALUES ('lock', %s) ON CONFLICT (key) DO NOTHING", (lock,)
            )
            cur.execute("SELECT value FROM store_settings WHERE key = 'lock'")
            used = cur.fetchone()[0]
        if used != lock:
            self.close()
            raise InvalidInputError(
                f"--store {self._safe_dsn()}: this database's replicas use skyroute_lock={used}, got "
                f"{lock}: every replica must use the same design (to change it, stop them all and "
                f"UPDATE store_settings SET value = '{lock}' WHERE key = 'lock')"
            )

    def _safe_dsn(self) -> str:
        """The DSN without a password (for messages)."""
        try:
            info = psycopg.conninfo.conninfo_to_dict(self.dsn)
        except psycopg.Error:
            return "postgresql"
        return f"postgresql://{info.get('host', '')}:{info.get('port', '')}/{info.get('dbname', '')}"

    def _connect(self) -> Any:
        """An open connection: an idle one of the pool (checked with an empty query when it has been
        idle for :data:`_PING_AFTER_S` or more: the server may have restarted since), else a new one."""
        while True:
            try:
                conn, idle_since = self._idle.get_nowait()
            except queue.Empty:
                break
            if time.monotonic() - idle_since < _PING_AFTER_S:
                return conn
            try:
                conn.execute("")
                return conn
            except psycopg.Error:
                conn.close()
                self._drop_idle()  # the server went away: every idle connection is dead too
        try:
            # autocommit: transactions are the explicit BEGIN .. COMMIT of conn.transaction(), and
            # the idle check's empty query opens none
            return psycopg.connect(self.dsn, connect_timeout=_CONNECT_TIMEOUT_S, autocommit=True)
        except psycopg.Error as exc:
            raise StoreUnavailableError(
                f"store {self._safe_dsn()}: cannot connect: {_one_line(exc)}", backend="postgresql"
            ) from exc

    def _drop_idle(self) -> None:
        while True:
            try:
                self._idle.get_nowait()[0].close()
            except queue.Empty:
                return

    @contextmanager
    def _begin(
        self,
        keys: list[int] | None = None,
        *,
        exclusive: bool = False,
        serializable: bool = False,
        held: tuple[set[int], bool] | None = None,
    ) -> Iterator[Any]:
        self._held.keys = held  # what _cover finds taken (one transaction per thread at a time)
        with self._slots:
            conn = self._connect()
            ok = False
            try:
                with conn.transaction(), conn.cursor() as cur:
                    if serializable:
                        cur.execute("SET TRANSACTION ISOLATION LEVEL SERIALIZABLE")
                    if keys is not None:
                        lock = "pg_advisory_xact_lock" if exclusive else "pg_advisory_xact_lock_shared"
                        cur.execute(f"SELECT {lock}(%s)", (_GLOBAL_KEY,))
                        for k in keys:
                            cur.execute("SELECT pg_advisory_xact_lock(%s)", (k,))
                    yield cur
                ok = True
            except psycopg.errors.SerializationFailure:
                raise
            except (psycopg.OperationalError, psycopg.InterfaceError) as exc:
                self._drop_idle()  # a lost server: the idle connections are gone with it
                raise StoreUnavailableError(
                    f"store {self._safe_dsn()}: {_one_line(exc)}", backend="postgresql"
                ) from exc
            finally:
                if ok or (
                    not conn.closed and conn.info.transaction_status == psycopg.pq.TransactionStatus.IDLE
                ):
                    self._idle.put((conn, time.monotonic()))
                else:
                    conn.close()

    def _transaction(
        self,
        plan: FlightPlanRecord | None = None,
        *,
        plan_id: str | None = None,
        area: Sequence[Volume4] = (),
    ) -> Any:
        if (plan is not None or area) and self.lock == "serializable":
            return self._begin(None, serializable=True)
        if plan is not None:
            keys, exclusive = lock_keys(plan)
            return self._begin(keys, exclusive=exclusive)
        if area:
            keys, exclusive = area_keys(area, str(plan_id))
            return self._begin(keys, exclusive=exclusive, held=(set(keys), exclusive))
        if plan_id is not None:
            return self._begin([_key("plan", plan_id)])
        return self._begin([], exclusive=True)  # deletes of many plans: everyone waits

    def _cover(self, cur: Any, plan: FlightPlanRecord) -> None:
        held = getattr(self._held, "keys", None)
        if held is None or held[1]:  # SERIALIZABLE (its predicate locks cover reads), or everything
            return
        # the plan's cells not locked with the area (never for a plan inside it), one by one: the
        # global key cannot be taken exclusively while it is held shared; a deadlock with another
        # writer is detected by the server and answered as unavailable (retry)
        keys, _ = area_keys(plan.counted_volumes, plan.id, max_cells=2**31)
        missing = sorted(set(keys) - held[0])
        if missing:
            log.debug("plan %s reaches beyond its area: %d more cell locks", plan.id, len(missing))
        for k in missing:
            cur.execute("SELECT pg_advisory_xact_lock(%s)", (k,))

    def _retrying(self, attempt_once: Callable[[], AcceptResult]) -> AcceptResult:
        if self.lock != "serializable":
            return attempt_once()
        for attempt in range(_MAX_RETRIES):
            try:
                return attempt_once()
            except psycopg.errors.SerializationFailure:
                self.retries += 1
                time.sleep(random.uniform(0, 0.002 * 2 ** min(attempt, 6)))  # [s] jittered back-off
        raise StoreUnavailableError(
            f"store {self._safe_dsn()}: {_MAX_RETRIES} serialization failures in a row", backend="postgresql"
        )

    def accept(self, plan: FlightPlanRecord, *, dry_run: bool = False) -> AcceptResult:
        return self._retrying(lambda: super(PostgresStore, self).accept(plan, dry_run=dry_run))

    def accept_planned(
        self,
        area: Volume4,
        plan: Callable[[list[FlightPlanRecord]], FlightPlanRecord],
        *,
        plan_id: str,
        dry_run: bool = False,
    ) -> AcceptResult:
        return self._retrying(
            lambda: super(PostgresStore, self).accept_planned(area, plan, plan_id=plan_id, dry_run=dry_run)
        )

    def _reader(self) -> Any:
        return self._begin(None)

    def _candidate_sql(self) -> str:
        return _CANDIDATES

    def _insert_volume(self, cur: Any, row: dict[str, Any]) -> None:
        cur.execute(_INSERT, row)

    def _delete_volumes(self, cur: Any, plan_id: str) -> None:
        cur.execute("DELETE FROM volumes WHERE plan_id = %s", (plan_id,))

    def close(self) -> None:
        self._drop_idle()

    def __repr__(self) -> str:
        return f"PostgresStore({self._safe_dsn()!r})"
