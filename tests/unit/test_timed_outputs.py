"""Timing in the checked-route step and in the writers: schedule properties, GPX <time>, KML TimeSpan."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest
import shapely

import skyroute
from skyroute.export import route_gpx, route_kml
from skyroute.route.checked import check_waypoints, schedule_properties
from skyroute.route.schedule import Schedule, TimedRoute


@pytest.fixture(scope="module")
def room():
    return skyroute.RiskField(
        [skyroute.Unit(shapely.box(18, 12, 22, 18), 4.0)], extent=(0.0, 0.0, 40.0, 30.0)
    )


def test_the_checked_step_times_the_route(room):
    s = Schedule("2026-12-22T10:00:00Z", speed_m_s=10.0, climb_m_s=2.0, descent_m_s=1.0)
    c = check_waypoints([(5.0, 5.0), (35.0, 5.0), (35.0, 25.0)], room, schedule=s, altitude_m=20.0)
    p = c.properties
    # 10 s climb, 3 s and 2 s of cruise, 20 s descent
    assert p["depart"] == "2026-12-22T10:00:00.000Z" and p["arrive"] == "2026-12-22T10:00:35.000Z"
    assert p["times"] == ["2026-12-22T10:00:10.000Z", "2026-12-22T10:00:13.000Z", "2026-12-22T10:00:15.000Z"]
    assert p["duration_s"] == 35.0 and c.timed is not None and len(c.timed.waypoints) == 5
    assert "times" not in check_waypoints([(5.0, 5.0), (35.0, 5.0)], room).properties


def test_a_schedule_needs_the_altitude(room):
    with pytest.raises(skyroute.InvalidInputError, match="altitude_m"):
        check_waypoints([(5.0, 5.0), (35.0, 5.0)], room, schedule=Schedule("2026-12-22T10:00:00Z"))


def test_at_altitude_zero_the_times_are_depart_and_arrive():
    t = TimedRoute.of([(0.0, 0.0), (150.0, 0.0)], Schedule("2026-12-22T10:00:00Z"), altitude_m=0.0)
    p = schedule_properties(t)
    assert p["times"] == [p["depart"], p["arrive"]] and p["duration_s"] == 10.0


def test_gpx_points_carry_the_times_and_kml_a_time_span():
    t = TimedRoute.of([(0.0, 0.0), (150.0, 0.0)], Schedule("2026-12-22T10:00:00Z"), altitude_m=30.0)
    props = schedule_properties(t)
    ll = [(24.94, 60.17), (24.95, 60.17)]
    root = ET.fromstring(route_gpx(ll, altitude_m=30.0, properties=props).split("\n", 1)[1])
    ns = {"g": "http://www.topografix.com/GPX/1/1"}
    assert [
        p.find("g:time", ns).text for p in root.iter("{http://www.topografix.com/GPX/1/1}rtept")
    ] == props["times"]
    assert "times:" not in root.find(".//g:desc", ns).text
    kml = route_kml(ll, altitude_m=30.0, properties=props)
    assert f"<begin>{props['depart']}</begin>" in kml and f"<end>{props['arrive']}</end>" in kml
