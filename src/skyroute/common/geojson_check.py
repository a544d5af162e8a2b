"""Checks shared by the GeoJSON and RGeoJSON readers: problems, not parsing.

A :class:`Context` collects the problems of one input (``"<path>: <what is wrong>"``,
where ``<path>`` locates the value in the document, e.g.
``features[3].geometry.coordinates``) instead of raising, so that a reader can report
all of them at once (STYLE.md, "Errors"). Here are the context, the descriptions of bad
values in messages (:func:`describe`), the checks of JSON values (properties, metadata,
feature ids) and of coordinates (finite numbers within :data:`MAX_COORDINATE`). The
geometry and feature parsers that use them are in :mod:`skyroute.common.geojson`, which
re-exports every public name here.
"""

from __future__ import annotations

import json
import logging
import math
import numbers
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.common.validate import is_number

__all__ = [
    "MAX_COORDINATE",
    "Context",
    "NonFinite",
    "check_feature_id",
    "check_json_value",
    "describe",
    "shorten",
]

_MAX_VALUE_DEPTH = 500  # nested arrays/objects inside properties and metadata
MAX_COORDINATE = 1e12
"""Largest coordinate magnitude accepted [m]: larger values are not map coordinates,
and squaring them in the field's arithmetic would overflow."""


class NonFinite:
    """Stand-in for the ``NaN`` / ``Infinity`` / ``-Infinity`` literals that
    :func:`json.loads` accepts but JSON does not; validators report it where it occurs."""

    __slots__ = ("literal",)

    def __init__(self, literal: str) -> None:
        self.literal = literal

    def __repr__(self) -> str:
        return self.literal


# -- descriptions of values in messages ------------------------------------------


def _marked(obj: Any) -> str:
    return f"\0{obj.literal}\0" if isinstance(obj, NonFinite) else repr(obj)


def shorten(value: Any, limit: int = 60) -> str:
    try:
        text = json.dumps(value, default=_marked, ensure_ascii=False)
        text = re.sub(r'"\\u0000(-?\w+)\\u0000"', r"\1", text)  # NaN etc. unquoted
    except (TypeError, ValueError, RecursionError):
        try:
            text = repr(value)
        except Exception:  # a value whose repr fails: name its type only
            text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def describe(value: Any) -> str:
    """A short JSON-flavoured description of ``value`` for an error message."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"a boolean ({'true' if value else 'false'})"
    if isinstance(value, str):
        return f"a string ({shorten(value)})"
    if isinstance(value, NonFinite):
        return value.literal
    if isinstance(value, numbers.Real):
        return f"the number {shorten(value)}"
    if isinstance(value, list | tuple):
        return f"an array ({shorten(value)})" if value else "an empty array"
    if isinstance(value, Mapping):
        return "an object"
    return f"a {type(value).__name__} ({shorten(value)})"


def _key_path(path: str, key: str) -> str:
    name = key if key.isidentifier() else json.dumps(key, ensure_ascii=False)
    if not key.isidentifier():
        return f"{path}[{name}]" if path else f"[{name}]"
    return f"{path}.{name}" if path else name


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


# -- context -----------------------------------------------------------------------


@dataclass
class Context:
    """Problems and options of one read."""

    source: str
    fmt: str  # "RGeoJSON" or "GeoJSON", for messages
    strict: bool
    log: logging.Logger
    geometry_types: tuple[str, ...]
    read_repulsion: bool  # read geometry-level `repulsion` members (RGeoJSON)
    # accept a Polygon written as a single ring with two levels of arrays (the authors' dialect)
    single_ring_polygons: bool = False
    # Parses a geometry's `repulsion` member: (value, path, ctx) -> matrix or None (problem added).
    # The field layer supplies it (skyroute.field.geojson.parse_matrix); this parser knows no field.
    repulsion_parser: Callable[[Any, str, Context], NDArray[np.float64] | None] | None = None
    problems: list[str] = field(default_factory=list)
    _noted: set[str] = field(default_factory=set)
    _matrices: dict[bytes, NDArray[np.float64]] = field(default_factory=dict)  # validated, by bits

    def add(self, path: str, message: str) -> None:
        self.problems.append(f"{path or 'top level'}: {message}")

    def note_once(self, key: str, message: str, *args: Any, level: int = logging.DEBUG) -> None:
        """Log a message (debug by default) the first time ``key`` is seen in this input."""
        if key not in self._noted:
            self._noted.add(key)
            self.log.log(level, "%s: " + message, self.source, *args)

    def fail(self) -> InvalidInputError:
        n = len(self.problems)
        return InvalidInputError(
            f"{self.source}: invalid {self.fmt} ({n} problem{'s' if n != 1 else ''})",
            problems=self.problems,
        )


# -- JSON values (properties, metadata) ----------------------------------------------


_FLAT_TYPES = (str, bool, int)


def check_json_value(value: Any, path: str, problems: list[str]) -> tuple[Any, bool]:
    """``(deep copy, True)`` if ``value`` is a JSON value; else add problems, ``(None, False)``.

    JSON values: null, booleans, strings, finite numbers, arrays (lists or tuples;
    copied as lists) and objects with string keys. NaN and infinities are
    rejected because JSON has no literal for them. Iterative, so deep nesting and
    circular references are reported rather than crashing.
    """
    if type(value) is dict and all(
        type(k) is str and (v is None or type(v) in _FLAT_TYPES or (type(v) is float and math.isfinite(v)))
        for k, v in value.items()
    ):
        return dict(value), True  # fast path: a flat object of plain JSON scalars
    holder: list[Any] = [None]
    n_before = len(problems)
    # stack entries: value, path, container, key, ancestors (a linked list), depth
    stack: list[tuple[Any, str, Any, Any, tuple[Any, ...] | None, int]] = [(value, path, holder, 0, None, 0)]
    while stack:
        v, p, container, key, ancestors, depth = stack.pop()
        where = p or "top level"
        if v is None or isinstance(v, str | bool):
            container[key] = v
        elif isinstance(v, numbers.Integral):
            container[key] = int(v)
        elif isinstance(v, numbers.Real):
            x = float(v)
            if math.isfinite(x):
                container[key] = x
            else:
                problems.append(f"{where}: {x!r} is not allowed (JSON numbers must be finite)")
        elif isinstance(v, NonFinite):
            problems.append(f"{where}: {v.literal} is not allowed (JSON numbers must be finite)")
        elif isinstance(v, Mapping | list | tuple):
            node = ancestors
            circular = False
            while node is not None:
                if node[0] is v:
                    circular = True
                    break
                node = node[1]
            if circular:
                problems.append(f"{where}: circular reference")
                continue
            if depth >= _MAX_VALUE_DEPTH:
                problems.append(f"{where}: nested more than {_MAX_VALUE_DEPTH} levels deep")
                continue
            chain = (v, ancestors)
            if isinstance(v, Mapping):
                new: dict[str, Any] = {}
                container[key] = new
                items = []
                for k, sub in v.items():
                    if not isinstance(k, str):
                        problems.append(f"{where}: object key {k!r} is not a string")
                        continue
                    new[k] = None
                    items.append((sub, _key_path(p, k), new, k, chain, depth + 1))
                stack.extend(reversed(items))
            else:
                arr: list[Any] = [None] * len(v)
                container[key] = arr
                stack.extend(
                    (sub, f"{p}[{i}]", arr, i, chain, depth + 1) for i, sub in reversed(list(enumerate(v)))
                )
        else:
            problems.append(f"{where}: {describe(v)} is not a JSON value")
    if len(problems) == n_before:
        return holder[0], True
    return None, False


def check_feature_id(value: Any) -> str | None:
    """Why ``value`` cannot be a feature id (RFC 7946: a string or a number), or None."""
    if isinstance(value, str):
        return None
    if is_number(value) and isinstance(value, int | float):
        if isinstance(value, float) and not math.isfinite(value):
            return f"must be a string or a finite number, got {value!r}"
        return None
    return f"must be a string or a number, got {describe(value)}"


# -- numbers, positions, matrices -----------------------------------------------------


def _number(v: Any, path: str, ctx: Context) -> float | None:
    if type(v) is float and -MAX_COORDINATE <= v <= MAX_COORDINATE:
        return v
    if isinstance(v, NonFinite):
        ctx.add(path, f"{v.literal} is not allowed (coordinates must be finite numbers)")
        return None
    if not is_number(v):
        hint = " (wrong nesting?)" if isinstance(v, list | tuple) else ""
        ctx.add(path, f"expected a number, got {describe(v)}{hint}")
        return None
    try:
        x = float(v)
    except (OverflowError, ValueError, TypeError):
        ctx.add(path, f"number {shorten(v)} is out of range")
        return None
    if not math.isfinite(x):
        ctx.add(path, f"{x!r} is not allowed (coordinates must be finite numbers)")
        return None
    if abs(x) > MAX_COORDINATE:
        ctx.add(path, f"{x!r} is out of range (|coordinate| <= {MAX_COORDINATE:g} m)")
        return None
    return x


def _position(v: Any, path: str, ctx: Context) -> tuple[float, float] | None:
    if type(v) is list and len(v) == 2:
        x, y = v
        if (
            type(x) is float
            and type(y) is float
            and -MAX_COORDINATE <= x <= MAX_COORDINATE
            and -MAX_COORDINATE <= y <= MAX_COORDINATE
        ):
            return (x, y)
    if not isinstance(v, list | tuple):
        hint = " (wrong nesting?)" if is_number(v) else ""
        ctx.add(path, f"expected a position [x, y], got {describe(v)}{hint}")
        return None
    if len(v) < 2:
        ctx.add(path, f"a position needs at least 2 numbers [x, y], got {describe(v)}")
        return None
    nums = [_number(c, f"{path}[{k}]", ctx) for k, c in enumerate(v)]
    if any(n is None for n in nums):
        return None
    if len(v) > 2:
        ctx.note_once("z", "positions with more than 2 numbers: only x and y are kept")
    return (nums[0], nums[1])  # type: ignore[return-value]


def _positions(v: Any, path: str, ctx: Context, what: str) -> list[tuple[float, float]] | None:
    """An array of positions, or None (problems added). Empty arrays are reported."""
    if not isinstance(v, list | tuple):
        ctx.add(path, f"expected {what} (an array of positions), got {describe(v)}")
        return None
    if not v:
        ctx.add(path, f"{what} is empty (empty geometries are not supported)")
        return None
    if not isinstance(v[0], list | tuple) and all(not isinstance(c, list | tuple) for c in v):
        ctx.add(path, f"expected {what} (an array of positions), got {describe(v)} (wrong nesting?)")
        return None
    out: list[tuple[float, float]] = []
    ok = True
    for j, p in enumerate(v):
        q = _position(p, f"{path}[{j}]", ctx)
        if q is None:
            ok = False
        else:
            out.append(q)
    return out if ok else None


def _drop_repeats(pts: list[tuple[float, float]]) -> list[tuple[float, float]]:
    out = [pts[0]]
    for p in pts[1:]:
        if p != out[-1]:
            out.append(p)
    return out


def _array_of(v: Any, path: str, ctx: Context, what: str) -> Sequence[Any] | None:
    if not isinstance(v, list | tuple):
        ctx.add(path, f"expected an array of {what}, got {describe(v)}")
        return None
    if not v:
        ctx.add(path, "coordinates are empty (empty geometries are not supported)")
        return None
    return v
