"""The web planner's altitude and airspace (issues 24, 25, 26 in the page), on a desktop (1280x800) and a
phone (390x844, touch): headless Debian Chromium driven by Playwright against the service on uvicorn at
127.0.0.1, with a real SQLite airspace store for the stored intents.

- flight levels chosen in the panel plan a 3D route; the altitude profile under the map draws it with
  the buildings it passes over, and the download carries its altitudes;
- others' intents from a file are drawn under the time slider, the route is deconflicted against them
  (its own volumes, checked here independently, never meet an active intent), and a flight that
  cannot get out is said in words;
- intents stored in the service (another client's flight) appear without a reload.
"""

from __future__ import annotations

import datetime as dt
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
from web_helpers import DEVICES, OK, Page, free_point  # noqa: E402

pytestmark = [pytest.mark.slow, pytest.mark.parametrize("device", list(DEVICES))]


@pytest.fixture(scope="module")
def served() -> ServedMap:
    city = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=DEFAULT_MAP_RADIUS_M)
    m = ServedMap("helsinki", city, skyroute.decompose(city.field, min_cell_m=4.0))
    m.warm()
    return m


@pytest.fixture(scope="module")
def live(served: ServedMap, tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    from skyroute.store import open_store

    store = open_store(f"sqlite:///{tmp_path_factory.mktemp('store') / 'airspace.db'}")
    with LiveServer(create_app([served], store=store)) as srv:
        yield srv


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with sync_api.sync_playwright() as pw:
        b = launch_chromium(pw)
        yield b
        b.close()


def _iso(t: dt.datetime) -> str:
    return t.astimezone(dt.UTC).isoformat(timespec="seconds").replace("+00:00", "Z")


def _intent(ident: str, ring_lonlat: np.ndarray, t0: dt.datetime, t1: dt.datetime) -> dict[str, Any]:
    """An Accepted F3548 OperationalIntent of one volume: the ring, every altitude, [t0, t1]."""
    when = {"value": _iso(t0), "format": "RFC3339"}, {"value": _iso(t1), "format": "RFC3339"}
    vertices = [{"lng": float(x), "lat": float(y)} for x, y in ring_lonlat]
    vol = {
        "volume": {
            "outline_polygon": {"vertices": vertices},
            "altitude_lower": {"value": -1000, "reference": "W84", "units": "M"},
            "altitude_upper": {"value": 10000, "reference": "W84", "units": "M"},
        },
        "time_start": when[0],
        "time_end": when[1],
    }
    ref = {
        "id": ident, "manager": "test-uss", "uss_availability": "Normal", "version": 1, "state": "Accepted",
        "ovn": f"ovn-{ident}", "time_start": when[0], "time_end": when[1],
        "uss_base_url": "https://uss.example", "subscription_id": "sub-1",
    }  # fmt: skip
    return {"reference": ref, "details": {"volumes": [vol], "off_nominal_volumes": [], "priority": 0}}


def _square(served: ServedMap, centre_m: np.ndarray, half_m: float) -> tuple[np.ndarray, shapely.Polygon]:
    c = np.asarray(centre_m, dtype=float)
    ring = c + half_m * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float)
    return np.asarray(served.geo.to_lonlat(ring)), shapely.Polygon(ring)


def _meets(
    route: dict[str, Any], outline_m: shapely.Polygon, t0: dt.datetime, t1: dt.datetime, served: ServedMap
) -> bool:
    """Whether one of the route's own volumes meets the outline during [t0, t1] (an independent 4D test)."""
    for v in route["properties"]["volumes"]:
        s, e = dt.datetime.fromisoformat(v["start"]), dt.datetime.fromisoformat(v["end"])
        if (
            s <= t1
            and t0 <= e
            and shapely.Polygon(served.geo.to_local(np.array(v["outline"]))).intersects(outline_m)
        ):
            return True
    return False


def _profile_clears_buildings(profile: dict[str, Any]) -> None:
    d, h = np.array(profile["distance_m"]), np.array(profile["altitude_m"])
    for b in profile["buildings"]:
        assert b["height_m"] is not None, b  # an unknown height is an obstacle: never flown over
        mid = (b["from_m"] + b["to_m"]) / 2
        assert np.interp(mid, d, h) > b["height_m"], (b, profile)


# -- issue 24 in the page: levels selectable, an altitude profile under the map ---------------------------
def test_levels_plan_a_3d_route_drawn_in_the_profile(
    live: LiveServer, served: ServedMap, browser: Any, device: str
) -> None:
    p = Page(browser, live.url, device)
    a, b = free_point(served, (-200.0, -150.0)), free_point(served, (220.0, 160.0))
    flat = p.plan_ab(a, b)
    prof = p.eval("window.skyroute.state.profile")
    assert int(p.eval("document.body.dataset.profile")) == len(prof["distance_m"]) >= 4
    assert max(prof["altitude_m"]) == DEFAULT_MAP_ALTITUDE_M and prof["altitude_m"][0] == 0
    assert prof["length_m"] == pytest.approx(flat["properties"]["length_m"], rel=0.01)
    _profile_clears_buildings(prof)
    if not p.phone:
        assert p.page.locator("#profile svg .profile-route").is_visible()
    # flight levels: chosen in the panel, planned at once
    p.press("#altitude-choice")
    p.page.select_option("#altitude-choice", "levels")
    levels_js = "Array.isArray(window.skyroute.state.plan.route.properties.flight_levels_m)"
    p.page.wait_for_function(f"{OK} && {levels_js}", timeout=180_000)
    route = p.route()
    props = route["properties"]
    assert props["flight_levels_m"] == [30.0, 60.0, 90.0] == p.eval("window.skyroute.state.levels")
    alts = props["altitudes_m"]
    assert alts[0] == 0 and alts[-1] == 0 and set(alts) - {0.0} <= {30.0, 60.0, 90.0}
    assert p.page.locator("#altitude").inner_text().strip() == "30 / 60 / 90 m"
    prof = p.eval("window.skyroute.state.profile")
    assert prof["altitude_m"] == alts and len(prof["distance_m"]) == len(route["geometry"]["coordinates"])
    _profile_clears_buildings(prof)
    assert "climb" in p.page.inner_text("#metrics") or p.phone
    # the download is this 3D route, with its altitudes
    with p.page.expect_download() as d:
        p.press("#downloads button[data-format='plan']")
    items = json.loads(Path(d.value.path()).read_text(encoding="utf-8"))["mission"]["items"]
    way = [it for it in items if it.get("command") == 16]
    assert {round(it["params"][6]) for it in way} == {round(v) for v in alts if v > 0}
    # a level ticked off: replanned over the rest; a via with levels is refused in words
    p.press("#level-90")
    two = "window.skyroute.state.plan.route.properties.flight_levels_m.length === 2"
    p.page.wait_for_function(f"{OK} && {two}", timeout=180_000)
    via = free_point(served, (0.0, -120.0))
    p.show([a, b, via])
    p.press("#modes button[data-mode='via']")
    p.close_panel()
    p.tap(via)
    p.page.wait_for_function("document.body.dataset.routeStatus === 'invalid'", timeout=10_000)
    assert "via points are not planned over flight levels" in p.page.inner_text("#status")
    p.done()


# -- issue 25 in the page: others' intents under a time slider, the route's volumes, deconfliction -----------
def test_intents_from_a_file_deconflict_the_route(
    live: LiveServer, served: ServedMap, browser: Any, device: str, tmp_path: Path
) -> None:
    p = Page(browser, live.url, device)
    a, b = free_point(served, (-220.0, 20.0)), free_point(served, (220.0, 20.0))
    first = p.plan_ab(a, b)
    assert "deconfliction" not in first["properties"]
    now = dt.datetime.now(dt.UTC)
    # "crane": active now on the middle of the route; "later": only from in 25 min
    line = shapely.LineString(served.geo.to_local(np.array(first["geometry"]["coordinates"])[:, :2]))
    mid_m = np.array(line.interpolate(0.5, normalized=True).coords[0])
    crane_ll, crane = _square(served, mid_m, 30.0)
    later_ll, later = _square(served, mid_m + np.array([0.0, 120.0]), 30.0)
    t_crane = (now - dt.timedelta(minutes=1), now + dt.timedelta(minutes=20))
    t_later = (now + dt.timedelta(minutes=25), now + dt.timedelta(minutes=90))  # past the slider's 1 h
    doc = [_intent(f"crane-{device}", crane_ll, *t_crane), _intent(f"later-{device}", later_ll, *t_later)]
    path = tmp_path / "intents.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    if p.phone:
        p.page.click("#panel-toggle")
    p.page.set_input_files("#intent-file", str(path))  # loaded, drawn and planned around at once
    p.page.wait_for_function("document.body.dataset.intents === '2'", timeout=10_000)
    assert p.page.locator(f"#intent-list li[data-intent='crane-{device}']").count() == 1
    p.page.wait_for_function(
        f"{OK} && Boolean(window.skyroute.state.plan.route.properties.deconfliction)", timeout=120_000
    )
    p.close_panel()
    route = p.route()
    dec = route["properties"]["deconfliction"]
    assert dec["intents"] == 2 and dec["strategy"] != "none", dec
    assert _meets(first, crane, *t_crane, served)  # the first route flew through the crane's volume
    assert not _meets(route, crane, *t_crane, served) and not _meets(route, later, *t_later, served)
    assert "other flight(s)" in p.page.inner_text("#status")
    p.page.wait_for_function(
        "window.skyroute.map.querySourceFeatures('route-volumes').length >= 1", timeout=30_000
    )  # tiled by the map's worker
    # the time slider, by keyboard: its start shows the crane, its end the later intent
    assert p.page.locator("#timebar").is_visible()
    p.page.focus("#time-slider")
    p.page.keyboard.press("Home")
    p.page.wait_for_function(
        f"window.skyroute.state.timeView.intents.join() === 'crane-{device}'", timeout=10_000
    )
    p.page.keyboard.press("End")
    p.page.wait_for_function(
        f"window.skyroute.state.timeView.intents.join() === 'later-{device}'", timeout=10_000
    )
    assert p.eval("window.skyroute.state.timeView.volumes.length") == 0  # the flight is over by then
    assert "intent(s) active" in p.page.inner_text("#time-label")
    # B inside the active crane volume, with no wait allowed: said in words, the route kept
    p.press("#modes button[data-mode='B']")
    p.close_panel()
    p.tap([float(v) for v in served.geo.to_lonlat(mid_m)])
    p.page.wait_for_function("document.body.dataset.routeStatus === '409'", timeout=120_000)
    status = p.page.inner_text("#status")
    assert "other flights block every way" in status and f"crane-{device}" in status, status
    assert p.route()["geometry"] == route["geometry"]
    p.done(allowed=("status of 409",))


# -- issue 26 in the page: the map's stored intents --------------------------------------------------
def test_stored_intents_appear_and_are_avoided(
    live: LiveServer, served: ServedMap, browser: Any, device: str
) -> None:
    p = Page(browser, live.url, device)
    assert p.eval("document.body.dataset.intents") == "0"
    # another client stores a flight across the map (skyroute's own USS endpoint, submitted)
    s, g = free_point(served, (0.0, -230.0)), free_point(served, (0.0, 230.0))
    body = {"from": s, "to": g, "ground_wgs84_m": 20.0, "submit": True, "flight_plan_id": f"north-{device}",
            "speed_m_s": 2.0}  # fmt: skip
    req = urllib.request.Request(
        live.url + "/v1/maps/helsinki/flights",
        data=json.dumps(body).encode(),
        headers={"Content-Type": "application/json"},
    )
    with urllib.request.urlopen(req, timeout=180) as r:
        stored = json.loads(r.read())
    assert stored["properties"]["submitted"] is True
    p.page.wait_for_function("Number(document.body.dataset.intents) >= 1", timeout=30_000)
    ident = p.eval("window.skyroute.state.intents.stored.map(i => i.reference.id)")
    assert f"north-{device}" in ident
    p.page.wait_for_function(
        "window.skyroute.map.querySourceFeatures('intents').length >= 1", timeout=30_000
    )  # tiled by the map's worker
    # a route across it, now: planned around the stored flight
    route = p.plan_ab(free_point(served, (-220.0, 0.0)), free_point(served, (220.0, 0.0)))
    assert route["properties"]["deconfliction"]["intents"] >= 1
    for v in stored["properties"]["operational_intent"]["volumes"]:
        ring = np.array([[q["lng"], q["lat"]] for q in v["volume"]["outline_polygon"]["vertices"]])
        outline = shapely.Polygon(served.geo.to_local(ring))
        t0 = dt.datetime.fromisoformat(v["time_start"]["value"])
        t1 = dt.datetime.fromisoformat(v["time_end"]["value"])
        assert not _meets(route, outline, t0, t1, served)
    # unticked: the page plans without them (the straight way through)
    p.press("#avoid-intents")
    p.page.wait_for_function(
        f"{OK} && !window.skyroute.state.plan.route.properties.deconfliction", timeout=120_000
    )
    gone = urllib.request.Request(
        f"{live.url}/flight_planning/v1/flight_plans/north-{device}", method="DELETE"
    )
    urllib.request.urlopen(gone, timeout=60).close()  # leave the store as found
    p.done()
