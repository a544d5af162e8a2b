"""The web planner in a real browser: headless Debian Chromium (WebGL on SwiftShader) driven by Playwright,
against the service on uvicorn at 127.0.0.1.

Skips (with the reason) when Playwright for Python or a Chromium binary is absent; never
``playwright install``.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import skyroute
from skyroute import DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M, default_map_path, load_city
from skyroute.serve import ServedMap

sync_api = pytest.importorskip("playwright.sync_api", reason="needs the playwright package (pip)")
pytest.importorskip("uvicorn", reason="needs the serve extra (uvicorn)")
from live_helpers import LiveServer, launch_chromium  # noqa: E402
from skyroute.serve.app import create_app  # noqa: E402

READY = "document.body.dataset.ready === '1'"


@pytest.fixture(scope="module")
def served() -> ServedMap:
    city = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=DEFAULT_MAP_RADIUS_M)
    return ServedMap("helsinki", city, skyroute.decompose(city.field, min_cell_m=4.0))


@pytest.fixture(scope="module")
def live(served: ServedMap) -> Iterator[LiveServer]:
    with LiveServer(create_app([served])) as srv:
        yield srv


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    with sync_api.sync_playwright() as pw:
        b = launch_chromium(pw)
        yield b
        b.close()


class Watch:
    """Console errors and every request a page makes."""

    def __init__(self, page: object) -> None:
        self.errors: list[str] = []
        self.requests: list[str] = []
        page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: self.errors.append(str(e)))
        page.on("request", lambda r: self.requests.append(r.url))


def _free_lonlat(served: ServedMap, xy: tuple[float, float]) -> list[float]:
    """(lon, lat) of the centre of the big safest-zone leaf nearest to ``xy`` [m]."""
    dec = served.decomposition
    ok = np.flatnonzero((dec.zones == dec.safest_zone) & (dec.sizes >= 8.0))
    k = ok[np.argmin(np.hypot(*(dec.centers[ok] - np.array(xy)).T))]
    return [float(v) for v in served.geo.to_lonlat(dec.centers[k])]


def _pixel(page: object, lonlat: list[float]) -> tuple[float, float]:
    p = page.evaluate("ll => window.skyroute.map.project(ll)", lonlat)
    return float(p["x"]), float(p["y"])


@pytest.mark.slow
def test_plan_on_the_map_in_chromium(
    live: LiveServer, served: ServedMap, browser: object, tmp_path: Path
) -> None:
    ctx = browser.new_context(viewport={"width": 1280, "height": 800}, accept_downloads=True)
    page = ctx.new_page()
    watch = Watch(page)
    page.goto(live.url + "/")
    page.wait_for_function(READY, timeout=90_000)

    # the layers are there, with the map's data
    for layer in ("cells-fill", "buildings-fill", "buildings-blocking", "routes-casing", "routes-line"):
        assert page.evaluate("id => Boolean(window.skyroute.map.getLayer(id))", layer), layer
    n_buildings = page.evaluate("window.skyroute.map.querySourceFeatures('buildings').length")
    assert n_buildings >= len(served.geo.buildings) // 2  # tiles may split a footprint; all are loaded
    assert "OpenStreetMap contributors" in page.inner_text(".maplibregl-ctrl-attrib")
    assert page.locator(".maplibregl-ctrl-scale").inner_text().strip().endswith("m")

    # click the start, then the goal: the route is planned, drawn and its figures shown
    a = _free_lonlat(served, (-150.0, -120.0))
    b = _free_lonlat(served, (230.0, 160.0))
    straight = float(np.hypot(*np.diff(served.geo.to_local(np.array([a, b])), axis=0)[0]))
    page.mouse.click(*_pixel(page, a))
    assert "goal" in page.inner_text("#status")
    page.mouse.click(*_pixel(page, b))
    page.wait_for_function("document.body.dataset.routeStatus === '200'", timeout=30_000)
    metrics = page.inner_text("#metrics")
    assert (
        "length" in metrics and "peak risk" in metrics and "clearance" in metrics and "flight time" in metrics
    )
    length_text = page.inner_text("#metrics td[data-key='length_m']")
    assert length_text.endswith(" m") and float(length_text.split()[0]) >= straight - 0.5
    route = page.evaluate("window.skyroute.state.routes[0]")
    xy = served.geo.to_local(np.array(route["geometry"]["coordinates"])[:, :2])
    assert not skyroute.route_collides(xy, served.field)
    page.wait_for_function("window.skyroute.map.querySourceFeatures('routes').length > 0", timeout=10_000)
    # the route is drawn: its middle is a rendered feature of the route layer
    mid = [float(v) for v in served.geo.to_lonlat(xy[len(xy) // 2])]
    hits = page.evaluate(
        "ll => window.skyroute.map.queryRenderedFeatures(window.skyroute.map.project(ll),"
        " {layers: ['routes-line']}).length",
        mid,
    )
    assert hits >= 1
    page.screenshot(path=str(tmp_path / "planned.png"))

    # drag the goal marker: the route is planned again
    before = route["properties"]["length_m"]
    gx, gy = _pixel(page, b)
    c = _free_lonlat(served, (100.0, -250.0))
    cx, cy = _pixel(page, c)
    page.mouse.move(gx, gy)
    page.mouse.down()
    page.mouse.move(cx, cy, steps=8)
    page.mouse.up()
    routes_js = "window.skyroute.state.routes"
    changed = f"{routes_js}.length && {routes_js}[0].properties.length_m !== {before}"
    page.wait_for_function(changed, timeout=30_000)
    end = page.evaluate("window.skyroute.state.routes[0].geometry.coordinates.slice(-1)[0]")
    assert np.allclose(end[:2], c, atol=2e-5)  # the new goal, to within the drag's pixel rounding

    # downloads: the GPX comes from the service, the GeoJSON from the page
    with page.expect_download() as d:
        page.click("#downloads button[data-format='gpx']")
    gpx = Path(d.value.path()).read_text(encoding="utf-8")
    assert d.value.suggested_filename.endswith(".gpx") and ET.fromstring(gpx).tag.endswith("gpx")
    with page.expect_download() as d:
        page.click("#downloads button[data-format='geojson']")
    feature = json.loads(Path(d.value.path()).read_text(encoding="utf-8"))
    assert feature["geometry"]["type"] == "LineString" and feature["properties"]["verified"] is True

    # a goal inside a building: the problem's message is shown, no route is drawn
    buildings = [u for u in served.field.units if not u.properties.get("fence")]
    big = max(buildings, key=lambda u: u.geometry.area).geometry.representative_point()
    inside = [float(v) for v in served.geo.to_lonlat(np.array([big.x, big.y]))]
    page.fill("#snap", "0")
    page.press("#snap", "Enter")  # the option plans at once (Enter), the same route without snapping
    page.wait_for_function("document.body.dataset.planning === '0'", timeout=30_000)
    page.click("#modes button[data-mode='B']")  # a placed plan is edited in a mode: re-place B
    page.evaluate("c => window.skyroute.map.jumpTo({center: c})", inside)  # clear of the profile and panel
    page.wait_for_timeout(200)
    page.mouse.click(*_pixel(page, inside))
    page.wait_for_function("document.body.dataset.routeStatus === '422'", timeout=30_000)
    status = page.inner_text("#status")
    assert status.startswith("B is inside building ") and "the previous route is kept" in status, status

    # keyboard: + zooms in, an arrow pans; the zoom-in button is disabled at the zoom limit
    z0 = page.evaluate("window.skyroute.map.getZoom()")
    page.focus(".maplibregl-canvas")
    page.keyboard.press("Equal")
    page.wait_for_function(f"window.skyroute.map.getZoom() > {z0} + 0.5", timeout=5_000)
    c0 = page.evaluate("window.skyroute.map.getCenter().lng")
    page.keyboard.press("ArrowRight")
    page.wait_for_function(f"window.skyroute.map.getCenter().lng > {c0}", timeout=5_000)
    page.evaluate("window.skyroute.map.jumpTo({zoom: window.skyroute.map.getMaxZoom()})")
    page.wait_for_timeout(100)
    assert page.locator(".maplibregl-ctrl-zoom-in").is_disabled()
    ctx.close()
    # the browser logs the 422 answer it was asked to provoke; nothing else
    assert [e for e in watch.errors if "status of 422" not in e] == [], watch.errors
    outside = [u for u in watch.requests if not u.startswith((live.url + "/", "blob:" + live.url, "data:"))]
    assert not outside, outside


@pytest.mark.slow
def test_phone_layout_and_pinch_zoom(live: LiveServer, browser: object) -> None:
    ctx = browser.new_context(
        viewport={"width": 390, "height": 844}, has_touch=True, is_mobile=True, device_scale_factor=2
    )
    page = ctx.new_page()
    watch = Watch(page)
    page.goto(live.url + "/")
    page.wait_for_function(READY, timeout=90_000)
    box = page.locator("#map").bounding_box()
    assert box is not None and box["width"] >= 389 and box["height"] >= 0.95 * 844  # full-screen map
    # the panel starts collapsed to its header and opens on demand
    assert page.locator("#panel-body").is_hidden()
    assert page.get_attribute("#panel-toggle", "aria-expanded") == "false"
    panel = page.locator("#panel").bounding_box()
    assert panel is not None and panel["height"] < 80
    page.click("#panel-toggle")
    assert page.locator("#panel-body").is_visible()
    panel = page.locator("#panel").bounding_box()
    assert panel is not None and panel["height"] <= 0.56 * 844 + 1  # a bottom sheet, the map stays visible
    page.click("#panel-toggle")
    # pinch (two fingers moving apart) zooms in, it does not pan
    z0 = page.evaluate("window.skyroute.map.getZoom()")
    cdp = ctx.new_cdp_session(page)
    cx, cy = 195, 400
    under = page.evaluate(f"window.skyroute.map.unproject([{cx}, {cy}]).toArray()")

    def touch(kind: str, d: float) -> None:
        points = (
            [] if kind == "touchEnd" else [{"x": cx - d, "y": cy, "id": 0}, {"x": cx + d, "y": cy, "id": 1}]
        )
        cdp.send("Input.dispatchTouchEvent", {"type": kind, "touchPoints": points})

    touch("touchStart", 30)
    for d in range(35, 150, 8):
        touch("touchMove", d)
        page.wait_for_timeout(16)
    touch("touchEnd", 0)
    page.wait_for_timeout(400)
    z1 = page.evaluate("window.skyroute.map.getZoom()")
    assert z1 > z0 + 1.0, (z0, z1)
    # the place under the fingers' midpoint stays there: a zoom, not a pan
    p = page.evaluate("ll => window.skyroute.map.project(ll)", under)
    assert abs(p["x"] - cx) < 25 and abs(p["y"] - cy) < 25, (p, cx, cy)
    ctx.close()
    assert not watch.errors, watch.errors


@pytest.mark.slow
def test_live_zones_are_drawn_in_chromium(browser: object) -> None:
    import urllib.request

    from skyroute.cli.common import fence_clip_circle

    city = fence_clip_circle(load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=250.0))
    served = ServedMap("helsinki", city, skyroute.decompose(city.field, min_cell_m=8.0))
    centre = _free_lonlat(served, (0.0, 0.0))
    zone = {"type": "Feature", "properties": {"id": "crane", "radius_m": 30},
            "geometry": {"type": "Point", "coordinates": centre}}  # fmt: skip
    with LiveServer(create_app([served])) as srv:
        req = urllib.request.Request(
            srv.url + "/v1/maps/helsinki/zones",
            data=json.dumps(zone).encode(),
            headers={"Content-Type": "application/json"},
        )
        with urllib.request.urlopen(req, timeout=60) as resp:
            assert resp.status == 201
        ctx = browser.new_context(viewport={"width": 1000, "height": 700})
        page = ctx.new_page()
        watch = Watch(page)
        page.goto(srv.url + "/")
        page.wait_for_function(READY, timeout=90_000)
        assert page.evaluate("document.body.dataset.zones") == "1"
        x, y = _pixel(page, centre)
        hits = page.evaluate(
            "p => window.skyroute.map.queryRenderedFeatures([p[0], p[1]], {layers: ['zones-fill']})"
            ".map(f => f.properties.id)",
            [x, y],
        )
        assert hits == ["crane"]
        page.mouse.move(x, y)  # the tooltip names it (as text)
        page.wait_for_function("!document.getElementById('tooltip').hidden", timeout=10_000)
        tip = page.inner_text("#tooltip")
        assert "no-fly zone crane" in tip and "applies now" in tip
        assert "No-fly zones" in page.inner_text("#legend")
        far = _pixel(page, _free_lonlat(served, (-180.0, 0.0)))
        assert (
            page.evaluate(
                "p => window.skyroute.map"
                ".queryRenderedFeatures([p[0], p[1]], {layers: ['zones-fill']}).length",
                list(far),
            )
            == 0
        )
        assert not watch.errors, watch.errors
        ctx.close()
