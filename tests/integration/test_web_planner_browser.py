"""The web planner as a user meets it (issue 29), on a desktop (1280x800) and a phone (390x844, touch):
headless Debian Chromium (WebGL on SwiftShader) driven by Playwright against the service on uvicorn
at 127.0.0.1.

Each test drives the page through its documented hooks (``docs/web.md``): ``body[data-ready]``,
``body[data-route-status]``, ``body[data-route-warning]``, ``body[data-zones]`` and
``window.skyroute.state``. Skips (with the reason) when Playwright or Chromium is absent.
"""

from __future__ import annotations

import json
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely

import skyroute
from skyroute import DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M, default_map_path, load_city
from skyroute.serve import ServedMap

sync_api = pytest.importorskip("playwright.sync_api", reason="needs the playwright package (pip)")
pytest.importorskip("uvicorn", reason="needs the serve extra (uvicorn)")
from live_helpers import LiveServer, launch_chromium  # noqa: E402
from skyroute.serve.app import create_app  # noqa: E402
from web_helpers import DEVICES, OK, Page, free_point, inside_near_edge, zones_of  # noqa: E402

pytestmark = [pytest.mark.slow, pytest.mark.parametrize("device", list(DEVICES))]


@pytest.fixture(scope="module")
def served() -> ServedMap:
    city = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=DEFAULT_MAP_RADIUS_M)
    m = ServedMap("helsinki", city, skyroute.decompose(city.field, min_cell_m=4.0))
    m.warm()
    return m


@pytest.fixture(scope="module")
def live(served: ServedMap) -> Iterator[LiveServer]:
    with LiveServer(create_app([served])) as srv:
        yield srv


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with sync_api.sync_playwright() as pw:
        b = launch_chromium(pw)
        yield b
        b.close()


# -- 1: the download is the route on screen ---------------------------------------------------------
def test_download_is_the_route_on_screen(
    live: LiveServer, served: ServedMap, browser: Any, device: str
) -> None:
    p = Page(browser, live.url, device)
    a, b = free_point(served, (-150.0, -120.0)), free_point(served, (200.0, 140.0))
    first = p.plan_ab(a, b)
    # changing the risk weight (Enter) plans again with it: the route shown is the new one
    p.press("#risk-weight")
    p.page.fill("#risk-weight", "0")
    p.page.press("#risk-weight", "Enter")
    p.page.wait_for_function(
        f"{OK} && window.skyroute.state.plan.route.properties.risk_weight === 0", timeout=60_000
    )
    shown = p.route()
    assert shown["properties"]["length_m"] <= first["properties"]["length_m"] + 1e-6
    n_requests = len([u for u in p.requests if u.endswith("/routes")])
    for fmt in ("plan", "gpx", "geojson"):
        with p.page.expect_download() as d:
            p.press(f"#downloads button[data-format='{fmt}']")
        name = d.value.suggested_filename
        assert name.startswith("helsinki-A") and "-B" in name and name.endswith("." + fmt), name
        text = Path(d.value.path()).read_text(encoding="utf-8")
        if fmt == "plan":
            items = json.loads(text)["mission"]["items"]
            coords = [it["params"][4:6] for it in items if it.get("command") == 16]  # NAV_WAYPOINT
            assert len(coords) == len(shown["geometry"]["coordinates"])
            assert np.allclose(np.array(coords)[:, ::-1], np.array(shown["geometry"]["coordinates"])[:, :2])
        if fmt == "geojson":
            assert json.loads(text)["geometry"]["coordinates"] == shown["geometry"]["coordinates"]
    # no download planned again: the only plan requests are the two plans
    assert len([u for u in p.requests if u.endswith("/routes")]) == n_requests
    p.done()


# -- 2: clicks in or near buildings ---------------------------------------------------------------------
def test_point_in_a_building_is_moved_and_said(
    live: LiveServer, served: ServedMap, browser: Any, device: str
) -> None:
    p = Page(browser, live.url, device)
    a = free_point(served, (-150.0, -120.0))
    inside, _inner = inside_near_edge(served, 3.0)
    route = p.plan_ab(a, inside)
    pts = route["properties"]["points"]
    assert pts[-1]["label"] == "B" and pts[-1]["moved_m"] >= 2.0
    status = p.page.inner_text("#status")
    assert "B was inside a building" in status and "moved to the nearest open air" in status, status
    # the B marker moved to the point the route starts from, out of the building
    marker = p.eval("window.skyroute.state.markers.B.getLngLat().toArray()")
    assert np.allclose(marker, route["geometry"]["coordinates"][-1][:2], atol=1e-7)
    xy = served.geo.to_local(np.array(marker))
    assert not any(u.geometry.contains(shapely.Point(*xy)) for u in served.field.units)
    # snap 0 and a point in the building: the error names B and says what to do; the route stays
    p.press("#snap")
    p.page.fill("#snap", "0")
    p.page.press("#snap", "Enter")  # replans with snap 0: the moved B is in open air, so it works
    p.page.wait_for_function(OK, timeout=60_000)
    p.close_panel()
    good = p.route()
    p.press("#modes button[data-mode='B']")
    p.close_panel()
    p.tap(inside)
    p.page.wait_for_function("document.body.dataset.routeStatus === '422'", timeout=60_000)
    status = p.page.inner_text("#status")
    assert status.startswith("B is inside building ") and "move it into open air" in status, status
    assert "previous route is kept" in status
    assert p.route()["geometry"] == good["geometry"]
    back = p.eval("window.skyroute.state.markers.B.getLngLat().toArray()")
    assert np.allclose(back, good["geometry"]["coordinates"][-1][:2], atol=1e-7)  # B went back
    p.done(allowed=("status of 422",))


def test_walled_courtyard_is_said_in_words(browser: Any, device: str, tmp_path: Path) -> None:
    proj = skyroute.LocalProjection.from_center(24.0, 60.0)
    outer = [(-50, -50), (50, -50), (50, 50), (-50, 50), (-50, -50)]
    hole = [(-20, -20), (-20, 20), (20, 20), (20, -20), (-20, -20)]
    ring = lambda pts: proj.to_lonlat(np.array(pts, dtype=float)).tolist()  # noqa: E731
    doc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"building": "yes", "height": 40},
         "geometry": {"type": "Polygon", "coordinates": [ring(outer), ring(hole)]}}]}  # fmt: skip
    path = tmp_path / "courtyard.geojson"
    path.write_text(json.dumps(doc), encoding="utf-8")
    city = load_city(path, altitude_m=20.0, center=(24.0, 60.0), radius_m=200.0)
    m = ServedMap("courtyard", city, skyroute.decompose(city.field, min_cell_m=2.0))
    with LiveServer(create_app([m])) as srv:
        p = Page(browser, srv.url, device)
        a = [float(v) for v in city.to_lonlat(np.array([-120.0, 0.0]))]
        yard = [float(v) for v in city.to_lonlat(np.array([0.0, 0.0]))]
        assert p.eval("document.body.dataset.basemap") == "0"  # a user's GeoJSON map: no basemap
        p.show([a, yard])
        p.tap(a)
        p.tap(yard)
        p.page.wait_for_function("document.body.dataset.routeStatus === '409'", timeout=60_000)
        status = p.page.inner_text("#status")
        assert "no way joins A and B at 20 m" in status and "courtyard" in status, status
        for jargon in ("from from", "to to", "searched", "cells", "(-", "start (", "goal ("):
            assert jargon not in status, (jargon, status)
        if p.phone:  # the panel is collapsed: the status is still on screen
            assert p.page.locator("#panel-body").is_hidden() and p.page.locator("#status").is_visible()
        p.done(allowed=("status of 409",))


# -- 3: a phone talks back --------------------------------------------------------------------------------
def test_status_and_tooltips_on_screen(
    live: LiveServer, served: ServedMap, browser: Any, device: str
) -> None:
    p = Page(browser, live.url, device)
    hint = p.page.locator("#hint").text_content() or ""
    if p.phone:
        assert "Tap" in hint and "Click" not in hint and "Keys" not in hint
        assert p.page.locator("#panel-body").is_hidden()
    else:
        assert "Click" in hint and "Keys" in hint
    p.plan_ab(free_point(served, (-150.0, -120.0)), free_point(served, (150.0, 120.0)))
    # status and the route's summary stay in view, with the panel collapsed on a phone
    assert p.page.locator("#status").is_visible() and p.page.locator("#summary").is_visible()
    assert " m · risk " in p.page.inner_text("#summary")
    # a building's tooltip: shown (tap or hover), inside the screen, and gone on the next tap / move away
    centre = [float(v) for v in served.geo.to_lonlat(np.array([0.0, 0.0]))]
    big = min(
        (u for u in served.field.units if not u.properties.get("fence")),
        key=lambda u: u.geometry.distance(shapely.Point(0, 0)) - u.geometry.area**0.5,
    )
    rp = big.geometry.representative_point()
    ll = [float(v) for v in served.geo.to_lonlat(np.array([rp.x, rp.y]))]
    p.eval("ll => window.skyroute.map.jumpTo({center: ll, zoom: 18})", ll)
    p.page.wait_for_timeout(300)
    vw = p.page.viewport_size["width"]
    x = vw - 12  # next to the right edge: the tooltip must turn to stay on screen
    y = 300.0
    target = p.eval("a => window.skyroute.map.unproject(a).toArray()", [x, y])
    p.eval(
        "a => window.skyroute.map.jumpTo({center: [2 * a[1][0] - a[0][0], 2 * a[1][1] - a[0][1]]})",
        [target, ll],
    )
    p.page.wait_for_timeout(300)
    if p.phone:
        p.page.touchscreen.tap(x, y)
    else:
        p.page.mouse.move(x, y)
    p.page.wait_for_function("!document.getElementById('tooltip').hidden", timeout=10_000)
    box = p.page.locator("#tooltip").bounding_box()
    assert box is not None and box["x"] >= 0 and box["x"] + box["width"] <= vw, box
    if p.phone:
        p.page.touchscreen.tap(x, y)
    else:
        p.page.hover("#status")  # off the map, onto the panel: the map's mouseout hides it
    p.page.wait_for_function("document.getElementById('tooltip').hidden", timeout=10_000)
    assert centre
    p.done()


# -- 4: zones by hand, and from other clients ---------------------------------------------------------------
def test_zones_drawn_uploaded_deleted_and_pushed(
    live: LiveServer, served: ServedMap, browser: Any, device: str, tmp_path: Path
) -> None:
    p = Page(browser, live.url, device)
    a, b = free_point(served, (-180.0, 0.0)), free_point(served, (180.0, 0.0))
    first = p.plan_ab(a, b)
    line = shapely.LineString(served.geo.to_local(np.array(first["geometry"]["coordinates"])[:, :2]))
    half = line.interpolate(0.5, normalized=True)  # the route's middle, far from A and B
    mid = [float(v) for v in served.geo.to_lonlat(np.array([half.x, half.y]))]
    # draw a circle on the route's middle, named, with a band and a time window
    p.press("#zone-name")
    p.page.fill("#zone-name", f"crane {device}")
    p.page.fill("#zone-lower", "0")
    p.page.fill("#zone-upper", "120")
    p.page.fill("#zone-start", "2020-01-01T00:00")
    p.page.fill("#zone-end", "2099-01-01T00:00")
    p.page.fill("#zone-radius", "25")
    p.press("#zone-circle")
    p.close_panel()
    p.tap(mid)
    p.page.wait_for_function(
        f"{OK} && window.skyroute.state.plan.route.properties.zones_applied.length === 1", timeout=60_000
    )
    listing = zones_of(live)
    mine = [f for f in listing["features"] if f["properties"].get("name") == f"crane {device}"]
    assert len(mine) == 1 and mine[0]["properties"]["volumes"][0]["upper"] == "120 m AGL"
    assert "2099-01-01" in mine[0]["properties"]["time"]
    routed = served.geo.to_local(np.array(p.route()["geometry"]["coordinates"])[:, :2])
    centre = served.geo.to_local(np.array(mid))
    assert shapely.LineString(routed).distance(shapely.Point(*centre)) >= 25 - 0.5
    assert p.page.locator(f"#zone-list li[data-zone='{mine[0]['properties']['id']}']").count() == 1
    # a zone added by another client appears without a reload
    other = {"type": "Feature", "properties": {"id": f"other-{device}", "radius_m": 10},
             "geometry": {"type": "Point", "coordinates": free_point(served, (0.0, -200.0))}}  # fmt: skip
    req = urllib.request.Request(
        live.url + "/v1/maps/helsinki/zones",
        data=json.dumps(other).encode(),
        headers={"Content-Type": "application/json"},
    )
    urllib.request.urlopen(req, timeout=60).close()
    p.page.wait_for_function(
        f"document.querySelector(\"#zone-list li[data-zone='other-{device}']\") !== null", timeout=20_000
    )
    # upload a GeoJSON zone file
    upload = tmp_path / "zone.geojson"
    upload.write_text(
        json.dumps(
            {
                "type": "FeatureCollection",
                "features": [
                    {
                        "type": "Feature",
                        "properties": {"id": f"upload-{device}", "name": "upload", "radius_m": 8},
                        "geometry": {"type": "Point", "coordinates": free_point(served, (0.0, 200.0))},
                    }
                ],
            }
        ),
        encoding="utf-8",
    )
    if p.phone and p.page.locator("#panel-body").is_hidden():
        p.page.click("#panel-toggle")
    p.page.set_input_files("#zone-file", str(upload))
    p.page.wait_for_function(
        f"document.querySelector(\"#zone-list li[data-zone='upload-{device}']\") !== null", timeout=20_000
    )
    # delete the drawn zone: the route goes back through the middle
    p.press(f"#zone-list li[data-zone='{mine[0]['properties']['id']}'] button.delete-zone")
    p.page.wait_for_function(
        f"{OK} && window.skyroute.state.plan.route.properties.zones_applied.length === 2", timeout=60_000
    )
    ids = {f["properties"]["id"] for f in zones_of(live)["features"]}
    assert mine[0]["properties"]["id"] not in ids
    for ident in (f"other-{device}", f"upload-{device}"):  # leave the map as found
        urllib.request.urlopen(
            urllib.request.Request(f"{live.url}/v1/maps/helsinki/zones/{ident}", method="DELETE"), timeout=60
        ).close()
    p.done()


# -- 5: the basemap ------------------------------------------------------------------------------------------
def test_basemap_under_the_buildings(live: LiveServer, browser: Any, device: str) -> None:
    p = Page(browser, live.url, device)
    ids = p.eval("window.skyroute.map.getStyle().layers.map(l => l.id)")
    base = [i for i in ids if i.startswith("basemap-")]
    assert {"basemap-water", "basemap-park", "basemap-street"} <= set(base)
    assert max(ids.index(i) for i in base) < ids.index("buildings-fill")  # drawn under the buildings
    assert int(p.eval("document.body.dataset.basemap")) > 500
    p.page.wait_for_function(
        "window.skyroute.map.querySourceFeatures('basemap').length > 100", timeout=30_000
    )  # tiled by the map's worker
    assert "OpenStreetMap contributors" in p.page.inner_text(".maplibregl-ctrl-attrib")
    # names: places always, street names when zoomed in
    assert p.page.locator(".basemap-place", has_text="Kluuvi").count() == 1
    p.eval("window.skyroute.map.jumpTo({zoom: 17})")
    p.page.wait_for_timeout(300)
    assert p.page.locator(".basemap-street-name:visible").count() > 3
    p.done()


# -- 7: editing a plan ---------------------------------------------------------------------------------------
def test_edit_plan_replace_swap_and_vias(
    live: LiveServer, served: ServedMap, browser: Any, device: str
) -> None:
    p = Page(browser, live.url, device)
    a, b = free_point(served, (-150.0, -100.0)), free_point(served, (150.0, 100.0))
    p.plan_ab(a, b)
    # a later tap does not move B: the mode is off until chosen
    assert p.eval("window.skyroute.state.mode") is None
    a2 = free_point(served, (-150.0, 100.0))
    p.show([a, b, a2])
    p.press("#modes button[data-mode='A']")
    p.close_panel()
    p.tap(a2)
    p.page.wait_for_function(OK, timeout=60_000)
    r = p.route()["geometry"]["coordinates"]
    assert np.allclose(r[0][:2], a2, atol=2e-5) and np.allclose(r[-1][:2], b, atol=1e-7)
    # swap
    p.press("#swap")
    p.page.wait_for_function(
        f"{OK} && Math.abs(window.skyroute.state.plan.route.geometry.coordinates[0][0] - {b[0]}) < 2e-5",
        timeout=60_000,
    )
    # add a via, then drag it: the route passes through it
    via = free_point(served, (0.0, -200.0))
    p.show([a2, b, via])
    p.press("#modes button[data-mode='via']")
    p.close_panel()
    p.tap(via)
    p.page.wait_for_function(
        f"{OK} && window.skyroute.state.plan.route.properties.points.length === 3", timeout=60_000
    )
    assert p.page.locator(".marker-via").count() == 1
    via2 = free_point(served, (60.0, -220.0))
    x0, y0 = p.pixel(p.eval("window.skyroute.state.plan.vias[0]"))
    x1, y1 = p.pixel(via2)
    if p.phone:
        cdp = p.ctx.new_cdp_session(p.page)
        for kind, (x, y) in (
            [("touchStart", (x0, y0))]
            + [("touchMove", (x0 + (x1 - x0) * t / 8, y0 + (y1 - y0) * t / 8)) for t in range(1, 9)]
            + [("touchEnd", (x1, y1))]
        ):
            pts = [] if kind == "touchEnd" else [{"x": x, "y": y, "id": 0}]
            cdp.send("Input.dispatchTouchEvent", {"type": kind, "touchPoints": pts})
            p.page.wait_for_timeout(20)
    else:
        p.page.mouse.move(x0, y0)
        p.page.mouse.down()
        p.page.mouse.move(x1, y1, steps=8)
        p.page.mouse.up()
    p.page.wait_for_function(
        f"{OK} && Math.abs(window.skyroute.state.plan.route.properties.points[1].requested[0]"
        f" - {via[0]}) > 1e-6",
        timeout=60_000,
    )
    route = p.route()
    used = route["properties"]["points"][1]["used"]
    assert np.allclose(used, via2, atol=4e-5)  # within the drag's pixel rounding
    xy = served.geo.to_local(np.array(route["geometry"]["coordinates"])[:, :2])
    assert shapely.LineString(xy).distance(shapely.Point(*served.geo.to_local(np.array(used)))) < 0.01
    assert p.page.locator("#altitude").inner_text().strip() == f"{DEFAULT_MAP_ALTITUDE_M:g} m"
    p.done()


# -- 8: risky looks risky; bad options are named -------------------------------------------------------------
def test_risk_colours_warning_and_checked_options(
    live: LiveServer, served: ServedMap, browser: Any, device: str
) -> None:
    p = Page(browser, live.url, device)
    assert p.page.title().startswith("Helsinki center")
    a = free_point(served, (-150.0, -120.0))
    _, inner = inside_near_edge(served, 1.0)
    b = [float(v) for v in served.geo.to_lonlat(np.array([inner.x, inner.y]))]
    route = p.plan_ab(a, b)  # B snapped out of a building: the route ends next to it
    props = route["properties"]
    # the coloured segments are in the map's source once its worker has tiled the new data
    p.page.wait_for_function(
        "window.skyroute.map.querySourceFeatures('route-risk').length >= 1", timeout=30_000
    )
    assert len(props["risk_profile"]["segment_peak_risk"]) == len(route["geometry"]["coordinates"]) - 1
    warn = props["peak_risk"] >= 0.6 or props["min_clearance_m"] < 5.0
    assert warn  # next to a building
    assert p.eval("document.body.dataset.routeWarning") == "1"
    assert "Careful" in p.page.inner_text("#status")
    assert p.page.locator("#clearance-marker").is_visible()
    assert p.page.locator("#clearance-marker").inner_text().endswith(" m")
    # a safe route is drawn without the warning
    p.press("#modes button[data-mode='B']")
    p.close_panel()
    safe_b = free_point(served, (-60.0, -160.0))
    p.show([a, safe_b])
    p.tap(safe_b)
    p.page.wait_for_function(OK + " && document.body.dataset.routeWarning === '0'", timeout=60_000)
    sp = p.route()["properties"]
    assert sp["peak_risk"] < 0.6 and sp["min_clearance_m"] >= 5.0
    if not p.phone:
        table = p.page.inner_text("#metrics")
        assert "e-" not in table and "route\troute" not in table
    # out-of-range options are named and nothing is planned
    n = len([u for u in p.requests if u.endswith("/routes")])
    for field, value, words in (("#risk-weight", "1000", "risk weight"), ("#snap", "-5", "snap")):
        p.press(field)
        p.page.fill(field, value)
        p.page.press(field, "Enter")
        p.page.wait_for_function("document.body.dataset.routeStatus === 'invalid'", timeout=10_000)
        assert words in p.page.inner_text("#status")
        assert p.page.get_attribute(field, "aria-invalid") == "true"
        p.page.fill(field, "1")
        p.page.press(field, "Enter")
        p.page.wait_for_function(OK, timeout=60_000)
    assert len([u for u in p.requests if u.endswith("/routes")]) == n + 2
    p.done()
