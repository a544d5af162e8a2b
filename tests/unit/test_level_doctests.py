"""The Examples sections of the flight-level modules run as doctests (issue 24)."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "skyroute.map.level",
    "skyroute.map.level_airspace",
    "skyroute.graph.vertical",
    "skyroute.route.level_planner",
    "skyroute.route.verify3d",
    "skyroute.export.route3d",
    "skyroute.viz.profile",
]


@pytest.mark.parametrize("name", MODULES)
def test_module_examples(name, tmp_path, monkeypatch):  # type: ignore[no-untyped-def]
    monkeypatch.chdir(tmp_path)
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"{name} has no examples"
    assert result.failed == 0
