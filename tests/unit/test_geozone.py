"""Zone semantics: time applicability, vertical bands, restrictions, and zones as units."""

from __future__ import annotations

import datetime as dt
import math
from pathlib import Path

import numpy as np
import pytest
import shapely

from skyroute import InvalidInputError
from skyroute.airspace import Ground, read_zones, zone_units
from skyroute.map.geozone import DailyPeriod, TimePeriod, VerticalLimit, Volume, Zone, parse_time
from skyroute.map.projection import LocalProjection
from skyroute.map.restriction import applicable_zones, local_shape

DATA = Path(__file__).resolve().parents[1] / "data" / "zones"
SQUARE = shapely.box(24.94, 60.17, 24.941, 60.171)
PROJ = LocalProjection.from_center(24.94429, 60.171586)


def zone(ident="Z", restriction="PROHIBITED", periods=(), lower=0.0, upper=None, ref="AGL"):
    return Zone(
        ident, restriction, (Volume(SQUARE, VerticalLimit(lower, ref), VerticalLimit(upper, ref)),), periods
    )


def t(text):
    return parse_time(text)


def test_parse_time_forms():
    assert t("2026-12-20T10:00Z") == dt.datetime(2026, 12, 20, 10, tzinfo=dt.UTC)
    assert t("2026-12-20T11:30:00+01:30") == t("2026-12-20T10:00:00Z")
    assert t("2026-12-20T10:00:00") == t("2026-12-20T10:00Z")  # no offset: UTC
    assert t(dt.datetime(2026, 12, 20, 10)) == t("2026-12-20T10:00Z")
    with pytest.raises(InvalidInputError, match="ISO 8601"):
        t("20/12/2026")
    with pytest.raises(InvalidInputError, match="ISO 8601"):
        t(12)


def test_window_is_half_open():
    p = TimePeriod(start=t("2026-12-20T08:00Z"), end=t("2026-12-20T12:00Z"))
    z = zone(periods=(p,))
    assert not z.active_at("2026-12-20T07:59:59Z")
    assert z.active_at("2026-12-20T08:00Z")
    assert z.active_at("2026-12-20T11:59:59Z")
    assert not z.active_at("2026-12-20T12:00Z")
    with pytest.raises(InvalidInputError, match="before it starts"):
        TimePeriod(start=t("2026-12-20T12:00Z"), end=t("2026-12-20T08:00Z"))


def test_daily_periods_and_midnight_wrap():
    weekdays = DailyPeriod(days=frozenset(range(5)), start=dt.time(7), end=dt.time(19))
    z = zone(periods=(TimePeriod(daily=(weekdays,)),))
    # 2026-12-21 is a Monday, 2026-12-20 a Sunday
    assert z.active_at("2026-12-21T07:00Z") and not z.active_at("2026-12-21T19:00Z")
    assert not z.active_at("2026-12-20T12:00Z")
    night = DailyPeriod(days=frozenset({4}), start=dt.time(22), end=dt.time(2))  # Friday 22:00 - Sat 02:00
    zn = zone(periods=(TimePeriod(daily=(night,)),))
    assert zn.active_at("2026-12-25T23:00Z")  # Friday
    assert zn.active_at("2026-12-26T01:59Z")  # Saturday morning, from Friday's window
    assert not zn.active_at("2026-12-26T02:00Z")
    assert not zn.active_at("2026-12-26T23:00Z")  # Saturday evening
    to_midnight = DailyPeriod(days=frozenset({0}), start=dt.time(20), end=dt.time(0))
    zm = zone(periods=(TimePeriod(daily=(to_midnight,)),))
    assert zm.active_at("2026-12-21T23:59Z") and not zm.active_at("2026-12-22T00:00Z")
    # sunrise/sunset events are not evaluated: that side is open (the zone applies longer)
    ev = DailyPeriod(days=frozenset({0}), start=dt.time(10), end=dt.time(11), end_event="SS")
    assert zone(periods=(TimePeriod(daily=(ev,)),)).active_at("2026-12-21T23:00Z")


def test_sample_schedules():
    z = {x.identifier: x for x in read_zones(DATA / "ed269_helsinki.json")}
    helipad = z["HEL002"]
    assert helipad.active_at("2026-12-21T10:00Z")  # Monday inside December
    assert not helipad.active_at("2026-12-20T10:00Z")  # Sunday
    assert not helipad.active_at("2026-12-21T20:00Z")  # evening
    assert not helipad.active_at("2027-01-04T10:00Z")  # after the end date
    assert z["HEL001"].active_at("1999-01-01T00:00Z")  # permanent


def test_vertical_band():
    z = zone(lower=100.0, upper=200.0)
    assert not z.applies(at="2026-12-20T10:00Z", altitude_m=50)
    assert z.applies(at="2026-12-20T10:00Z", altitude_m=50, band_m=50)  # closed bands touch at 100 m
    assert z.applies(at="2026-12-20T10:00Z", altitude_m=150)
    assert not z.applies(at="2026-12-20T10:00Z", altitude_m=201)
    assert zone(lower=0.0, upper=None).applies(at="2026-12-20T10:00Z", altitude_m=10_000)
    assert not zone(restriction="NO_RESTRICTION").applies(at="2026-12-20T10:00Z", altitude_m=50)


def test_amsl_needs_the_ground_elevation():
    z = zone(lower=400.0, upper=600.0, ref="AMSL")
    with pytest.raises(InvalidInputError, match="ground_amsl_m"):
        z.applies(at="2026-12-20T10:00Z", altitude_m=50)
    assert z.applies(at="2026-12-20T10:00Z", altitude_m=50, ground=Ground(amsl_m=380.0))  # 20-220 m AGL
    assert not z.applies(at="2026-12-20T10:00Z", altitude_m=50, ground=Ground(amsl_m=300.0))  # 100-300
    w = zone(lower=400.0, upper=600.0, ref="WGS84")
    with pytest.raises(InvalidInputError, match="ground_wgs84_m"):
        w.applies(at="2026-12-20T10:00Z", altitude_m=50, ground=Ground(amsl_m=380.0))
    # every zone that cannot be placed is listed at once
    with pytest.raises(InvalidInputError) as info:
        applicable_zones(
            [zone("A", ref="AMSL", lower=1, upper=2), zone("B", ref="AMSL", lower=1, upper=2)],
            at="2026-12-20T10:00Z",
            altitude_m=50,
        )
    assert len(info.value.problems) == 2 and "'A'" in info.value.problems[0]


def test_restrictions_and_authorisations():
    at = "2026-12-21T10:00Z"
    zones = read_zones(DATA / "ed269_helsinki.json")
    units = zone_units(zones, PROJ, at=at, altitude_m=50)
    kinds = {u.properties["zone"]: (u.kind, u.properties.get("soft", False)) for u in units}
    # HEL004 (no restriction) and HEL005 (above 100 m) add nothing
    assert kinds == {"HEL001": ("Polygon", False), "HEL002": ("Polygon", False), "HEL003": ("Point", True)}
    authorised = zone_units(zones, PROJ, at=at, altitude_m=50, authorisations={"HEL002"})
    assert {u.properties["zone"] for u in authorised} == {"HEL001", "HEL003"}
    assert all(u.properties["restriction"] is True for u in units)
    # on Sunday the helipad zone is not in force
    sunday = zone_units(zones, PROJ, at="2026-12-20T10:00Z", altitude_m=50)
    assert "HEL002" not in {u.properties["zone"] for u in sunday}


def test_circle_unit_contains_the_true_circle():
    (z,) = [x for x in read_zones(DATA / "nofly.geojson") if x.identifier == "crane"]
    lon, lat, r = z.volumes[0].circle
    shape = local_shape(z, PROJ)
    cx, cy = PROJ.to_local([lon, lat])
    ang = np.linspace(0, 2 * math.pi, 2000)
    pts = shapely.points(np.column_stack([cx + r * np.cos(ang), cy + r * np.sin(ang)]))
    assert shapely.covers(shape, pts).all()
    assert shape.area < math.pi * r * r * 1.01  # and not much larger


def test_conditional_unit_is_soft():
    (z,) = [x for x in read_zones(DATA / "ed269_helsinki.json") if x.identifier == "HEL003"]
    (u,) = zone_units([z], PROJ, at="2026-12-20T10:00Z", altitude_m=50)
    shape = local_shape(z, PROJ)
    assert u.kind == "Point" and shape.covers(u.geometry)
    # the default repulsion puts risk 0.2 on the farthest boundary point
    far = shapely.hausdorff_distance(u.geometry, shape.boundary)
    assert math.exp(-(far**2) / u.repulsion[0, 0]) == pytest.approx(0.2)
    (own,) = zone_units([z], PROJ, at="2026-12-20T10:00Z", altitude_m=50, conditional_repulsion=100.0)
    assert own.repulsion[0, 0] == 100.0


def test_zone_validation():
    with pytest.raises(InvalidInputError, match="restriction"):
        zone(restriction="MAYBE")
    with pytest.raises(InvalidInputError, match="identifier"):
        zone(ident="")
    with pytest.raises(InvalidInputError, match="vertical reference"):
        VerticalLimit(1.0, "QNH")
    with pytest.raises(InvalidInputError, match="non-empty"):
        Volume(shapely.Polygon())
    with pytest.raises(InvalidInputError, match="GeometryCollection"):
        Volume(shapely.GeometryCollection([shapely.Point(0, 0)]))
