"""The airspace store on its real backends: an SQLite file, and a throw-away PostgreSQL cluster.

Each test runs on both backends (PostgreSQL skips with the reason where no server binaries
exist). Two store objects on one database stand for two replicas of the service.
"""

from __future__ import annotations

import sqlite3
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from skyroute._errors import InvalidInputError, StoreUnavailableError
from skyroute.store import AirspaceStore, FlightPlanRecord, StoredZone, Volume4, open_store, volumes_meet
from skyroute.store.schema import SCHEMA_VERSION

pytest.importorskip("psycopg", reason="needs the uss extra (psycopg)")
from pg_helpers import PostgresCluster, pg_bin

NOW = time.time()


def square(lon: float, lat: float, w: float = 0.001) -> dict:
    return {"polygon": [(lon, lat), (lon + w, lat), (lon + w, lat + w), (lon, lat + w)]}


def plan(
    pid: str,
    lon: float,
    lat: float,
    *,
    alt=(0.0, 100.0),
    t=(0.0, 600.0),
    priority: int = 0,
    state: str = "Accepted",
    w: float = 0.001,
) -> FlightPlanRecord:
    vol = Volume4(square(lon, lat, w), alt, (NOW + t[0], NOW + t[1]))
    return FlightPlanRecord(pid, (vol,), priority=priority, state=state)


@pytest.fixture(scope="module")
def postgres() -> Iterator[PostgresCluster]:
    with PostgresCluster(pg_bin()) as pg:
        yield pg


_db_counter = iter(range(10_000))


@pytest.fixture(params=["sqlite", "postgresql", "postgresql-serializable"])
def opener(request: pytest.FixtureRequest, tmp_path: Path) -> Callable[[], AirspaceStore]:
    """Opens stores on one fresh database (call twice: two replicas)."""
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path / 'airspace.db'}"
    else:
        pg: PostgresCluster = request.getfixturevalue("postgres")
        import psycopg

        name = f"t{next(_db_counter)}"
        with psycopg.connect(pg.dsn, autocommit=True) as c:
            c.execute(f"CREATE DATABASE {name}")
        url = pg.dsn.rsplit("/", 1)[0] + f"/{name}"
        if request.param == "postgresql-serializable":
            url += "?skyroute_lock=serializable"  # the second design: SERIALIZABLE, retried
    opened: list[AirspaceStore] = []

    def open_one() -> AirspaceStore:
        opened.append(open_store(url))
        return opened[-1]

    yield open_one
    for s in opened:
        s.close()


def test_accept_follows_f3548_priority_rules(opener: Callable[[], AirspaceStore]) -> None:
    store = opener()
    assert store.accept(plan("a", 24.9, 60.1)).accepted  # nominal
    clash = store.accept(plan("b", 24.9005, 60.1005, alt=(50, 150), t=(300, 900)))
    assert not clash.accepted and [c.plan_id for c in clash.conflicts] == ["a"]  # equal priority
    assert store.accept(plan("c", 24.9005, 60.1005, priority=1)).accepted  # higher over lower
    assert not store.accept(plan("d", 24.9005, 60.1005, priority=1)).accepted  # equal to c
    assert store.accept(plan("e", 24.9, 60.1, alt=(101, 200))).accepted  # above: no conflict
    assert store.accept(plan("f", 24.9, 60.1, t=(601, 900))).accepted  # later: no conflict
    assert store.accept(plan("g", 24.903, 60.1)).accepted  # beside (1 mdeg, ~55 m, away)
    assert sorted(r.id for r in store.all_plans()) == ["a", "c", "e", "f", "g"]


def test_touching_counts_and_off_nominal_volumes_count_by_state(opener: Callable[[], AirspaceStore]) -> None:
    store = opener()
    assert store.accept(plan("a", 24.9, 60.1, t=(0, 600))).accepted
    assert not store.accept(plan("touch", 24.9, 60.1, t=(600, 700))).accepted  # closed intervals
    assert not store.accept(plan("edge", 24.901, 60.1)).accepted  # shares the edge lon = 24.901
    # a Contingent plan occupies only its off-nominal volumes
    nominal = Volume4(square(24.95, 60.1), (0, 100), (NOW, NOW + 600))
    off = Volume4(square(24.96, 60.1), (0, 100), (NOW, NOW + 600), off_nominal=True)
    assert store.accept(FlightPlanRecord("k", (nominal, off), state="Contingent")).accepted
    assert store.accept(plan("on-nominal", 24.95, 60.1)).accepted
    assert not store.accept(plan("on-off-nominal", 24.96, 60.1)).accepted


def test_update_versions_delete_frees_and_clear_area(opener: Callable[[], AirspaceStore]) -> None:
    store = opener()
    first = store.accept(plan("a", 24.9, 60.1))
    assert first.created and first.record is not None and first.record.version == 1
    moved = store.accept(plan("a", 24.9, 60.1, t=(0, 1200)))  # an update never conflicts with itself
    assert moved.accepted and not moved.created and moved.record is not None and moved.record.version == 2
    got = store.get("a")
    assert got is not None and got.version == 2 and got.volumes[0].time_s[1] == pytest.approx(NOW + 1200)
    assert not store.accept(plan("b", 24.9, 60.1, t=(900, 1000))).accepted
    assert store.delete("a") is not None and store.get("a") is None and store.delete("a") is None
    assert store.accept(plan("b", 24.9, 60.1, t=(900, 1000))).accepted  # delete frees the airspace
    assert store.accept(plan("far", 25.5, 60.5)).accepted
    area = Volume4(square(24.89, 60.09, 0.05), (-1000, 10_000), (NOW - 10, NOW + 5000))
    assert store.clear_area(area) == ["b"] and [r.id for r in store.all_plans()] == ["far"]
    hypothetical = store.accept(plan("h", 24.9, 60.1), dry_run=True)
    assert hypothetical.accepted and store.get("h") is None


def test_query_is_4d_and_zones_round_trip(opener: Callable[[], AirspaceStore]) -> None:
    store = opener()
    for i in range(20):
        assert store.accept(plan(f"p{i}", 24.9 + 0.002 * i, 60.1, t=(100 * i, 100 * i + 50))).accepted
    box = Volume4(square(24.9, 60.1, 0.0105), (0, 50), (NOW + 260, NOW + 520))
    assert [r.id for r in store.query(box)] == ["p3", "p4", "p5"]
    zone = StoredZone("helsinki", "z1", {"type": "FeatureCollection", "features": []})
    store.put_zone(zone)
    assert [z.zone_id for z in store.zones("helsinki")] == ["z1"] and store.zones("other") == []
    assert store.delete_zone("helsinki", "z1") and not store.delete_zone("helsinki", "z1")


def test_schema_is_versioned_and_reopening_migrates_nothing(opener: Callable[[], AirspaceStore]) -> None:
    a = opener()
    a.accept(plan("a", 24.9, 60.1))
    b = opener()  # a second replica: same schema, sees the plan at once
    assert b.get("a") is not None and b.count() == 1
    with b._reader() as cur:
        cur.execute("SELECT version FROM schema_version ORDER BY version")
        assert [r[0] for r in cur.fetchall()] == list(range(1, SCHEMA_VERSION + 1))


def test_two_replicas_never_both_accept_intersecting_equal_priority_plans(
    opener: Callable[[], AirspaceStore],
) -> None:
    replicas = [opener(), opener()]
    groups, per_group = 6, 8  # 8 clients race for each of 6 cells of airspace
    results: dict[str, bool] = {}
    lock = threading.Lock()

    def client(g: int, k: int) -> None:
        store = replicas[k % 2]
        r = store.accept(plan(f"g{g}-{k}", 24.9 + 0.01 * g + 0.0001 * k, 60.1, priority=0))
        with lock:
            results[f"g{g}-{k}"] = r.accepted

    threads = [threading.Thread(target=client, args=(g, k)) for g in range(groups) for k in range(per_group)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for g in range(groups):
        assert sum(results[f"g{g}-{k}"] for k in range(per_group)) == 1, results
    stored = list(replicas[0].all_plans())
    assert len(stored) == groups
    for i, p in enumerate(stored):  # an independent 4D test over everything stored
        for q in stored[i + 1 :]:
            assert not any(volumes_meet(u, v) for u in p.volumes for v in q.volumes), (p.id, q.id)


def test_bad_input_is_refused_with_the_field() -> None:
    with pytest.raises(InvalidInputError, match="time_s"):
        Volume4(square(24.9, 60.1), (0, 100), (NOW + 10, NOW))
    with pytest.raises(InvalidInputError, match="altitude_w84_m"):
        Volume4(square(24.9, 60.1), (100, 0), (NOW, NOW + 10))
    with pytest.raises(InvalidInputError, match="polygon"):
        Volume4({"polygon": [(24.9, 60.1), (24.91, 60.1)]}, (0, 100), (NOW, NOW + 10))
    with pytest.raises(InvalidInputError, match="state"):
        FlightPlanRecord("x", (Volume4(square(24.9, 60.1), (0, 1), (NOW, NOW + 1)),), state="Ended")
    with pytest.raises(InvalidInputError, match="--store"):
        open_store("mysql://nowhere")


def test_unreachable_postgres_is_store_unavailable() -> None:
    pytest.importorskip("psycopg")
    from live_helpers import free_port

    with pytest.raises(StoreUnavailableError) as info:
        open_store(f"postgresql://postgres@127.0.0.1:{free_port()}/postgres")
    assert info.value.backend == "postgresql"


def test_sqlite_file_is_a_plain_database(tmp_path: Path) -> None:
    with open_store(str(tmp_path / "a.db")) as store:
        store.accept(plan("a", 24.9, 60.1))
    with sqlite3.connect(tmp_path / "a.db") as c:
        assert c.execute("SELECT id, version FROM flight_plans").fetchall() == [("a", 1)]


def test_plan_and_accept_in_one_transaction_never_loses_a_race(opener: Callable[[], AirspaceStore]) -> None:
    """Replicas planning in one area at once: each plans from what the others stored (the read,
    the planning and the write are one transaction), so all are accepted, in distinct slots."""
    replicas = [opener(), opener()]
    slots = [24.9 + 0.002 * k for k in range(8)]  # 8 places side by side (~110 m apart)
    area = Volume4(square(24.899, 60.099, 0.02), (-1000, 10_000), (NOW - 10, NOW + 700))
    seen: dict[str, list[str]] = {}

    def planner(pid: str) -> Callable[[list[FlightPlanRecord]], FlightPlanRecord]:
        def make(stored: list[FlightPlanRecord]) -> FlightPlanRecord:
            seen[pid] = sorted(r.id for r in stored)
            taken = {round(r.volumes[0].bbox[0], 6) for r in stored}
            free = next(x for x in slots if round(x, 6) not in taken)
            time.sleep(0.05)  # [s] a planner's work: the window another replica would race into
            return plan(pid, free, 60.1)

        return make

    results: dict[str, bool] = {}

    def client(k: int) -> None:
        pid = f"flight-{k}"
        results[pid] = replicas[k % 2].accept_planned(area, planner(pid), plan_id=pid).accepted

    threads = [threading.Thread(target=client, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(results.values()), results
    stored = list(replicas[1].all_plans())
    assert len(stored) == 6 and len({p.volumes[0].bbox[0] for p in stored}) == 6
    assert sorted(len(v) for v in seen.values())[-1] >= 5, seen  # the last one saw the five others
    for i, p in enumerate(stored):
        for q in stored[i + 1 :]:
            assert not any(volumes_meet(u, v) for u in p.volumes for v in q.volumes), (p.id, q.id)


def test_plan_and_accept_checks_the_plan_made(opener: Callable[[], AirspaceStore]) -> None:
    store = opener()
    assert store.accept(plan("a", 24.9, 60.1)).accepted
    area = Volume4(square(24.89, 60.09, 0.05), (-1000, 10_000), (NOW - 10, NOW + 5000))
    clash = store.accept_planned(area, lambda stored: plan("b", 24.9, 60.1), plan_id="b")
    assert not clash.accepted and [c.plan_id for c in clash.conflicts] == ["a"]  # checked as accept
    beyond = store.accept_planned(area, lambda stored: plan("far", 25.7, 60.7), plan_id="far")
    assert beyond.accepted and store.get("far") is not None  # beyond the area: locked too, stored
    with pytest.raises(InvalidInputError, match="'c'"):
        store.accept_planned(area, lambda stored: plan("other", 24.95, 60.1), plan_id="c")
    with pytest.raises(ZeroDivisionError):  # the planner's error rolls back and propagates
        store.accept_planned(area, lambda stored: 1 // 0, plan_id="d")  # type: ignore[arg-type, return-value]
    assert sorted(r.id for r in store.all_plans()) == ["a", "far"]


def test_postgres_restart_fails_cleanly_keeps_what_was_accepted_and_resumes() -> None:
    with PostgresCluster(pg_bin()) as pg:
        store = open_store(pg.dsn)
        assert store.accept(plan("before", 24.9, 60.1)).accepted
        pg.stop()
        with pytest.raises(StoreUnavailableError) as info:
            store.accept(plan("while-down", 24.95, 60.1))
        assert info.value.backend == "postgresql"
        with pytest.raises(StoreUnavailableError):
            store.get("before")
        pg.start()
        assert store.get("before") is not None, "nothing accepted is lost"
        assert store.accept(plan("after", 24.95, 60.1)).accepted, "resumes without reopening the store"
        assert store.get("while-down") is None
        pg.stop()  # a restart while the store is idle: its pooled connections are dead
        pg.start()
        time.sleep(1.1)  # [s] idle connections are checked (an empty query) after a second idle
        assert store.get("after") is not None, "a stale pooled connection is never used"
        store.close()


def test_replicas_must_share_the_locking_design(postgres: PostgresCluster) -> None:
    import psycopg

    with psycopg.connect(postgres.dsn, autocommit=True) as c:
        c.execute("CREATE DATABASE mixed_locks")
    url = postgres.dsn.rsplit("/", 1)[0] + "/mixed_locks"
    with open_store(url):
        with pytest.raises(InvalidInputError, match="skyroute_lock=advisory"):
            open_store(url + "?skyroute_lock=serializable")  # would not exclude the advisory replica
        with open_store(url) as again:
            assert again.count() == 0


def test_an_older_schema_is_migrated_and_a_newer_one_refused(tmp_path: Path) -> None:
    from skyroute.store.schema import MIGRATIONS

    db = tmp_path / "v1.db"
    with sqlite3.connect(db) as c:  # a store written by the first release: migration 1 only
        c.execute("CREATE TABLE schema_version (version INTEGER PRIMARY KEY, applied_s REAL)")
        for stmt in MIGRATIONS["sqlite"][0]:
            c.execute(stmt)
        c.execute("INSERT INTO schema_version VALUES (1, 0)")
    with open_store(str(db)) as store:
        assert store.accept(plan("a", 24.9, 60.1)).accepted
    with sqlite3.connect(db) as c:
        assert [r[0] for r in c.execute("SELECT version FROM schema_version ORDER BY 1")] == [1, 2]
        c.execute("INSERT INTO schema_version VALUES (99, 0)")
    with pytest.raises(StoreUnavailableError, match="newer"):
        open_store(str(db))
