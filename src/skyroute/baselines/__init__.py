"""Baseline planners of the paper's comparison (Section IV), sharing one shape.

Every baseline follows OMPL's pattern: a planner object built once for a field
(``MAPF(field)``, ``InformedRRTStar(field)``), a :class:`Problem` (start, goal,
extent), a time budget given to ``solve``, and a :class:`Result` carrying a
status and, on success, the path. All coordinates are the field's local metric
coordinates [m].

The planners are in their own modules so that the optional OMPL dependency is
only imported when asked for: :mod:`skyroute.baselines.apf` (M-APF) and
:mod:`skyroute.baselines.irrt` (Informed RRT*, needs ``skyroute[rrt]``).
"""

from __future__ import annotations

from typing import Any

from skyroute.baselines.problem import STATUSES, Problem, Result

__all__ = ["MAPF", "STATUSES", "InformedRRTStar", "Problem", "Result"]


def __getattr__(name: str) -> Any:
    # the planners are loaded lazily: irrt needs the optional OMPL bindings
    if name == "MAPF":
        from skyroute.baselines.apf import MAPF

        return MAPF
    if name == "InformedRRTStar":
        from skyroute.baselines.irrt import InformedRRTStar

        return InformedRRTStar
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
