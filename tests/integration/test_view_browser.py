"""The self-contained map file (``skyroute view``) in a real browser: headless Debian Chromium
(WebGL on SwiftShader) driven by Playwright, opened from disk with no server.

Skips (with the reason) when Playwright for Python or a Chromium binary is absent; never
``playwright install``.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import skyroute
from skyroute import DEFAULT_MAP_ALTITUDE_M, default_map_path, load_city
from skyroute.cli.common import fence_clip_circle
from skyroute.viz.html import write_html_map

sync_api = pytest.importorskip("playwright.sync_api", reason="needs the playwright package (pip)")
from live_helpers import launch_chromium  # noqa: E402

READY = "document.body.dataset.ready === '1'"
EVIL = '<img src=x onerror="window.__pwned=1">'


@pytest.fixture(scope="module")
def page_file(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object, list]:
    # the embedded map, clipped small, with one building renamed to markup that must stay text
    doc = json.loads(default_map_path().read_text(encoding="utf-8"))
    city0 = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=250.0)
    tallest = str(
        city0.buildings.ids[
            int(np.nanargmax(np.where(np.isfinite(city0.buildings.heights), city0.buildings.heights, -1)))
        ]
    )
    for f in doc["features"]:
        if f["properties"].get("osm_id") == tallest:
            f["properties"]["name"] = EVIL
    folder = tmp_path_factory.mktemp("view")
    src = folder / "helsinki.geojson"
    src.write_text(json.dumps(doc), encoding="utf-8")
    # fenced at its clip circle as the CLI loads maps: routes stay where the map is known (verify_route)
    city = fence_clip_circle(
        load_city(src, altitude_m=DEFAULT_MAP_ALTITUDE_M, center=city0.center, radius_m=250.0)
    )
    dec = skyroute.decompose(city.field, min_cell_m=4.0)
    planner = skyroute.Planner(dec)
    r1 = planner.plan(np.array([-150.0, -150.0]), np.array([0.0, -200.0]), snap_m=60.0)
    r2 = planner.plan(np.array([-200.0, 0.0]), np.array([0.0, 200.0]), snap_m=60.0)
    path = folder / "map.html"
    write_html_map(city, path, routes=[{"waypoints": r1.waypoints, "name": "south"}, r2], decomposition=dec)
    return path, city, [r1, r2]


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    with sync_api.sync_playwright() as pw:
        b = launch_chromium(pw)
        yield b
        b.close()


def _watch(page: object) -> tuple[list[str], list[str]]:
    errors: list[str] = []
    requests: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("request", lambda r: requests.append(r.url))
    return errors, requests


def _pixel(page: object, lonlat: list[float]) -> tuple[float, float]:
    p = page.evaluate("ll => window.skyroute.map.project(ll)", lonlat)
    return float(p["x"]), float(p["y"])


@pytest.mark.slow
def test_view_file_in_chromium(page_file: tuple[Path, object, list], browser: object, tmp_path: Path) -> None:
    path, city, routes = page_file
    ctx = browser.new_context(viewport={"width": 1200, "height": 800}, accept_downloads=True)
    page = ctx.new_page()
    errors, requests = _watch(page)
    page.goto(path.as_uri())
    page.wait_for_function(READY, timeout=90_000)
    for layer in ("cells-fill", "buildings-fill", "buildings-blocking", "routes-casing", "routes-line"):
        assert page.evaluate("id => Boolean(window.skyroute.map.getLayer(id))", layer), layer
    assert page.locator("#route-list li").count() == 2
    assert "south" in page.inner_text("#metrics")  # the first route is selected at first

    # clicking the second route on the map selects it and shows its figures
    w = routes[1].waypoints
    mid = [float(v) for v in city.to_lonlat((w[0] + w[1]) / 2)]
    page.mouse.click(*_pixel(page, mid))
    page.wait_for_function("document.body.dataset.selected === '1'", timeout=10_000)
    length = float(page.inner_text("#metrics td[data-key='length_m']").split()[0])
    assert length == pytest.approx(routes[1].length_m, abs=0.1)
    # and the list selects too
    page.click("#route-list li[data-i='0']")
    page.wait_for_function("document.body.dataset.selected === '0'", timeout=10_000)

    # the route's files are inlined: download the KML and the GeoJSON without any server
    with page.expect_download() as d:
        page.click("#downloads button[data-format='kml']")
    assert "<kml" in Path(d.value.path()).read_text(encoding="utf-8")
    with page.expect_download() as d:
        page.click("#downloads button[data-format='geojson']")
    feat = json.loads(Path(d.value.path()).read_text(encoding="utf-8"))
    assert np.allclose(
        city.to_local(np.array(feat["geometry"]["coordinates"])[:, :2]), routes[0].waypoints, atol=0.2
    )

    # a building whose name is markup: the tooltip shows it as text, nothing runs
    evil = next(
        u for u in city.field.units if u.properties.get("name") == EVIL
    ).geometry.representative_point()
    page.mouse.move(*_pixel(page, [float(v) for v in city.to_lonlat(np.array([evil.x, evil.y]))]))
    page.wait_for_function("!document.getElementById('tooltip').hidden", timeout=5_000)
    assert EVIL in page.inner_text("#tooltip") and "height" in page.inner_text("#tooltip")
    assert page.locator("#tooltip img").count() == 0 and page.evaluate("window.__pwned") is None

    # layer toggles hide and show the buildings
    page.click("#toggle-buildings")
    assert page.evaluate("window.skyroute.map.getLayoutProperty('buildings-fill', 'visibility')") == "none"
    page.click("#toggle-buildings")
    assert page.evaluate("window.skyroute.map.getLayoutProperty('buildings-fill', 'visibility')") == "visible"
    # lon/lat readout under the mouse (Helsinki: lat 60.17, lon 24.9x)
    assert "lat 60.1" in page.inner_text("#coords") and "lon 24.9" in page.inner_text("#coords")
    page.screenshot(path=str(tmp_path / "view.png"))
    ctx.close()

    # a phone: full-screen map, the panel collapsed to a bar
    ctx = browser.new_context(viewport={"width": 390, "height": 844}, has_touch=True, is_mobile=True)
    phone = ctx.new_page()
    phone_errors, phone_requests = _watch(phone)
    phone.goto(path.as_uri())
    phone.wait_for_function(READY, timeout=90_000)
    box = phone.locator("#map").bounding_box()
    assert box is not None and box["height"] >= 0.95 * 844 and box["width"] >= 389
    assert phone.locator("#panel-body").is_hidden()
    ctx.close()

    assert not errors and not phone_errors, errors + phone_errors
    local = ("file:", "blob:", "data:", "about:")
    assert all(u.startswith(local) for u in requests + phone_requests), requests + phone_requests


@pytest.mark.slow
@pytest.mark.parametrize("device", ["desktop", "phone"])
def test_view_of_the_embedded_map_as_serve_shows_it(browser: object, tmp_path: Path, device: str) -> None:
    """``skyroute view -o map.html`` with no MAP and no --altitude (issue 29, item 6): the embedded map
    at its default altitude and radius (the buildings serve shows), its basemap, zoomable out to all of it."""
    import subprocess
    import sys

    from skyroute import DEFAULT_MAP_RADIUS_M

    out = tmp_path / "map.html"
    run = subprocess.run(
        [sys.executable, "-m", "skyroute", "view", "-o", str(out), "--quiet"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr
    city = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=DEFAULT_MAP_RADIUS_M)
    opts = (
        {"viewport": {"width": 1280, "height": 800}}
        if device == "desktop"
        else {"viewport": {"width": 390, "height": 844}, "has_touch": True, "is_mobile": True}
    )
    ctx = browser.new_context(**opts)
    page = ctx.new_page()
    errors, requests = _watch(page)
    page.goto(out.as_uri())
    page.wait_for_function(READY, timeout=90_000)
    info = page.evaluate("window.skyroute.config.maps[0]")
    assert info["buildings"] == len(city.buildings) < 572 and info["altitude_m"] == DEFAULT_MAP_ALTITUDE_M
    assert int(page.evaluate("document.body.dataset.basemap")) > 500
    assert page.evaluate("window.skyroute.map.getStyle().layers.some(l => l.id === 'basemap-street')")
    # zoomed all the way out, the whole map is in view
    page.evaluate("window.skyroute.map.jumpTo({zoom: window.skyroute.map.getMinZoom()})")
    page.wait_for_timeout(300)
    view = page.evaluate("window.skyroute.map.getBounds().toArray()")
    ext = info["extent"]
    inside = view[0][0] <= ext[0] and view[0][1] <= ext[1] and view[1][0] >= ext[2] and view[1][1] >= ext[3]
    assert inside, (view, ext)
    ctx.close()
    assert not errors, errors
    assert all(u.startswith(("file:", "blob:", "data:", "about:")) for u in requests), requests
