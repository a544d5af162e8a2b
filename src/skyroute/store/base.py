"""The airspace store's interface: flight plans, their 4D volumes, zones; accept = one transaction.

:class:`AirspaceStore` is what the service and the planner talk to; the SQLite
(:mod:`skyroute.store.sqlite`) and PostgreSQL (:mod:`skyroute.store.postgres`) backends differ
only in how they open connections, lock and index. The strategic-conflict rule (ASTM F3548-21
SCD0035 / SCD0040): a plan may not meet, in space and time, a counted volume of another plan of
equal or higher priority; it may meet lower-priority ones. :meth:`AirspaceStore.accept` checks
that rule and writes the plan in one transaction, after the backend has made sure that no other
transaction can accept a plan meeting this one meanwhile (SQLite: ``BEGIN IMMEDIATE``, the
database's single writer lock; PostgreSQL: transaction-level advisory locks on the area/time
cells the plan covers). Two replicas can therefore never both accept intersecting plans of
equal priority.

Candidates come from the 4D index (outline bounding box x altitude x time, SQL); the exact
test (:func:`~skyroute.store.volume.volumes_meet`) runs on what it returns.
"""

from __future__ import annotations

import json
import logging
import re
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from typing import Any

from skyroute._errors import InvalidInputError
from skyroute.airspace.intent import COUNTED_VOLUMES
from skyroute.store.volume import Volume4

__all__ = [
    "PRIORITY_RANGE",
    "VOLUME_COLUMNS",
    "AcceptResult",
    "AirspaceStore",
    "FlightPlanRecord",
    "StoredConflict",
    "StoredZone",
]

log = logging.getLogger(__name__)

VOLUME_COLUMNS = (
    "plan_id", "ordinal", "off_nominal", "counted", "priority",
    "minx", "maxx", "miny", "maxy", "alt_lo", "alt_hi", "t0", "t1", "outline",
)  # fmt: skip
"""The columns of a ``volumes`` row (lon/lat degrees, W84 metres, seconds since the epoch)."""
PRIORITY_RANGE = (-(2**31), 2**31 - 1)
"""The priorities a store keeps (a 32-bit integer column)."""
_NAMED = re.compile(r"(?<!:):([a-z_][a-z0-9_]*)")


@dataclass(frozen=True)
class FlightPlanRecord:
    """A flight plan as stored: its id, F3548 fields and volumes.

    Attributes
    ----------
    id
        The flight plan id (also its operational intent's id here).
    volumes
        Its 4D volumes (nominal and off-nominal: :attr:`Volume4.off_nominal`).
    priority
        F3548 priority (higher wins), default 0.
    state
        F3548 ``OperationalIntentState`` (``Accepted``, ``Activated``, ``Nonconforming``, ``Contingent``).
    usage_state
        InterUSS ``BasicFlightPlanInformationUsageState`` (``Planned``, ``InUse``).
    owner, manager
        Who submitted it (the token's subject) and the managing USS.
    version
        1 for a new plan, +1 on each accepted update (set by the store).
    document
        The request as submitted (JSON), for ``as_planned``.
    updated_s
        When the store last wrote it [s since the epoch] (set by the store).
    """

    id: str
    volumes: tuple[Volume4, ...]
    priority: int = 0
    state: str = "Accepted"
    usage_state: str = "Planned"
    owner: str = ""
    manager: str = "skyroute"
    version: int = 0
    document: Mapping[str, Any] | None = None
    updated_s: float = 0.0

    def __post_init__(self) -> None:
        problems = []
        if not isinstance(self.id, str) or not 1 <= len(self.id) <= 200:
            problems.append(f"id: a string of 1 to 200 characters expected, got {self.id!r}")
        if self.state not in COUNTED_VOLUMES:
            problems.append(f"state: one of {', '.join(COUNTED_VOLUMES)} expected, got {self.state!r}")
        if not isinstance(self.priority, int) or isinstance(self.priority, bool):
            problems.append(f"priority: an integer expected, got {self.priority!r}")
        elif not PRIORITY_RANGE[0] <= self.priority <= PRIORITY_RANGE[1]:
            problems.append(
                f"priority: an integer in {PRIORITY_RANGE[0]}..{PRIORITY_RANGE[1]} expected, "
                f"got {self.priority!r}"
            )
        vols = tuple(self.volumes)
        if not vols or not all(isinstance(v, Volume4) for v in vols):
            problems.append("volumes: at least one Volume4 expected")
        if problems:
            raise InvalidInputError(f"invalid flight plan {self.id!r}", problems=problems)
        object.__setattr__(self, "volumes", vols)

    def counted(self, volume: Volume4) -> bool:
        """Does ``volume`` occupy airspace in this plan's state (F3548: nominal and/or off-nominal)?"""
        return ("off_nominal_volumes" if volume.off_nominal else "volumes") in COUNTED_VOLUMES[self.state]

    @property
    def counted_volumes(self) -> tuple[Volume4, ...]:
        return tuple(v for v in self.volumes if self.counted(v))

    def to_intent(self) -> dict[str, Any]:
        """The plan as an F3548 ``OperationalIntent`` JSON (``reference`` + ``details``)."""
        t0 = min(v.time_s[0] for v in self.volumes)
        t1 = max(v.time_s[1] for v in self.volumes)
        from skyroute.store.volume import format_rfc3339

        return {
            "reference": {
                "id": self.id,
                "manager": self.manager,
                "uss_availability": "Normal",
                "version": self.version,
                "state": self.state,
                "ovn": f"{self.id}.{self.version}",
                "time_start": {"value": format_rfc3339(t0), "format": "RFC3339"},
                "time_end": {"value": format_rfc3339(t1), "format": "RFC3339"},
                "uss_base_url": "https://skyroute.invalid",
                "subscription_id": "00000000-0000-4000-8000-000000000000",
            },
            "details": {
                "volumes": [v.to_f3548() for v in self.volumes if not v.off_nominal],
                "off_nominal_volumes": [v.to_f3548() for v in self.volumes if v.off_nominal],
                "priority": self.priority,
            },
        }


@dataclass(frozen=True)
class StoredConflict:
    """A counted volume of a stored plan (of equal or higher priority) that a new plan meets."""

    plan_id: str
    priority: int
    volume: Volume4
    own_volume: int  # index of the new plan's volume it meets

    def describe(self) -> str:
        return f"flight plan {self.plan_id!r} (priority {self.priority}) meets volume {self.own_volume}"


@dataclass(frozen=True)
class AcceptResult:
    """What :meth:`AirspaceStore.accept` did: accepted (and stored, unless a dry run) or not, and why."""

    accepted: bool
    record: FlightPlanRecord | None
    conflicts: tuple[StoredConflict, ...] = ()
    created: bool = False


@dataclass(frozen=True)
class StoredZone:
    """A zone document kept for a map (GeoJSON, ED-269 or ED-318 JSON, as the service reads them)."""

    map_id: str
    zone_id: str
    document: Mapping[str, Any]
    updated_s: float = field(default=0.0)


class AirspaceStore(ABC):
    """Flight plans, their volumes and zones, shared by every replica of a service.

    Backends implement the connection, locking and index parts (the underscored abstract
    methods); the rules live here, once. All methods are thread-safe; each runs in its own
    transaction. Database failures raise :class:`~skyroute._errors.StoreUnavailableError`.
    """

    backend: str = "abstract"
    placeholder: str = ":"

    # --- what a backend provides ---------------------------------------------------------
    @abstractmethod
    def _transaction(
        self,
        plan: FlightPlanRecord | None = None,
        *,
        plan_id: str | None = None,
        area: Sequence[Volume4] = (),
    ) -> AbstractContextManager[Any]:
        """A cursor in a write transaction (committed on success, rolled back on error); with
        ``plan``, no other transaction can accept a plan meeting it, or write the same id, until
        this one ends; with ``plan_id``, none can write that id; with ``area`` (and ``plan_id``),
        none can accept a plan meeting any of its volumes or write that id."""

    def _cover(self, cur: Any, plan: FlightPlanRecord) -> None:
        """Inside a transaction opened with ``area``: make sure ``plan`` is covered as if the
        transaction had been opened with it (a backend that locks less than everything takes
        the locks still missing)."""
        return None  # a backend whose write transactions exclude each other entirely

    @abstractmethod
    def _reader(self) -> AbstractContextManager[Any]:
        """A cursor for reads (a consistent snapshot)."""

    @abstractmethod
    def _candidate_sql(self) -> str:
        """SQL returning ``plan_id, priority, off_nominal, outline, alt_lo, alt_hi, t0, t1`` of the
        counted volumes meeting a 4D box; parameters: minx, maxx, miny, maxy, alt_lo, alt_hi, t0, t1,
        min_priority, exclude_plan_id."""

    @abstractmethod
    def _insert_volume(self, cur: Any, row: dict[str, Any]) -> None:
        """Insert one volumes row (:data:`VOLUME_COLUMNS`) and its index entry."""

    @abstractmethod
    def _delete_volumes(self, cur: Any, plan_id: str) -> None:
        """Delete a plan's volume rows and their index entries."""

    @abstractmethod
    def close(self) -> None:
        """Release the connections."""

    # --- the rules -------------------------------------------------------------------------
    def _sql(self, text: str) -> str:
        """``text`` with ``:name`` parameters in the driver's style (SQLite's own; ``%(name)s``)."""
        return text if self.placeholder == ":" else _NAMED.sub(r"%(\1)s", text)

    def _candidates(
        self, cur: Any, v: Volume4, *, min_priority: int | None, exclude: str | None
    ) -> list[tuple[str, int, Volume4]]:
        (x0, y0, x1, y1), (a0, a1), (t0, t1) = v.bbox, v.altitude_w84_m, v.time_s
        e = 2e-7  # [deg] outlines within 1 cm may meet
        params = {
            "minx": x0 - e, "maxx": x1 + e, "miny": y0 - e, "maxy": y1 + e, "alt_lo": a0, "alt_hi": a1,
            "t0": t0, "t1": t1, "min_priority": -(2**62) if min_priority is None else min_priority,
            "exclude": exclude or "",
        }  # fmt: skip
        cur.execute(self._sql(self._candidate_sql()), params)
        out = []
        for pid, prio, off, outline, lo, hi, s, t in cur.fetchall():
            if hi < a0 or lo > a1 or t < t0 or s > t1:  # an index may round its boxes outward
                continue
            out.append((pid, int(prio), _volume(outline, lo, hi, s, t, off)))
        return out

    def conflicts(self, plan: FlightPlanRecord, cur: Any = None) -> list[StoredConflict]:
        """Counted volumes of other stored plans, of priority >= ``plan.priority``, that ``plan`` meets."""
        if cur is None:
            with self._reader() as c:
                return self.conflicts(plan, c)
        from skyroute.store.volume import volumes_meet

        out = []
        for k, own in enumerate(plan.counted_volumes):
            for pid, prio, other in self._candidates(cur, own, min_priority=plan.priority, exclude=plan.id):
                if volumes_meet(own, other):
                    out.append(StoredConflict(pid, prio, other, k))
        return out

    def accept(self, plan: FlightPlanRecord, *, dry_run: bool = False) -> AcceptResult:
        """Check ``plan`` against the stored plans and, if nothing of equal or higher priority
        meets it, store it (replacing a plan of the same id, version + 1): one transaction.

        Parameters
        ----------
        plan
            The plan (its ``version`` and ``updated_s`` are set by the store).
        dry_run
            Check only (InterUSS ``Hypothetical``): nothing is written.

        Returns
        -------
        AcceptResult
            ``accepted`` and the stored record, or the conflicts that refused it.
        """
        with self._transaction(plan) as cur:
            return self._accept_in(cur, plan, dry_run=dry_run)

    def accept_planned(
        self,
        area: Volume4,
        plan: Callable[[list[FlightPlanRecord]], FlightPlanRecord],
        *,
        plan_id: str,
        dry_run: bool = False,
    ) -> AcceptResult:
        """Plan against the stored plans meeting ``area``, then accept the plan made: one transaction.

        The transaction first makes sure no other one can accept a plan meeting ``area`` (or
        write ``plan_id``) until it ends, reads the stored plans meeting ``area``'s 4D box, hands
        them to ``plan`` and checks and writes the record it returns as :meth:`accept` does. No
        other replica can take the airspace between the read and the write. ``plan`` runs with
        that lock held (keep it short), and may run again when the backend retries the
        transaction (``SERIALIZABLE``); its errors roll the transaction back and propagate.

        Parameters
        ----------
        area
            The 4D box the plan will lie in (lon/lat outline, W84 altitudes, UTC times): what is
            read and locked. A plan reaching beyond it is still checked exactly; the backend
            then locks the rest as well.
        plan
            Makes the record from the stored plans (any priority); its id must be ``plan_id``.
        plan_id
            The id of the plan to be stored.
        dry_run
            Check only: nothing is written.

        Returns
        -------
        AcceptResult
            As :meth:`accept`.

        Raises
        ------
        InvalidInputError
            If ``plan`` returns a record of another id.
        StoreUnavailableError
            If the database fails.
        """
        with self._transaction(plan_id=plan_id, area=(area,)) as cur:
            stored = self._query(cur, area, min_priority=None)
            record = plan(stored)
            if not isinstance(record, FlightPlanRecord) or record.id != plan_id:
                raise InvalidInputError(f"the plan made must be a FlightPlanRecord of id {plan_id!r}")
            self._cover(cur, record)
            return self._accept_in(cur, record, dry_run=dry_run)

    def _accept_in(self, cur: Any, plan: FlightPlanRecord, *, dry_run: bool) -> AcceptResult:
        conflicts = self.conflicts(plan, cur)
        if conflicts:
            return AcceptResult(False, None, tuple(conflicts))
        cur.execute(self._sql("SELECT version FROM flight_plans WHERE id = :id"), {"id": plan.id})
        old = cur.fetchone()
        version = (int(old[0]) if old else 0) + 1
        now = time.time()
        stored = _replace(plan, version=version, updated_s=now)
        if dry_run:
            return AcceptResult(True, stored, (), created=old is None)
        if old is not None:
            self._delete_volumes(cur, plan.id)
            cur.execute(self._sql("DELETE FROM flight_plans WHERE id = :id"), {"id": plan.id})
        cur.execute(
            self._sql(
                "INSERT INTO flight_plans (id, priority, state, usage_state, owner, manager, "
                "version, document, updated_s) VALUES (:id, :priority, :state, :usage_state, :owner, "
                ":manager, :version, :document, :updated_s)"
            ),
            {
                "id": plan.id,
                "priority": plan.priority,
                "state": plan.state,
                "usage_state": plan.usage_state,
                "owner": plan.owner,
                "manager": plan.manager,
                "version": version,
                "updated_s": now,
                "document": json.dumps(plan.document) if plan.document is not None else None,
            },
        )
        for k, v in enumerate(plan.volumes):
            (x0, y0, x1, y1), (a0, a1), (t0, t1) = v.bbox, v.altitude_w84_m, v.time_s
            vrow = (plan.id, k, int(v.off_nominal), int(plan.counted(v)), plan.priority,
                   x0, x1, y0, y1, a0, a1, t0, t1, v.outline_json())  # fmt: skip
            self._insert_volume(cur, dict(zip(VOLUME_COLUMNS, vrow, strict=True)))
        return AcceptResult(True, stored, (), created=old is None)

    def get(self, plan_id: str) -> FlightPlanRecord | None:
        """The stored plan ``plan_id``, or None."""
        with self._reader() as cur:
            return self._get(cur, plan_id)

    def _get(self, cur: Any, plan_id: str) -> FlightPlanRecord | None:
        cur.execute(
            self._sql(
                "SELECT id, priority, state, usage_state, owner, manager, version, document, updated_s "
                "FROM flight_plans WHERE id = :id"
            ),
            {"id": plan_id},
        )
        row = cur.fetchone()
        if row is None:
            return None
        cur.execute(
            self._sql(
                "SELECT off_nominal, outline, alt_lo, alt_hi, t0, t1 FROM volumes WHERE plan_id = :id "
                "ORDER BY ordinal"
            ),
            {"id": plan_id},
        )
        vols = tuple(_volume(o, lo, hi, s, t, off) for off, o, lo, hi, s, t in cur.fetchall())
        return _record(row, vols)

    def delete(self, plan_id: str) -> FlightPlanRecord | None:
        """Remove plan ``plan_id``; the record it had, or None if there was none."""
        with self._transaction(plan_id=plan_id) as cur:
            old = self._get(cur, plan_id)
            if old is not None:
                self._delete_volumes(cur, plan_id)
                cur.execute(self._sql("DELETE FROM flight_plans WHERE id = :id"), {"id": plan_id})
            return old

    def query(self, area: Volume4, *, min_priority: int | None = None) -> list[FlightPlanRecord]:
        """The stored plans with a counted volume meeting ``area``'s 4D box (bbox x altitude x time)."""
        with self._reader() as cur:
            return self._query(cur, area, min_priority=min_priority)

    def _query(self, cur: Any, area: Volume4, *, min_priority: int | None) -> list[FlightPlanRecord]:
        hits = self._candidates(cur, area, min_priority=min_priority, exclude=None)
        ids = sorted({pid for pid, _, _ in hits})
        return [r for r in (self._get(cur, i) for i in ids) if r is not None]

    def clear_area(self, area: Volume4) -> list[str]:
        """Delete every plan with a volume meeting ``area`` (exactly); the ids deleted."""
        from skyroute.store.volume import volumes_meet

        with self._transaction() as cur:
            hits = self._candidates(cur, area, min_priority=None, exclude=None)
            ids = sorted({pid for pid, _, v in hits if volumes_meet(area, v)})
            for pid in ids:
                self._delete_volumes(cur, pid)
                cur.execute(self._sql("DELETE FROM flight_plans WHERE id = :id"), {"id": pid})
            return ids

    def count(self) -> int:
        """Number of stored plans."""
        with self._reader() as cur:
            cur.execute("SELECT count(*) FROM flight_plans")
            return int(cur.fetchone()[0])

    def all_plans(self) -> Iterator[FlightPlanRecord]:
        """Every stored plan (for audits and exports)."""
        with self._reader() as cur:
            cur.execute("SELECT id FROM flight_plans ORDER BY id")
            ids = [r[0] for r in cur.fetchall()]
            records = [self._get(cur, i) for i in ids]
        yield from (r for r in records if r is not None)

    # --- zones -----------------------------------------------------------------------------
    def put_zone(self, zone: StoredZone) -> None:
        """Store (or replace) a zone document of a map."""
        with self._transaction() as cur:
            key = {"map_id": zone.map_id, "zone_id": zone.zone_id}
            cur.execute(self._sql("DELETE FROM zones WHERE map_id = :map_id AND zone_id = :zone_id"), key)
            cur.execute(
                self._sql(
                    "INSERT INTO zones (map_id, zone_id, document, updated_s) "
                    "VALUES (:map_id, :zone_id, :document, :updated_s)"
                ),
                {**key, "document": json.dumps(zone.document), "updated_s": time.time()},
            )

    def delete_zone(self, map_id: str, zone_id: str) -> bool:
        """Remove a zone; True if it was there."""
        with self._transaction() as cur:
            cur.execute(
                self._sql("DELETE FROM zones WHERE map_id = :map_id AND zone_id = :zone_id"),
                {"map_id": map_id, "zone_id": zone_id},
            )
            return bool(cur.rowcount)

    def zones(self, map_id: str) -> list[StoredZone]:
        """The zone documents of a map, by id."""
        with self._reader() as cur:
            cur.execute(
                self._sql(
                    "SELECT zone_id, document, updated_s FROM zones WHERE map_id = :map_id ORDER BY zone_id"
                ),
                {"map_id": map_id},
            )
            return [StoredZone(map_id, z, json.loads(d), float(u)) for z, d, u in cur.fetchall()]

    def __enter__(self) -> AirspaceStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _volume(outline: str, lo: float, hi: float, t0: float, t1: float, off: Any) -> Volume4:
    o = json.loads(outline)
    return Volume4(o, (float(lo), float(hi)), (float(t0), float(t1)), off_nominal=bool(off))


def _record(row: Sequence[Any], vols: tuple[Volume4, ...]) -> FlightPlanRecord:
    pid, prio, state, usage, owner, manager, version, doc, updated = row
    if isinstance(doc, str):
        doc = json.loads(doc)
    return FlightPlanRecord(
        pid,
        vols,
        priority=int(prio),
        state=state,
        usage_state=usage,
        owner=owner,
        manager=manager,
        version=int(version),
        document=doc,
        updated_s=float(updated),
    )


def _replace(plan: FlightPlanRecord, **changes: Any) -> FlightPlanRecord:
    from dataclasses import replace

    return replace(plan, **changes)
