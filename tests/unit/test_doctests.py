"""The Examples sections of the public API run as doctests."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "skyroute.field.risk_field",
    "skyroute.field.synthetic",
    "skyroute.decomposition",
    "skyroute.planner",
    "skyroute.projection",
    "skyroute.city",
    "skyroute.io.rgeojson",
    "skyroute.io.geojson",
    "skyroute.io.route_export",
    "skyroute.baselines.apf",
]


@pytest.mark.parametrize("name", MODULES)
def test_module_examples(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"
