"""Decomposition stage: a risk field -> a risk-annotated multi-scale quadtree (or grid).

:mod:`~skyroute.decomposition.quadtree` (Algorithm 1 with the ``exact`` and
``paper`` bounds; :class:`Decomposition` holds the leaves as arrays), its compiled
kernels (``_kernels``), Morton codes (:mod:`~skyroute.decomposition.morton`) and the
decomposition file format (:mod:`~skyroute.decomposition.decomposition_file`). Saved builds
(a decomposition with its map and landmarks) are :mod:`skyroute.build`.

``SavedBuild``, ``load_build`` and ``save_build`` still resolve here (lazily, with a
:class:`DeprecationWarning`) until skyroute 0.2: import them from :mod:`skyroute.build`.
"""

from __future__ import annotations

import warnings
from typing import Any

from skyroute.decomposition.quadtree import DEFAULT_SPLIT_RISK, DEFAULT_ZONES, Decomposition, decompose, grid

__all__ = [
    "DEFAULT_SPLIT_RISK",
    "DEFAULT_ZONES",
    "Decomposition",
    "decompose",
    "grid",
]

_MOVED_TO_BUILD = ("SavedBuild", "load_build", "save_build")


def __getattr__(name: str) -> Any:
    if name not in _MOVED_TO_BUILD:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import skyroute.build  # deprecated alias: a lazy, upward import

    warnings.warn(
        f"skyroute.decomposition.{name} is deprecated; import it from skyroute.build",
        DeprecationWarning,
        stacklevel=2,
    )
    return getattr(skyroute.build, name)
