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
    "SkyrouteError",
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


class NoRouteError(SkyrouteError):
    """No collision-free route joins the start and the goal."""


class MapDataError(SkyrouteError):
    """A map holds no usable data (for example no buildings in the area)."""


class MissingDependencyError(SkyrouteError, ImportError):
    """An optional dependency is missing; the message names the extra to install."""

    def __init__(self, package: str, extra: str, purpose: str) -> None:
        self.package = package
        self.extra = extra
        super().__init__(
            f"{purpose} needs the optional package {package!r}; "
            f"install it with: pip install 'skyroute[{extra}]'"
        )
