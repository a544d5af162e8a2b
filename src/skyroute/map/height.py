"""Building heights from OpenStreetMap-style tags.

OSM tags are free text: ``height=45``, ``45 m``, ``45m``, ``12,5``, ``150 ft``,
``150'``, ``10'6"``, ``45;50`` and plain garbage all occur. This module turns
them into numbers [m] or ``None`` (unknown); it never raises on a bad value.

The height of a building (its top [m] above ground) is taken, in order, from:

1. ``height`` (a number, or a tag string parsed by :func:`parse_height`), else
   ``height_tag`` (the raw tag string kept by the shared GeoJSON files);
2. ``building:levels`` x ``level_height_m``, plus ``roof:height`` (or
   ``roof:levels`` x ``level_height_m``) when given;
3. otherwise it is unknown.

Its bottom is ``min_height``, else ``building:min_level`` x ``level_height_m``,
else 0 (OSM Simple 3D Buildings: ``building:levels`` counts from the ground,
including the levels skipped by ``building:min_level``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = [
    "DEFAULT_UNKNOWN_HEIGHT",
    "HEIGHT_SOURCES",
    "MAX_HEIGHT_M",
    "MAX_LEVELS",
    "BuildingHeight",
    "building_height",
    "parse_height",
    "parse_levels",
    "parse_unknown_height",
]

MAX_HEIGHT_M = 1000.0
"""Heights above this [m] are treated as garbage (the tallest building is 828 m)."""

MAX_LEVELS = 300.0
"""Level counts above this are treated as garbage (the most is 163)."""

HEIGHT_SOURCES = ("tagged", "levels", "unknown")
"""Where :func:`building_height` found a building's top."""

_FT_M = 0.3048  # [m] per foot
_IN_M = 0.0254  # [m] per inch

_NUMBER = r"(\d+(?:[.,]\d*)?|[.,]\d+)"
_METRES = re.compile(rf"^{_NUMBER}\s*(?:m|mt|mtr|mtrs|meters?|metres?)?\.?$")
_FEET = re.compile(rf"^{_NUMBER}\s*(?:'|ft|feet|foot)\.?(?:\s*{_NUMBER}\s*(?:\"|''|in|inch|inches))?$")
_INCHES = re.compile(rf"^{_NUMBER}\s*(?:\"|''|in|inch|inches)$")
_LEVELS = re.compile(rf"^\+?{_NUMBER}$")


def _number(text: str) -> float:
    return float(text.replace(",", "."))


def _parse_one_length(text: str) -> float | None:
    text = text.strip().lower()
    if not text:
        return None
    if m := _METRES.match(text):
        return _number(m.group(1))
    if m := _FEET.match(text):
        inches = _number(m.group(2)) if m.group(2) else 0.0
        return _number(m.group(1)) * _FT_M + inches * _IN_M
    if m := _INCHES.match(text):
        return _number(m.group(1)) * _IN_M
    return None


def _as_number(value: Any) -> float | None:
    """A finite real from an int/float (not bool), or None."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    v = float(value)
    return v if math.isfinite(v) else None


def _parse(value: Any, parse_one: Any, limit: float, allow_zero: bool) -> float | None:
    number = _as_number(value)
    if number is None:
        if not isinstance(value, str):
            return None
        parts = [parse_one(p) for p in value.replace("\u00a0", " ").split(";")]
        found = [p for p in parts if p is not None]
        if not found:
            return None
        number = max(found)
    if not (0.0 <= number <= limit) or (number == 0.0 and not allow_zero):
        return None
    return number


def parse_height(value: Any, *, allow_zero: bool = False) -> float | None:
    """A length tag (``height``, ``min_height``, ``roof:height``) in metres, or None.

    Parameters
    ----------
    value
        A number [m], or an OSM tag string. Understood: ``"45"``, ``"45 m"``,
        ``"45m"``, ``"45.5"``, ``"12,5"`` (decimal comma), ``"150 ft"``,
        ``"150'"``, ``"10'6\\""`` (feet and inches), and ``;``-separated lists
        (``"45;50"`` gives the larger, 50).
    allow_zero
        Accept 0 (for ``min_height``); a building's height must be > 0.

    Returns
    -------
    float or None
        The length [m]; None for a missing, unparseable, negative, zero (unless
        ``allow_zero``) or implausibly large (> :data:`MAX_HEIGHT_M`) value.

    Examples
    --------
    >>> parse_height("45 m"), parse_height("12,5"), parse_height("45;50")
    (45.0, 12.5, 50.0)
    >>> round(parse_height("150 ft"), 2)
    45.72
    >>> parse_height("tall") is None, parse_height(None) is None
    (True, True)
    """
    return _parse(value, _parse_one_length, MAX_HEIGHT_M, allow_zero)


def _parse_one_level(text: str) -> float | None:
    m = _LEVELS.match(text.strip())
    return _number(m.group(1)) if m else None


def parse_levels(value: Any, *, allow_zero: bool = False) -> float | None:
    """A level count (``building:levels``, ``roof:levels``, ``building:min_level``), or None.

    Parameters
    ----------
    value
        A number, or an OSM tag string (``"5"``, ``"5.5"``, ``"2,5"``,
        ``"5;6"`` gives the larger).
    allow_zero
        Accept 0 (for ``building:min_level`` and ``roof:levels``).

    Returns
    -------
    float or None
        The number of levels; None for a missing, unparseable, negative, zero
        (unless ``allow_zero``) or implausible (> :data:`MAX_LEVELS`) value.

    Examples
    --------
    >>> parse_levels("8"), parse_levels("3;4"), parse_levels("many") is None
    (8.0, 4.0, True)
    """
    return _parse(value, _parse_one_level, MAX_LEVELS, allow_zero)


@dataclass(frozen=True)
class BuildingHeight:
    """A building's vertical extent, as found in its tags.

    Attributes
    ----------
    top_m
        Top above ground [m], or None when unknown.
    bottom_m
        Bottom above ground [m] (0 for a building standing on the ground).
    source
        One of :data:`HEIGHT_SOURCES`: ``"tagged"``, ``"levels"`` or ``"unknown"``.
    """

    top_m: float | None
    bottom_m: float
    source: str


def building_height(tags: Mapping[str, Any], *, level_height_m: float = 3.5) -> BuildingHeight:
    """The top and bottom [m] of a building from its tags (see the module notes).

    Parameters
    ----------
    tags
        OSM tags, or the properties of a shared city GeoJSON feature (numeric
        ``height`` plus the raw ``height_tag``).
    level_height_m
        Height of one level [m], for ``building:levels``, ``roof:levels`` and
        ``building:min_level``.

    Returns
    -------
    BuildingHeight
        ``top_m`` is None when neither a height nor a level count is usable.
        A bottom at or above the top is discarded (set to 0) as inconsistent.

    Examples
    --------
    >>> building_height({"height": "45 m", "min_height": "10"})
    BuildingHeight(top_m=45.0, bottom_m=10.0, source='tagged')
    >>> building_height({"building:levels": "4", "roof:levels": "1"})
    BuildingHeight(top_m=17.5, bottom_m=0.0, source='levels')
    >>> building_height({"building": "yes"})
    BuildingHeight(top_m=None, bottom_m=0.0, source='unknown')
    """
    top = parse_height(tags.get("height"))
    if top is None:
        top = parse_height(tags.get("height_tag"))
    source = "tagged"
    if top is None:
        levels = parse_levels(tags.get("building:levels"))
        if levels is not None:
            roof = parse_height(tags.get("roof:height"), allow_zero=True)
            if roof is None:
                roof_levels = parse_levels(tags.get("roof:levels"), allow_zero=True)
                roof = roof_levels * level_height_m if roof_levels is not None else 0.0
            top = levels * level_height_m + roof
            source = "levels"
        else:
            source = "unknown"
    bottom = parse_height(tags.get("min_height"), allow_zero=True)
    if bottom is None:
        min_level = parse_levels(tags.get("building:min_level"), allow_zero=True)
        bottom = min_level * level_height_m if min_level is not None else 0.0
    if top is not None and bottom >= top:
        bottom = 0.0
    return BuildingHeight(top, bottom, source)


DEFAULT_UNKNOWN_HEIGHT = "obstacle"
"""Unknown-height policy of :func:`~skyroute.map.load.load_city` and of the CLI:
a building whose height is missing or unusable blocks at every altitude."""


def parse_unknown_height(value: Any, *, default_height_m: float = 12.0) -> tuple[str, float | None]:
    """An unknown-height policy as ``(mode, assumed height [m] or None)``.

    A building's height is *unknown* when :func:`building_height` finds none:
    no ``height``/``building:levels`` tag, or only unusable values (not a
    number, negative, zero, NaN or infinite, above :data:`MAX_HEIGHT_M`).

    Parameters
    ----------
    value
        ``"obstacle"`` (it blocks at every altitude; the default),
        ``"assume:M"`` (it is ``M`` metres tall, 0 < M <= :data:`MAX_HEIGHT_M`),
        ``"default"`` (the same as ``"assume:<default_height_m>"``) or
        ``"ignore"`` (it is dropped: unsafe, for experiments only).
    default_height_m
        The height ``"default"`` stands for [m].

    Returns
    -------
    tuple
        ``("obstacle", None)``, ``("ignore", None)`` or ``("assume", M)``.

    Raises
    ------
    InvalidInputError
        For anything else (the message lists the accepted forms).

    Examples
    --------
    >>> parse_unknown_height("obstacle"), parse_unknown_height("assume:12")
    (('obstacle', None), ('assume', 12.0))
    >>> parse_unknown_height("assume:-3")
    Traceback (most recent call last):
    ...
    skyroute._errors.InvalidInputError: unknown height assume:M needs 0 < M <= 1000 m, got 'assume:-3'
    """
    from skyroute._errors import InvalidInputError

    if value in ("obstacle", "ignore"):
        return str(value), None
    if value == "default":
        return "assume", float(default_height_m)
    if isinstance(value, str) and value.startswith("assume:"):
        try:
            m = float(value[len("assume:") :])
        except ValueError:
            m = math.nan
        if not (math.isfinite(m) and 0.0 < m <= MAX_HEIGHT_M):
            raise InvalidInputError(
                f"unknown height assume:M needs 0 < M <= {MAX_HEIGHT_M:g} m, got {value!r}"
            )
        return "assume", m
    raise InvalidInputError(
        "unknown_height must be 'obstacle', 'assume:M' (M a height in metres), 'default' or 'ignore', "
        f"got {value!r}"
    )
