"""Timed routes: a departure time, speeds, and an estimated time of arrival at every waypoint.

A :class:`Schedule` says when a flight leaves and how fast it flies: ``speed_m_s`` along
horizontal legs, ``climb_m_s`` up and ``descent_m_s`` down along vertical ones. A leg that
changes both (a sloped climb) takes the longer of its horizontal and vertical times: the
drone flies the slope no faster than either limit allows (a multirotor's horizontal and
vertical speed limits are separate, as PX4's ``MPC_XY_CRUISE`` and ``MPC_Z_VEL_MAX_UP/DN``).

:func:`timed_waypoints` turns waypoints (x, y, z) [m, z above ground] into seconds after
departure; :func:`flight_profile` builds the vertical legs a flight at one altitude implies
(take-off at the start, landing at the goal), so a 2D route and a 3D one are timed alike.

Coordinates are the map's local metres; times are UTC.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.validate import is_finite_number

__all__ = [
    "DEFAULT_CLIMB_M_S",
    "DEFAULT_DESCENT_M_S",
    "DEFAULT_SPEED_M_S",
    "Schedule",
    "TimedRoute",
    "flight_profile",
    "format_time",
    "parse_duration",
    "timed_waypoints",
]

DEFAULT_SPEED_M_S = 15.0
"""Cruise speed [m/s]: QGroundControl's default mission cruise speed (as the service's flight time)."""
DEFAULT_CLIMB_M_S = 3.0
"""Climb rate [m/s]: PX4's default maximum ascent velocity ``MPC_Z_VEL_MAX_UP``."""
DEFAULT_DESCENT_M_S = 1.5
"""Descent rate [m/s]: PX4's default maximum descent velocity ``MPC_Z_VEL_MAX_DN``."""

_MAX_DURATION_S = 7 * 24 * 3600.0


def _utc(value: Any, what: str) -> dt.datetime:
    if isinstance(value, dt.datetime):
        if value.tzinfo is None:
            raise InvalidInputError(f"{what} must carry a time zone (RFC 3339), got {value.isoformat()!r}")
        return value.astimezone(dt.UTC)
    if isinstance(value, str):
        text = value.strip()
        try:
            t = dt.datetime.fromisoformat(text.replace("z", "Z"))
        except ValueError:
            t = None
        if t is None or t.tzinfo is None or "T" not in text.upper():
            raise InvalidInputError(
                f"{what} must be an RFC 3339 date-time with a time zone (e.g. 2026-12-22T10:00:00Z), "
                f"got {value!r}"
            )
        return t.astimezone(dt.UTC)
    raise InvalidInputError(f"{what} must be an RFC 3339 date-time string or datetime, got {value!r}")


def format_time(t: dt.datetime) -> str:
    """RFC 3339 in UTC with a ``Z`` and millisecond precision (``2026-12-22T10:00:00.000Z``)."""
    return t.astimezone(dt.UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def parse_duration(text: Any, *, what: str = "duration") -> float:
    """Seconds in a duration such as ``"30m"``, ``"90s"``, ``"1h30m"``, ``"45"`` (seconds).

    Raises
    ------
    InvalidInputError
        For anything else, a negative duration, or one above a week.
    """
    if is_finite_number(text):
        seconds = float(text)
    elif isinstance(text, str) and text.strip():
        rest, seconds = text.strip().lower(), 0.0
        units = {"h": 3600.0, "m": 60.0, "s": 1.0}
        number = ""
        for ch in rest:
            if ch.isdigit() or ch == ".":
                number += ch
            elif ch in units and number:
                seconds += float(number) * units[ch]
                number = ""
            else:
                raise InvalidInputError(
                    f"{what} must look like 30m, 90s, 1h30m or a number of seconds, got {text!r}"
                )
        if number:
            seconds += float(number)
    else:
        raise InvalidInputError(f"{what} must look like 30m, 90s, 1h30m or a number of seconds, got {text!r}")
    if not (0 <= seconds <= _MAX_DURATION_S):
        raise InvalidInputError(f"{what} must be between 0 and 7 days, got {text!r}")
    return seconds


@dataclass(frozen=True)
class Schedule:
    """When a flight departs and how fast it flies.

    Attributes
    ----------
    depart
        Departure time (UTC; an aware :class:`datetime.datetime` or an RFC 3339 string).
    speed_m_s
        Horizontal cruise speed [m/s] (default :data:`DEFAULT_SPEED_M_S`).
    climb_m_s, descent_m_s
        Vertical speeds up and down [m/s] (defaults :data:`DEFAULT_CLIMB_M_S`,
        :data:`DEFAULT_DESCENT_M_S`).
    """

    depart: dt.datetime
    speed_m_s: float = DEFAULT_SPEED_M_S
    climb_m_s: float = DEFAULT_CLIMB_M_S
    descent_m_s: float = DEFAULT_DESCENT_M_S

    def __post_init__(self) -> None:
        object.__setattr__(self, "depart", _utc(self.depart, "depart"))
        problems = []
        for name in ("speed_m_s", "climb_m_s", "descent_m_s"):
            v = getattr(self, name)
            if not (is_finite_number(v) and 0 < v <= 200):
                problems.append(f"{name} must be a number in (0, 200] m/s, got {v!r}")
            else:
                object.__setattr__(self, name, float(v))
        if problems:
            raise InvalidInputError("; ".join(problems))

    @classmethod
    def now(cls, **options: Any) -> Schedule:
        """A schedule departing now (UTC, to the millisecond)."""
        t = dt.datetime.now(dt.UTC)
        return cls(t.replace(microsecond=t.microsecond // 1000 * 1000), **options)

    def delayed(self, seconds: float) -> Schedule:
        """The same schedule departing ``seconds`` later."""
        return Schedule(
            self.depart + dt.timedelta(seconds=float(seconds)),
            speed_m_s=self.speed_m_s,
            climb_m_s=self.climb_m_s,
            descent_m_s=self.descent_m_s,
        )


def flight_profile(waypoints_xy: ArrayLike, altitude_m: float) -> NDArray[np.float64]:
    """The (x, y, z) [m] flight of a route at one altitude: take-off, cruise, landing.

    A vertical leg from the ground (z = 0) to ``altitude_m`` at the first waypoint, the
    waypoints at ``altitude_m``, and a vertical leg down to the ground at the last one.
    Waypoints that already carry z (N, 3) are returned as they are (a copy).
    """
    w = np.asarray(waypoints_xy, dtype=np.float64)
    if w.ndim != 2 or w.shape[1] not in (2, 3) or len(w) < 2 or not np.isfinite(w).all():
        raise InvalidInputError(f"waypoints must be a finite (N >= 2, 2 or 3) array [m], got shape {w.shape}")
    if w.shape[1] == 3:
        return w.copy()
    if not (is_finite_number(altitude_m) and altitude_m >= 0):
        raise InvalidInputError(f"altitude_m must be a finite number >= 0, got {altitude_m!r}")
    z = np.full((len(w), 1), float(altitude_m))
    cruise = np.hstack([w, z])
    if altitude_m == 0:
        return cruise
    return np.vstack([[w[0, 0], w[0, 1], 0.0], cruise, [w[-1, 0], w[-1, 1], 0.0]])


def timed_waypoints(waypoints_xyz: ArrayLike, schedule: Schedule) -> NDArray[np.float64]:
    """Seconds after departure at which the flight reaches each waypoint (N,) [s].

    Each leg takes ``max(horizontal / speed, climb / climb rate, descent / descent rate)``.
    """
    w = np.asarray(waypoints_xyz, dtype=np.float64)
    if w.ndim != 2 or w.shape[1] != 3 or len(w) < 1 or not np.isfinite(w).all():
        raise InvalidInputError(f"waypoints must be a finite (N, 3) array [m], got shape {w.shape}")
    d = np.diff(w, axis=0)
    horizontal = np.hypot(d[:, 0], d[:, 1]) / schedule.speed_m_s
    vertical = np.where(d[:, 2] > 0, d[:, 2] / schedule.climb_m_s, -d[:, 2] / schedule.descent_m_s)
    return np.concatenate([[0.0], np.cumsum(np.maximum(horizontal, vertical))])


@dataclass(frozen=True, eq=False)
class TimedRoute:
    """A flight in space and time: waypoints (x, y, z) [m, z above ground] and their times.

    Attributes
    ----------
    waypoints
        (N, 3) local metres, z above ground, take-off and landing included.
    offsets_s
        (N,) seconds after :attr:`schedule`'s departure.
    schedule
        The schedule the times follow.
    """

    waypoints: NDArray[np.float64]
    offsets_s: NDArray[np.float64]
    schedule: Schedule

    def __post_init__(self) -> None:
        w = np.asarray(self.waypoints, dtype=np.float64)
        t = np.asarray(self.offsets_s, dtype=np.float64)
        if w.ndim != 2 or w.shape[1] != 3 or t.shape != (len(w),):
            raise InvalidInputError(
                f"TimedRoute needs (N, 3) waypoints and (N,) times, got {w.shape}, {t.shape}"
            )
        if len(t) and (not np.isfinite(t).all() or (np.diff(t) < 0).any()):
            raise InvalidInputError("TimedRoute times must be finite and non-decreasing")
        w.setflags(write=False)
        t.setflags(write=False)
        object.__setattr__(self, "waypoints", w)
        object.__setattr__(self, "offsets_s", t)

    @classmethod
    def of(cls, waypoints: ArrayLike, schedule: Schedule, *, altitude_m: float | None = None) -> TimedRoute:
        """Time ``waypoints``: (N, 3) as they are, or (N, 2) at ``altitude_m`` with take-off and landing."""
        w = np.asarray(waypoints, dtype=np.float64)
        if w.ndim == 2 and w.shape[1] == 2:
            if altitude_m is None:
                raise InvalidInputError("2D waypoints need altitude_m to be timed")
            w = flight_profile(w, altitude_m)
        return cls(w, timed_waypoints(w, schedule), schedule)

    @property
    def duration_s(self) -> float:
        return float(self.offsets_s[-1]) if len(self.offsets_s) else 0.0

    @property
    def times(self) -> list[dt.datetime]:
        """Every waypoint's ETA (UTC)."""
        t0 = self.schedule.depart
        return [t0 + dt.timedelta(seconds=float(s)) for s in self.offsets_s]

    @property
    def arrive(self) -> dt.datetime:
        return self.schedule.depart + dt.timedelta(seconds=self.duration_s)

    def delayed(self, seconds: float) -> TimedRoute:
        """The same flight departing ``seconds`` later."""
        return TimedRoute(self.waypoints, self.offsets_s, self.schedule.delayed(seconds))

    def __repr__(self) -> str:
        departs = format_time(self.schedule.depart)
        return f"TimedRoute({len(self.waypoints)} waypoints, departs {departs}, {self.duration_s:.1f} s)"
