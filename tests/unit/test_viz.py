"""Figures and the HTML map: files open, are not blank, and pixels are where the geometry is."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely

import skyroute

pytest.importorskip("matplotlib")
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.image import imread

from skyroute import viz
from skyroute.cli import main as cli_main
from skyroute.export import write_routes
from skyroute.map import DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M, default_map_path, load_city

EXTENT = (0.0, 0.0, 100.0, 100.0)
PX = 200  # the tiny scene is saved at 200 x 200 px: 0.5 m per pixel


@pytest.fixture(scope="module")
def scene() -> tuple[skyroute.RiskField, skyroute.Decomposition]:
    """A 100 m square with one 20 m x 20 m building in the middle (A = 4 I)."""
    field = skyroute.RiskField([skyroute.Unit(shapely.box(40, 40, 60, 60), 4.0)], extent=EXTENT)
    return field, skyroute.decompose(field, min_cell_m=2.0)


@pytest.fixture(scope="module")
def helsinki() -> tuple[object, skyroute.Decomposition]:
    city = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=DEFAULT_MAP_RADIUS_M)
    return city, skyroute.decompose(city.field, min_cell_m=6.0)


def _bare_axes() -> tuple[Figure, object]:
    """Axes filling a 2 in x 2 in figure: saved at 100 dpi, pixel (r, c) is x = c/2, y = 100 - r/2 [m]."""
    fig = Figure(figsize=(2, 2), dpi=100)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_axis_off()
    return fig, ax


def _pixel(x: float, y: float) -> tuple[int, int]:
    return int((EXTENT[3] - y) / 100 * PX), int(x / 100 * PX)


def _read(path: Path) -> np.ndarray:
    img = imread(str(path))
    assert img.ndim == 3 and img.shape[2] in (3, 4)
    return img[:, :, :3].astype(float)


def _not_blank(img: np.ndarray) -> None:
    assert img.std() > 0.02, "the image is blank"
    assert len(np.unique(img.reshape(-1, 3).round(2), axis=0)) > 5


# -- pixel checks on the tiny scene ------------------------------------------------------------
def test_obstacle_cells_are_white_and_safe_cells_coloured(scene, tmp_path: Path) -> None:
    _field, dec = scene
    fig, ax = _bare_axes()
    viz.plot_decomposition(dec, ax=ax, edges=False, legend=False)
    assert len(ax.collections) == 1 and len(ax.collections[0].get_paths()) == len(dec)
    path = viz.save_figure(fig, tmp_path / "cells.png", dpi=100)
    img = _read(path)
    assert img.shape[:2] == (PX, PX)
    # inside the building every leaf is zone 0: white
    r, c = _pixel(50, 50)
    assert np.allclose(img[r - 10 : r + 10, c - 10 : c + 10], 1.0, atol=0.01)
    assert dec.zones[dec.locate(np.array([50.0, 50.0]))] == 0
    # far from it, the safest zone's colour
    safest = viz.zone_colors(dec.zone_bounds)[dec.safest_zone][:3]
    r, c = _pixel(5, 95)
    assert np.allclose(img[r, c], safest, atol=0.02)
    # every leaf centre has its zone's colour
    colors = viz.zone_colors(dec.zone_bounds)[:, :3]
    big = dec.sizes >= 4.0
    for (x, y), z in zip(dec.centers[big], dec.zones[big], strict=True):
        r, c = _pixel(x, y)
        assert np.allclose(img[r, c], colors[z], atol=0.02), (x, y, z)


def test_route_pixels_are_on_the_route(scene, tmp_path: Path) -> None:
    field, _ = scene
    fig, ax = _bare_axes()
    route = np.array([[10.0, 20.0], [90.0, 20.0], [90.0, 80.0]])  # [m]
    viz.plot_routes(field, [route], ax=ax, buildings=False, legend=False, scale_bar=False,
                    north_arrow=False, route_width=2.0)  # fmt: skip
    img = _read(viz.save_figure(fig, tmp_path / "route.png", dpi=100))
    colour = np.array(to_rgb(viz.figures.OKABE_ITO[0]))
    r, _ = _pixel(0, 20)
    for x in range(20, 85, 5):  # along the first leg, away from the end markers
        assert np.allclose(img[r, _pixel(x, 0)[1]], colour, atol=0.05), x
    c = _pixel(90, 0)[1]
    for y in range(30, 75, 5):  # the second leg
        assert np.allclose(img[_pixel(0, y)[0], c], colour, atol=0.05), y
    # off the route: white background
    assert np.allclose(img[_pixel(0, 50)[0], _pixel(50, 0)[1]], 1.0)
    assert np.allclose(img[_pixel(0, 90)[0], _pixel(20, 0)[1]], 1.0)


def test_field_heat_map(scene, tmp_path: Path) -> None:
    field, _ = scene
    fig, ax = _bare_axes()
    viz.plot_field(field, ax=ax, resolution=PX, colorbar=False)
    img = _read(viz.save_figure(fig, tmp_path / "field.png", dpi=100))
    from matplotlib import colormaps

    top = np.array(colormaps["viridis"](1.0)[:3])
    low = np.array(colormaps["viridis"](0.0)[:3])
    r, c = _pixel(50, 50)
    assert np.allclose(img[r, c], top, atol=0.02)  # risk 1 inside the building
    r, c = _pixel(3, 3)
    assert np.allclose(img[r, c], low, atol=0.02)  # risk ~ 0 far away


def test_field_colour_bar_marks_zone_bounds(scene) -> None:
    field, _ = scene
    ax = viz.plot_field(field, resolution=32)
    fig = ax.figure
    cbar_ax = next(a for a in fig.axes if a is not ax)
    ticks = sorted(round(float(t), 3) for t in cbar_ax.get_yticks())
    assert {0.2, 0.4, 0.6, 0.8} <= set(ticks)
    assert len(cbar_ax.lines) == 4


# -- real city figures, sizes and formats ----------------------------------------------------
def test_route_figure_on_a_city(helsinki, tmp_path: Path) -> None:
    city, dec = helsinki
    planner = skyroute.Planner(dec)
    route = planner.plan(np.array([-300.0, -250.0]), np.array([300.0, 250.0]), snap_m=60.0)
    for ext in ("png", "svg", "pdf"):
        out = viz.save_route_figure(city, [route.waypoints], tmp_path / f"routes.{ext}", decomposition=dec,
                                    labels=["delivery-1"])  # fmt: skip
        assert out.stat().st_size > 5_000
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".")], "temporary files left behind"
    img = _read(tmp_path / "routes.png")
    assert img.shape[:2] == (1200, 1500)  # 7.5 in x 6 in at 200 dpi
    _not_blank(img)
    assert (tmp_path / "routes.svg").read_text(encoding="utf-8").lstrip().startswith("<?xml")
    assert (tmp_path / "routes.pdf").read_bytes().startswith(b"%PDF")


def test_lonlat_ticks_and_decorations(helsinki) -> None:
    city, _ = helsinki
    ax = viz.plot_routes(city, [])
    labels = [t.get_text() for t in ax.get_xticklabels()] + [t.get_text() for t in ax.get_yticklabels()]
    assert any("°E" in s for s in labels) and any("°N" in s for s in labels)
    assert ax.get_xlabel() == "longitude"
    assert any(t.get_text() == "N" for t in ax.texts)  # the north arrow
    assert len(ax.collections) == 1  # all footprints are one PathCollection


def test_paper_style_gives_an_89_mm_figure(helsinki, tmp_path: Path) -> None:
    _city, dec = helsinki
    with viz.paper_style() as rc:
        assert rc["font.size"] == 8
        ax = viz.plot_decomposition(dec)
        viz.save_figure(ax.figure, tmp_path / "paper.png")
    img = _read(tmp_path / "paper.png")
    assert img.shape[1] == round(viz.SINGLE_COLUMN_IN * 300)  # 3.5 in = 88.9 mm at 300 dpi
    _not_blank(img)
    with viz.paper_style(columns=2):
        assert Figure().get_size_inches()[0] == pytest.approx(viz.DOUBLE_COLUMN_IN)


def test_bad_input(scene, tmp_path: Path) -> None:
    field, _dec = scene
    with pytest.raises(skyroute.InvalidInputError, match=r"routes\[1\]"):
        viz.plot_routes(field, [np.zeros((3, 2)), np.zeros((3, 3))])
    with pytest.raises(skyroute.InvalidInputError, match="labels"):
        viz.plot_routes(field, [np.zeros((3, 2))], labels=["a", "b"])
    with pytest.raises(skyroute.InvalidInputError, match="resolution"):
        viz.plot_field(field, resolution=1)
    with pytest.raises(skyroute.InvalidInputError, match="figure format"):
        viz.save_figure(Figure(), tmp_path / "x.jpg")
    with pytest.raises(skyroute.InvalidInputError, match="does not exist"):
        viz.save_figure(Figure(), tmp_path / "missing" / "x.png")
    (tmp_path / "keep.png").write_bytes(b"old")
    with pytest.raises(skyroute.InvalidInputError):
        viz.save_route_figure(field, [np.zeros((1, 2))], tmp_path / "keep.png")
    assert (tmp_path / "keep.png").read_bytes() == b"old"


def test_missing_matplotlib_names_the_extra() -> None:
    code = (
        "import sys; sys.modules['matplotlib'] = None\n"
        "try:\n    import skyroute.viz\nexcept ImportError as e:\n"
        "    print(type(e).__name__, e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.startswith("MissingDependencyError") and "skyroute[viz]" in out


# -- HTML map ----------------------------------------------------------------------------------
def test_html_map_is_self_contained(helsinki, tmp_path: Path) -> None:
    city, dec = helsinki
    route = np.array([[-300.0, -250.0], [0.0, 0.0]])
    page = viz.html_map(city, routes=[route], decomposition=dec)
    for ident in ("layer-buildings", "layer-cells", "layer-routes", "layer-tiles", "toggle-tiles", "coords"):
        assert f'id="{ident}"' in page
    assert "<script src" not in page and "<link" not in page and "@import" not in page
    assert 'id="toggle-tiles">' in page  # present, unchecked
    data = json.loads(page.split('id="skyroute-data">')[1].split("</script>")[0])
    assert data["routes"][0]["metrics"]["length_m"] == pytest.approx(np.hypot(300, 250), abs=0.01)
    assert len(data["buildings"]) == len(city.buildings)
    assert len(page) < 1_500_000
    merged = viz.html_map(city, decomposition=dec, max_cells=100)
    assert "merged by zone" in merged and len(merged) < len(page)


def test_html_map_without_geographic_reference(scene, tmp_path: Path) -> None:
    field, dec = scene
    out = viz.write_html_map(field, tmp_path / "room.html", decomposition=dec)
    page = out.read_text(encoding="utf-8")
    assert '"grid":null' in page and 'id="toggle-tiles" disabled' in page


# -- CLI -------------------------------------------------------------------------------------
def _routes_file(city, tmp_path: Path) -> Path:
    xy = np.array([[-300.0, -250.0], [0.0, 0.0], [200.0, 100.0]])
    path = tmp_path / "routes.geojson"
    write_routes(path, [{"name": "r1", "waypoints_lonlat": city.to_lonlat(xy), "altitude_m": 20.0,
                         "properties": {"length_m": 1.0, "peak_risk": 0.5}}])  # fmt: skip
    return path


def test_cli_render_and_view(helsinki, tmp_path: Path) -> None:
    city, _ = helsinki
    m = str(default_map_path())
    routes = str(_routes_file(city, tmp_path))
    base = [m, "--altitude", "20", "--radius", "500", "--min-cell", "6", "-q"]
    fig = tmp_path / "map.png"
    assert cli_main(["render", *base, "--routes", routes, "-o", str(fig)]) == 0
    _not_blank(_read(fig))
    bbox = "60.166,24.935,60.171,24.945"
    out = tmp_path / "zoom.svg"
    assert cli_main(["render", *base, "--layers", "field,buildings,routes", "--routes", routes,
                     "--bbox", bbox, "-o", str(out)]) == 0  # fmt: skip
    assert out.stat().st_size > 10_000
    page = tmp_path / "map.html"
    assert cli_main(["view", *base, "--routes", routes, "--cells", "-o", str(page)]) == 0
    text = page.read_text(encoding="utf-8")
    assert '"name":"r1"' in text and 'path class="cell' in text


def test_cli_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    m = str(default_map_path())
    assert cli_main(["render", m, "-o", str(tmp_path / "x.png")]) == 2
    assert "--altitude" in capsys.readouterr().err
    assert (
        cli_main(["render", m, "--altitude", "20", "--layers", "cells,foo", "-o", str(tmp_path / "x.png")])
        == 2
    )
    assert cli_main(["render", m, "--altitude", "20", "--bbox", "1,2,3", "-o", str(tmp_path / "x.png")]) == 2
    assert cli_main(["render", m, "--altitude", "20", "-o", str(tmp_path / "x.gif")]) == 2
    assert cli_main(["view", m, "--altitude", "20", "-o", str(tmp_path / "x.png")]) == 2
    bad = tmp_path / "bad.geojson"
    bad.write_text('{"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {}, '
                   '"geometry": {"type": "Point", "coordinates": [24.9, 60.1]}}]}')  # fmt: skip
    assert (
        cli_main(["view", m, "--altitude", "20", "--routes", str(bad), "-o", str(tmp_path / "x.html")]) == 2
    )
    assert "features[0]" in capsys.readouterr().err
