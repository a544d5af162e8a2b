"""Helpers of the web planner's browser tests: a Playwright page on the planner, and points of the map.

The page is driven through its documented hooks (``docs/web.md``).
"""

from __future__ import annotations

import json
import urllib.request
from typing import Any

import numpy as np
import pytest
import shapely

from live_helpers import LiveServer
from skyroute.serve import ServedMap

READY = "document.body.dataset.ready === '1'"
OK = "document.body.dataset.routeStatus === '200' && document.body.dataset.planning === '0'"
DEVICES = {
    "desktop": {"viewport": {"width": 1280, "height": 800}},
    "phone": {"viewport": {"width": 390, "height": 844}, "has_touch": True, "is_mobile": True,
              "device_scale_factor": 2},
}  # fmt: skip


class Page:
    """One browser page on the planner, with its console errors, and helpers to place points."""

    def __init__(self, browser: Any, url: str, device: str) -> None:
        self.ctx = browser.new_context(accept_downloads=True, **DEVICES[device])
        self.page = self.ctx.new_page()
        self.phone = device == "phone"
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.goto(url + "/")
        self.page.wait_for_function(READY, timeout=90_000)

    def eval(self, js: str, arg: Any = None) -> Any:
        return self.page.evaluate(js, arg)

    def pixel(self, lonlat: list[float]) -> tuple[float, float]:
        p = self.eval("ll => window.skyroute.map.project(ll)", lonlat)
        return float(p["x"]), float(p["y"])

    def show(self, points: list[list[float]]) -> None:
        """Fit the map to the points, so each is on screen (and clear of the panel)."""
        pts = np.array(points)
        box = [
            [float(pts[:, 0].min()), float(pts[:, 1].min())],
            [float(pts[:, 0].max()), float(pts[:, 1].max())],
        ]
        # clear of the panel, the time bar (top) and the altitude profile (bottom)
        pad = (
            {"top": 110, "bottom": 200, "left": 40, "right": 60}
            if self.phone
            else {"top": 70, "bottom": 180, "left": 360, "right": 80}
        )
        self.eval("a => window.skyroute.map.fitBounds(a[0], {padding: a[1], animate: false})", [box, pad])
        self.page.wait_for_timeout(150)

    def tap(self, lonlat: list[float]) -> None:
        x, y = self.pixel(lonlat)
        if self.phone:
            self.page.touchscreen.tap(x, y)
        else:
            self.page.mouse.click(x, y)

    def press(self, selector: str) -> None:
        """Press a panel control (opening the bottom sheet on a phone first, closing it after)."""
        if self.phone and self.page.locator("#panel-body").is_hidden():
            self.page.click("#panel-toggle")
        self.page.locator(selector).scroll_into_view_if_needed()
        if self.phone:
            self.page.tap(selector)
        else:
            self.page.click(selector)

    def close_panel(self) -> None:
        if self.phone and self.page.locator("#panel-body").is_visible():
            self.page.click("#panel-toggle")

    def route(self) -> dict[str, Any]:
        return self.eval("window.skyroute.state.plan.route")  # type: ignore[no-any-return]

    def plan_ab(self, a: list[float], b: list[float]) -> dict[str, Any]:
        self.show([a, b])
        self.tap(a)
        self.tap(b)
        self.page.wait_for_function(OK, timeout=60_000)
        return self.route()

    def done(self, allowed: tuple[str, ...] = ()) -> None:
        self.ctx.close()
        errors = [e for e in self.errors if not any(a in e for a in allowed)]
        assert errors == [], errors
        assert all(u.startswith(("http://127.0.0.1", "blob:", "data:")) for u in self.requests), self.requests


def free_point(served: ServedMap, xy: tuple[float, float]) -> list[float]:
    """(lon, lat) of the centre of the big safest-zone leaf nearest to ``xy`` [m]."""
    dec = served.decomposition
    ok = np.flatnonzero((dec.zones == dec.safest_zone) & (dec.sizes >= 8.0))
    k = ok[np.argmin(np.hypot(*(dec.centers[ok] - np.array(xy)).T))]
    return [float(v) for v in served.geo.to_lonlat(dec.centers[k])]


def inside_near_edge(served: ServedMap, depth_m: float) -> tuple[list[float], Any]:
    """A point ``depth_m`` inside a blocking building near (0, 0), with open air just outside it."""
    units = sorted(
        (u for u in served.field.units if not u.properties.get("fence")),
        key=lambda u: u.geometry.distance(shapely.Point(0, 0)),
    )
    everything = shapely.union_all([u.geometry for u in units])
    for u in units[:40]:
        g = u.geometry
        ring = g.exterior if hasattr(g, "exterior") else g.geoms[0].exterior
        for t in np.linspace(0, ring.length, 24, endpoint=False):
            p = ring.interpolate(t)
            q = ring.interpolate(t + 1.0)
            nx, ny = q.y - p.y, -(q.x - p.x)
            n = np.hypot(nx, ny)
            for sign in (1, -1):
                inner = shapely.Point(p.x - sign * depth_m * nx / n, p.y - sign * depth_m * ny / n)
                outer = shapely.Point(p.x + sign * 15 * nx / n, p.y + sign * 15 * ny / n)
                if (
                    g.contains(inner)
                    and ring.distance(inner) >= depth_m * 0.8  # inside, depth_m from the edge
                    and everything.distance(outer) > 8
                ):
                    ll = served.geo.to_lonlat(np.array([inner.x, inner.y]))
                    return [float(v) for v in ll], inner
    pytest.fail("no building edge with open air next to it")


def zones_of(live: LiveServer) -> dict[str, Any]:
    with urllib.request.urlopen(live.url + "/v1/maps/helsinki/zones", timeout=60) as r:
        return json.loads(r.read())  # type: ignore[no-any-return]
