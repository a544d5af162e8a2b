"""Deprecated alias (goes in skyroute 0.2): the saved-build format now lives in two modules.

- :mod:`skyroute.build`: saved builds (:class:`~skyroute.build.SavedBuild`,
  :func:`~skyroute.build.save_build`, :func:`~skyroute.build.load_build`), above the graph
  stage because a build carries the planner's landmarks;
- :mod:`skyroute.decomposition.decomposition_file`: the decomposition file format
  (:func:`~skyroute.decomposition.decomposition_file.save_decomposition`,
  :func:`~skyroute.decomposition.decomposition_file.load_decomposition`, the format constants).

Every name this module used to export still resolves, lazily (importing this module imports
neither), with a :class:`DeprecationWarning` naming the new place. ``save_decomposition`` here
keeps its old signature (``landmarks=`` a planner's Landmarks, ``landmarks_risk_weight=``).
"""

from __future__ import annotations

import os
import warnings
from typing import Any

from skyroute.decomposition import decomposition_file
from skyroute.decomposition.quadtree import Decomposition

__all__: list[str] = []  # nothing new is meant to be imported from here

_TO_BUILD = ("MAP_FORMAT", "SavedBuild", "load_build", "save_build")
_TO_FILE = (
    "ARRAYS", "FORMAT_NAME", "FORMAT_VERSION", "LANDMARKS_MEMBER", "READ_VERSIONS", "load_decomposition",
)  # fmt: skip


def _save_decomposition(
    path: str | os.PathLike[str],
    dec: Decomposition,
    *,
    attachments: dict[str, str] | None = None,
    landmarks: Any = None,
    landmarks_risk_weight: float | None = None,
) -> None:
    """The old ``save_decomposition``: a planner's ``landmarks`` are checked, then stored."""
    from skyroute.build import landmark_section  # deprecated alias: a lazy, upward import

    section = landmark_section(dec, landmarks, landmarks_risk_weight)
    decomposition_file.save_decomposition(path, dec, attachments=attachments, landmarks=section)


def __getattr__(name: str) -> Any:
    if name in _TO_BUILD:
        import skyroute.build  # deprecated alias: a lazy, upward import

        where, value = "skyroute.build", getattr(skyroute.build, name)
    elif name in _TO_FILE:
        where, value = "skyroute.decomposition.decomposition_file", getattr(decomposition_file, name)
    elif name == "save_decomposition":
        where, value = "skyroute.decomposition.decomposition_file", _save_decomposition
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn(
        f"skyroute.decomposition.build_file is deprecated; import {name} from {where}"
        + (
            " (it takes a LandmarkSection; skyroute.build.save_build takes a planner's Landmarks)"
            if name == "save_decomposition"
            else ""
        ),
        DeprecationWarning,
        stacklevel=2,
    )
    return value
