"""``skyroute.decomposition.quadtree`` after its split into ``tree``, ``builder`` and ``budget``:
every name it exported before is still there, as the very object of the module it moved to."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from skyroute.decomposition import budget, builder, quadtree, tree

# the public names of quadtree.py before the split (its __all__ plus two helpers imported by name)
BEFORE_SPLIT = {
    "BYTES_PER_LEAF": budget,
    "BYTES_PER_LEAF_IMPLICIT": budget,
    "DEFAULT_MAX_MEMORY_BYTES": budget,
    "DEFAULT_SPLIT_RISK": quadtree,
    "DEFAULT_ZONES": quadtree,
    "IMPLICIT_GRAPH_MIN_LEAVES": budget,
    "Decomposition": tree,
    "decompose": quadtree,
    "estimate_leaves": budget,
    "grid": quadtree,
    "bytes_for_leaves": budget,
    "leaves_within": budget,
    "Bound": builder,
}


@pytest.mark.parametrize("name", sorted(BEFORE_SPLIT))
def test_quadtree_still_exports_the_name(name):
    home = BEFORE_SPLIT[name]
    assert getattr(quadtree, name) is getattr(home, name)


def test_quadtree_all_is_unchanged():
    assert sorted(quadtree.__all__) == sorted(
        n for n in BEFORE_SPLIT if n not in ("bytes_for_leaves", "leaves_within", "Bound")
    )
    for name in quadtree.__all__:
        assert hasattr(quadtree, name)


def test_the_build_makes_decompositions_of_the_tree_module():
    from skyroute import synthetic_city

    dec = quadtree.decompose(synthetic_city(n_buildings=3, size_m=200.0, seed=0), min_cell_m=10.0)
    assert type(dec) is tree.Decomposition
    assert type(dec).__module__ == "skyroute.decomposition.tree"


@pytest.mark.parametrize("module", [tree, builder, budget, quadtree])
def test_the_split_modules_stay_short(module):
    path = Path(module.__file__)
    assert len(path.read_text(encoding="utf-8").splitlines()) <= 700
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.FunctionDef):
            assert node.end_lineno - node.lineno < 150, f"{path.name}: {node.name} is too long"
