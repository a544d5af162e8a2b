"""The skyroute error tree.

Every error skyroute raises on purpose derives from :class:`SkyrouteError`, so
callers can catch the whole family at once, or one branch of it.
"""

from __future__ import annotations

__all__ = [
    "InvalidInputError",
    "MapDataError",
    "MissingDependencyError",
    "NoRouteError",
    "OpenSkyError",
    "ResourceLimitError",
    "SkyrouteError",
    "StoreUnavailableError",
    "UnsafeRouteError",
]


class SkyrouteError(Exception):
    """Base class of every error skyroute raises on purpose."""


class InvalidInputError(SkyrouteError, ValueError):
    """An argument or input file is malformed or out of range.

    ``problems`` holds every problem found in one input (readers collect them all
    and raise once); ``str(error)`` lists them.

    An error about one point of a route says which, as attributes (None when the
    error is not about a point), so no caller reads the message:

    - ``point``: its name in the call that raised (``"start"`` / ``"goal"`` from
      :meth:`skyroute.Planner.plan`; ``"from"``, ``"via.0"``, ``"to"`` from
      :meth:`~skyroute.Planner.plan_via`; the caller's names from
      :func:`skyroute.route.checked.checked_route`);
    - ``point_index``: its index among the points given (0 is the start);
    - ``reason``: ``"outside"`` (off the map or the decomposition's extent),
      ``"obstacle"`` (in an obstacle cell, or an obstacle's clearance margin),
      ``"no_free_cell"`` (no free cell within ``snap_m``) or ``"zone"`` (in a no-fly zone);
    - ``detail``: the message without the point's name;
    - ``xy``: the point (x, y) [m, local metres], when known;
    - ``snap_m``: the snap distance [m] that was not enough (``"no_free_cell"``);
    - ``obstacle``: the building, restriction or zone the point lies in, when known.
    """

    def __init__(
        self,
        message: str,
        *,
        problems: tuple[str, ...] | list[str] = (),
        point: str | None = None,
        point_index: int | None = None,
        reason: str | None = None,
        detail: str | None = None,
        xy: tuple[float, float] | None = None,
        snap_m: float | None = None,
        obstacle: str | None = None,
    ) -> None:
        self.problems: tuple[str, ...] = tuple(problems)
        self.point = point
        self.point_index = point_index
        self.reason = reason
        self.detail = detail
        self.xy = xy
        self.snap_m = snap_m
        self.obstacle = obstacle
        if self.problems:
            shown = "\n".join(f"  - {p}" for p in self.problems[:50])
            more = len(self.problems) - 50
            if more > 0:
                shown += f"\n  ... and {more} more"
            message = f"{message}\n{shown}"
        super().__init__(message)


class ResourceLimitError(InvalidInputError):
    """An input would need more memory or data than allowed (a decompression
    bomb, a too-fine decomposition); the message names the option to change.

    ``needed_bytes`` and ``limit_bytes`` hold the estimate and the limit, when known.
    """

    def __init__(
        self, message: str, *, needed_bytes: int | None = None, limit_bytes: int | None = None
    ) -> None:
        self.needed_bytes = needed_bytes
        self.limit_bytes = limit_bytes
        super().__init__(message)


class UnsafeRouteError(SkyrouteError):
    """A route failed the exact safety check against its map's obstacles.

    Raised by :meth:`skyroute.route.verify.RouteVerification.raise_for_violations`;
    ``report`` is that :class:`~skyroute.route.verify.RouteVerification` (every
    violation: which obstacle, where, how close). Nothing is written for such a route.
    """

    def __init__(self, message: str, *, report: object = None) -> None:
        self.report = report
        super().__init__(message)


class NoRouteError(SkyrouteError):
    """No collision-free route joins the start and the goal.

    For a route through several points, ``leg`` is the index of the leg that has
    none (0 joins the first two points) and ``from_point`` / ``to_point`` name its
    two ends (as :attr:`InvalidInputError.point` does); None when unknown.
    """

    def __init__(
        self,
        message: str = "",
        *,
        leg: int | None = None,
        from_point: str | None = None,
        to_point: str | None = None,
    ) -> None:
        self.leg = leg
        self.from_point = from_point
        self.to_point = to_point
        super().__init__(message)


class MapDataError(SkyrouteError):
    """A map holds no usable data (for example no buildings in the area)."""


class OpenSkyError(MapDataError):
    """Nothing blocks at the flight altitude: the map has buildings, but none reaches it.

    There is no obstacle to build a risk field from, so :func:`skyroute.load_city`
    refuses the map; every straight line inside the map's area is then clear of
    buildings, which the CLI uses to plan the straight route. ``area`` describes
    that area: ``projection`` (the local projection, lon/lat to metres),
    ``extent`` (x0, y0, x1, y1) [m], ``radius_m`` (clip circle or None),
    ``altitude_m``, ``buildings`` (count in the area), ``tallest_m`` and
    ``tallest_id`` (None when no height is known).
    """

    def __init__(self, message: str, *, area: dict[str, object] | None = None) -> None:
        self.area: dict[str, object] = dict(area or {})
        super().__init__(message)


class MissingDependencyError(SkyrouteError, ImportError):
    """An optional dependency is missing; the message names the extra to install."""

    def __init__(self, package: str, extra: str, purpose: str) -> None:
        self.package = package
        self.extra = extra
        super().__init__(
            f"{purpose} needs the optional package {package!r}; "
            f"install it with: pip install 'skyroute[{extra}]'"
        )


class StoreUnavailableError(SkyrouteError):
    """The airspace store (its database) cannot be reached or failed mid-transaction.

    ``backend`` names the store (``"sqlite"``, ``"postgresql"``); nothing was written. The
    service answers 503; retry later.
    """

    def __init__(self, message: str, *, backend: str) -> None:
        self.backend = backend
        super().__init__(message)
