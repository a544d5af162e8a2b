"""CPU of one whole service route request in process, by stage: parse, plan, feature, points, risk profile, own volumes, JSON.

Run: python benchmarks/profile_service_request.py [N] [--profile [tottime|cumulative]]
Setting: the map ``skyroute serve`` loads by default (embedded Helsinki extract, min cell 3 m),
served as the service serves it; N (default 150) random pairs of free leaves in the inner area
with ``snap_m`` 10 (as the web page's clicks), the first 20 as warm-up. Each request runs what
``POST /v1/maps/{id}/routes`` runs after the HTTP stack: the body parsed by its pydantic schema,
:meth:`skyroute.serve.ServedMap.plan` (search, smoothing, refinement, verification, metrics),
the Feature, the points as used, the risk profile, the route's own 4D volumes and the JSON body. Prints the process CPU per
request and each stage's wall-time median and mean; ``--profile`` the 45 largest entries.
One numba thread, as a planning thread runs.
"""

from __future__ import annotations

import cProfile
import json
import os
import pstats
import sys
import time

import numba
import numpy as np

from skyroute import SkyrouteError
from skyroute.cli import _build_parser
from skyroute.cli.serve import served_maps
from skyroute.serve.responses import json_response
from skyroute.serve.routes.routes import _volumes, route_schedule
from skyroute.serve.schemas import RouteRequest
from skyroute.serve.wording import risk_profile, route_points

STAGES = ("parse", "plan", "feature", "points", "profile", "volumes", "json")


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 and sys.argv[1].isdigit() else 150
    numba.set_num_threads(1)
    m = served_maps(_build_parser().parse_args(["serve", "-q"]), None)[0]
    m.warm()
    dec = m.decomposition
    zones, centres = np.asarray(dec.zones), np.asarray(dec.centers)
    free = np.flatnonzero(zones == zones.max())
    free = free[np.hypot(centres[free, 0], centres[free, 1]) < 0.9 * m.geo.radius_m]
    rng = np.random.default_rng(1)
    bodies = []
    for _ in range(n):
        ll = m.geo.to_lonlat(centres[rng.choice(free, 2, replace=False)])
        doc = {
            "from": [round(float(v), 7) for v in ll[0]],
            "to": [round(float(v), 7) for v in ll[1]],
            "snap_m": 10,
        }
        bodies.append(json.dumps(doc).encode())
    parts: dict[str, list[float]] = {k: [] for k in STAGES}

    def one(raw: bytes) -> None:
        t = [time.perf_counter()]
        body = RouteRequest.model_validate_json(raw)
        t.append(time.perf_counter())
        pts, names = [tuple(body.from_), tuple(body.to)], ["from", "to"]
        try:
            route = m.plan(
                pts,
                names=names,
                risk_weight=6.0,
                snap_m=body.snap_m,
                suboptimality=0.0,
                schedule=route_schedule(body),
            )
        except SkyrouteError:
            return
        t.append(time.perf_counter())
        feat = route.feature()
        t.append(time.perf_counter())
        props = feat["properties"]
        props["points"] = route_points(pts, names, route.waypoints_lonlat, route.waypoints_m, m.geo.to_local)
        t.append(time.perf_counter())
        view = m.view()
        props["risk_profile"] = risk_profile(
            route.waypoints_m, view.field, view.metrics_map(m.geo), m.geo.to_lonlat
        )
        t.append(time.perf_counter())
        props["volumes"] = _volumes(route.waypoints_m, props, m, m.altitude_m)
        t.append(time.perf_counter())
        json_response(feat, media_type="application/geo+json")
        t.append(time.perf_counter())
        for k, a, b in zip(parts, t, t[1:], strict=False):
            parts[k].append(b - a)

    for raw in bodies[:20]:  # warm-up
        one(raw)
    for v in parts.values():
        v.clear()
    t0 = time.process_time()
    for raw in bodies[20:]:
        one(raw)
    cpu = time.process_time() - t0
    print(
        f"service request CPU: {cpu / len(bodies[20:]) * 1e3:.2f} ms per request ({len(bodies) - 20} requests), "
        f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}"
    )
    for k, v in parts.items():
        print(f"  {k:8s} median {np.median(v) * 1e3:7.2f} ms  mean {np.mean(v) * 1e3:7.2f} ms")
    if "--profile" in sys.argv:
        prof = cProfile.Profile()
        prof.enable()
        for raw in bodies[20:]:
            one(raw)
        prof.disable()
        order = sys.argv[-1] if sys.argv[-1] in ("tottime", "cumulative") else "tottime"
        pstats.Stats(prof).sort_stats(order).print_stats(45)


if __name__ == "__main__":
    main()
