"""The altitude profile of a 3D route: altitude against distance along it, the buildings under it (issue 24).

Drawn on a :class:`matplotlib.figure.Figure` directly (no ``pyplot``). The x axis is the
horizontal distance along the route [m]; every building whose footprint the route's ground track
crosses is a grey bar over the stretch where the track is inside it, from its bottom to its top
(hatched when its height is unknown and treated as an obstacle); the flight levels are dotted
lines, zones in force crossed by the track red bars over their vertical band.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from skyroute.map.level_airspace import LevelAirspace
from skyroute.route.route3d import Route3D

__all__ = ["plot_profile", "profile_figure", "route_profile"]


def route_profile(route: Route3D) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(distance along the ground track [m], altitude [m]) of each waypoint."""
    w = np.asarray(route.waypoints)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(w[:, :2], axis=0).T))])
    return s, w[:, 2].copy()


def _crossings(w: NDArray[np.float64], s: NDArray[np.float64], geom: Any) -> list[tuple[float, float]]:
    """Intervals [s0, s1] of the ground track inside ``geom``."""
    out = []
    for i in range(len(w) - 1):
        a, b = w[i, :2], w[i + 1, :2]
        n = float(np.hypot(*(b - a)))
        if n == 0.0:
            continue
        inside = shapely.intersection(shapely.LineString([a, b]), geom)
        for part in getattr(inside, "geoms", [inside]):
            if part.is_empty or part.geom_type != "LineString":
                continue
            t = [float(np.hypot(*(np.asarray(c) - a))) for c in part.coords]
            out.append((s[i] + min(t), s[i] + max(t)))
    return out


def plot_profile(ax: Any, route: Route3D, airspace: LevelAirspace, *, top_m: float | None = None) -> Any:
    """Draw the profile on ``ax`` (a matplotlib Axes); returns ``ax``."""
    s, z = route_profile(route)
    w = np.asarray(route.waypoints)
    track = shapely.LineString(w[:, :2]) if len(np.unique(w[:, :2], axis=0)) > 1 else shapely.Point(w[0, :2])
    solids = airspace.solids
    ceiling = float(top_m if top_m is not None else 1.15 * max(airspace.levels.highest_m, float(z.max())))
    for j in solids.tree.query(track, predicate="intersects"):
        kind = solids.kinds[j]
        lo = max(0.0, float(solids.bottom_m[j]))
        hi = float(solids.top_m[j])
        unknown = not math.isfinite(hi)
        hi = min(hi, ceiling)
        for s0, s1 in _crossings(w, s, solids.geoms[j]):
            if kind == "building":
                hatch = "//" if unknown else None
                ax.bar(
                    0.5 * (s0 + s1),
                    hi - lo,
                    width=max(s1 - s0, 0.5),
                    bottom=lo,
                    color="0.6",
                    edgecolor="0.35",
                    linewidth=0.4,
                    hatch=hatch,
                    zorder=1,
                )
            else:
                ax.bar(
                    0.5 * (s0 + s1),
                    hi - lo,
                    width=max(s1 - s0, 0.5),
                    bottom=lo,
                    color="tab:red",
                    alpha=0.25,
                    linewidth=0,
                    zorder=0,
                )
    for level in airspace.levels:
        ax.axhline(level, color="0.5", linestyle=":", linewidth=0.6, zorder=0)
    ax.plot(s, z, color="tab:blue", linewidth=1.6, zorder=3, label="route")
    ax.set_xlim(0.0, max(float(s[-1]), 1.0))
    ax.set_ylim(0.0, ceiling)
    ax.set_xlabel("distance along the route [m]")
    ax.set_ylabel("altitude above ground [m]")
    ax.set_yticks(list(airspace.levels), minor=False)
    return ax


def profile_figure(
    route: Route3D,
    airspace: LevelAirspace,
    *,
    width_in: float = 7.0,
    height_in: float = 2.6,
    title: str | None = None,
) -> Any:
    """A :class:`matplotlib.figure.Figure` holding the route's profile (:func:`plot_profile`).

    Examples
    --------
    >>> import numpy as np, shapely
    >>> from skyroute.map.level import FlightLevels
    >>> from skyroute.map.level_airspace import level_airspace
    >>> from skyroute.map.city_map import BuildingTable, CityMap
    >>> from skyroute.field.risk_field import RiskField
    >>> from skyroute.field.unit import Unit
    >>> from skyroute.route.level_planner import LevelPlanner
    >>> from pathlib import Path
    >>> hall = shapely.box(40, -100, 60, 100)
    >>> table = BuildingTable([hall], [40.0], [0.0], [True], ["hall"], [None], ["tagged"], [False])
    >>> field = RiskField([Unit(hall, 20.0, properties={"osm_id": "hall"})], extent=(0, -100, 100, 100))
    >>> city = CityMap(field, table, None, None, (0, -100, 100, 100), 1e-3, 50.0, None, Path("x"), "geojson")
    >>> air = level_airspace(city, FlightLevels((30.0, 60.0)))
    >>> fig = profile_figure(LevelPlanner(air, min_cell_m=2.0).plan((10.0, 0.0), (90.0, 0.0)), air)
    >>> len(fig.axes[0].patches)          # the hall under the route
    1
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    plot_profile(ax, route, airspace)
    if title:
        ax.set_title(title)
    return fig
