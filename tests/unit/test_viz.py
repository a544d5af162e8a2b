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
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.image import imread
from matplotlib.legend import Legend
from matplotlib.offsetbox import AnchoredOffsetbox
from matplotlib.text import Text
from matplotlib.transforms import Bbox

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
    # unknown heights assumed 12 m ("default"), so the defaulted-height hatching is exercised
    city = load_city(
        default_map_path(),
        altitude_m=DEFAULT_MAP_ALTITUDE_M,
        radius_m=DEFAULT_MAP_RADIUS_M,
        unknown_height="default",
    )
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
    viz.plot_routes(
        field,
        [route],
        ax=ax,
        buildings=False,
        legend=False,
        scale_bar=False,
        north_arrow=False,
        route_width=2.0,
    )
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
    cbar_ax = next(a for a in ax.child_axes if hasattr(a, "_colorbar"))
    ticks = sorted(round(float(t), 3) for t in cbar_ax.get_yticks())
    assert {0.2, 0.4, 0.6, 0.8} <= set(ticks)
    assert len(cbar_ax.lines) == 4


# -- real city figures, sizes and formats ----------------------------------------------------
def test_route_figure_on_a_city(helsinki, tmp_path: Path) -> None:
    city, dec = helsinki
    planner = skyroute.Planner(dec)
    route = planner.plan(np.array([-300.0, -250.0]), np.array([300.0, 250.0]), snap_m=60.0)
    for ext in ("png", "svg", "pdf"):
        out = viz.save_route_figure(
            city, [route.waypoints], tmp_path / f"routes.{ext}", decomposition=dec, labels=["delivery-1"]
        )
        assert out.stat().st_size > 5_000
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".")], "temporary files left behind"
    img = _read(tmp_path / "routes.png")
    assert img.shape[1] == 1500 and 600 <= img.shape[0] <= 1200  # 7.5 in wide, at most 6 in tall, 200 dpi
    _not_blank(img)
    assert (tmp_path / "routes.svg").read_text(encoding="utf-8").lstrip().startswith("<?xml")
    assert (tmp_path / "routes.pdf").read_bytes().startswith(b"%PDF")


def test_lonlat_ticks_and_decorations(helsinki) -> None:
    city, _ = helsinki
    ax = viz.plot_routes(city, [])
    labels = [t.get_text() for t in ax.get_xticklabels()] + [t.get_text() for t in ax.get_yticklabels()]
    assert any("°E" in s for s in labels) and any("°N" in s for s in labels)
    assert ax.get_xlabel() == "longitude"
    boxes = [a for a in ax.artists if isinstance(a, AnchoredOffsetbox)]
    texts = [t.get_text() for b in boxes for t in b.findobj(Text)]
    assert "N" in texts and "200 m" in texts  # north arrow and scale bar, inside the map
    # measured, defaulted (hatched) footprints: one collection per kind, all of them drawn
    assert sum(len(c.get_paths()) for c in ax.collections) == len(city.buildings)
    hatched = [c for c in ax.collections if c.get_hatch()]
    assert len(hatched) == 1 and len(hatched[0].get_paths()) == int(
        (city.buildings.height_source == "default").sum()
    )


def test_height_classes_split_at_the_flight_altitude(helsinki) -> None:
    city, _ = helsinki
    edges = viz.style.height_classes(city.altitude_m, float(np.nanmax(city.buildings.heights)))
    assert (
        city.altitude_m in edges.tolist() and edges[0] == 0 and edges[-1] >= np.nanmax(city.buildings.heights)
    )
    ax = viz.plot_routes(city, [])
    cbar = next(a for a in ax.child_axes if hasattr(a, "_colorbar"))
    assert cbar._colorbar.norm.boundaries.tolist() == edges.tolist()
    assert f"flight altitude {city.altitude_m:g} m" in cbar.get_ylabel()
    # a building just under the altitude and one just over it get different greys
    cmap, norm = cbar._colorbar.cmap, cbar._colorbar.norm
    assert cmap(norm(city.altitude_m - 0.1)) != cmap(norm(city.altitude_m + 0.1))
    with pytest.raises(skyroute.InvalidInputError, match="altitude_m"):
        viz.style.height_classes(0.0)


def test_titles_name_the_map_and_altitude(helsinki) -> None:
    city, _ = helsinki
    assert viz.map_title(city) == "Helsinki Center, flight altitude 20 m"
    fig = viz.map_figure(city, [np.array([[-300.0, -250.0], [300.0, 250.0]])])
    assert fig.axes[0].get_title() == "Helsinki Center, flight altitude 20 m: 1 route"


def test_paper_style_gives_an_89_mm_figure(helsinki, tmp_path: Path) -> None:
    _city, dec = helsinki
    with viz.paper_style() as rc:
        assert rc["font.size"] == 8
        ax = viz.plot_decomposition(dec)
        viz.save_figure(ax.figure, tmp_path / "paper.png")
    img = _read(tmp_path / "paper.png")
    assert img.shape[1] == round(89 / 25.4 * 300)  # 89 mm at 300 dpi
    _not_blank(img)
    with viz.paper_style(columns=2):
        assert Figure().get_size_inches()[0] * 25.4 == pytest.approx(183.0)


# -- layout: nothing clipped, nothing overlapping, nothing hidden ---------------------------------
def _drawn(fig: Figure):
    if not hasattr(fig.canvas, "get_renderer"):
        FigureCanvasAgg(fig)
    fig.canvas.draw()
    return fig.canvas.get_renderer()


def _visible_ticks(axis) -> list[Text]:
    lo, hi = sorted(axis.get_view_interval())
    span = hi - lo
    return [
        t.label1
        for t in axis.get_major_ticks()
        if t.label1.get_visible()
        and t.label1.get_text()
        and lo - 1e-9 * span <= t.get_loc() <= hi + 1e-9 * span
    ]


def _layout_boxes(fig: Figure) -> list[tuple[str, Bbox]]:
    """Window extents of everything a reader must see whole: legends, colour bars, labels, ticks, titles."""
    r = _drawn(fig)
    boxes: list[tuple[str, Bbox]] = []
    for leg in fig.findobj(Legend):
        boxes.append((f"legend {[t.get_text() for t in leg.get_texts()][:2]}", leg.get_window_extent(r)))
    for ax in [a for top in fig.axes for a in (top, *top.child_axes)]:
        name = "colour bar" if hasattr(ax, "_colorbar") else "map"
        if name == "colour bar":
            boxes.append(("colour bar", ax.get_window_extent(r)))
        for axis in (ax.xaxis, ax.yaxis):
            boxes += [(f"{name} tick {t.get_text()!r}", t.get_window_extent(r)) for t in _visible_ticks(axis)]
            if axis.label.get_text():
                boxes.append((f"{name} label {axis.label.get_text()!r}", axis.label.get_window_extent(r)))
        if ax.get_title():
            boxes.append((f"title {ax.get_title()!r}", ax.title.get_window_extent(r)))
        for a in ax.artists:
            if isinstance(a, AnchoredOffsetbox):
                boxes.append((f"box {[t.get_text() for t in a.findobj(Text)]}", a.get_window_extent(r)))
    return boxes


def _layout_problems(fig: Figure) -> list[str]:
    boxes = _layout_boxes(fig)
    page = fig.bbox
    problems = [
        f"{n} extends beyond the figure ({b.bounds} vs {page.bounds})"
        for n, b in boxes
        if b.x0 < page.x0 - 0.5 or b.y0 < page.y0 - 0.5 or b.x1 > page.x1 + 0.5 or b.y1 > page.y1 + 0.5
    ]
    for i, (n1, b1) in enumerate(boxes):
        for n2, b2 in boxes[i + 1 :]:
            inter = Bbox.intersection(b1, b2)
            if inter is not None and inter.width > 0.5 and inter.height > 0.5:
                problems.append(f"{n1} overlaps {n2}")
    return problems


def _covered_vertices(fig: Figure) -> list[str]:
    """Route vertices and start/goal markers under an in-map legend or box (scale bar, north arrow)."""
    r = _drawn(fig)
    out = []
    for ax in fig.axes:
        covers = [leg for leg in ax.findobj(Legend) if leg not in fig.legends]
        covers += [a for a in ax.artists if isinstance(a, AnchoredOffsetbox)]
        for line in ax.lines:
            xy = line.get_xydata()
            if len(xy) == 0:
                continue
            px = ax.transData.transform(xy)
            for c in covers:
                b = c.get_window_extent(r)
                inside = (px[:, 0] >= b.x0) & (px[:, 0] <= b.x1) & (px[:, 1] >= b.y0) & (px[:, 1] <= b.y1)
                if inside.any():
                    out.append(
                        f"{type(c).__name__} covers {int(inside.sum())} vertices of {line.get_label()!r}"
                    )
    return out


def test_layout_checker_catches_clipping_and_overlap() -> None:
    """The checks below can fail: a legend pushed off the figure and two colliding labels are found."""
    fig = Figure(figsize=(3, 3))
    ax = fig.add_subplot()
    ax.plot([0, 1], [0, 1], label="a route")
    ax.legend(loc="upper left", bbox_to_anchor=(1.5, 1.0))
    ax.set_xlabel("x label")
    ax.set_title("t")
    problems = _layout_problems(fig)
    assert any("legend" in p and "beyond the figure" in p for p in problems)
    fig = Figure(figsize=(3, 3))
    ax = fig.add_subplot()
    ax.set_xticks([0.0, 0.01], ["a long tick label", "another long one"])
    assert any("overlaps" in p for p in _layout_problems(fig))
    fig = Figure(figsize=(3, 3))
    ax = fig.add_subplot()
    ax.plot([0.05, 0.5], [0.95, 0.5], label="r")
    ax.set_xlim(0, 1), ax.set_ylim(0, 1)
    ax.legend(loc="upper left")
    assert _covered_vertices(fig)


def _boston_path() -> Path:
    """The shared Boston map (../shared/data/cities beside the checkout, as in tests/conftest.py)."""
    env = os.environ.get("SKYROUTE_SHARED_DATA")
    root = Path(env) if env else Path(__file__).resolve().parents[2].parent / "shared" / "data" / "cities"
    return root / "boston_seaport.geojson"


@pytest.fixture(scope="module")
def maps(helsinki):
    """(name, map, decomposition, routes) on the embedded map, a synthetic city and Boston when present."""
    out = []
    hel, hel_dec = helsinki
    synth = skyroute.synthetic_city(n_buildings=60, seed=4)
    synth_dec = skyroute.decompose(synth, min_cell_m=8.0)
    scenes = [("helsinki", hel, hel_dec), ("synthetic", synth, synth_dec)]
    if _boston_path().exists():  # else the two maps above only
        bos = load_city(_boston_path(), altitude_m=40.0, center=(-71.05727, 42.35624), radius_m=500.0)
        scenes.append(("boston", bos, skyroute.decompose(bos.field, min_cell_m=4.0)))
    rng = np.random.default_rng(7)
    for name, m, dec in scenes:
        planner = skyroute.Planner(dec)
        x0, _, x1, _ = dec.extent
        free = dec.centers[dec.zones == dec.safest_zone]
        routes = []
        while len(routes) < 5:
            a, b = free[rng.integers(len(free), size=2)]
            if np.hypot(*(a - b)) < 0.3 * (x1 - x0):
                continue
            try:
                routes.append(planner.plan(a, b).waypoints)
            except skyroute.NoRouteError:
                continue
        out.append((name, m, dec, routes))
    return out


LAYOUTS = [
    ("screen", None, ("cells", "buildings", "routes")),
    ("screen", None, ("buildings", "routes")),
    ("screen", None, ("field", "buildings", "routes")),
    ("single", "single", ("buildings", "routes")),
    ("single", "single", ("cells", "buildings", "routes")),
    ("double", "double", ("field", "cells", "buildings", "routes")),
]


@pytest.mark.parametrize(
    ("size", "paper", "layers"), LAYOUTS, ids=[f"{a}-{'+'.join(c)}" for a, _, c in LAYOUTS]
)
def test_map_figures_clip_nothing_and_hide_nothing(maps, size, paper, layers) -> None:
    for name, m, dec, routes in maps:
        fig = viz.map_figure(
            m,
            routes,
            labels=[f"delivery {i + 1}" for i in range(len(routes))],
            decomposition=dec,
            layers=layers,
            paper=paper,
        )
        assert _layout_problems(fig) == [], (name, size, layers)
        assert _covered_vertices(fig) == [], (name, size, layers)
        # every route is listed somewhere (in the map or in the figure key), and every text is legible
        labels = {t.get_text() for leg in fig.findobj(Legend) for t in leg.get_texts()}
        assert {f"delivery {i + 1}" for i in range(len(routes))} <= labels, name
        if paper:
            small = [
                (t.get_text(), t.get_fontsize())
                for t in fig.findobj(Text)
                if t.get_visible() and t.get_text() and t.get_fontsize() < 6.0
            ]
            assert small == [], (name, small)
            width_mm = fig.get_size_inches()[0] * 25.4
            assert width_mm == pytest.approx(89.0 if paper == "single" else 183.0)
            ax = fig.axes[0]
            slot = ax.get_position(original=True)
            # the map fills its slot: no white bands beside it
            assert ax.get_position().width >= slot.width - 0.02, name


def test_route_legend_goes_to_an_empty_corner_or_outside(helsinki) -> None:
    city, _ = helsinki
    # one short route in the middle: the legend fits in a corner of the round map, covering no building
    fig = Figure(figsize=(9.0, 8.0), layout="constrained")
    ax = viz.plot_routes(
        city,
        [np.array([[-50.0, -20.0], [60.0, 30.0]])],
        labels=["r"],
        ax=fig.add_subplot(),
        extent=(-750.0, -750.0, 750.0, 750.0),
    )
    inner = [leg for leg in ax.findobj(Legend) if leg not in fig.legends]
    assert len(inner) == 1
    r = _drawn(fig)
    box = inner[0].get_window_extent(r)
    (x0, y0), (x1, y1) = ax.transData.inverted().transform([[box.x0, box.y0], [box.x1, box.y1]])
    footprint = shapely.box(x0, y0, x1, y1)
    assert not any(footprint.intersects(g) for g in city.buildings.footprints)
    # crossing routes through every corner: no corner is free, so the legend joins the figure key
    r_m = 520.0
    corners = [np.array([[-r_m, -r_m], [r_m, r_m]]), np.array([[-r_m, r_m], [r_m, -r_m]]),
               np.array([[-r_m, 0.0], [r_m, 0.0]]), np.array([[0.0, -r_m], [0.0, r_m]])]  # fmt: skip
    ax = viz.plot_routes(city, corners, extent=(-500, -500, 500, 500))
    fig = ax.figure
    assert not [leg for leg in ax.findobj(Legend) if leg not in fig.legends]
    assert "route 1" in [t.get_text() for t in fig.legends[0].get_texts()]
    assert _covered_vertices(fig) == [] and _layout_problems(fig) == []


def test_tick_labels_are_thinned_until_they_do_not_touch(helsinki) -> None:
    city, _ = helsinki
    fig = Figure(figsize=(2.2, 2.2), layout="constrained")
    ax = fig.add_subplot()
    viz.plot_routes(city, [], ax=ax, colorbar=False, scale_bar=False, north_arrow=False, legend=False)
    r = _drawn(fig)
    ticks = sorted((t.get_window_extent(r) for t in _visible_ticks(ax.xaxis)), key=lambda b: b.x0)
    assert len(ticks) >= 1
    assert all(b.x0 - a.x1 > 0 for a, b in zip(ticks, ticks[1:], strict=False))


def test_field_scale_shows_halos_on_large_maps(tmp_path: Path) -> None:
    """On a 2 km map a 5 m halo is invisible in linear scale; the auto (distance) scale shows it."""
    field = skyroute.RiskField(
        [skyroute.Unit(shapely.box(-10, -10, 10, 10), 20.0)], extent=(-1000, -1000, 1000, 1000)
    )
    for scale, label in (("linear", "risk R"), ("auto", "distance scale"), ("log", "log scale")):
        ax = viz.plot_field(field, resolution=400, scale=scale)
        cbar = next(a for a in ax.child_axes if hasattr(a, "_colorbar"))
        assert label in cbar.get_ylabel()
        img = ax.images[0]
        rgba = img.to_rgba(img.get_array())
        row = rgba.shape[0] // 2
        px_per_m = rgba.shape[1] / 2000.0
        near = rgba[row, int((1000 + 10 + 30.0) * px_per_m), :3]  # 30 m from the building's face
        far = rgba[5, 5, :3]
        differs = np.abs(near - far).max() > 0.1
        assert differs == (scale != "linear"), scale
    with pytest.raises(skyroute.InvalidInputError, match="scale"):
        viz.plot_field(field, scale="rainbow")


def test_svg_keeps_text_and_rasterises_cells(helsinki, tmp_path: Path) -> None:
    city, dec = helsinki
    fig = viz.map_figure(city, [np.array([[-300.0, -250.0], [300.0, 250.0]])], decomposition=dec)
    svg = viz.save_figure(fig, tmp_path / "map.svg", dpi=100).read_text(encoding="utf-8")
    assert "<image" in svg  # the cell layer is one image inside the vector file
    assert svg.count("<path") < len(dec) / 4  # not one path per leaf
    assert "Helsinki Center" in svg and "longitude" in svg  # text kept as text
    pdf = viz.save_figure(fig, tmp_path / "map.pdf").read_bytes()
    assert b"/FontFile2" in pdf  # TrueType fonts embedded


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
def _page_data(page: str) -> dict:
    return json.loads(page.split('id="skyroute-data">')[1].split("</script>")[0])


def test_html_map_is_self_contained(helsinki, tmp_path: Path) -> None:
    city, dec = helsinki
    # open cells well inside the map's clip circle (beyond it the map is unknown: verify_route refuses)
    free = np.flatnonzero((dec.zones == dec.safest_zone) & (np.hypot(*dec.centers.T) < 400.0))
    a, b = (
        dec.centers[free[np.argmin(dec.centers[free, 0])]],
        dec.centers[free[np.argmax(dec.centers[free, 0])]],
    )
    route = skyroute.Planner(dec).plan(a, b)
    big = max(city.field.units, key=lambda u: u.geometry.area).geometry
    x0, _, x1, _ = big.bounds
    y = big.representative_point().y
    through = np.array([[x0 - 5.0, y], [x1 + 5.0, y]])  # straight through a blocking building
    page = viz.html_map(city, routes=[route, through], decomposition=dec)
    for ident in ("map", "panel", "panel-toggle", "metrics", "downloads", "route-list", "legend", "coords"):
        assert f'id="{ident}"' in page, ident
    # one file: the map library, our script, styles and data are inlined; nothing is fetched
    assert "<script src" not in page and '<link rel="stylesheet' not in page and "@import" not in page
    assert "MapLibre GL JS" in page and "window.skyroute" in page
    assert "https://" not in page.split('id="skyroute-data">')[1].split("</script>")[0]
    data = _page_data(page)
    assert data["mode"] == "file"
    layers = data["layers"]["map"]
    assert len(layers["buildings"]["features"]) == len(city.buildings)
    assert len(layers["cells"]["zone"]) == len(dec)
    r0, r1 = data["routes"]
    assert r0["properties"]["length_m"] == pytest.approx(route.length_m, abs=0.01)
    assert r0["properties"]["touches_obstacle"] is False and set(r0["exports"]) == {
        "geojson",
        "plan",
        "kml",
        "gpx",
    }
    assert json.loads(r0["exports"]["geojson"])["geometry"]["type"] == "LineString"
    lonlat = np.array(r0["geometry"]["coordinates"])
    assert np.allclose(city.to_local(lonlat), route.waypoints, atol=0.2)  # written to ~0.1 m
    # the straight segment crosses blocking buildings: drawn, flagged, no files offered
    assert r1["properties"]["touches_obstacle"] is True and r1["exports"] == {}
    assert r1["properties"]["safety"].startswith("enters building")  # verify_route's first violation
    assert r1["properties"]["length_m"] == pytest.approx(x1 - x0 + 10.0, abs=0.01)
    without = viz.html_map(city, decomposition=dec, max_cells=100)
    assert _page_data(without)["layers"]["map"]["cells"] is None and "left out" in without


def test_html_map_escapes_map_properties(tmp_path: Path) -> None:
    proj = skyroute.LocalProjection.from_center(24.0, 60.0)
    ring = proj.to_lonlat(np.array([(0, 0), (30, 0), (30, 30), (0, 30), (0, 0)], dtype=float)).tolist()
    evil = '</script><img src=x onerror="alert(1)">&amp;'
    doc = {"type": "FeatureCollection", "name": evil, "features": [
        {"type": "Feature", "properties": {"building": "yes", "height": 40, "name": evil},
         "geometry": {"type": "Polygon", "coordinates": [ring]}}]}  # fmt: skip
    path = tmp_path / "evil.geojson"
    path.write_text(json.dumps(doc), encoding="utf-8")
    city = load_city(path, altitude_m=20.0)
    page = viz.html_map(city, routes=[{"waypoints": np.array([[-5.0, -5.0], [-5.0, 40.0]]), "name": evil}])
    from skyroute.web.page import SCRIPT_FILES

    # the data block, the library, our scripts
    assert "<img" not in page and page.count("</script>") == 2 + len(SCRIPT_FILES)
    data = _page_data(page)
    assert data["layers"]["map"]["buildings"]["features"][0]["properties"]["name"] == evil
    assert data["routes"][0]["properties"]["name"] == evil
    assert "&lt;/script&gt;&lt;img" in page.split("<title>")[1].split("</title>")[0]


def test_html_map_without_geographic_reference(scene, tmp_path: Path) -> None:
    field, dec = scene
    out = viz.write_html_map(
        field, tmp_path / "room.html", decomposition=dec, routes=[np.array([[5.0, 5.0], [95.0, 5.0]])]
    )
    data = _page_data(out.read_text(encoding="utf-8"))
    entry = data["maps"][0]
    assert entry["georeferenced"] is False and entry["attribution"] is None
    assert data["routes"][0]["exports"] == {}  # no lon/lat: no flight files
    assert len(data["layers"]["map"]["buildings"]["features"]) == len(field)
    with pytest.raises(skyroute.InvalidInputError, match="precision_m"):
        viz.html_map(field, precision_m=0.5)
    with pytest.raises(skyroute.InvalidInputError, match="routes"):
        viz.html_map(field, routes=[np.zeros((1, 2))])


# -- CLI -------------------------------------------------------------------------------------
def _routes_file(city, tmp_path: Path) -> Path:
    xy = np.array([[-300.0, -250.0], [0.0, 0.0], [200.0, 100.0]])
    path = tmp_path / "routes.geojson"
    write_routes(
        path,
        [
            {
                "name": "r1",
                "waypoints_lonlat": city.to_lonlat(xy),
                "altitude_m": 20.0,
                "properties": {"length_m": 1.0, "peak_risk": 0.5},
            }
        ],
    )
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
    assert (
        cli_main(
            [
                "render",
                *base,
                "--layers",
                "field,buildings,routes",
                "--routes",
                routes,
                "--bbox",
                bbox,
                "-o",
                str(out),
            ]
        )
        == 0
    )
    assert out.stat().st_size > 10_000
    page = tmp_path / "map.html"
    assert cli_main(["view", *base, "--routes", routes, "--cells", "-o", str(page)]) == 0
    text = page.read_text(encoding="utf-8")
    data = _page_data(text)
    assert (
        data["routes"][0]["properties"]["name"] == "r1" and len(data["layers"]["map"]["cells"]["zone"]) > 100
    )


def test_cli_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    m = str(default_map_path())
    own = tmp_path / "own.geojson"  # a user's map has no default altitude (the embedded one has)
    own.write_bytes(default_map_path().read_bytes())
    assert cli_main(["render", str(own), "-o", str(tmp_path / "x.png")]) == 2
    assert "--altitude" in capsys.readouterr().err
    assert (
        cli_main(["render", m, "--altitude", "20", "--layers", "cells,foo", "-o", str(tmp_path / "x.png")])
        == 2
    )
    assert cli_main(["render", m, "--altitude", "20", "--bbox", "1,2,3", "-o", str(tmp_path / "x.png")]) == 2
    assert cli_main(["render", m, "--altitude", "20", "-o", str(tmp_path / "x.gif")]) == 2
    assert cli_main(["view", m, "--altitude", "20", "-o", str(tmp_path / "x.png")]) == 2
    bad = tmp_path / "bad.geojson"
    bad.write_text(
        '{"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {}, '
        '"geometry": {"type": "Point", "coordinates": [24.9, 60.1]}}]}'
    )
    assert (
        cli_main(["view", m, "--altitude", "20", "--routes", str(bad), "-o", str(tmp_path / "x.html")]) == 2
    )
    assert "features[0]" in capsys.readouterr().err
