"""Incremental updates equal full rebuilds: leaves, zones, risk bounds and the leaf graph.

The arbiter of the live airspace (issue 13): random fields, random sequences of
unit additions and removals, every state compared with a full rebuild.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import skyroute
from skyroute.airspace import LiveAirspace, Volume, Zone
from skyroute.decomposition.update import update_decomposition
from skyroute.field import RiskField, Unit
from skyroute.graph.adjacency import adjacency
from skyroute.graph.update import patch_adjacency
from skyroute.map.geozone_file import circle_polygon

ARRAYS = ("ix", "iy", "level", "zones", "risk_m")
EXTENT = (0.0, 0.0, 320.0, 320.0)
ORIGIN = (160.0, 160.0)


def assert_same(dec, adj, full, full_adj, where=""):
    assert len(dec) == len(full), where
    for name in ARRAYS:
        a, b = getattr(dec, name), getattr(full, name)
        assert np.array_equal(a, b), f"{where}: {name} differs at {np.flatnonzero(a != b)[:5]}"
    for name in ("span", "centers", "codes"):  # per-leaf geometry (the patch may make it itself)
        assert np.array_equal(getattr(dec, name), getattr(full, name)), f"{where}: {name} differs"
    assert np.array_equal(adj.indptr, full_adj.indptr), where
    assert np.array_equal(adj.indices, full_adj.indices), where


@st.composite
def unit_strategy(draw):
    x = draw(st.floats(-20, 340))
    y = draw(st.floats(-20, 340))
    a = draw(st.sampled_from([4.0, 20.0, 150.0, ((30.0, 12.0), (12.0, 10.0))]))
    kind = draw(st.sampled_from(["circle", "box", "point", "line", "ellipse"]))
    r = draw(st.floats(2.0, 70.0))
    if kind == "ellipse":  # exact ellipse units (the ellipse table, no segments)
        t = draw(st.floats(0.0, math.pi))
        b = draw(st.floats(1.0, 40.0))
        rot = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
        return Unit.ellipse((x, y), rot @ np.diag([r, b]), np.asarray(a, dtype=float))
    if kind == "circle":
        g = shapely.Point(x, y).buffer(r, quad_segs=draw(st.integers(2, 8)))
    elif kind == "box":
        g = shapely.box(x, y, x + r, y + draw(st.floats(1.0, 40.0)))
    elif kind == "point":
        g = shapely.Point(x, y)
    else:
        g = shapely.LineString([(x, y), (x + r, y + draw(st.floats(-30, 30)))])
    return Unit(g, np.asarray(a, dtype=float))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10_000),
    n_buildings=st.integers(1, 25),
    extra=st.lists(unit_strategy(), min_size=1, max_size=5),
    ops=st.lists(st.integers(0, 1_000), min_size=1, max_size=8),
    min_cell_m=st.sampled_from([2.0, 3.0, 5.0]),
    max_cell_m=st.sampled_from([math.inf, 40.0]),
    bound=st.sampled_from(["exact", "paper"]),
    threads=st.sampled_from([1, 2, 3]),
)
def test_random_adds_and_removes_equal_full_rebuilds(
    seed, n_buildings, extra, ops, min_cell_m, max_cell_m, bound, threads
):
    base = skyroute.synthetic_city(n_buildings=n_buildings, size_m=320, seed=seed)
    static = list(base.units)
    opts = {"extent": EXTENT, "min_cell_m": min_cell_m, "max_cell_m": max_cell_m, "bound": bound}
    active: list[int] = []
    field = RiskField(static, extent=EXTENT, origin=ORIGIN)
    dec = skyroute.decompose(field, **opts)
    adj = adjacency(dec)
    for step, op in enumerate(ops):
        inactive = [i for i in range(len(extra)) if i not in active]
        if active and (op % 3 == 0 or not inactive):
            j = op % len(active)
            old_field = field
            active.pop(j)
            field = RiskField(static + [extra[i] for i in active], extent=EXTENT, origin=ORIGIN)
            patch = update_decomposition(dec, field, removed=len(static) + j, old_field=old_field)
        else:
            active.append(inactive[op % len(inactive)])
            field = RiskField(static + [extra[i] for i in active], extent=EXTENT, origin=ORIGIN)
            patch = update_decomposition(dec, field, added=len(field) - 1, threads=threads)
        adj = patch_adjacency(adj, patch, threads=threads)
        dec = patch.decomposition
        full = skyroute.decompose(field, **opts)
        assert_same(dec, adj, full, adjacency(full), f"step {step}")
        # the patch says what it replaced: the other leaves are the old ones, in order
        assert (np.diff(patch.kept[patch.kept >= 0]) > 0).all()


def test_removing_restores_the_previous_build_exactly():
    base = skyroute.synthetic_city(n_buildings=20, size_m=320, seed=4)
    field0 = RiskField(list(base.units), extent=EXTENT, origin=ORIGIN)
    dec0 = skyroute.decompose(field0, min_cell_m=2.0, extent=EXTENT)
    adj0 = adjacency(dec0)
    zone = Unit(shapely.Point(150, 170).buffer(60, quad_segs=16), 20.0)
    field1 = RiskField([*base.units, zone], extent=EXTENT, origin=ORIGIN)
    p1 = update_decomposition(dec0, field1, added=len(field1) - 1)
    assert len(p1.added) > 0  # the zone changed the tree
    p2 = update_decomposition(p1.decomposition, field0, removed=len(field1) - 1, old_field=field1)
    assert_same(p2.decomposition, patch_adjacency(patch_adjacency(adj0, p1), p2), dec0, adj0, "restore")


@pytest.mark.parametrize("threads", [2, 3, 7])
def test_an_addition_does_not_depend_on_the_thread_count(threads):
    """Cut into Morton windows for the threads, an addition equals the one-thread one (and a rebuild)."""
    base = skyroute.synthetic_city(n_buildings=30, size_m=320, seed=11)
    field0 = RiskField(list(base.units), extent=EXTENT, origin=ORIGIN)
    dec0 = skyroute.decompose(field0, min_cell_m=2.0, extent=EXTENT)
    adj0 = adjacency(dec0)
    zone = Unit(shapely.Point(170, 150).buffer(90, quad_segs=16), 20.0)  # 64 segments: many windows
    field1 = RiskField([*base.units, zone], extent=EXTENT, origin=ORIGIN)
    one = update_decomposition(dec0, field1, added=len(field1) - 1, threads=1)
    many = update_decomposition(dec0, field1, added=len(field1) - 1, threads=threads)
    full = skyroute.decompose(field1, min_cell_m=2.0, extent=EXTENT)
    adj = patch_adjacency(adj0, many, threads=threads)
    assert_same(many.decomposition, adj, full, adjacency(full), f"{threads} threads")
    for name in ("kept", "added", "risk_changed", "regions"):
        assert np.array_equal(getattr(one, name), getattr(many, name)), name


def _zone(rng, city, i):
    lon, lat = city.center
    k = 111_320.0
    dx, dy = rng.uniform(-320, 320, 2)
    zlon, zlat = lon + dx / (k * math.cos(math.radians(lat))), lat + dy / k
    r = float(rng.uniform(5, 90))
    restriction = str(rng.choice(["PROHIBITED", "REQ_AUTHORISATION", "CONDITIONAL"]))
    if rng.random() < 0.6:
        vol = Volume(circle_polygon(zlon, zlat, r), circle=(zlon, zlat, r))
    else:
        vol = Volume(shapely.box(zlon, zlat, zlon + r / 40_000, zlat + r / k))
    return Zone(f"Z{i}", restriction, (vol,))


def test_live_airspace_hundred_random_updates_on_a_small_map():
    """100 random adds/removes on the embedded map: identical to a full rebuild at every step."""
    city = skyroute.load_city(skyroute.default_map_path(), altitude_m=20.0, radius_m=350.0)
    live = LiveAirspace(city, min_cell_m=4.0, at="2026-12-20T10:00Z", authorisations={"Z5", "Z9", "Z12"})
    rng = np.random.default_rng(2026)
    n = 0
    for step in range(100):
        if live.zones and rng.random() < 0.45:
            live.remove(live.zones[int(rng.integers(len(live.zones)))].identifier)
        else:
            live.add(_zone(rng, city, n))
            n += 1
        assert live.last_update.mode in ("patch", "none")
        dec, adj = live.rebuild()
        assert_same(live.decomposition, live.adjacency, dec, adj, f"step {step}")
    assert n > 40


@pytest.mark.parametrize("bound", ["exact", "paper"])
def test_time_switches_patch_to_the_same_state(bound):
    city = skyroute.load_city(skyroute.default_map_path(), altitude_m=20.0, radius_m=300.0)
    rng = np.random.default_rng(7)
    zones = []
    for i in range(6):
        z = _zone(rng, city, i)
        start = f"2026-12-20T{8 + i:02d}:00Z"
        zones.append(
            Zone(
                z.identifier,
                z.restriction,
                z.volumes,
                (
                    skyroute.airspace.TimePeriod(
                        start=skyroute.airspace.parse_time(start),
                        end=skyroute.airspace.parse_time("2026-12-20T18:00Z"),
                    ),
                ),
            )
        )
    live = LiveAirspace(city, zones=zones, min_cell_m=4.0, bound=bound, at="2026-12-20T07:00Z")
    assert live.active == ()
    for hour, expected in [(9, 2), (12, 5), (20, 0), (13, 6)]:
        switched = live.set_time(f"2026-12-20T{hour:02d}:00Z")
        assert len(live.active) == expected, (hour, switched)
        dec, adj = live.rebuild()
        assert_same(live.decomposition, live.adjacency, dec, adj, f"{hour}:00")
