"""The Examples sections of the public API run as doctests."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "skyroute.field.risk_field",
    "skyroute.field.synthetic",
    "skyroute.decomposition.quadtree",
    "skyroute.route.planner",
    "skyroute.route.checked",
    "skyroute.graph.leaf_graph",
    "skyroute.graph.cost",
    "skyroute.graph.astar",
    "skyroute.map.projection",
    "skyroute.map.load",
    "skyroute.map.embedded",
    "skyroute.map.repair",
    "skyroute.field.rgeojson",
    "skyroute.field.geojson",
    "skyroute.export.writer",
    "skyroute.export.mission",
    "skyroute.export.geojson",
    "skyroute.export.kml",
    "skyroute.export.gpx",
    "skyroute.export.reader",
    "skyroute.baselines.apf",
    "skyroute.viz.style",
    "skyroute.viz.figures",
    "skyroute.viz.field_plot",
    "skyroute.viz.decomposition_plot",
    "skyroute.viz.route_plot",
    "skyroute.web.layers",
    "skyroute.web.airspace",
    "skyroute.serve.limits",
    "skyroute.serve.metrics",
    "skyroute.serve.problem",
    "skyroute.serve.zones",
    "skyroute.serve.admission",
    "skyroute.route.verify",
    "skyroute.viz.html",
    "skyroute.cli.serve",
    "skyroute.store",
    "skyroute.map.geozone",
    "skyroute.map.geozone_file",
    "skyroute.map.restriction",
    "skyroute.airspace.live",
    "skyroute.airspace.flight",
    "skyroute.batch.request",
    "skyroute.common.pool",
]


@pytest.mark.parametrize("name", MODULES)
def test_module_examples(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"
