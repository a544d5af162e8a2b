"""Benchmark maps and seeded query pairs (paper Section IV).

A :class:`MapSpec` names a building file with its flight altitude and clip
radius; :func:`default_maps` lists the shared city files (with the paper's
altitudes and radii where the area is one of the paper's) plus the embedded
map. :func:`make_queries` draws start/goal pairs in free space; the pairs are
saved to ``queries.json`` (local metres and lon/lat) so that a run can be
repeated exactly.
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.atomic import atomic_write_text
from skyroute.field.risk_field import RiskField
from skyroute.map import DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M, CityMap, default_map_path, load_city

__all__ = [
    "BENCH_CLEARANCE_M",
    "BENCH_UNKNOWN_HEIGHT",
    "DEFAULT_ALTITUDE_M",
    "MIN_SEPARATION_M",
    "PAPER_AREAS",
    "QUERY_MAX_RISK",
    "MapSpec",
    "Scenario",
    "default_maps",
    "file_radius_m",
    "load_queries",
    "load_scenario",
    "make_queries",
    "save_queries",
    "shared_cities_dir",
]

log = logging.getLogger(__name__)

DEFAULT_ALTITUDE_M = 50.0

BENCH_UNKNOWN_HEIGHT = "assume:12"
"""Unknown-height policy of the benchmark maps. Table I was measured with
buildings of unknown height taken as 12 m tall; the benchmark keeps that
setting explicitly (and no clearance margin, ``BENCH_CLEARANCE_M``) so its
figures stay comparable, although planning defaults to ``"obstacle"``."""

BENCH_CLEARANCE_M = 0.0
"""Clearance margin [m] of the benchmark maps: none, the paper's field."""
"""Flight altitude [m] of a map that is not one of the paper's areas."""
QUERY_MAX_RISK = 0.2
"""Start and goal lie where the field risk is at most this (the lowest zone boundary)."""
MIN_SEPARATION_M = 200.0
"""Start and goal are at least this far apart [m]."""

PAPER_AREAS: dict[str, tuple[float, float | None]] = {
    # file stem: (altitude [m], radius [m]; None = the file's clip radius). NOTES.md "Experiments".
    "boston_seaport": (50.0, 500.0),  # the file covers only the paper's 500 m
    "marina_bay": (50.0, 1000.0),
    "lucky_plaza": (50.0, 1000.0),
    "austin_capitol": (50.0, None),  # substitute for the paper's Austin (1.7 km north of it)
    "hongkong_tst": (50.0, None),  # substitute for the paper's Hong Kong Central
}
"""Altitudes and radii used for the shared city files."""

UNLICENSED = frozenset({"sf_downtown"})
"""Shared files whose licence is unclear (tests only): benchmarked only on request."""


def shared_cities_dir() -> Path:
    """The shared city folder: ``$SKYROUTE_SHARED_DATA``, else ``<checkout>/../shared/data/cities``."""
    env = os.environ.get("SKYROUTE_SHARED_DATA")
    if env:
        return Path(env)
    checkout = Path(__file__).resolve().parents[3]  # src/skyroute/bench/scenarios.py -> checkout
    return checkout.parent / "shared" / "data" / "cities"


def file_radius_m(path: str | os.PathLike[str]) -> float | None:
    """The clip radius [m] a city file declares (``"clip": "circle radius N m"``), or None."""
    try:
        with open(path, encoding="utf-8") as fh:
            head = fh.read(4096)
    except (OSError, UnicodeDecodeError):
        return None
    m = re.search(r'"clip"\s*:\s*"circle radius\s+([0-9.]+)\s*m"', head)
    if m is None:  # the member may come after the features
        try:
            with open(path, encoding="utf-8") as fh:
                clip = json.load(fh).get("clip", "")
        except (OSError, ValueError, AttributeError):
            return None
        m = re.search(r"circle radius\s+([0-9.]+)\s*m", str(clip))
    return float(m.group(1)) if m else None


@dataclass(frozen=True)
class MapSpec:
    """One benchmark map: a building file, a flight altitude [m] and a clip radius [m]."""

    name: str
    path: str
    altitude_m: float
    radius_m: float | None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.altitude_m) and self.altitude_m > 0):
            raise InvalidInputError(f"map {self.name!r}: altitude_m must be > 0, got {self.altitude_m!r}")
        if self.radius_m is not None and not (math.isfinite(self.radius_m) and self.radius_m > 0):
            raise InvalidInputError(f"map {self.name!r}: radius_m must be > 0, got {self.radius_m!r}")

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "path": self.path,
            "altitude_m": self.altitude_m,
            "radius_m": self.radius_m,
        }


def spec_for(
    path: str | os.PathLike[str], *, altitude_m: float | None = None, radius_m: float | None = None
) -> MapSpec:
    """The :class:`MapSpec` of a map file: given values, else the paper's, else 50 m and the file's radius."""
    p = Path(path)
    if not p.is_file():
        raise InvalidInputError(f"map file {str(p)!r} does not exist")
    stem = p.name.split(".")[0]
    rad: float | None
    if p.resolve() == default_map_path().resolve():
        alt, rad = DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M
    elif stem in PAPER_AREAS:
        alt, rad0 = PAPER_AREAS[stem]
        rad = rad0 if rad0 is not None else file_radius_m(p)
    else:
        alt, rad = DEFAULT_ALTITUDE_M, file_radius_m(p)
    return MapSpec(
        name=stem,
        path=str(p),
        altitude_m=float(altitude_m if altitude_m is not None else alt),
        radius_m=float(radius_m) if radius_m is not None else rad,
    )


def default_maps(
    *, shared_dir: str | os.PathLike[str] | None = None, include_unlicensed: bool = False
) -> list[MapSpec]:
    """Every shared city file that exists (sorted), then the embedded map.

    Files whose licence is unclear (:data:`UNLICENSED`, the FCND San Francisco
    colliders) are left out unless ``include_unlicensed``.
    """
    folder = Path(shared_dir) if shared_dir is not None else shared_cities_dir()
    specs: list[MapSpec] = []
    if folder.is_dir():
        for p in sorted(folder.glob("*.geojson")):
            stem = p.name.split(".")[0]
            if stem in UNLICENSED and not include_unlicensed:
                log.info("skipping %s (licence unclear; pass include_unlicensed)", p.name)
                continue
            specs.append(spec_for(p))
    else:
        log.warning("shared city folder %s is absent: benchmarking the embedded map only", folder)
    specs.append(spec_for(default_map_path()))
    return specs


def _query_disk(city: CityMap) -> tuple[NDArray[np.float64], float]:
    """(centre, radius) [m] of the area queries are drawn from."""
    if city.radius_m is not None and city.projection is not None:
        return np.zeros(2), float(city.radius_m)
    x0, y0, x1, y1 = city.extent
    return np.array([(x0 + x1) / 2, (y0 + y1) / 2]), 0.5 * min(x1 - x0, y1 - y0)


def make_queries(
    field: RiskField,
    center: NDArray[np.float64] | Sequence[float],
    radius_m: float,
    n: int,
    *,
    seed: int | Sequence[int],
    max_risk: float = QUERY_MAX_RISK,
    min_separation_m: float = MIN_SEPARATION_M,
    max_tries: int = 200,
    connected_in: tuple[float, float, float, float] | None = None,
) -> NDArray[np.float64]:
    """``n`` seeded (start, goal) pairs [m] in free space: an (n, 2, 2) array.

    Both points lie in the disk of ``radius_m`` [m] around ``center``, where
    ``field.risk <= max_risk``, and at least ``min_separation_m`` apart. With
    ``connected_in`` (an extent [m]), both also lie in the same connected
    component of that box minus the units' geometry (exact, shapely), so that
    a collision-free path between them exists (courtyards enclosed by
    buildings are not used); this test involves no planner.

    Raises
    ------
    InvalidInputError
        If ``n`` pairs cannot be found (the disk is too small or too full).
    """
    if not (isinstance(n, int) and n >= 1):
        raise InvalidInputError(f"n must be an integer >= 1, got {n!r}")
    if 2 * radius_m < min_separation_m:
        raise InvalidInputError(
            f"radius_m={radius_m!r} is too small for start/goal pairs {min_separation_m} m apart"
        )
    rng = np.random.default_rng(seed)
    c = np.asarray(center, dtype=np.float64)
    pts: list[NDArray[np.float64]] = []

    def free_points(k: int) -> NDArray[np.float64]:
        r = radius_m * np.sqrt(rng.uniform(size=k))
        t = rng.uniform(0, 2 * np.pi, size=k)
        p = c + np.column_stack([r * np.cos(t), r * np.sin(t)])
        return p[np.asarray(field.risk(p)) <= max_risk]

    component = _components(field, connected_in) if connected_in is not None else None
    pairs: list[NDArray[np.float64]] = []
    for _ in range(max_tries):
        while len(pts) < 2 * (n - len(pairs)) + 2:
            pts.extend(free_points(4 * n))
        a = np.array(pts[0::2])
        b = np.array(pts[1::2])
        m = min(len(a), len(b))
        a, b = a[:m], b[:m]
        ok = np.hypot(*(a - b).T) >= min_separation_m
        if component is not None:
            ok &= component(a) == component(b)
        for s, g in zip(a[ok], b[ok], strict=True):
            if len(pairs) < n:
                pairs.append(np.stack([s, g]))
        pts = []
        if len(pairs) >= n:
            return np.array(pairs)
    raise InvalidInputError(f"could not draw {n} free start/goal pairs in a {radius_m} m disk")


def _components(
    field: RiskField, extent: tuple[float, float, float, float]
) -> Callable[[NDArray[np.float64]], NDArray[np.int64]]:
    """A function giving the free-space component index of points (-1 = not free)."""
    geoms = [u.geometry for u in field.units]
    box = shapely.box(*extent)
    free = box.difference(shapely.union_all(geoms)) if geoms else box
    parts = np.array(shapely.get_parts(free), dtype=object)
    shapely.prepare(parts)
    tree = shapely.STRtree(parts)

    def which(xy: NDArray[np.float64]) -> NDArray[np.int64]:
        out = np.full(len(xy), -1, dtype=np.int64)
        pt_idx, part_idx = tree.query(shapely.points(xy), predicate="intersects")
        out[pt_idx] = part_idx
        return out

    return which


@dataclass(frozen=True, eq=False)
class Scenario:
    """A loaded benchmark map with its query pairs ``queries`` (Q, 2, 2) [m]."""

    spec: MapSpec
    city: CityMap
    queries: NDArray[np.float64]

    @property
    def field(self) -> RiskField:
        return self.city.field

    @property
    def extent(self) -> tuple[float, float, float, float]:
        ext = self.city.field.extent
        return ext if ext is not None else self.city.extent


def _map_seed(seed: int, name: str) -> list[int]:
    return [int(seed), zlib.crc32(name.encode("utf-8"))]


def load_scenario(
    spec: MapSpec, *, n_queries: int, seed: int, queries: NDArray[np.float64] | None = None
) -> Scenario:
    """Load ``spec``'s map and draw its queries (or use the given ones)."""
    city = load_city(
        spec.path,
        altitude_m=spec.altitude_m,
        radius_m=spec.radius_m,
        unknown_height=BENCH_UNKNOWN_HEIGHT,
        clearance_m=BENCH_CLEARANCE_M,
    )
    if queries is None:
        center, radius = _query_disk(city)
        ext = city.field.extent if city.field.extent is not None else city.extent
        queries = make_queries(
            city.field, center, radius, n_queries, seed=_map_seed(seed, spec.name), connected_in=ext
        )
    q = np.array(queries, dtype=np.float64)
    if q.ndim != 3 or q.shape[1:] != (2, 2):
        raise InvalidInputError(f"map {spec.name!r}: queries must have shape (Q, 2, 2), got {q.shape}")
    q.setflags(write=False)
    return Scenario(spec, city, q)


def save_queries(path: str | os.PathLike[str], scenarios: Sequence[Scenario], *, seed: int) -> None:
    """Write the query sets to ``path`` (JSON; local metres and lon/lat), atomically."""
    maps = []
    for sc in scenarios:
        items = []
        for i, (s, g) in enumerate(sc.queries):
            item: dict[str, Any] = {
                "id": i,
                "start_xy": [float(v) for v in s],
                "goal_xy": [float(v) for v in g],
            }
            if sc.city.projection is not None:
                ll = sc.city.to_lonlat(np.stack([s, g]))
                item["start_lonlat"] = [float(v) for v in ll[0]]
                item["goal_lonlat"] = [float(v) for v in ll[1]]
            items.append(item)
        entry = sc.spec.to_json()
        entry["center_lonlat"] = None if sc.city.center is None else list(sc.city.center)
        entry["queries"] = items
        maps.append(entry)
    doc = {
        "skyroute_bench_queries": 1,
        "seed": seed,
        "crs": "local metres (x east, y north) and WGS84 lon/lat",
        "maps": maps,
    }
    atomic_write_text(path, json.dumps(doc, indent=1) + "\n")


def load_queries(path: str | os.PathLike[str]) -> list[tuple[MapSpec, NDArray[np.float64]]]:
    """Read a ``queries.json`` written by :func:`save_queries`: (map spec, (Q, 2, 2) [m]) per map."""
    try:
        with open(path, encoding="utf-8") as fh:
            doc = json.load(fh)
    except (OSError, ValueError) as exc:
        raise InvalidInputError(f"cannot read queries file {str(path)!r}: {exc}") from exc
    if not isinstance(doc, dict) or "maps" not in doc:
        raise InvalidInputError(f"{str(path)!r} is not a skyroute bench queries file (no 'maps')")
    out = []
    for k, m in enumerate(doc["maps"]):
        try:
            spec = MapSpec(
                str(m["name"]),
                str(m["path"]),
                float(m["altitude_m"]),
                None if m["radius_m"] is None else float(m["radius_m"]),
            )
            q = np.array([[it["start_xy"], it["goal_xy"]] for it in m["queries"]], dtype=np.float64)
        except (KeyError, TypeError, ValueError) as exc:
            raise InvalidInputError(f"{str(path)!r}: map entry {k} is malformed: {exc}") from exc
        if q.ndim != 3 or q.shape[1:] != (2, 2) or not np.isfinite(q).all():
            raise InvalidInputError(f"{str(path)!r}: map entry {k} has malformed queries")
        out.append((spec, q))
    return out
