"""UAS geographical zones: horizontal shape, vertical band, time applicability.

A :class:`Zone` is one restriction of the airspace, as published in EUROCAE
ED-269 / ED-318 files or written as a plain GeoJSON no-fly area. Its shape is
in WGS84 (lon, lat) degrees; planning converts it to a map's local metres
(:mod:`skyroute.map.restriction`).

Semantics (issue 13):

- a zone *applies* when one of its volumes' vertical band meets the flight
  band and its time applicability contains the planned time;
- ``PROHIBITED`` is an obstacle; ``REQ_AUTHORISATION`` is an obstacle unless
  the operator holds an authorisation for its identifier; ``CONDITIONAL`` is a
  soft risk unit; ``NO_RESTRICTION`` is ignored;
- heights above mean sea level (``AMSL``) or the WGS84 ellipsoid need the
  ground's elevation in that reference; without it the zone cannot be placed
  vertically and :meth:`Zone.applies` raises instead of guessing.
"""

from __future__ import annotations

import datetime as dt
import math
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import shapely

from skyroute._errors import InvalidInputError

__all__ = [
    "DAYS",
    "RESTRICTIONS",
    "VERTICAL_REFERENCES",
    "DailyPeriod",
    "Ground",
    "TimePeriod",
    "VerticalLimit",
    "Volume",
    "Zone",
    "parse_time",
]

RESTRICTIONS = ("PROHIBITED", "REQ_AUTHORISATION", "CONDITIONAL", "NO_RESTRICTION")
"""Restriction kinds, most restrictive first (ED-269 spelling)."""

VERTICAL_REFERENCES = ("AGL", "AMSL", "WGS84")
"""Vertical references: above ground level, above mean sea level, above the WGS84 ellipsoid."""

DAYS = ("MON", "TUE", "WED", "THU", "FRI", "SAT", "SUN")
"""Week days as ED-269 / ED-318 spell them (``ANY`` in a file means all of them)."""

FEET_M = 0.3048
"""One foot [m]."""

UNLIMITED_M = 99999.0
"""Upper limits at or above this value [m or ft] mean "no upper limit" (as in published data)."""


def parse_time(value: Any, *, what: str = "time") -> dt.datetime:
    """An aware UTC :class:`datetime.datetime` from an ISO 8601 string or a datetime.

    A value without a UTC offset is taken as UTC (documented rule, the same for
    files and for ``at=``).

    Raises
    ------
    InvalidInputError
        If ``value`` is neither a datetime nor an ISO 8601 date-time string.

    Examples
    --------
    >>> parse_time("2026-12-20T10:00Z").isoformat()
    '2026-12-20T10:00:00+00:00'
    >>> parse_time("2026-12-20T11:00+01:00") == parse_time("2026-12-20T10:00Z")
    True
    """
    if isinstance(value, dt.datetime):
        t = value
    elif isinstance(value, str):
        text = value.strip()
        if text.endswith(("Z", "z")):
            text = text[:-1] + "+00:00"
        try:
            t = dt.datetime.fromisoformat(text)
        except ValueError:
            raise InvalidInputError(
                f"{what} {value!r} is not an ISO 8601 date-time (e.g. 2026-12-20T10:00Z)"
            ) from None
    else:
        raise InvalidInputError(f"{what} must be an ISO 8601 date-time string, got {value!r}")
    if t.tzinfo is None:
        t = t.replace(tzinfo=dt.UTC)
    return t.astimezone(dt.UTC)


@dataclass(frozen=True)
class Ground:
    """Elevation of the ground under the map, for zones given above MSL or the ellipsoid.

    Attributes
    ----------
    amsl_m
        Ground elevation above mean sea level [m], or None if unknown.
    wgs84_m
        Ground height above the WGS84 ellipsoid [m], or None if unknown.
    """

    amsl_m: float | None = None
    wgs84_m: float | None = None

    def __post_init__(self) -> None:
        for name in ("amsl_m", "wgs84_m"):
            v = getattr(self, name)
            if v is not None and not (
                isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            ):
                raise InvalidInputError(f"ground {name} must be a finite number [m] or None, got {v!r}")

    def of(self, reference: str) -> float | None:
        """Ground elevation [m] in ``reference`` (0 for AGL), None if unknown."""
        if reference == "AGL":
            return 0.0
        return self.amsl_m if reference == "AMSL" else self.wgs84_m


@dataclass(frozen=True)
class VerticalLimit:
    """One vertical limit of a volume: a height [m] in a reference; ``value_m=None`` is unlimited."""

    value_m: float | None
    reference: str = "AGL"

    def __post_init__(self) -> None:
        if self.reference not in VERTICAL_REFERENCES:
            raise InvalidInputError(
                f"vertical reference must be one of {VERTICAL_REFERENCES}, got {self.reference!r}"
            )
        v = self.value_m
        if v is not None and not (
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
        ):
            raise InvalidInputError(f"vertical limit must be a finite number [m] or None, got {v!r}")

    def above_ground_m(self, ground: Ground) -> float | None:
        """The limit above ground [m] (None = unlimited); raises if the ground is unknown."""
        if self.value_m is None:
            return None
        g = ground.of(self.reference)
        if g is None:
            option = "ground_amsl_m" if self.reference == "AMSL" else "ground_wgs84_m"
            raise InvalidInputError(
                f"a limit of {self.value_m:g} m {self.reference} needs the ground elevation "
                f"({option}=, CLI --{option.replace('_', '-')[:-2]}); skyroute does not guess it"
            )
        return self.value_m - g

    def describe(self) -> str:
        return "unlimited" if self.value_m is None else f"{self.value_m:g} m {self.reference}"


@dataclass(frozen=True)
class Volume:
    """A horizontal shape (WGS84 lon/lat) between two vertical limits.

    The shape is a (Multi)Polygon for published zones; static no-fly files read by
    :func:`skyroute.load_city` may also hold lines and points (obstacles without area).
    ``circle`` holds ``(lon, lat, radius_m)`` for a circular projection (``shape`` is
    then a polygon around it, for display); otherwise None and ``shape`` is the
    (Multi)Polygon itself.
    """

    shape: shapely.Geometry
    lower: VerticalLimit = VerticalLimit(0.0)
    upper: VerticalLimit = VerticalLimit(None)
    circle: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.shape, shapely.Geometry) or self.shape.is_empty:
            raise InvalidInputError(f"a zone volume needs a non-empty shape, got {self.shape!r}")
        if self.shape.geom_type == "GeometryCollection":
            raise InvalidInputError("a zone volume's shape cannot be a GeometryCollection")
        if self.circle is not None and not (self.circle[2] > 0 and math.isfinite(self.circle[2])):
            raise InvalidInputError(f"a circle radius must be > 0 m, got {self.circle[2]!r}")

    def band_m(self, ground: Ground) -> tuple[float, float]:
        """(bottom, top) above ground [m]; unlimited limits are -inf / +inf."""
        lo = self.lower.above_ground_m(ground)
        hi = self.upper.above_ground_m(ground)
        return (-math.inf if lo is None else lo, math.inf if hi is None else hi)


_ALL_DAYS = frozenset(range(7))


@dataclass(frozen=True)
class DailyPeriod:
    """Week days (0 = Monday) and a UTC time-of-day window; None times mean the whole day.

    ``end`` before ``start`` spans midnight (the part after midnight belongs to the
    next day); ``end`` 00:00 means midnight at the end of the day. ``start_event`` /
    ``end_event`` hold sunrise/sunset style limits (``BMCT``, ``SR``, ``SS``,
    ``EECT``) that skyroute cannot evaluate without an ephemeris: that side of the
    window is then open (conservative: the zone applies longer, never shorter).
    """

    days: frozenset[int] = _ALL_DAYS
    start: dt.time | None = None
    end: dt.time | None = None
    start_event: str | None = None
    end_event: str | None = None

    def contains(self, t: dt.datetime) -> bool:
        tod = t.time().replace(tzinfo=None)
        day = t.weekday()
        start = None if self.start_event else self.start
        end = None if self.end_event else self.end
        if start is None and end is None:
            return day in self.days
        s = start or dt.time(0, 0)
        if end is None or end == dt.time(0, 0) or s < end:
            return day in self.days and s <= tod and (end is None or end == dt.time(0, 0) or tod < end)
        # wraps midnight: [s, 24h) on a listed day, [0, end) the day after
        return (day in self.days and tod >= s) or ((day - 1) % 7 in self.days and tod < end)


@dataclass(frozen=True)
class TimePeriod:
    """A date-time window [start, end) (None = open) with optional daily periods (any of them)."""

    start: dt.datetime | None = None
    end: dt.datetime | None = None
    daily: tuple[DailyPeriod, ...] = ()

    def __post_init__(self) -> None:
        if self.start is not None and self.end is not None and self.end <= self.start:
            raise InvalidInputError(
                f"time period ends ({self.end.isoformat()}) before it starts ({self.start.isoformat()})"
            )

    def contains(self, t: dt.datetime) -> bool:
        if self.start is not None and t < self.start:
            return False
        if self.end is not None and t >= self.end:
            return False
        return not self.daily or any(d.contains(t) for d in self.daily)


@dataclass(frozen=True, eq=False)
class Zone:
    """One UAS geographical zone (or no-fly area).

    Attributes
    ----------
    identifier
        The zone's identifier (unique within an airspace); routes and alerts name it.
    restriction
        One of :data:`RESTRICTIONS`.
    volumes
        The zone's volumes (WGS84 lon/lat shapes with vertical limits).
    periods
        Time applicability: the zone applies during any of them; empty = permanent.
    name, message, country, kind, reasons
        Descriptive fields from the file (``kind`` is ED-269 ``type`` /
        ED-318 ``variant``: ``COMMON`` or ``CUSTOMIZED``).
    repulsion
        Optional repulsion [m^2] for this zone's unit (number or 2x2); None uses
        the defaults of :func:`~skyroute.map.restriction.zone_units`.
    source
        Where it was read (file and index), for messages.
    properties
        Other fields, kept read-only.
    """

    identifier: str
    restriction: str
    volumes: tuple[Volume, ...]
    periods: tuple[TimePeriod, ...] = ()
    name: str | None = None
    message: str | None = None
    country: str | None = None
    kind: str | None = None
    reasons: tuple[str, ...] = ()
    repulsion: Any = None
    source: str = ""
    properties: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.identifier, str) or not self.identifier:
            raise InvalidInputError(f"a zone identifier must be a non-empty string, got {self.identifier!r}")
        if self.restriction not in RESTRICTIONS:
            raise InvalidInputError(
                f"zone {self.identifier!r}: restriction must be one of {RESTRICTIONS}, "
                f"got {self.restriction!r}"
            )
        if not self.volumes or not all(isinstance(v, Volume) for v in self.volumes):
            raise InvalidInputError(f"zone {self.identifier!r} needs at least one Volume")
        object.__setattr__(self, "volumes", tuple(self.volumes))
        object.__setattr__(self, "periods", tuple(self.periods))
        object.__setattr__(self, "reasons", tuple(self.reasons))
        object.__setattr__(self, "properties", MappingProxyType(dict(self.properties)))

    @property
    def permanent(self) -> bool:
        return not self.periods

    def active_at(self, at: dt.datetime | str) -> bool:
        """True when the time applicability contains ``at`` (UTC; see :func:`parse_time`)."""
        t = parse_time(at, what="at")
        return not self.periods or any(p.contains(t) for p in self.periods)

    def volumes_in_band(
        self, altitude_m: float, *, band_m: float = 0.0, ground: Ground | None = None
    ) -> tuple[Volume, ...]:
        """The volumes whose closed vertical band meets [altitude_m, altitude_m + band_m] (above ground)."""
        g = ground or Ground()
        lo_f, hi_f = float(altitude_m), float(altitude_m) + float(band_m)
        out = []
        for v in self.volumes:
            try:
                lo, hi = v.band_m(g)
            except InvalidInputError as exc:
                raise InvalidInputError(f"zone {self.identifier!r}: {exc}") from None
            if lo <= hi_f and hi >= lo_f:
                out.append(v)
        return tuple(out)

    def applies(
        self,
        *,
        at: dt.datetime | str,
        altitude_m: float,
        band_m: float = 0.0,
        ground: Ground | None = None,
    ) -> bool:
        """True when the zone is in force at ``at`` and meets the flight band.

        Raises
        ------
        InvalidInputError
            If a volume is given above MSL / the ellipsoid and ``ground`` does not
            know that elevation.
        """
        return (
            self.restriction != "NO_RESTRICTION"
            and self.active_at(at)
            and bool(self.volumes_in_band(altitude_m, band_m=band_m, ground=ground))
        )

    def blocks(self, authorisations: Collection[str] = ()) -> bool:
        """True for an obstacle zone: PROHIBITED, or REQ_AUTHORISATION without an authorisation."""
        if self.restriction == "PROHIBITED":
            return True
        return self.restriction == "REQ_AUTHORISATION" and self.identifier not in authorisations

    def shape(self) -> shapely.Geometry:
        """Union of the volumes' shapes (WGS84 lon/lat)."""
        return shapely.union_all([v.shape for v in self.volumes])

    def describe_time(self) -> str:
        if not self.periods:
            return "permanent"
        parts = []
        for p in self.periods:
            s = p.start.isoformat() if p.start else "..."
            e = p.end.isoformat() if p.end else "..."
            daily = ""
            if p.daily:
                daily = " " + "; ".join(
                    ",".join(DAYS[d] for d in sorted(d.days))
                    + (f" {d.start or '00:00'}-{d.end or '24:00'}" if (d.start or d.end) else "")
                    for d in p.daily
                )
            parts.append(f"{s} to {e}{daily}")
        return " | ".join(parts)

    def __repr__(self) -> str:
        n = len(self.volumes)
        return f"Zone({self.identifier!r}, {self.restriction}, {n} volume(s), {self.describe_time()})"
