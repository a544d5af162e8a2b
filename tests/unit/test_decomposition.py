"""Tests of skyroute.decomposition.quadtree: tiling, Algorithm 1 invariants, grid(), save/load."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from helpers_bounds import leaf_boxes, leaves_meeting_geometry
from skyroute import (
    Decomposition,
    InvalidInputError,
    RiskField,
    Unit,
    decompose,
    grid,
    synthetic_city,
)
from skyroute.decomposition.decomposition_file import load_decomposition, save_decomposition


@pytest.fixture(scope="module")
def town() -> RiskField:
    return synthetic_city(size_m=300.0, n_buildings=12, seed=3)


@pytest.fixture(scope="module")
def room() -> RiskField:
    """A 40 m x 30 m room: four walls (a closed LineString) and a pillar, A = 4 I."""
    walls = shapely.LineString([(0, 0), (40, 0), (40, 30), (0, 30), (0, 0)])
    pillar = shapely.box(18, 12, 22, 18)
    return RiskField([Unit(walls, 4.0), Unit(pillar, 4.0)], extent=(0.0, 0.0, 40.0, 30.0))


@pytest.fixture(scope="module")
def town_dec(town) -> Decomposition:
    return decompose(town, min_cell_m=2.0, max_cell_m=64.0)


def _brute_locate(boxes: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(N, L) closed-square containment of every point in every leaf."""
    x, y = pts[:, 0:1], pts[:, 1:2]
    return (x >= boxes[:, 0]) & (x <= boxes[:, 2]) & (y >= boxes[:, 1]) & (y <= boxes[:, 3])


# -- tiling --------------------------------------------------------------------------


@pytest.mark.parametrize("bound", ["exact", "paper"])
def test_quadtree_leaves_tile_the_root_square(town, bound):
    dec = decompose(town, min_cell_m=2.0, bound=bound)
    # in finest units the areas are integers: the sum is exact
    assert int((dec.span**2).sum()) == 4**dec.depth
    assert float((dec.sizes**2).sum()) == pytest.approx(dec.root_size**2, rel=1e-12)
    # Morton order with disjoint ranges: together with the area, an exact tiling
    codes = dec._codes
    assert (np.diff(codes) > 0).all()
    assert (codes[:-1] + dec.span[:-1] ** 2 <= codes[1:]).all()
    assert codes[0] == 0 and codes[-1] + dec.span[-1] ** 2 == 4**dec.depth
    # the root square holds the extent
    xmin, ymin, xmax, ymax = dec.extent
    ox, oy = dec.origin
    assert ox <= xmin and oy <= ymin
    assert ox + dec.root_size >= xmax and oy + dec.root_size >= ymax


def test_every_point_of_the_root_square_is_in_exactly_one_leaf(town_dec):
    dec = town_dec
    rng = np.random.default_rng(0)
    ox, oy = dec.origin
    pts = np.column_stack([ox, oy]) + rng.uniform(0, dec.root_size, size=(20_000, 2))
    leaf = dec.locate(pts)
    assert (leaf >= 0).all()
    boxes = leaf_boxes(dec)
    b = boxes[leaf]
    assert ((pts >= b[:, :2]) & (pts <= b[:, 2:])).all()
    # brute force on a subset: exactly one half-open square holds each generic point
    sub = pts[:400]
    x, y = sub[:, 0:1], sub[:, 1:2]
    half_open = (x >= boxes[:, 0]) & (x < boxes[:, 2]) & (y >= boxes[:, 1]) & (y < boxes[:, 3])
    assert (half_open.sum(axis=1) == 1).all()
    assert np.array_equal(np.argmax(half_open, axis=1), leaf[:400])


def test_locate_on_edges_corners_and_outside(town_dec):
    dec = town_dec
    boxes = leaf_boxes(dec)
    rng = np.random.default_rng(1)
    pick = rng.choice(len(dec), 300, replace=False)
    corners = np.vstack([boxes[pick][:, [0, 1]], boxes[pick][:, [2, 3]], boxes[pick][:, [0, 3]]])
    leaf = dec.locate(corners)
    assert (leaf >= 0).all()
    closed = _brute_locate(boxes, corners)
    assert closed[np.arange(len(corners)), leaf].all()
    # (the tie rule on shared edges is exact only on a dyadic lattice: see the next test)
    ox, oy = dec.origin
    r = dec.root_size
    top_right = dec.locate(np.array([[ox + r, oy + r], [ox + r, oy + 0.5 * r], [ox, oy + r]]))
    assert (top_right >= 0).all()
    outside = np.array(
        [[ox - 1e-9, oy], [ox, oy - 1e-9], [ox + r + 1e-6, oy], [ox, oy + r + 1e-6], [1e9, 1e9]]
    )
    assert (dec.locate(outside) == -1).all()
    assert dec.locate(np.array([np.nan, 0.0])) == -1
    assert isinstance(dec.locate((ox + 1.0, oy + 1.0)), int | np.integer)


def test_locate_puts_shared_edges_in_the_leaf_above_right(room):
    dec = decompose(room, min_cell_m=0.5, extent=(0.0, 0.0, 64.0, 64.0))
    assert dec.origin == (0.0, 0.0) and dec.unit_m == 0.5
    boxes = leaf_boxes(dec)
    # lower-left corner and a point on the bottom and left edges: the leaf itself
    assert np.array_equal(dec.locate(boxes[:, [0, 1]]), np.arange(len(dec)))
    mid = 0.5 * (boxes[:, :2] + boxes[:, 2:])
    assert np.array_equal(dec.locate(np.column_stack([mid[:, 0], boxes[:, 1]])), np.arange(len(dec)))
    assert np.array_equal(dec.locate(np.column_stack([boxes[:, 0], mid[:, 1]])), np.arange(len(dec)))
    # top-right corner: the leaf itself only on the root's top-right corner
    tr = dec.locate(boxes[:, [2, 3]])
    on_root = (boxes[:, 2] == 64.0) & (boxes[:, 3] == 64.0)
    assert (tr[on_root] == np.flatnonzero(on_root)).all()
    assert (tr[~on_root] != np.flatnonzero(~on_root)).all()


def test_grid_tiles_its_cells_and_covers_the_extent(room):
    cell = 1.5
    g = grid(room, cell_m=cell)
    assert g.kind == "grid"
    assert np.all(g.sizes == cell)
    xmin, ymin, xmax, ymax = g.extent
    nx, ny = math.ceil((xmax - xmin) / cell), math.ceil((ymax - ymin) / cell)
    assert len(g) == nx * ny
    assert float((g.sizes**2).sum()) == pytest.approx(nx * ny * cell**2, rel=1e-12)
    boxes = leaf_boxes(g)
    assert boxes[:, 0].min() == xmin and boxes[:, 1].min() == ymin
    assert boxes[:, 2].max() >= xmax and boxes[:, 3].max() >= ymax
    assert boxes[:, 2].max() - cell < xmax and boxes[:, 3].max() - cell < ymax
    # no two cells overlap: distinct lower-left corners on one lattice
    assert len({(int(i), int(j)) for i, j in zip(g.ix, g.iy, strict=True)}) == len(g)
    rng = np.random.default_rng(2)
    pts = np.column_stack([rng.uniform(xmin, xmax, 10_000), rng.uniform(ymin, ymax, 10_000)])
    leaf = g.locate(pts)
    assert (leaf >= 0).all()
    b = boxes[leaf]
    assert ((pts >= b[:, :2]) & (pts <= b[:, 2:])).all()
    # inside the root square but beyond the kept cells: -1
    beyond = np.array([[xmin + 1.0, boxes[:, 3].max() + 0.5], [boxes[:, 2].max() + 0.5, ymin + 1]])
    assert (g.locate(beyond) == -1).all()


# -- Algorithm 1 invariants ----------------------------------------------------------------


@pytest.mark.parametrize("bound", ["exact", "paper"])
@pytest.mark.parametrize(("min_cell", "max_cell"), [(2.0, math.inf), (1.0, 16.0), (3.0, 3.0)])
def test_leaf_sizes_follow_algorithm_1(town, bound, min_cell, max_cell):
    dec = decompose(town, min_cell_m=min_cell, max_cell_m=max_cell, bound=bound)
    assert dec.sizes.max() <= max_cell or dec.sizes.max() <= min_cell
    finest = dec.root_size / 2**dec.depth
    assert min_cell / 2 < finest <= min_cell
    # a leaf larger than the smallest cell is in the safest zone, or inside an obstacle
    # (a zone-0 cell inside a building stops splitting, issue 12)
    big = dec.sizes > min_cell
    assert np.isin(dec.zones[big], [0, dec.safest_zone]).all()
    solid = shapely.union_all([u.geometry for u in town.units])
    for box in leaf_boxes(dec)[big & (dec.zones == 0)]:
        assert solid.contains(shapely.box(*box))
    # every zone is in range, and upper risk is the top of the zone's range
    assert dec.zones.min() >= 0 and dec.zones.max() <= dec.safest_zone
    top = np.array([1.0, 1.0, *dec.zone_bounds])
    assert np.array_equal(dec.upper_risk, top[dec.zones])


def test_custom_zone_bounds(town):
    dec = decompose(town, min_cell_m=2.0, zones=(0.5, 0.1))
    assert dec.n_zones == 4 and dec.safest_zone == 3
    assert set(np.unique(dec.zones)) <= {0, 1, 2, 3}
    assert np.array_equal(dec.upper_risk, np.array([1.0, 1.0, 0.5, 0.1])[dec.zones])


def test_stats_agree_with_the_arrays(town_dec):
    st = town_dec.stats()
    assert st["leaves"] == len(town_dec)
    assert sum(st["leaves_per_zone"].values()) == len(town_dec)
    for z, n in st["leaves_per_zone"].items():
        assert n == int((town_dec.zones == z).sum())
    assert st["total_area_m2"] == pytest.approx(town_dec.root_size**2, rel=1e-12)
    blocked = float((town_dec.sizes[town_dec.zones == 0] ** 2).sum())
    assert st["blocked_area_m2"] == pytest.approx(blocked)
    assert st["min_leaf_m"] == town_dec.sizes.min() and st["max_leaf_m"] == town_dec.sizes.max()


def test_arrays_are_read_only(town_dec):
    for name in ("ix", "iy", "level", "zones", "centers", "sizes", "upper_risk"):
        arr = getattr(town_dec, name)
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 0


def test_progress_is_reported(town):
    calls = []
    decompose(town, min_cell_m=2.0, progress=lambda done, total: calls.append((done, total)))
    assert calls and all(t == calls[0][1] for _, t in calls)
    assert [d for d, _ in calls] == list(range(1, len(calls) + 1))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"min_cell_m": 0.0}, "min_cell_m must be > 0"),
        ({"min_cell_m": -5.0}, "min_cell_m must be > 0"),
        ({"min_cell_m": math.nan}, "min_cell_m must be > 0"),
        ({"min_cell_m": 4.0, "max_cell_m": 2.0}, "max_cell_m must be >= min_cell_m"),
        ({"min_cell_m": 2.0, "zones": (0.2, 0.6)}, "strictly descending"),
        ({"min_cell_m": 2.0, "zones": (0.8, 0.8)}, "strictly descending"),
        ({"min_cell_m": 2.0, "zones": (1.2, 0.5)}, r"in \(0, 1\)"),
        ({"min_cell_m": 2.0, "zones": ()}, "at least one"),
        ({"min_cell_m": 2.0, "zones": "abc"}, "zones"),
        ({"min_cell_m": 2.0, "bound": "loose"}, "bound must be"),
        ({"min_cell_m": 2.0, "extent": (0, 0, -1, 10)}, "extent"),
        ({"min_cell_m": 2.0, "extent": (0, 0, 10)}, "extent"),
        ({"min_cell_m": 2.0, "extent": (0, 0, math.inf, 10)}, "extent"),
        ({"min_cell_m": 1e-9}, r"min_cell_m=1e-09"),  # refused by the memory estimate first
    ],
)
def test_decompose_rejects_bad_input(town, kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        decompose(town, **kwargs)


def test_grid_and_decompose_reject_a_non_field():
    with pytest.raises(InvalidInputError, match="RiskField"):
        decompose([shapely.box(0, 0, 1, 1)], min_cell_m=1.0)
    with pytest.raises(InvalidInputError, match="RiskField"):
        grid(None, cell_m=1.0)


@pytest.mark.parametrize("cell", [0.0, -1.0, math.inf, math.nan])
def test_grid_rejects_bad_cell_size(room, cell):
    with pytest.raises(InvalidInputError, match="cell_m must be > 0"):
        grid(room, cell_m=cell)


# -- grid() vs decompose() ---------------------------------------------------------------


@pytest.mark.parametrize("bound", ["exact", "paper"])
def test_grid_zones_agree_with_quadtree_at_the_same_resolution(bound):
    # a square extent of cell * 2**k: grid cells and finest quadtree leaves share one lattice
    units = [
        Unit(shapely.box(10.3, 12.1, 21.7, 19.9), 20.0),
        Unit(shapely.LineString([(35.2, 8.4), (50.9, 30.3), (44.1, 55.5)]), 8.0),
        Unit(shapely.Point(20.5, 47.25), 30.0),
    ]
    field = RiskField(units)
    ext = (0.0, 0.0, 64.0, 64.0)
    g = grid(field, cell_m=1.0, extent=ext, bound=bound)
    q = decompose(field, min_cell_m=1.0, extent=ext, bound=bound)
    assert len(g) == 64 * 64
    assert q.unit_m == g.unit_m == 1.0 and q.origin == g.origin
    finest = q.span == 1
    at = g.locate(q.centers[finest])
    assert np.array_equal(g.zones[at], q.zones[finest])
    # a larger quadtree leaf is in the safest zone; for the exact bound, so are its grid cells
    if bound == "exact":
        cell_leaf = q.locate(g.centers)
        coarse = q.span[cell_leaf] > 1
        assert np.array_equal(g.zones[coarse], q.zones[cell_leaf[coarse]])
        assert np.isin(g.zones[coarse], [0, g.safest_zone]).all()


def test_grid_zone0_cells_are_exactly_the_cells_meeting_geometry(room):
    g = grid(room, cell_m=0.75)
    meets = leaves_meeting_geometry(g, room)
    assert meets.any()
    assert np.array_equal(g.zones == 0, meets)


# save / load: tests/unit/test_build_file.py


@pytest.mark.parametrize("split", [0.1, 0.05, 0.01])
def test_split_risk_resolves_the_low_risk_band(split):
    field = synthetic_city(size_m=300.0, n_buildings=12, seed=3, repulsion=30.0)
    coarse = decompose(field, min_cell_m=1.0, split_risk=0.2)
    fine = decompose(field, min_cell_m=1.0, split_risk=split)
    assert len(fine) > len(coarse)
    # a free leaf above the smallest size has a continuous bound at most split_risk ...
    big = (fine.zones > 0) & (fine.sizes > fine.sizes.min())
    assert (fine.max_risk[big] <= split * (1 + 1e-12)).all()
    # ... and the bound still never under-estimates the sampled risk
    rng = np.random.default_rng(0)
    free = np.flatnonzero(fine.zones > 0)
    leaf = rng.choice(free, 3000)
    p = fine.centers[leaf] + (rng.uniform(-0.5, 0.5, (3000, 2)) * fine.sizes[leaf, None])
    assert (np.asarray(field.risk(p)) <= fine.max_risk[leaf] * (1 + 1e-9) + 1e-12).all()
    # the finer tree refines the coarser one: each leaf lies in a coarse leaf, zone at least as safe
    at = coarse.locate(fine.centers)
    assert (fine.sizes <= coarse.sizes[at]).all()
    assert (fine.zones >= coarse.zones[at]).all()
    assert ((fine.zones == 0) == (coarse.zones[at] == 0)).all()


def test_split_risk_at_the_lowest_zone_bound_is_algorithm_1():
    field = synthetic_city(size_m=300.0, n_buildings=12, seed=3)
    a = decompose(field, min_cell_m=2.0, split_risk=0.2)
    b = decompose(field, min_cell_m=2.0, split_risk=None)
    for name in ("ix", "iy", "level", "zones", "max_risk"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


@pytest.mark.parametrize("split", [0.0, -0.1, 0.3, 1.0, math.nan, "0.01", True])
def test_a_bad_split_risk_is_rejected(split):
    field = synthetic_city(size_m=300.0, n_buildings=5, seed=3)
    with pytest.raises(InvalidInputError, match="split_risk"):
        decompose(field, min_cell_m=2.0, split_risk=split)


def test_split_risk_survives_save_and_load(tmp_path):
    field = synthetic_city(size_m=300.0, n_buildings=5, seed=3)
    dec = decompose(field, min_cell_m=2.0, split_risk=0.02)
    save_decomposition(tmp_path / "d.npz", dec)
    back = load_decomposition(tmp_path / "d.npz")[0]
    assert back.split_risk == 0.02


def test_a_build_that_outgrows_its_memory_budget_stops_while_building():
    from skyroute._errors import ResourceLimitError
    from skyroute.decomposition.quadtree import (
        _default_extent,
        bytes_for_leaves,
        estimate_leaves,
    )

    field = synthetic_city(size_m=300.0, n_buildings=12, seed=3)
    ext = _default_extent(field, (0.8, 0.6, 0.4, 0.2))
    est = estimate_leaves(field, extent=ext, min_cell_m=1.0, stop_risk=0.01)
    full = decompose(field, min_cell_m=1.0, max_memory_bytes=None)
    assert 0 < est < len(full)  # an estimate from below
    budget = int(bytes_for_leaves(0.5 * (est + len(full))))  # passes the estimate, not the build
    with pytest.raises(ResourceLimitError, match=r"passed .* leaves .*--min-cell"):
        decompose(field, min_cell_m=1.0, max_memory_bytes=budget)
    ok = decompose(field, min_cell_m=1.0, max_memory_bytes=int(bytes_for_leaves(1.05 * len(full))))
    assert np.array_equal(ok.ix, full.ix)


def test_paper_bound_blocks_a_cell_whose_corner_touches_a_line_end():
    """Found by Hypothesis: the line ends exactly at the corner two cells share, at exactly
    n / sqrt 2 from their centres; in the field's origin-relative coordinates that distance
    came out a few ulps larger, and the paper bound freed both cells."""
    field = RiskField(
        [Unit(shapely.LineString([(8, 8.923905959589288), (8, 41)]), np.eye(2) * 2.0)], tolerance=1e-12
    )
    dec = decompose(field, extent=(0.0, 0.0, 64.0, 64.0), min_cell_m=1.0, bound="paper")
    meets = leaves_meeting_geometry(dec, field)
    corner = np.flatnonzero(meets & np.all(np.isin(leaf_boxes(dec)[:, [1, 3]], [41.0, 42.0]), axis=1))
    assert len(corner) >= 2
    assert (dec.zones[meets] == 0).all()
