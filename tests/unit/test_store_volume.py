"""The store's 4D volumes: the Volume4D reader names each bad field; the exact 4D test."""

from __future__ import annotations

import math
import time

import pytest
import shapely

from skyroute.store import Volume4, parse_volumes, volumes_meet
from skyroute.store.volume import format_rfc3339

NOW = time.time()


def v4d(outline: dict, *, alt=(0.0, 100.0), t=(60.0, 600.0), ref: str = "W84") -> dict:
    return {
        "volume": {
            **outline,
            "altitude_lower": {"value": alt[0], "reference": ref, "units": "M"},
            "altitude_upper": {"value": alt[1], "reference": ref, "units": "M"},
        },
        "time_start": {"value": format_rfc3339(NOW + t[0]), "format": "RFC3339"},
        "time_end": {"value": format_rfc3339(NOW + t[1]), "format": "RFC3339"},
    }


def poly(*pts: tuple[float, float]) -> dict:
    return {"outline_polygon": {"vertices": [{"lng": x, "lat": y} for x, y in pts]}}


SQUARE = poly((24.9, 60.1), (24.901, 60.1), (24.901, 60.101), (24.9, 60.101))


def circle(lon: float, lat: float, r: float) -> dict:
    return {"outline_circle": {"center": {"lng": lon, "lat": lat}, "radius": {"value": r, "units": "M"}}}


def test_reads_polygons_and_circles() -> None:
    problems: list[str] = []
    vols = parse_volumes([v4d(SQUARE), v4d(circle(24.9, 60.1, 50))], "area", problems, now_s=NOW)
    assert problems == [] and len(vols) == 2
    assert vols[0].outline["polygon"][0] == (24.9, 60.1) and vols[1].outline["circle"] == (24.9, 60.1, 50.0)
    assert vols[0].time_s[0] == pytest.approx(NOW + 60, abs=1e-3)
    back = parse_volumes([vols[0].to_f3548()], "again", problems)
    assert problems == [] and back[0].bbox == vols[0].bbox


@pytest.mark.parametrize(
    ("obj", "expected"),
    [
        (v4d(SQUARE, t=(600, 60)), "area[0]: time_end"),
        (v4d(poly((24.9, 60.1), (24.901, 60.1))), "area[0].volume.outline_polygon"),
        (v4d(SQUARE, alt=(200, 100)), "altitude_lower (200 m) is above altitude_upper"),
        (v4d(SQUARE, t=(-600, -60)), "area[0].time_end: "),
        (v4d(SQUARE, ref="SFC"), "area[0].volume.altitude_lower.reference"),
        (v4d({**SQUARE, **circle(24.9, 60.1, 5)}), "exactly one of outline_polygon and outline_circle"),
        (v4d(circle(24.9, 60.1, -5)), "area[0].volume.outline_circle"),
        ({"volume": SQUARE}, "area[0].volume.altitude_lower"),
    ],
)
def test_each_problem_names_its_field(obj: dict, expected: str) -> None:
    problems: list[str] = []
    assert parse_volumes([obj], "area", problems, now_s=NOW) == []
    assert any(expected in p for p in problems), problems


def test_not_a_list() -> None:
    problems: list[str] = []
    assert parse_volumes({"volume": {}}, "area", problems) == [] and "a list of Volume4D" in problems[0]


def _sq(lon: float, lat: float, w: float = 0.001) -> dict:
    return {"polygon": [(lon, lat), (lon + w, lat), (lon + w, lat + w), (lon, lat + w)]}


def test_meet_is_closed_in_every_dimension() -> None:
    a = Volume4(_sq(24.9, 60.1), (0, 100), (NOW, NOW + 600))
    assert volumes_meet(a, Volume4(_sq(24.901, 60.1), (0, 100), (NOW, NOW + 600)))  # shared edge
    assert volumes_meet(a, Volume4(_sq(24.9, 60.1), (100, 200), (NOW, NOW + 600)))  # touching altitudes
    assert volumes_meet(a, Volume4(_sq(24.9, 60.1), (0, 100), (NOW + 600, NOW + 700)))  # touching times
    assert not volumes_meet(a, Volume4(_sq(24.9, 60.1), (100.5, 200), (NOW, NOW + 600)))
    assert not volumes_meet(a, Volume4(_sq(24.9, 60.1), (0, 100), (NOW + 600.5, NOW + 700)))
    assert not volumes_meet(a, Volume4(_sq(24.9011, 60.1), (0, 100), (NOW, NOW + 600)))  # ~5.5 m away


def test_circles_use_the_exact_distance() -> None:
    c = Volume4({"circle": (24.9, 60.1, 100.0)}, (0, 100), (NOW, NOW + 600))
    m_per_deg_lon = 111_320.0 * math.cos(math.radians(60.1))
    near = 24.9 + 99.0 / m_per_deg_lon  # a square starting 99 m east of the centre: inside the circle
    far = 24.9 + 101.0 / m_per_deg_lon
    assert volumes_meet(c, Volume4(_sq(near, 60.1 - 0.0001), (0, 100), (NOW, NOW + 600)))
    assert not volumes_meet(c, Volume4(_sq(far, 60.1 - 0.0001), (0, 100), (NOW, NOW + 600)))
    # symmetric, and agrees with shapely on polygons
    p, q = (
        Volume4(_sq(24.9, 60.1), (0, 1), (NOW, NOW + 1)),
        Volume4(_sq(24.9005, 60.1005), (0, 1), (NOW, NOW + 1)),
    )
    assert (
        volumes_meet(p, q)
        == volumes_meet(q, p)
        == shapely.Polygon(p.outline["polygon"]).intersects(shapely.Polygon(q.outline["polygon"]))
    )
