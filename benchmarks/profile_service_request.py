"""CPU of one whole service route request in process, by stage: parse, plan, feature, points, risk profile, JSON.

Run: python benchmarks/profile_service_request.py [N] [--profile [tottime|cumulative]]
Setting: the map ``skyroute serve`` loads by default (embedded Helsinki extract, min cell 3 m),
served as the service serves it; N (default 150) random pairs of free leaves in the inner area
with ``snap_m`` 10 (as the web page's clicks), the first 20 as warm-up. Each request runs what
``POST /v1/maps/{id}/routes`` runs after the HTTP stack: the body parsed by its pydantic schema,
:meth:`skyroute.serve.ServedMap.plan` (search, smoothing, refinement, verification, metrics),
the Feature, the points as used, the risk profile and the JSON body. Prints the process CPU per
request and each stage's wall-time median and mean; ``--profile`` the 45 largest entries.
One numba thread, as a planning thread runs.
"""
import cProfile
import json
import os
import pstats
import sys
import time

import numba
import numpy as np

from skyroute.cli import _build_parser
from skyroute.cli.serve import served_maps
from skyroute.serve.schemas import RouteRequest
from skyroute.serve.wording import risk_profile, route_points
from skyroute.serve.responses import json_response
from skyroute import SkyrouteError
numba.set_num_threads(1)
m = served_maps(_build_parser().parse_args(["serve", "-q"]), None)[0]
m.warm()
dec = m.decomposition
free = np.flatnonzero(np.asarray(dec.zones) == np.asarray(dec.zones).max())
c = np.asarray(dec.centers)
r = m.geo.radius_m
free = free[np.hypot(c[free,0], c[free,1]) < 0.9*r]
rng = np.random.default_rng(1)
bodies = []
for _ in range(int(sys.argv[1]) if len(sys.argv) > 1 else 150):
    a, b = rng.choice(free, 2, replace=False)
    ll = m.geo.to_lonlat(c[[a, b]])
    bodies.append(json.dumps({"from": [round(float(ll[0,0]),7), round(float(ll[0,1]),7)], "to": [round(float(ll[1,0]),7), round(float(ll[1,1]),7)], "snap_m": 10}).encode())
parts = {k: [] for k in ("parse", "plan", "feature", "points", "profile", "json")}
def one(raw):
    t = [time.perf_counter()]
    body = RouteRequest.model_validate_json(raw); t.append(time.perf_counter())
    pts = [tuple(body.from_), tuple(body.to)]; names = ["from", "to"]
    try:
        route = m.plan(pts, names=names, risk_weight=6.0, snap_m=body.snap_m, suboptimality=0.0)
    except SkyrouteError:
        return
    t.append(time.perf_counter())
    feat = route.feature(); t.append(time.perf_counter())
    feat["properties"]["points"] = route_points(pts, names, route.waypoints_lonlat, route.waypoints_m, m.geo.to_local); t.append(time.perf_counter())
    view = m.view()
    feat["properties"]["risk_profile"] = risk_profile(route.waypoints_m, view.field, view.metrics_map(m.geo), m.geo.to_lonlat); t.append(time.perf_counter())
    json_response(feat, media_type="application/geo+json"); t.append(time.perf_counter())
    for k, a, b in zip(parts, t, t[1:]):
        parts[k].append(b - a)
for raw in bodies[:20]: one(raw)
for k in parts: parts[k].clear()
t0 = time.process_time()
for raw in bodies[20:]: one(raw)
cpu = time.process_time() - t0
print(f"service request CPU: {cpu / len(bodies[20:]) * 1e3:.2f} ms per request ({len(bodies) - 20} requests), "
      f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
for k, v in parts.items():
    print(f"{k:8s} median {np.median(v)*1e3:7.2f} ms  mean {np.mean(v)*1e3:7.2f} ms")
if "--profile" in sys.argv:
    p = cProfile.Profile(); p.enable()
    for raw in bodies[20:]: one(raw)
    p.disable(); pstats.Stats(p).sort_stats(sys.argv[3] if len(sys.argv) > 3 else "tottime").print_stats(45)
