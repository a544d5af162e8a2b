"""risk_profile (one field evaluation and two obstacle queries per route): equal to the per-leg loop."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
import shapely
from tests.conftest import shared_city

import skyroute
from skyroute.map import DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M, default_map_path, load_city
from skyroute.route.verify import nearest_obstacle, point_clearances, segment_clearances
from skyroute.serve import ServedMap
from skyroute.serve.wording import (
    _MAX_SAMPLES,
    _SAMPLE_STEP_M,
    CLEARANCE_WARNING_M,
    RISK_WARNING,
    risk_profile,
)

pytest.importorskip("fastapi")


def _reference(route_m: np.ndarray, field: Any, metrics_map: Any, to_lonlat: Any) -> dict[str, Any]:
    """The loop of one field evaluation and one obstacle query per leg (before issue 27)."""
    seg = np.diff(route_m, axis=0)
    lens = np.hypot(seg[:, 0], seg[:, 1])
    step = max(_SAMPLE_STEP_M, float(lens.sum()) / _MAX_SAMPLES)
    peaks: list[float] = []
    best: tuple[float, Any, Any] = (math.inf, None, None)
    for i, (p, d, n) in enumerate(zip(route_m[:-1], seg, lens, strict=True)):
        t = np.linspace(0.0, 1.0, max(2, int(math.ceil(n / step)) + 1))
        pts = p + t[:, None] * d
        peaks.append(round(float(np.max(field.risk(pts))), 4))
        c, _ = nearest_obstacle(np.vstack([p, p + d]), metrics_map)
        if c < best[0]:
            dist = [nearest_obstacle(q[None, :], metrics_map)[0] for q in pts[:: max(1, len(pts) // 24)]]
            j = int(np.argmin(dist)) * max(1, len(pts) // 24)
            best = (c, i, pts[j])
    at = None
    if best[2] is not None:
        at = [round(float(v), 8) for v in np.asarray(to_lonlat(best[2]), dtype=np.float64)]
    return {
        "segment_peak_risk": peaks,
        "min_clearance_lonlat": at,
        "min_clearance_segment": best[1],
        "risk_warning": RISK_WARNING,
        "clearance_warning_m": CLEARANCE_WARNING_M,
    }


def _routes(m: ServedMap, n: int, seed: int) -> list[np.ndarray]:
    dec = m.decomposition
    zones = np.asarray(dec.zones)
    centres = np.asarray(dec.centers)
    free = np.flatnonzero(zones == zones.max())
    free = free[np.hypot(centres[free, 0], centres[free, 1]) < 0.8 * float(m.geo.radius_m)]
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        a, b = rng.choice(free, 2, replace=False)
        ll = m.geo.to_lonlat(centres[[a, b]])
        try:
            r = m.plan([tuple(map(float, ll[0])), tuple(map(float, ll[1]))], snap_m=10.0)
        except skyroute.SkyrouteError:
            continue
        out.append(r.waypoints_m)
    return out


def _check(m: ServedMap, routes: list[np.ndarray]) -> None:
    view = m.view()
    metrics_map = view.metrics_map(m.geo)
    for way in routes:
        got = risk_profile(way, view.field, metrics_map, m.geo.to_lonlat)
        assert got == _reference(way, view.field, metrics_map, m.geo.to_lonlat)
        assert len(got["segment_peak_risk"]) == len(way) - 1


def test_risk_profile_equals_the_per_leg_loop_on_the_embedded_map() -> None:
    city = load_city(default_map_path(), altitude_m=DEFAULT_MAP_ALTITUDE_M, radius_m=DEFAULT_MAP_RADIUS_M)
    m = ServedMap("helsinki", city, skyroute.decompose(city.field, min_cell_m=4.0))
    _check(m, _routes(m, 12, seed=3))


def test_risk_profile_equals_the_per_leg_loop_on_a_shared_city() -> None:
    city = load_city(shared_city("austin_capitol.geojson"), altitude_m=20.0, radius_m=400.0)
    m = ServedMap("austin", city, skyroute.decompose(city.field, min_cell_m=4.0))
    _check(m, _routes(m, 6, seed=4))


def test_risk_profile_edge_cases(tiny_room: skyroute.RiskField) -> None:
    ident = lambda xy: np.asarray(xy, dtype=np.float64)  # noqa: E731 - no geographic reference here
    # a repeated waypoint (a zero-length leg) and a leg grazing the pillar's corner
    way = np.array([[5.0, 5.0], [5.0, 5.0], [18.0, 11.0], [35.0, 25.0]])
    assert risk_profile(way, tiny_room, tiny_room, ident) == _reference(way, tiny_room, tiny_room, ident)


def test_vectorised_clearances_equal_nearest_obstacle(tiny_room: skyroute.RiskField, rng: Any) -> None:
    a = rng.uniform(0, 40, (50, 2))
    b = a + rng.normal(0, 5, (50, 2))
    b[::7] = a[::7]  # zero-length segments: their point
    got = segment_clearances(a, b, tiny_room)
    want = [nearest_obstacle(np.vstack([p, q]), tiny_room)[0] for p, q in zip(a, b, strict=True)]
    assert got.tolist() == want
    assert point_clearances(a, tiny_room).tolist() == [nearest_obstacle(p[None], tiny_room)[0] for p in a]
    assert segment_clearances(a[:0], b[:0], tiny_room).shape == (0,)
    inside = point_clearances([(20.0, 15.0)], tiny_room)[0]  # in the pillar
    assert inside == shapely.box(18, 12, 22, 18).distance(shapely.Point(20, 15)) == 0.0
