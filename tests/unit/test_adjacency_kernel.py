"""Issue 12: the compiled adjacency kernel gives exactly the arrays of the previous probe-and-sort code."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from reference_decomposition import reference_adjacency
from skyroute import RiskField, Unit, decompose, grid, synthetic_city
from skyroute.graph import adjacency


def _maps():
    walls = shapely.LineString([(0, 0), (40, 0), (40, 30), (0, 30), (0, 0)])
    holed = shapely.Polygon(
        [(5, 5), (35, 5), (35, 25), (5, 25)], holes=[[(12, 10), (28, 10), (28, 20), (12, 20)]]
    )
    room = RiskField([Unit(walls, 4.0), Unit(holed, 9.0)], extent=(-2.0, -2.0, 42.0, 32.0))
    town = synthetic_city(size_m=400.0, n_buildings=30, seed=3, repulsion=100.0)
    aniso = synthetic_city(
        size_m=300.0, n_buildings=15, seed=5, repulsion=np.array([[60.0, 25.0], [25.0, 30.0]])
    )
    return {
        "town exact": lambda: decompose(town, min_cell_m=2.0),
        "town paper": lambda: decompose(town, min_cell_m=2.0, bound="paper"),
        "town algorithm 1": lambda: decompose(town, min_cell_m=2.0, split_risk=None),
        "anisotropic max cell": lambda: decompose(aniso, min_cell_m=1.0, max_cell_m=16.0),
        "room": lambda: decompose(room, min_cell_m=0.5),
        "grid": lambda: grid(town, cell_m=4.0),
    }


MAPS = _maps()


@pytest.mark.parametrize("name", list(MAPS))
def test_adjacency_kernel_matches_the_reference(name):
    dec = MAPS[name]()
    ip, ind = reference_adjacency(dec)
    adj = adjacency(dec)
    assert adj.indices.dtype == np.int32 and adj.indptr.dtype == np.int64
    assert np.array_equal(adj.indptr, ip)
    assert np.array_equal(adj.indices, ind)  # same edges, same order within each row
    assert adj.nbytes == adj.indptr.nbytes + adj.indices.nbytes
    # and the probe helpers the incremental patches use (skyroute.graph.update) agree
    from skyroute.graph.adjacency import edge_keys, from_keys, probe_edges

    n = len(dec)
    ref = from_keys(edge_keys(*probe_edges(dec, np.arange(n, dtype=np.int64)), n), n)
    assert np.array_equal(ref.indptr, adj.indptr) and np.array_equal(ref.indices, adj.indices)
