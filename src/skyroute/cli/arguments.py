"""The command line's argument types: ``LAT,LON`` parsing, checked numbers, sizes, output paths.

Coordinates on the command line are ``LAT,LON`` (as map apps show them); every Python API
takes (lon, lat). Each type raises :class:`~skyroute._errors.InvalidInputError` (or
``argparse.ArgumentTypeError``) naming the option and the value.
"""

from __future__ import annotations

import argparse
import math
import os
import re
from collections.abc import Callable, Sequence
from pathlib import Path

from skyroute._errors import InvalidInputError

__all__ = [
    "COORDINATE_OPTIONS",
    "check_output_path",
    "count_arg",
    "finite_arg",
    "join_negative_coordinates",
    "landmarks_arg",
    "nonnegative_arg",
    "parse_latlon",
    "positive_arg",
    "size_arg",
]


def parse_latlon(text: str, *, what: str) -> tuple[float, float]:
    """``"LAT,LON"`` -> (lon, lat), validated, with a hint when the two look swapped."""
    parts = [p.strip() for p in str(text).replace(";", ",").split(",")]
    if len(parts) != 2:
        raise InvalidInputError(f"{what} must be LAT,LON (two numbers separated by a comma), got {text!r}")
    try:
        lat, lon = float(parts[0]), float(parts[1])
    except ValueError as exc:
        raise InvalidInputError(f"{what} must be LAT,LON in degrees, got {text!r}") from exc
    if not (math.isfinite(lat) and math.isfinite(lon)):
        raise InvalidInputError(f"{what} must be finite, got {text!r}")
    if not -90.0 <= lat <= 90.0:
        hint = " (did you swap latitude and longitude? the order is LAT,LON)" if -90 <= lon <= 90 else ""
        raise InvalidInputError(f"{what}: latitude {lat!r} is outside [-90, 90]{hint}")
    if not -180.0 <= lon <= 180.0:
        raise InvalidInputError(f"{what}: longitude {lon!r} is outside [-180, 180]")
    return lon, lat


def positive_arg(name: str) -> Callable[[str], float]:
    """An argparse ``type`` accepting finite numbers > 0; errors name the option."""

    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from exc
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"{name} must be > 0, got {text!r}")
        return v

    return conv


def nonnegative_arg(name: str) -> Callable[[str], float]:
    """An argparse ``type`` accepting finite numbers >= 0; errors name the option."""

    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from exc
        if not (math.isfinite(v) and v >= 0):
            raise argparse.ArgumentTypeError(f"{name} must be >= 0, got {text!r}")
        return v

    return conv


def finite_arg(name: str) -> Callable[[str], float]:
    """An argparse ``type`` accepting any finite number (negative too); errors name the option."""

    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from exc
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{name} must be a finite number, got {text!r}")
        return v

    return conv


def landmarks_arg(text: str) -> int:
    """An argparse ``type`` for ``--landmarks K``: an integer from 0 (none) to 64."""
    try:
        v = int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(
            f"--landmarks must be an integer from 0 (none) to 64, got {text!r}"
        ) from exc
    if not 0 <= v <= 64:
        raise argparse.ArgumentTypeError(f"--landmarks must be an integer from 0 (none) to 64, got {text!r}")
    return v


def count_arg(text: str) -> int:
    try:
        v = int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from exc
    if not 1 <= v <= 50:
        raise argparse.ArgumentTypeError(f"must be between 1 and 50, got {text!r}")
    return v


COORDINATE_OPTIONS = (
    "--from",
    "--to",
    "--via",
    "--center",
    "--point",
    "--origin",
    "--from-xy",
    "--to-xy",
    "--via-xy",
    "--levels",
)
"""Options whose value is a coordinate pair (or, ``--levels``, a list of numbers); ``--from
-16.8,179.99`` is taken as ``--from=-16.8,179.99`` (argparse would read the value as an option)."""

_NEGATIVE_PAIR = re.compile(r"^-\s*(\d|\.\d)")


def join_negative_coordinates(argv: Sequence[str]) -> list[str]:
    """``[..., "--from", "-16.8,179.99", ...]`` -> ``[..., "--from=-16.8,179.99", ...]``.

    argparse reads any token starting with ``-`` as an option, so a southern
    latitude or a western longitude after a coordinate option would be an
    error; ``--from=-16.8,179.99`` always works and is what this produces.

    Examples
    --------
    >>> join_negative_coordinates(["plan", "m.geojson", "--from", "-16.8,179.99", "--to", "1,2"])
    ['plan', 'm.geojson', '--from=-16.8,179.99', '--to', '1,2']
    """
    out: list[str] = []
    i = 0
    argv = list(argv)
    while i < len(argv):
        tok = argv[i]
        if tok == "--":
            out.extend(argv[i:])
            break
        if tok in COORDINATE_OPTIONS and i + 1 < len(argv) and _NEGATIVE_PAIR.match(argv[i + 1]):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def check_output_path(output: str, *, inputs: Sequence[str | None] = (), what: str = "-o") -> Path:
    """Refuse an output that would overwrite an input or replace a symbolic link.

    Returns the output path. ``-`` (standard output) is returned as is.
    """
    if output == "-":
        return Path("-")
    out = Path(output)
    if out.is_symlink():
        raise InvalidInputError(
            f"{what} {output}: is a symbolic link; skyroute replaces outputs atomically and would "
            "replace the link itself, so give the real path instead"
        )
    for given in inputs:
        if given is None:
            continue
        src = Path(given)
        try:
            same = out.exists() and src.exists() and os.path.samefile(out, src)
        except OSError:
            same = False
        if same or out.resolve() == src.resolve():
            raise InvalidInputError(f"{what} {output}: is the input {given}; refusing to overwrite it")
    if out.is_dir():
        raise InvalidInputError(f"{what} {output}: is a folder; give a file name")
    return out


def size_arg(name: str) -> Callable[[str], int]:
    """An argparse ``type`` for a memory size: ``4G``, ``512M``, ``2.5GiB`` or a byte count."""

    units = {"": 1, "b": 1, "k": 2**10, "kb": 2**10, "kib": 2**10, "m": 2**20, "mb": 2**20, "mib": 2**20,
             "g": 2**30, "gb": 2**30, "gib": 2**30, "t": 2**40, "tb": 2**40, "tib": 2**40}  # fmt: skip

    def conv(text: str) -> int:
        m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?\d+)?)\s*([a-zA-Z]*)\s*", text)
        unit = units.get(m.group(2).lower()) if m else None
        if m is None or unit is None:
            raise argparse.ArgumentTypeError(f"{name} must be a size such as 4G, 512M or 2GiB, got {text!r}")
        value = float(m.group(1)) * unit
        if not (math.isfinite(value) and value >= 1):
            raise argparse.ArgumentTypeError(f"{name} must be at least 1 byte, got {text!r}")
        return int(value)

    return conv
