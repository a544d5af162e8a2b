"""The checked-route step: plan (with vias) -> round -> verify -> metrics -> properties."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely

import skyroute
from skyroute._errors import InvalidInputError, NoRouteError, UnsafeRouteError
from skyroute.map.projection import LocalProjection
from skyroute.route.checked import LONLAT_DECIMALS, CheckedRoute, check_waypoints, checked_route
from skyroute.route.verify import verify_route

CENTER = (24.94, 60.17)  # (lon, lat)
PROJ = LocalProjection.from_center(*CENTER)
# local metres: a tall block in the middle, and a tall courtyard building around a closed yard
BLOCK = shapely.box(-20, -20, 20, 20)
COURTYARD = shapely.Polygon(
    [(40, 40), (120, 40), (120, 120), (40, 120)], [[(60, 60), (100, 60), (100, 100), (60, 100)]]
)
YARD = (80.0, 80.0)  # inside the closed yard: open air, but shut in


def _ll(x: float, y: float) -> list[float]:
    lon, lat = PROJ.to_lonlat(np.array([x, y]))
    return [float(lon), float(lat)]


@pytest.fixture(scope="module")
def town(tmp_path_factory: pytest.TempPathFactory) -> skyroute.CityMap:
    feats = []
    for k, geom in enumerate([BLOCK, COURTYARD]):
        rings = [geom.exterior, *geom.interiors]
        coords = [[_ll(x, y) for x, y in ring.coords] for ring in rings]
        feats.append(
            {
                "type": "Feature",
                "properties": {"height": 60.0, "name": f"b{k}"},
                "geometry": {"type": "Polygon", "coordinates": coords},
            }
        )
    path = Path(tmp_path_factory.mktemp("checked")) / "town.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))
    return skyroute.load_city(path, altitude_m=30.0, center=CENTER, radius_m=180.0)


@pytest.fixture(scope="module")
def planner(town: skyroute.CityMap) -> skyroute.Planner:
    return skyroute.Planner(skyroute.decompose(town.field, min_cell_m=2.0), field=town.field)


def test_a_route_through_a_via_is_planned_rounded_verified_and_measured(town, planner) -> None:
    pts = [np.array([-100.0, 0.0]), np.array([0.0, -100.0]), np.array([100.0, -20.0])]
    c = checked_route(planner, pts, against=town)
    assert isinstance(c, CheckedRoute) and c.ok
    assert c.names == ("from", "via.0", "to")
    # the same route as plan_via gives (legs joined through the via)
    via = planner.plan_via(pts)
    np.testing.assert_allclose(c.route.waypoints, via.waypoints)
    assert np.min(np.hypot(*(c.waypoints_m - pts[1]).T)) < 1e-3  # it passes the via
    # the written (lon, lat) are rounded, and the verified waypoints are exactly those projected back
    assert np.array_equal(c.waypoints_lonlat, np.round(c.waypoints_lonlat, LONLAT_DECIMALS))
    assert np.array_equal(c.waypoints_m, np.asarray(town.to_local(c.waypoints_lonlat)))
    assert not np.array_equal(c.waypoints_m, c.route.waypoints)  # rounding moved them (by < 1 mm)
    assert np.abs(c.waypoints_m - c.route.waypoints).max() < 2e-3
    # the report and the metrics are those of the rounded waypoints
    assert c.report.min_clearance_m == pytest.approx(verify_route(c.waypoints_m, town).min_clearance_m)
    m = skyroute.evaluate_route(c.waypoints_m, town)
    assert c.metrics.length_m == m.length_m and c.metrics.peak_risk == m.peak_risk


def test_properties_are_head_metrics_tail_in_order(town, planner) -> None:
    c = checked_route(
        planner,
        [(-100.0, 0.0), (100.0, -20.0)],
        against=town,
        head={"name": "r", "map": "town"},
        tail=lambda ck: {"waypoints": len(ck.waypoints_m), "verified_clearance_m": ck.report.min_clearance_m},
    )
    p = c.properties
    assert list(p) == [
        "name",
        "map",
        "length_m",
        "peak_risk",
        "cumulative_risk",
        "min_clearance_m",
        "waypoints",
        "verified_clearance_m",
    ]
    assert p["name"] == "r" and p["map"] == "town"
    assert p["length_m"] == round(c.metrics.length_m, 3)
    assert p["peak_risk"] == round(c.metrics.peak_risk, 6)
    assert p["cumulative_risk"] == round(c.metrics.cumulative_risk, 4)
    assert p["min_clearance_m"] == round(c.metrics.min_clearance_m, 3)
    assert p["waypoints"] == len(c.waypoints_m) >= 2
    assert p["verified_clearance_m"] == c.report.min_clearance_m > 0
    # a mapping tail overrides a metric in place
    d = checked_route(planner, [(-100.0, 0.0), (100.0, -20.0)], against=town, tail={"min_clearance_m": -1})
    assert list(d.properties)[3] == "min_clearance_m" and d.properties["min_clearance_m"] == -1


def test_unrounded_when_asked(town, planner) -> None:
    c = checked_route(planner, [(-100.0, 0.0), (100.0, -20.0)], against=town, decimals=None)
    assert np.array_equal(c.waypoints_m, c.route.waypoints)
    np.testing.assert_allclose(c.waypoints_lonlat, town.to_lonlat(c.route.waypoints))


@pytest.mark.parametrize("index", [0, 1, 2])
def test_a_point_in_a_building_names_its_index(town, planner, index) -> None:
    pts = [(-100.0, 0.0), (0.0, -100.0), (100.0, -20.0)]
    pts[index] = (0.0, 0.0)  # inside the block
    with pytest.raises(InvalidInputError) as info:
        checked_route(planner, pts, against=town, names=["--from", "--via", "--to"])
    exc = info.value
    assert exc.point_index == index
    assert exc.point == ["--from", "--via", "--to"][index]
    assert exc.reason == "obstacle" and exc.xy == (0.0, 0.0)
    assert "lies in an obstacle cell" in str(exc) and exc.detail in str(exc)


def test_a_point_no_snap_can_free_says_so(town, planner) -> None:
    with pytest.raises(InvalidInputError) as info:
        checked_route(planner, [(-100.0, 0.0), (0.0, 0.0)], against=town, snap_m=0.5)
    exc = info.value
    assert (exc.point, exc.point_index, exc.reason, exc.snap_m) == ("to", 1, "no_free_cell", 0.5)


def test_a_point_off_the_map_is_named(town, planner) -> None:
    with pytest.raises(InvalidInputError) as info:
        checked_route(planner, [(-100.0, 0.0), (5000.0, 0.0), (100.0, -20.0)], against=town)
    assert (info.value.point, info.value.point_index, info.value.reason) == ("via.0", 1, "outside")


def test_no_route_names_the_leg(town, planner) -> None:
    pts = [(-100.0, 0.0), (0.0, -100.0), YARD, (100.0, -20.0)]
    with pytest.raises(NoRouteError) as info:
        checked_route(planner, pts, against=town)
    assert (info.value.leg, info.value.from_point, info.value.to_point) == (1, "via.0", "via.1")
    with pytest.raises(NoRouteError) as info:
        checked_route(planner, pts, against=town, names=["a", "b", "c", "d"])
    assert (info.value.leg, info.value.from_point, info.value.to_point) == (1, "b", "c")


def test_plan_via_alone_names_the_leg_and_point(planner) -> None:
    with pytest.raises(NoRouteError) as info:
        planner.plan_via([(-100.0, 0.0), YARD])
    assert (info.value.leg, info.value.from_point, info.value.to_point) == (0, "from", "to")
    with pytest.raises(InvalidInputError) as bad:
        planner.plan_via([(-100.0, 0.0), (0.0, -100.0), (0.0, 0.0)])
    assert (bad.value.point, bad.value.point_index) == ("to", 2)
    with pytest.raises(InvalidInputError) as one:  # Planner.plan names start and goal
        planner.plan((0.0, 0.0), (100.0, -20.0))
    assert (one.value.point, one.value.point_index) == ("start", 0)


def test_a_tampered_route_fails_verification(town, planner) -> None:
    good = checked_route(planner, [(-100.0, 0.0), (100.0, -20.0)], against=town)
    through = np.array([[-100.0, 0.0], [100.0, 0.0]])  # straight through the block
    with pytest.raises(UnsafeRouteError) as info:
        check_waypoints(through, town, what="the tampered route")
    assert not info.value.report.ok and "the tampered route" in str(info.value)
    assert any("b0" in v.label for v in info.value.report.violations)
    flagged = check_waypoints(through, town, refuse=False)
    assert not flagged.ok and flagged.metrics.peak_risk > 0.9
    assert check_waypoints(good.waypoints_m, town).ok


def test_a_zone_added_after_planning_fails_verification(town, planner) -> None:
    pts = [(-100.0, 0.0), (100.0, -20.0)]
    route = planner.plan_via(pts)
    mid = route.waypoints[len(route.waypoints) // 2]
    zone = shapely.Point(mid).buffer(3.0)  # a no-fly zone on the planned route, after planning
    with pytest.raises(UnsafeRouteError) as info:
        checked_route(planner, pts, against=town, verify=lambda w: verify_route(w, town, restrictions=[zone]))
    assert any(v.kind == "restriction" for v in info.value.report.violations)


def test_live_zones_that_refuse_the_route(town, planner) -> None:
    class _Zones:  # the check_route of skyroute.airspace.LiveAirspace
        def __init__(self, clear: bool) -> None:
            self.clear, self.seen = clear, []

        def check_route(self, way):
            self.seen.append(np.array(way))
            return self

        def summary(self) -> str:
            return "zone 'Z'"

    ok = _Zones(True)
    c = checked_route(planner, [(-100.0, 0.0), (100.0, -20.0)], against=town, zones=ok)
    assert c.zone_check is ok and np.array_equal(ok.seen[0], c.waypoints_m)
    with pytest.raises(NoRouteError, match=r"fails the zone check.*zone 'Z'") as info:
        checked_route(planner, [(-100.0, 0.0), (100.0, -20.0)], against=town, zones=_Zones(False))
    assert info.value.leg is None


def test_bad_names_and_points_are_refused(town, planner) -> None:
    with pytest.raises(InvalidInputError, match="at least 2 points"):
        checked_route(planner, [(-100.0, 0.0)], against=town)
    with pytest.raises(InvalidInputError, match="names must name each"):
        checked_route(planner, [(-100.0, 0.0), (100.0, -20.0)], against=town, names=["a"])
    with pytest.raises(InvalidInputError, match="finite"):
        check_waypoints(np.array([[0.0, np.nan], [1.0, 1.0]]), town)


def test_the_service_names_the_point_and_the_leg_from_the_fields(town, planner) -> None:
    from skyroute.serve.catalog import PointError, ServedMap

    served = ServedMap("town", town, planner.decomposition)
    a, b, c = _ll(-100.0, 0.0), _ll(0.0, -100.0), _ll(100.0, -20.0)
    ok = served.plan([a, b, c])
    assert ok.properties["map"] == "town" and ok.properties["verified"] is True
    assert list(ok.properties)[:7] == [
        "name",
        "map",
        "altitude_m",
        "length_m",
        "peak_risk",
        "cumulative_risk",
        "min_clearance_m",
    ]
    with pytest.raises(PointError) as info:  # a via in the block, which a 0.5 m snap cannot free
        served.plan([a, _ll(0.0, 0.0), c], snap_m=0.5)
    exc = info.value
    assert (exc.field, exc.point, exc.point_index, exc.reason) == ("via.0", "via.0", 1, "no_free_cell")
    assert str(exc) == f"via.0: {exc.message}" and "snap_m = 0.5 m" in exc.message
    with pytest.raises(NoRouteError) as none:
        served.plan([a, b, _ll(*YARD), c])
    assert (none.value.leg, none.value.from_point, none.value.to_point) == (1, "via.0", "via.1")
    assert str(none.value).startswith("no route from via.0 to via.1: ")
