"""The airspace of every flight level: one risk field per level, and the exact solids (issue 24).

At a level ``z`` [m above ground] with clearance ``c`` [m] (:mod:`skyroute.map.solid`):

- a building is an obstacle unit of the level's field when ``[bottom - c, top + c]`` holds ``z``
  (its footprint grown by ``c``, as :func:`~skyroute.map.load.load_city` grows it); lower
  buildings are not units, as in a single-altitude map (they contribute no risk at that level);
- the map's static restrictions and its clip-circle fence apply at every level;
- a zone applies at the levels its volumes' vertical bands cover, grown by ``c`` (a zone from 0 to 60 m
  blocks 30 and 45 but not 90), as a unit of :func:`~skyroute.map.restriction.zone_unit`;
- a level where nothing applies is *open*: its field is None and every straight line inside
  the map's area is free there (the planner gives it one free cell).

Coordinates: the map's local metres [m].
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import os
from collections.abc import Collection, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from skyroute._errors import InvalidInputError
from skyroute.field.risk_field import RiskField
from skyroute.field.unit import Unit, validate_repulsion
from skyroute.map.city_map import CityMap
from skyroute.map.geozone import Ground, Zone, parse_time
from skyroute.map.level import FlightLevels
from skyroute.map.load import load_city
from skyroute.map.repair import grow_by_clearance
from skyroute.map.restriction import zone_units
from skyroute.map.solid import Solids, solids_of

__all__ = ["LevelAirspace", "level_airspace", "load_city_levels"]

_BASE_ALTITUDE_M = 1e-3
"""The altitude :func:`load_city_levels` loads at: every building of positive height reaches it,
so the map's table and field hold every building (take-off and landing columns need the low ones)."""


@dataclasses.dataclass(frozen=True, eq=False)
class LevelAirspace:
    """A map's airspace at every level of a stack. Build it with :func:`level_airspace`.

    Attributes
    ----------
    city
        The map the levels are cut from (all its buildings, with heights).
    levels
        The :class:`~skyroute.map.level.FlightLevels`.
    fields
        One :class:`~skyroute.field.risk_field.RiskField` per level (local metres), or None for
        an open level (nothing applies there).
    blocking
        One (B,) mask per level: the buildings that are obstacles at it.
    zones_applied
        Per level, the identifiers of the zones that apply there.
    solids
        The exact 3D obstacles (:class:`~skyroute.map.solid.Solids`) every 3D route is checked
        against.
    clearance_m
        The map's clearance [m], horizontal and vertical.
    at
        The planned time the zones were evaluated at (UTC), or None without zones.
    zones, ground, authorisations, repulsion
        What :func:`level_airspace` was given (the zones, the ground elevation, the operator's
        authorisations, the zones' repulsion ``A`` [m^2]): the same airspace with more zones (for
        example others' operational intents made obstacles) is cut from them again. A saved level
        build has none of them (its zones are baked into its fields).
    """

    city: CityMap
    levels: FlightLevels
    fields: tuple[RiskField | None, ...]
    blocking: tuple[Any, ...]
    zones_applied: tuple[tuple[str, ...], ...]
    solids: Solids
    clearance_m: float
    at: dt.datetime | None = None
    zones: tuple[Zone, ...] = ()
    ground: Ground | None = None
    authorisations: tuple[str, ...] = ()
    repulsion: Any = 20.0

    def __post_init__(self) -> None:
        n = len(self.levels)
        if not (len(self.fields) == len(self.blocking) == len(self.zones_applied) == n):
            raise InvalidInputError(f"LevelAirspace needs one field, mask and zone list per level ({n})")

    @property
    def extent(self) -> tuple[float, float, float, float]:
        return self.city.extent

    def open_levels(self) -> tuple[float, ...]:
        """The levels where nothing applies [m]."""
        return tuple(z for z, f in zip(self.levels, self.fields, strict=True) if f is None)

    def summary_text(self) -> str:
        """One line per level: what blocks there."""
        lines = []
        for z, f, mask, zs in zip(self.levels, self.fields, self.blocking, self.zones_applied, strict=True):
            what = "open (nothing blocks)" if f is None else f"{int(np.sum(mask))} buildings block"
            if zs:
                what += f", zones {', '.join(zs)}"
            lines.append(f"level {z:g} m: {what}")
        return "\n".join(lines)


def load_city_levels(
    path: str | os.PathLike[str], *, levels: FlightLevels, clearance_m: float = 0.0, **options: Any
) -> CityMap:
    """Load a map for a stack of levels: :func:`~skyroute.map.load.load_city`, every building in its field.

    ``options`` are :func:`~skyroute.map.load.load_city`'s (``center``, ``radius_m``,
    ``restrictions``, ``unknown_height``, ``repulsion``, ...; not ``altitude_m`` or ``band_m``).
    The map is read once; :func:`level_airspace` cuts its levels from it.

    Raises
    ------
    InvalidInputError, MapDataError
        As :func:`~skyroute.map.load.load_city`; InvalidInputError when the lowest level is not
        above ``clearance_m``.
    """
    if not isinstance(levels, FlightLevels):
        raise InvalidInputError(f"levels must be FlightLevels, got {type(levels).__name__}")
    for name in ("altitude_m", "band_m"):
        if name in options:
            raise InvalidInputError(f"load_city_levels takes levels=, not {name}=")
    levels.check_clearance(float(clearance_m))
    return load_city(
        path,
        altitude_m=_BASE_ALTITUDE_M,
        band_m=levels.highest_m + float(clearance_m),
        clearance_m=clearance_m,
        **options,
    )


def _building_units(city: CityMap) -> dict[int, Unit]:
    """Building index -> its unit in the map's field (the blocking buildings' units come first)."""
    units = city.field.units
    if city.format == "rgeojson":
        return dict(enumerate(units))
    idx = np.flatnonzero(np.asarray(city.buildings.blocking))
    return {int(i): units[k] for k, i in enumerate(idx)}


def level_airspace(
    city: CityMap,
    levels: FlightLevels | Sequence[float],
    *,
    zones: Sequence[Zone] = (),
    at: dt.datetime | str | None = None,
    ground: Ground | None = None,
    authorisations: Collection[str] = (),
    repulsion: ArrayLike = 20.0,
) -> LevelAirspace:
    """The airspace of ``city`` at every level of ``levels`` (module notes).

    Parameters
    ----------
    city
        A map holding every building that may reach a level (:func:`load_city_levels`; a map
        loaded at one altitude lacks the lower buildings, whose take-off columns then go
        unchecked against them).
    levels
        The stack (:class:`~skyroute.map.level.FlightLevels` or a list of altitudes [m]).
    zones
        Geographical zones (:class:`~skyroute.map.geozone.Zone`); each applies at the levels its
        vertical bands cover, at time ``at`` (default now, UTC).
    ground
        Ground elevation for zone limits given above MSL or the ellipsoid.
    authorisations
        REQ_AUTHORISATION zones the operator may enter.
    repulsion
        Repulsion ``A`` [m^2] of building units the map's field does not hold yet, and of zones.

    Raises
    ------
    InvalidInputError
        For a bad stack (see :class:`~skyroute.map.level.FlightLevels`), a lowest level not above
        the map's clearance, or zones that cannot be placed (no geographic reference, unknown
        ground elevation).

    Examples
    --------
    >>> from skyroute.map import default_map_path
    >>> from skyroute.map.level import FlightLevels
    >>> stack = FlightLevels((15.0, 80.0))
    >>> city = load_city_levels(default_map_path(), levels=stack, unknown_height="assume:12")
    >>> air = level_airspace(city, stack)
    >>> air.fields[1] is None      # nothing on the map reaches 80 m: an open level
    True
    """
    stack = levels if isinstance(levels, FlightLevels) else FlightLevels(tuple(levels))
    c = float(city.clearance_m)
    stack.check_clearance(c)
    a = validate_repulsion(repulsion)
    when = None
    if zones:
        when = parse_time(at if at is not None else dt.datetime.now(dt.UTC), what="at")
        if city.projection is None:
            raise InvalidInputError("zones need a map with a geographic reference (not RGeoJSON)")
    solids = solids_of(city, zones=zones, at=when, ground=ground, authorisations=authorisations)
    known = _building_units(city)
    others = (
        [u for u in city.field.units if u.properties.get("restriction")] if city.format != "rgeojson" else []
    )
    n_b = len(city.buildings)
    is_building = np.array([k == "building" for k in solids.kinds])
    fields: list[RiskField | None] = []
    masks = []
    applied = []
    made: dict[int, Unit] = {}
    for z in stack:
        mask = (solids.band_mask(z, clearance_m=c) & is_building)[:n_b]
        units = []
        for i in np.flatnonzero(mask):
            u = known.get(int(i)) or made.get(int(i))
            if u is None:
                t = city.buildings
                u = Unit(
                    grow_by_clearance(t.footprints[i], c),
                    a,
                    properties={
                        "osm_id": t.ids[i],
                        "name": t.names[i],
                        "height": float(t.heights[i]) if np.isfinite(t.heights[i]) else None,
                        "bottom": float(t.bottoms[i]),
                        "height_source": str(t.height_source[i]),
                    },
                )
                made[int(i)] = u
            units.append(u)
        extra = []
        if zones:
            assert city.projection is not None
            # a zone within the clearance above or below the level applies too (as buildings do)
            extra = zone_units(
                zones,
                city.projection,
                at=when,
                altitude_m=z - c,
                band_m=2.0 * c,
                ground=ground,
                authorisations=authorisations,
                repulsion=a,
            )
            if c:
                extra = [
                    dataclasses.replace(u, geometry=grow_by_clearance(u.geometry, c), kind="")
                    if not u.properties.get("soft")
                    else u
                    for u in extra
                ]
        applied.append(tuple(dict.fromkeys(str(u.properties["zone"]) for u in extra)))
        all_units = [*units, *others, *extra]
        if not all_units:
            fields.append(None)
        else:
            meta = {**city.field.metadata, "altitude_m": z, "band_m": None}
            fields.append(RiskField(all_units, extent=city.extent, metadata=meta))
        mask.setflags(write=False)
        masks.append(mask)
    return LevelAirspace(
        city=city,
        levels=stack,
        fields=tuple(fields),
        blocking=tuple(masks),
        zones_applied=tuple(applied),
        solids=solids,
        clearance_m=c,
        at=when,
        zones=tuple(zones),
        ground=ground,
        authorisations=tuple(authorisations),
        repulsion=repulsion,
    )
