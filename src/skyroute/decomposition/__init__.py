"""Decomposition stage: a risk field -> a risk-annotated multi-scale quadtree (or grid).

:mod:`~skyroute.decomposition.quadtree` (Algorithm 1 with the ``exact`` and
``paper`` bounds; :class:`Decomposition` holds the leaves as arrays), its compiled
kernels (``_kernels``), Morton codes (:mod:`~skyroute.decomposition.morton`) and the
saved-build file format (:mod:`~skyroute.decomposition.build_file`).
"""

from skyroute.decomposition.build_file import SavedBuild, load_build, save_build
from skyroute.decomposition.quadtree import DEFAULT_SPLIT_RISK, DEFAULT_ZONES, Decomposition, decompose, grid

__all__ = [
    "DEFAULT_SPLIT_RISK",
    "DEFAULT_ZONES",
    "Decomposition",
    "SavedBuild",
    "decompose",
    "grid",
    "load_build",
    "save_build",
]
