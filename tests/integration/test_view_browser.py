"""The offline HTML map in a real browser: headless Chromium driven by Playwright.

Skips (with the reason) when Playwright for Python or a Chromium binary is not
installed. Uses the system Chromium (``/usr/bin/chromium`` or
``$SKYROUTE_CHROMIUM``); never ``playwright install``.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

import skyroute

pytest.importorskip("matplotlib")
from skyroute.map import DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M, default_map_path, load_city
from skyroute.viz import write_html_map

CHROMIUM_FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def _chromium() -> str:
    for cand in (os.environ.get("SKYROUTE_CHROMIUM"), "/usr/bin/chromium", shutil.which("chromium"),
                 shutil.which("chromium-browser")):  # fmt: skip
        if cand and Path(cand).exists():
            return cand
    pytest.skip("Chromium not found (apt-get install chromium, or set SKYROUTE_CHROMIUM)")


@pytest.fixture(scope="module")
def page_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    city = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=DEFAULT_MAP_RADIUS_M)
    dec = skyroute.decompose(city.field, min_cell_m=4.0)
    planner = skyroute.Planner(dec)
    r1 = planner.plan(np.array([-300.0, -250.0]), np.array([300.0, 250.0]), snap_m=60.0)
    r2 = planner.plan(np.array([-300.0, 250.0]), np.array([250.0, -300.0]), snap_m=60.0)
    path = tmp_path_factory.mktemp("view") / "map.html"
    routes = [
        {"waypoints": r1.waypoints, "name": "north-east", "properties": {"length_m": r1.length_m}},
        r2,
    ]
    write_html_map(city, path, routes=routes, decomposition=dec)
    return path


def test_view_in_headless_chromium(page_file: Path, tmp_path: Path) -> None:
    sync_api = pytest.importorskip("playwright.sync_api", reason="needs the playwright package (pip)")
    exe = _chromium()
    errors: list[str] = []
    requests: list[str] = []
    with sync_api.sync_playwright() as pw:
        try:
            ctx = pw.chromium.launch_persistent_context(
                str(tmp_path / "profile"), executable_path=exe, headless=True, args=CHROMIUM_FLAGS,
                viewport={"width": 1200, "height": 800},
            )  # fmt: skip
        except Exception as exc:  # the driver or the browser cannot start here
            pytest.skip(f"Chromium could not be started by Playwright: {exc}")
        try:
            page = ctx.new_page()
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("request", lambda r: requests.append(r.url))
            page.goto(page_file.as_uri())
            page.wait_for_selector("body[data-ready='1']", timeout=10_000)

            # the layers exist and are drawn
            for layer in ("layer-buildings", "layer-cells", "layer-routes", "layer-tiles"):
                assert page.locator(f"#{layer}").count() == 1, layer
            assert page.locator("#layer-buildings path").count() > 100
            assert page.locator("#layer-cells path.cell").count() >= 3
            assert page.locator("#route-0").count() == 1 and page.locator("#route-1").count() == 1
            assert page.locator("#layer-tiles").is_hidden()  # the online background is off by default
            page.screenshot(path=str(tmp_path / "initial.png"))

            # toggle the buildings off and on
            assert page.locator("#layer-buildings").is_visible()
            page.click("#toggle-buildings")
            assert page.locator("#layer-buildings").is_hidden()
            page.screenshot(path=str(tmp_path / "no-buildings.png"))
            page.click("#toggle-buildings")
            assert page.locator("#layer-buildings").is_visible()

            # the mouse readout shows lon/lat on the map (Helsinki: lat 60.17, lon 24.9x)
            box = page.locator("#map").bounding_box()
            assert box is not None
            page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
            readout = page.locator("#coords").inner_text()
            assert "lat 60.1" in readout and "lon 24.9" in readout, readout

            # wheel zoom shrinks the viewBox; drag pans it
            before = page.get_attribute("#map", "viewBox")
            page.mouse.wheel(0, -400)
            page.wait_for_timeout(100)
            zoomed = page.get_attribute("#map", "viewBox")
            assert before and zoomed and float(zoomed.split()[2]) < float(before.split()[2])
            page.mouse.move(box["x"] + 300, box["y"] + 300)
            page.mouse.down()
            page.mouse.move(box["x"] + 400, box["y"] + 350, steps=5)
            page.mouse.up()
            panned = page.get_attribute("#map", "viewBox")
            assert panned and float(panned.split()[0]) < float(zoomed.split()[0])
            page.click("#zoom-reset")

            # clicking a route in the legend shows its metrics
            page.click(".route-item[data-i='0']")
            info = page.locator("#info").inner_text()
            assert "north-east" in info and "peak_risk" in info and "length_m" in info, info
            page.screenshot(path=str(tmp_path / "selected.png"))
        finally:
            ctx.close()
    assert not errors, errors
    assert all(u.startswith(("file:", "data:", "about:")) for u in requests), requests
    assert (tmp_path / "initial.png").stat().st_size > 10_000
