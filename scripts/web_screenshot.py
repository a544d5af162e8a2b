"""Screenshot of the web planner for the README: skyroute serve on 127.0.0.1, headless Chromium, one route.

    python scripts/web_screenshot.py docs/figures/web_planner.png

Needs skyroute[serve], Playwright for Python and a Chromium (/usr/bin/chromium or $SKYROUTE_CHROMIUM).
"""

from __future__ import annotations

import os
import sys
import threading
import time
from pathlib import Path

import numpy as np
import uvicorn
from playwright.sync_api import sync_playwright

import skyroute
from skyroute.map import DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M, default_map_path, load_city
from skyroute.serve import ServedMap
from skyroute.serve.app import create_app

ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run",
]  # fmt: skip


def main() -> None:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/figures/web_planner.png")
    city = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=DEFAULT_MAP_RADIUS_M)
    served = ServedMap("helsinki", city, skyroute.decompose(city.field, min_cell_m=3.0))
    server = uvicorn.Server(
        uvicorn.Config(create_app([served]), host="127.0.0.1", port=8765, log_level="warning")
    )
    threading.Thread(target=server.run, daemon=True).start()
    while not server.started:
        time.sleep(0.1)
    dec = served.decomposition
    ok = np.flatnonzero((dec.zones == dec.safest_zone) & (dec.sizes >= 8))

    def near(xy: tuple[float, float]) -> list[float]:
        k = ok[np.argmin(np.hypot(*(dec.centers[ok] - np.array(xy)).T))]
        return [float(v) for v in city.to_lonlat(dec.centers[k])]

    exe = os.environ.get("SKYROUTE_CHROMIUM", "/usr/bin/chromium")
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, headless=True, args=ARGS)
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        page.goto("http://127.0.0.1:8765/")
        page.wait_for_function("document.body.dataset.ready === '1'", timeout=120_000)
        for ll in (near((-260.0, -200.0)), near((300.0, 230.0))):
            p = page.evaluate("ll => window.skyroute.map.project(ll)", ll)
            page.mouse.click(p["x"], p["y"])
            page.wait_for_timeout(300)
        page.wait_for_function("document.body.dataset.routeStatus === '200'", timeout=60_000)
        page.mouse.move(1, 1)
        page.wait_for_timeout(1500)
        page.screenshot(path=str(out))
        browser.close()
    server.should_exit = True
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
