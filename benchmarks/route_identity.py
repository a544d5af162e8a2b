"""Routes before/after a change, bit for bit: plan seeded random routes, save them, or compare.

Run: python benchmarks/route_identity.py save before.pkl   (on the commit before the change)
     python benchmarks/route_identity.py compare before.pkl (after it; prints the differing ones)
Setting: the demo map (load_city(default_map_path(), altitude_m=25, radius_m=500), as in the
README) with 200 random point pairs and boston_seaport from the shared data with 100, min cell
2 m, snap_m 30; planners: plain, ALT one-way and bidirectional, bidirectional alone, paper cost,
a callable cost with computed weights, implicit graph with ALT; suboptimality 0 and 0.5; a few
refined routes and vias. Saved per query: waypoint bytes, cost, expanded, cell bytes, length, or
the error's class and message. The old commit can be run with PYTHONPATH=<its src>.
"""

from __future__ import annotations

import pickle
import sys

import numpy as np

import skyroute
from skyroute.map import default_map_path, load_city


def maps():
    city = load_city(default_map_path(), altitude_m=25, radius_m=500)
    yield "demo", city, 200
    city = load_city("/work/shared/data/cities/boston_seaport.geojson", altitude_m=25, radius_m=500)
    yield "boston", city, 100


CONFIGS = {  # name: (planner options, suboptimalities, smooth)
    "plain": (dict(), (0.0, 0.5), True),
    "lm_oneway": (dict(landmarks=6, bidirectional=False), (0.0,), False),
    "lm_bidir": (dict(landmarks=6), (0.0, 0.5), False),
    "bidir": (dict(bidirectional=True), (0.0,), False),
    "paper": (dict(cost="paper"), (0.0, 0.5), True),
    "callable_computed": (
        dict(cost=lambda r: 1.0 + 3.0 * r, risk="leaf", store_weights=False),
        (0.0,),
        False,
    ),
    "implicit_lm": (dict(graph="implicit", landmarks=6), (0.0,), False),
}


def run():
    out = {}
    for name, city, n in maps():
        dec = skyroute.decompose(city.field, min_cell_m=2.0)
        x0, y0, x1, y1 = dec.extent
        rng = np.random.default_rng(7)
        pts = rng.uniform((x0, y0), (x1, y1), (n, 2, 2))
        for cname, (kw, subs, smooth) in CONFIGS.items():
            p = skyroute.Planner(dec, **kw)
            for sub in subs:
                rows = []
                for a, b in pts:
                    try:
                        r = p.plan(a, b, snap_m=30.0, suboptimality=sub, refine=False, smooth=smooth)
                        rows.append(
                            (r.waypoints.tobytes(), r.cost, r.expanded, r.cells.tobytes(), r.length_m)
                        )
                    except skyroute.SkyrouteError as e:
                        rows.append((type(e).__name__, str(e)))
                out[(name, cname, sub)] = rows
                ok = sum(len(r) == 5 for r in rows)
                print(name, cname, sub, ok, "routes", flush=True)
        # refined routes with the field, fewer
        p = skyroute.Planner(dec, field=city.field)
        rows = []
        for a, b in pts[:8]:
            try:
                r = p.plan(a, b, snap_m=30.0)
                rows.append((r.waypoints.tobytes(), r.cost, r.expanded, r.cells.tobytes(), r.length_m))
            except skyroute.SkyrouteError as e:
                rows.append((type(e).__name__, str(e)))
        out[(name, "refined", 0.0)] = rows
        # plan_via
        rows = []
        p = skyroute.Planner(dec, landmarks=6)
        for k in range(0, 30, 3):
            try:
                r = p.plan_via([pts[k, 0], pts[k, 1], pts[k + 1, 0]], snap_m=30.0)
                rows.append((r.waypoints.tobytes(), r.cost, r.expanded, r.cells.tobytes()))
            except skyroute.SkyrouteError as e:
                rows.append((type(e).__name__, str(e)))
        out[(name, "via", 0.0)] = rows
    return out


if __name__ == "__main__":
    mode, path = sys.argv[1], sys.argv[2]
    out = run()
    if mode == "save":
        with open(path, "wb") as f:
            pickle.dump(out, f)
    else:
        with open(path, "rb") as f:
            ref = pickle.load(f)
        assert ref.keys() == out.keys(), ref.keys() ^ out.keys()
        bad = 0
        for k in ref:
            for i, (x, y) in enumerate(zip(ref[k], out[k], strict=True)):
                if x != y:
                    bad += 1
                    if bad < 10:
                        print("DIFF", k, i, x[1:3] if len(x) > 2 else x, y[1:3] if len(y) > 2 else y)
        print("compared", sum(len(v) for v in ref.values()), "results;", bad, "differ")
