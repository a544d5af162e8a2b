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
    """

    def __init__(self, message: str, *, problems: tuple[str, ...] | list[str] = ()) -> None:
        self.problems: tuple[str, ...] = tuple(problems)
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
    """No collision-free route joins the start and the goal."""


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
