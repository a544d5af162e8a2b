"""The benchmark of the paper's Section IV: scenarios, runner, report.

``skyroute bench`` (:mod:`skyroute.cli.bench`) drives it:
:mod:`~skyroute.bench.scenarios` picks the maps and seeded query pairs,
:mod:`~skyroute.bench.runner` runs every planner on the same queries under the
same success rules, and :mod:`~skyroute.bench.report` writes the summary, the
Table I layout and the plots.
"""

from __future__ import annotations

__all__: list[str] = []
