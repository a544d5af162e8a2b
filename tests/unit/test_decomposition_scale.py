"""Issue 12 (metro scale): the depth-first build, the interior stop, the compact graph.

Everything is compared with the implementations as they were before the change
(``tests/reference_decomposition.py``): the free leaves, their zones and bounds,
the adjacency and the routes must be identical; only zone-0 cells that lie inside
an obstacle stop splitting.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from helpers_bounds import EXTENT, leaf_boxes, random_fields
from reference_decomposition import reference_adjacency, reference_decompose
from skyroute import Planner, RiskField, Unit, decompose, grid, synthetic_city
from skyroute.decomposition.quadtree import _default_extent
from skyroute.graph import adjacency, edge_weights

_ZONES = (0.8, 0.6, 0.4, 0.2)


def _maps() -> dict[str, tuple[RiskField, dict]]:
    aniso = np.array([[60.0, 25.0], [25.0, 30.0]])
    walls = shapely.LineString([(0, 0), (40, 0), (40, 30), (0, 30), (0, 0)])
    holed = shapely.Polygon(
        [(5, 5), (35, 5), (35, 25), (5, 25)], holes=[[(12, 10), (28, 10), (28, 20), (12, 20)]]
    )
    return {
        "town exact": (synthetic_city(size_m=400.0, n_buildings=30, seed=3, repulsion=100.0), {}),
        "town paper": (
            synthetic_city(size_m=400.0, n_buildings=30, seed=3, repulsion=100.0),
            {"bound": "paper"},
        ),
        "anisotropic": (synthetic_city(size_m=300.0, n_buildings=15, seed=5, repulsion=aniso), {}),
        "max cell + zones": (
            synthetic_city(size_m=300.0, n_buildings=20, seed=7),
            {"max_cell_m": 16.0, "zones": (0.5, 0.1)},
        ),
        "room": (
            RiskField(
                [Unit(walls, 4.0), Unit(holed, 9.0), Unit(shapely.Point(20, 15), 2.0)],
                extent=(-2.0, -2.0, 42.0, 32.0),
            ),
            {"min_cell_m": 0.5},
        ),
    }


MAPS = _maps()


def _same_free_leaves(new, ref) -> None:
    fn, fr = new.zones > 0, ref.zones > 0
    for name in ("ix", "iy", "level", "zones"):
        assert np.array_equal(
            getattr(new, name)[fn].astype(np.int64), getattr(ref, name)[fr].astype(np.int64)
        ), name
    assert np.array_equal(new.risk_m[fn], ref.risk_m[fr])  # bit for bit
    assert (new.depth, new.origin, new.root_size) == (ref.depth, ref.origin, ref.root_size)


def _check_zone0_cover(new, ref, field: RiskField) -> None:
    """New zone-0 leaves cover exactly the old ones; the larger ones lie inside an obstacle."""
    at = new.locate(ref.centers[ref.zones == 0])
    assert (at >= 0).all() and (new.zones[at] == 0).all()
    assert int((new.span[new.zones == 0].astype(np.int64) ** 2).sum()) == int(
        (ref.span[ref.zones == 0].astype(np.int64) ** 2).sum()
    )
    solid = shapely.union_all(
        [u.geometry for u in field.units if u.geometry.geom_type in ("Polygon", "MultiPolygon")]
    )
    big = (new.zones == 0) & (new.level < new.depth)
    for box in leaf_boxes(new)[big]:
        assert solid.contains(shapely.box(*box))


@pytest.mark.parametrize("name", list(MAPS))
def test_free_leaves_are_identical_to_the_full_split(name):
    field, opts = MAPS[name]
    kw = {"min_cell_m": 2.0, **opts}
    ext = _default_extent(field, tuple(kw.get("zones", _ZONES)))
    new = decompose(field, **kw)
    ref = reference_decompose(field, extent=ext, **kw)
    _same_free_leaves(new, ref)
    _check_zone0_cover(new, ref, field)
    assert len(new) <= len(ref)


def test_interior_cells_stop_splitting():
    field = MAPS["town exact"][0]
    new = decompose(field, min_cell_m=1.0)
    ref = reference_decompose(field, extent=_default_extent(field, _ZONES), min_cell_m=1.0)
    z_new, z_ref = int((new.zones == 0).sum()), int((ref.zones == 0).sum())
    assert z_new < z_ref / 2  # most obstacle leaves were inside buildings
    # locate still reports the obstacle everywhere inside a building
    rng = np.random.default_rng(1)
    for unit in field.units[:10]:
        b = unit.geometry
        x0, y0, x1, y1 = b.bounds
        pts = rng.uniform([x0, y0], [x1, y1], (300, 2))
        pts = pts[shapely.contains_xy(b, pts[:, 0], pts[:, 1])]
        assert len(pts) and (new.zones[new.locate(pts)] == 0).all()


def test_grid_is_unchanged():
    field = MAPS["town exact"][0]
    ext = _default_extent(field, _ZONES)
    new = grid(field, cell_m=4.0)
    ref = reference_decompose(field, extent=ext, min_cell_m=4.0, uniform=True)
    for name in ("ix", "iy", "level", "zones", "risk_m"):
        assert np.array_equal(getattr(new, name).astype(np.float64), getattr(ref, name).astype(np.float64)), (
            name
        )


@pytest.mark.parametrize("threads", [1, 3])
def test_the_result_does_not_depend_on_the_thread_count(threads):
    field = MAPS["town exact"][0]
    a = decompose(field, min_cell_m=1.0, threads=threads)
    b = decompose(field, min_cell_m=1.0)
    for name in ("ix", "iy", "level", "zones", "risk_m"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_derived_arrays_match_their_numpy_definitions():
    from skyroute.decomposition.morton import morton_encode

    dec = decompose(MAPS["anisotropic"][0], min_cell_m=1.0)
    span = np.left_shift(np.int64(1), dec.depth - dec.level.astype(np.int64))
    assert np.array_equal(dec.span, span)
    unit = dec.unit_m
    cx = dec.origin[0] + (dec.ix.astype(np.int64) + 0.5 * span) * unit
    cy = dec.origin[1] + (dec.iy.astype(np.int64) + 0.5 * span) * unit
    assert np.array_equal(dec.centers, np.column_stack([cx, cy]))  # bit for bit
    assert np.array_equal(dec.codes, morton_encode(dec.ix.astype(np.int64), dec.iy.astype(np.int64)))
    assert np.array_equal(dec.sizes, span * unit)
    top = np.array([1.0, 1.0, *dec.zone_bounds])
    assert np.array_equal(dec.upper_risk, top[dec.zones])


def test_leaf_arrays_are_compact():
    dec = decompose(MAPS["town exact"][0], min_cell_m=2.0)
    assert (dec.ix.dtype, dec.iy.dtype, dec.level.dtype, dec.zones.dtype) == (
        np.int32,
        np.int32,
        np.int8,
        np.int8,
    )
    adj = adjacency(dec)
    assert adj.indices.dtype == np.int32 and adj.indptr.dtype == np.int64


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    field=random_fields(), bound=st.sampled_from(["exact", "paper"]), cell=st.sampled_from([0.5, 1.0, 2.0])
)
def test_random_fields_match_the_reference(field, bound, cell):
    new = decompose(field, extent=EXTENT, min_cell_m=cell, bound=bound)
    ref = reference_decompose(field, extent=EXTENT, min_cell_m=cell, bound=bound)
    _same_free_leaves(new, ref)
    _check_zone0_cover(new, ref, field)
    ip, ind = reference_adjacency(ref)
    _same_adjacency(new, ref, adjacency(new), ip, ind)


# -- graph ---------------------------------------------------------------------------------


def _same_adjacency(new, ref, adj, ref_indptr, ref_indices) -> None:
    """Edge sets equal once leaves are matched by position (free leaves keep their order)."""
    fn, fr = np.flatnonzero(new.zones > 0), np.flatnonzero(ref.zones > 0)
    to_new = np.full(len(ref), -1)
    to_new[fr] = fn
    rows_ref = np.repeat(np.arange(len(ref)), np.diff(ref_indptr))
    rows_new = np.repeat(np.arange(len(new)), np.diff(adj.indptr))
    a = np.column_stack([to_new[rows_ref], to_new[ref_indices]])
    b = np.column_stack([rows_new, adj.indices.astype(np.int64)])
    assert np.array_equal(a, b)  # same edges, same order within each row


@pytest.mark.parametrize("name", ["town exact", "town paper", "room"])
def test_adjacency_matches_the_reference(name):
    field, opts = MAPS[name]
    kw = {"min_cell_m": 2.0, **opts}
    new = decompose(field, **kw)
    ref = reference_decompose(field, extent=_default_extent(field, _ZONES), **kw)
    _same_adjacency(new, ref, adjacency(new), *reference_adjacency(ref))
    # on the same leaves (full split) the kernel gives the reference arrays exactly
    ip, ind = reference_adjacency(ref)
    adj_ref = adjacency(ref)
    assert np.array_equal(adj_ref.indptr, ip) and np.array_equal(adj_ref.indices, ind)


def test_grid_adjacency_matches_the_reference():
    g = grid(MAPS["town exact"][0], cell_m=4.0)
    ip, ind = reference_adjacency(g)
    adj = adjacency(g)
    assert np.array_equal(adj.indptr, ip) and np.array_equal(adj.indices, ind)


def test_on_the_fly_weights_are_the_stored_weights_bit_for_bit():
    dec = decompose(MAPS["anisotropic"][0], min_cell_m=1.0)
    planner = Planner(dec)
    adj = planner.adjacency
    rows = np.repeat(np.arange(len(dec)), np.diff(adj.indptr))
    c = dec.centers
    numpy_w = planner.scale[adj.indices] * np.hypot(*(c[rows] - c[adj.indices]).T)
    assert np.array_equal(edge_weights(dec, adj, planner.scale), numpy_w)
    # and the search over on-the-fly weights finds what a search over stored weights finds
    from skyroute.graph.astar import astar
    from skyroute.graph.cost import EdgeCost
    from skyroute.graph.leaf_graph import LeafGraph

    rng = np.random.default_rng(3)
    free = np.flatnonzero(dec.zones > 0)
    paper = EdgeCost(planner.scale, form="paper", h_scale=1.4)
    stored = LeafGraph.from_decomposition(dec, adj, weights=numpy_w)
    computed = LeafGraph.from_decomposition(dec, adj)
    for s, g in rng.choice(free, (15, 2)):
        p1, c1, e1 = astar(stored, s, g, cost=paper)
        p2, c2, e2 = astar(computed, s, g, cost=paper)
        assert np.array_equal(p1, p2) and c1 == c2 and e1 == e2


def test_stored_and_computed_weights_give_the_same_routes():
    dec = decompose(MAPS["town exact"][0], min_cell_m=2.0)
    stored, computed = Planner(dec, store_weights=True), Planner(dec, store_weights=False)
    assert "weights" in stored.__dict__ and "weights" not in computed.__dict__
    rng = np.random.default_rng(2)
    pts = rng.uniform(10, 390, (80, 2))
    pts = pts[dec.zones[dec.locate(pts)] > 0]
    for a, b in zip(pts[0::2], pts[1::2], strict=False):
        r1, r2 = stored.plan(a, b), computed.plan(a, b)
        assert np.array_equal(r1.waypoints, r2.waypoints)
        assert r1.cost == r2.cost and r1.expanded == r2.expanded
    assert "weights" not in computed.__dict__  # the search never built them


@pytest.mark.parametrize("name", ["town exact", "anisotropic", "max cell + zones"])
def test_routes_are_identical_to_the_full_split(name):
    field, opts = MAPS[name]
    kw = {"min_cell_m": 2.0, **opts}
    new = decompose(field, **kw)
    ref = reference_decompose(field, extent=_default_extent(field, tuple(kw.get("zones", _ZONES))), **kw)
    pn, pr = Planner(new), Planner(ref)
    rng = np.random.default_rng(11)
    xmin, ymin, xmax, ymax = new.extent
    pts = rng.uniform([xmin, ymin], [xmax, ymax], (400, 2))
    pts = pts[new.zones[new.locate(pts)] > 0]
    n = 0
    for a, b in zip(pts[0::2], pts[1::2], strict=False):
        for snap in (None, 25.0):
            ra, rb = pn.plan(a, b, snap_m=snap), pr.plan(a, b, snap_m=snap)
            assert np.array_equal(ra.waypoints, rb.waypoints)
            assert ra.cost == rb.cost and ra.expanded == rb.expanded
            assert np.array_equal(leaf_boxes(new)[ra.cells], leaf_boxes(ref)[rb.cells])
            n += 1
    assert n >= 40
    # endpoints inside a building snap to the same point
    inside = np.array(shapely.get_coordinates(field.units[0].geometry.centroid))[0]
    assert np.array_equal(
        pn.plan(inside, pts[0], snap_m=500.0).waypoints, pr.plan(inside, pts[0], snap_m=500.0).waypoints
    )


def test_weighted_search_is_within_its_bound():
    field = MAPS["town exact"][0]
    planner = Planner(decompose(field, min_cell_m=1.0))
    rng = np.random.default_rng(5)
    dec = planner.decomposition
    pts = rng.uniform(10, 390, (200, 2))
    pts = pts[dec.zones[dec.locate(pts)] > 0]
    fewer = 0
    for a, b in zip(pts[0::2], pts[1::2], strict=False):
        exact = planner.plan(a, b, smooth=False)
        fast = planner.plan(a, b, smooth=False, suboptimality=0.2)
        assert exact.cost <= fast.cost <= 1.2 * exact.cost * (1 + 1e-12)
        fewer += fast.expanded <= exact.expanded
    assert fewer >= 0.8 * (len(pts) // 2)


@pytest.mark.parametrize("bad", [-0.1, math.nan, math.inf, "0.2"])
def test_plan_rejects_a_bad_suboptimality(bad):
    planner = Planner(decompose(MAPS["room"][0], min_cell_m=1.0))
    with pytest.raises(ValueError, match="suboptimality"):
        planner.plan((1.0, 1.0), (39.0, 29.0), suboptimality=bad)


def test_shared_city_matches_the_reference():
    """A real map (Marina Bay, 50 m): the same free leaves and adjacency."""
    import os
    from pathlib import Path

    from skyroute.map import load_city

    root = (
        os.environ.get("SKYROUTE_SHARED_DATA")
        or Path(__file__).resolve().parents[3] / "shared" / "data" / "cities"
    )
    path = Path(root) / "marina_bay.geojson"
    if not path.exists():
        pytest.skip(f"shared city data {path} is absent (set SKYROUTE_SHARED_DATA to its folder)")
    city = load_city(path, altitude_m=50.0, radius_m=400.0)
    new = decompose(city.field, min_cell_m=2.0)
    ref = reference_decompose(city.field, extent=_default_extent(city.field, _ZONES), min_cell_m=2.0)
    _same_free_leaves(new, ref)
    _same_adjacency(new, ref, adjacency(new), *reference_adjacency(ref))


@pytest.mark.parametrize("cost", ["objective", "paper"])
def test_implicit_graph_search_equals_the_csr_search(cost):
    """A planner that stores no edges (metro maps) returns the same routes, bit for bit."""
    dec = decompose(MAPS["town exact"][0], min_cell_m=2.0)
    csr, imp = Planner(dec, cost=cost, graph="csr"), Planner(dec, cost=cost, graph="implicit")
    assert "implicit graph" in repr(imp)
    rng = np.random.default_rng(11)
    pts = rng.uniform(5, 395, (80, 2))
    pts = pts[dec.zones[dec.locate(pts)] > 0]
    n = 0
    for a, b in zip(pts[0::2], pts[1::2], strict=False):
        for sub in (0.0, 0.5):
            ra, rb = csr.plan(a, b, suboptimality=sub), imp.plan(a, b, suboptimality=sub)
            assert np.array_equal(ra.cells, rb.cells) and ra.cost == rb.cost and ra.expanded == rb.expanded
            assert np.array_equal(ra.waypoints, rb.waypoints)
            n += 1
    assert n >= 40
    # the CSR arrays are still there on demand, equal to the stored graph's
    assert np.array_equal(imp.adjacency.indices, csr.adjacency.indices)
    with pytest.raises(ValueError, match="store_weights"):
        Planner(dec, graph="implicit", store_weights=True)
    with pytest.raises(ValueError, match="graph"):
        Planner(dec, graph="sparse")
