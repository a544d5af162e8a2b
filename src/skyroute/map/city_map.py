"""A loaded city: its buildings (:class:`BuildingTable`) and their risk field (:class:`CityMap`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.validate import is_finite_number
from skyroute.field.risk_field import RiskField
from skyroute.map.projection import LocalProjection

__all__ = ["TABLE_HEIGHT_SOURCES", "BuildingTable", "CityMap"]

TABLE_HEIGHT_SOURCES = ("tagged", "levels", "default", "obstacle", "rgeojson")
"""Values of :attr:`BuildingTable.height_source`."""


def _readonly(values: Any, dtype: Any) -> NDArray[Any]:
    arr = np.array(values, dtype=dtype)
    if dtype is object and arr.ndim != 1:  # np.array may unpack sequences
        arr = np.empty(len(values), dtype=object)
        arr[:] = list(values)
    arr.setflags(write=False)
    return arr


@dataclasses.dataclass(frozen=True, eq=False)
class BuildingTable:
    """The buildings of a city map, as a struct of read-only arrays.

    Attributes
    ----------
    footprints
        (B,) shapely Polygon / MultiPolygon footprints in the map's local
        metric coordinates [m] (exact, holes kept; clipped to the map's circle).
    heights
        (B,) top above ground [m]; ``inf`` for unknown heights treated as
        obstacles; ``nan`` for RGeoJSON maps (no heights).
    bottoms
        (B,) bottom above ground [m] (0 for buildings on the ground).
    blocking
        (B,) True where the building reaches the flight band (and so is a unit
        of the map's field).
    ids
        (B,) source ids (``"way/123"``, ``"relation/45"``, feature ids) or None.
    names
        (B,) ``name`` tags or None.
    height_source
        (B,) one of :data:`TABLE_HEIGHT_SOURCES` per building.
    clipped
        (B,) True where the footprint was cut by the clip circle.
    """

    footprints: NDArray[np.object_]
    heights: NDArray[np.float64]
    bottoms: NDArray[np.float64]
    blocking: NDArray[np.bool_]
    ids: NDArray[np.object_]
    names: NDArray[np.object_]
    height_source: NDArray[np.str_]
    clipped: NDArray[np.bool_]

    def __post_init__(self) -> None:
        n = len(self.footprints)
        arrays = {
            "footprints": (self.footprints, object),
            "heights": (self.heights, np.float64),
            "bottoms": (self.bottoms, np.float64),
            "blocking": (self.blocking, np.bool_),
            "ids": (self.ids, object),
            "names": (self.names, object),
            "height_source": (self.height_source, np.str_),
            "clipped": (self.clipped, np.bool_),
        }
        for name, (values, dtype) in arrays.items():
            arr = _readonly(values, dtype)
            if arr.shape != (n,):
                raise InvalidInputError(f"BuildingTable.{name} must have shape ({n},), got {arr.shape}")
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return len(self.footprints)

    def __repr__(self) -> str:
        return f"BuildingTable({len(self)} buildings, {int(self.blocking.sum())} blocking)"


@dataclasses.dataclass(frozen=True, eq=False)
class CityMap:
    """A city at a flight altitude: its buildings and the risk field of the blocking ones.

    Build it with :func:`load_city`. Immutable.

    Attributes
    ----------
    field
        :class:`~skyroute.field.risk_field.RiskField` in local metres: one
        Polygon / MultiPolygon unit per blocking building (properties
        ``osm_id``, ``name``, ``height``, ``bottom``, ``height_source``), then
        one unit per restriction (property ``restriction: True``). Its
        ``extent`` is :attr:`extent`.
    buildings
        :class:`BuildingTable` of every building in the area, blocking or not.
    center
        (lon, lat) [degrees] of the local frame's origin; None for RGeoJSON.
    projection
        The :class:`~skyroute.map.projection.LocalProjection`; None for RGeoJSON maps,
        which are already metric and have no geographic reference.
    extent
        (xmin, ymin, xmax, ymax) [m]: the clip circle's bounding box, or the
        bounds of the buildings when not clipped.
    altitude_m, band_m
        The flight band is [altitude_m, altitude_m + band_m] [m]; ``band_m``
        None means 0.
    radius_m
        Clip radius [m] around :attr:`center`, or None (whole file).
    source
        The file read.
    format
        Its format (see :data:`skyroute.map.format.FORMATS`).
    name, attribution
        From the file's top-level members, when present.
    clearance_m
        Safety margin [m] the blocking geometry was grown by before the field
        was built (see :func:`~skyroute.map.load.load_city`); routes planned on
        the map keep at least this distance from the :attr:`buildings`
        footprints and the restrictions, and
        :func:`~skyroute.route.verify.verify_route` checks it by default.
    restriction_footprints
        The no-fly restrictions exactly as read (local metres), before any
        clearance growth; the field's restriction units are these, grown.
    """

    field: RiskField
    buildings: BuildingTable
    center: tuple[float, float] | None
    projection: LocalProjection | None
    extent: tuple[float, float, float, float]
    altitude_m: float
    band_m: float | None
    radius_m: float | None
    source: Path
    format: str
    name: str | None = None
    attribution: str | None = None
    stats: Mapping[str, Any] = dataclasses.field(default_factory=dict, repr=False)
    clearance_m: float = 0.0
    restriction_footprints: tuple[Any, ...] = dataclasses.field(default=(), repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "stats", MappingProxyType(dict(self.stats)))
        object.__setattr__(self, "restriction_footprints", tuple(self.restriction_footprints))
        if not (is_finite_number(self.clearance_m) and self.clearance_m >= 0):
            raise InvalidInputError(f"clearance_m must be a finite number >= 0, got {self.clearance_m!r}")

    # -- coordinates ----------------------------------------------------------
    def _require_projection(self) -> LocalProjection:
        if self.projection is None:
            raise InvalidInputError(
                f"{self.source} is an RGeoJSON map in local metres with no geographic "
                "reference; lon/lat cannot be converted"
            )
        return self.projection

    def to_local(self, lonlat: ArrayLike) -> NDArray[np.float64]:
        """WGS84 (lon, lat) [degrees], (N, 2) or (2,), to the map's local (x, y) [m].

        Raises
        ------
        InvalidInputError
            For RGeoJSON maps (no geographic reference) or malformed input.
        """
        return self._require_projection().to_local(lonlat)

    def to_lonlat(self, xy: ArrayLike) -> NDArray[np.float64]:
        """Local (x, y) [m], (N, 2) or (2,), to WGS84 (lon, lat) [degrees].

        Raises
        ------
        InvalidInputError
            For RGeoJSON maps (no geographic reference) or malformed input.
        """
        return self._require_projection().to_lonlat(xy)

    # -- reporting ------------------------------------------------------------
    @property
    def band_top_m(self) -> float:
        """Top of the flight band [m]."""
        return self.altitude_m + (self.band_m or 0.0)

    def summary(self) -> dict[str, Any]:
        """Counts and facts about the map, as a JSON-serialisable dict.

        Keys: ``name``, ``source``, ``format``, ``center_lonlat``, ``radius_m``,
        ``altitude_m``, ``band_m``, ``extent_m``, ``buildings_in_file``,
        ``buildings`` (in the area), ``blocking``, ``heights`` (how many were
        ``tagged``, derived from ``levels``, ``default``-ed, treated as
        ``obstacle`` or ``ignored``), ``unknown_heights`` (how many buildings
        had no usable height), ``unknown_height`` (the policy applied to them),
        ``default_height_m`` (the height assumed, or None), ``clearance_m``, ``tallest_m``,
        ``tallest_id``, ``repaired``, ``clipped``, ``skipped``, ``simplified``,
        ``restrictions`` and ``units``.
        """
        b = self.buildings
        sources = {k: int((b.height_source == k).sum()) for k in TABLE_HEIGHT_SOURCES[:4]}
        sources["ignored"] = int(self.stats.get("ignored", 0))
        if self.format == "rgeojson":
            sources["rgeojson"] = int((b.height_source == "rgeojson").sum())
        return {
            "name": self.name,
            "source": str(self.source),
            "format": self.format,
            "center_lonlat": None if self.center is None else list(self.center),
            "radius_m": self.radius_m,
            "altitude_m": self.altitude_m,
            "band_m": self.band_m,
            "extent_m": list(self.extent),
            "buildings_in_file": int(self.stats.get("buildings_in_file", len(b))),
            "buildings": len(b),
            "blocking": int(b.blocking.sum()),
            "heights": sources,
            "unknown_heights": int(self.stats.get("unknown_heights", 0)),
            "unknown_height": self.stats.get("unknown_height"),
            "default_height_m": self.stats.get("default_height_m"),
            "clearance_m": self.clearance_m,
            "tallest_m": self.stats.get("tallest_m"),
            "tallest_id": self.stats.get("tallest_id"),
            "repaired": int(self.stats.get("repaired", 0)),
            "clipped": int(b.clipped.sum()),
            "skipped": int(self.stats.get("skipped", 0)),
            "simplified": int(self.stats.get("simplified", 0)),
            "restrictions": int(self.stats.get("restrictions", 0)),
            "units": len(self.field),
        }

    def summary_text(self) -> str:
        """A few human-readable lines describing the map (see :meth:`summary`)."""
        s = self.summary()
        where = (f"within {s['radius_m']:g} m of" if s["radius_m"] is not None else "around") + (
            f" (lon {s['center_lonlat'][0]:.6f}, lat {s['center_lonlat'][1]:.6f})"
            if s["center_lonlat"]
            else " the local origin"
        )
        lines = [
            f"{s['name'] or Path(s['source']).name} [{s['format']}] {s['source']}",
            f"{s['buildings']} buildings {where} (of {s['buildings_in_file']} in the file)",
        ]
        h = s["heights"]
        if s["format"] == "rgeojson":
            lines.append("heights: none (RGeoJSON units are obstacles as given)")
        else:
            unknown = []
            if h["default"]:
                unknown.append(f"{h['default']} without a usable height assumed {s['default_height_m']:g} m")
            if h["obstacle"]:
                unknown.append(f"{h['obstacle']} without a usable height treated as obstacles")
            if h["ignored"]:
                unknown.append(f"{h['ignored']} without a usable height ignored (unsafe)")
            lines.append(
                f"heights: {h['tagged']} tagged, {h['levels']} from levels"
                + "".join(f", {u}" for u in unknown)
            )
        band = (
            f"{s['altitude_m']:g} m"
            if not s["band_m"]
            else (f"{s['altitude_m']:g}-{s['altitude_m'] + s['band_m']:g} m")
        )
        tallest = f"; tallest {s['tallest_m']:g} m ({s['tallest_id']})" if s["tallest_m"] is not None else ""
        lines.append(f"flight band {band}: {s['blocking']} buildings block{tallest}")
        x0, y0, x1, y1 = s["extent_m"]
        lines.append(
            f"field: {s['units']} units ({s['restrictions']} restrictions); "
            f"extent {x1 - x0:.0f} m x {y1 - y0:.0f} m"
        )
        extras = [f"{s[k]} {k}" for k in ("repaired", "clipped", "simplified", "skipped") if s[k]]
        if extras:
            lines.append("footprints: " + ", ".join(extras))
        if self.clearance_m:
            lines.append(f"clearance: obstacles grown by {self.clearance_m:g} m before the field was built")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (
            f"CityMap({self.name or self.source.name!r}, {len(self.buildings)} buildings, "
            f"{int(self.buildings.blocking.sum())} blocking at {self.altitude_m:g} m, "
            f"{len(self.field)} units)"
        )
