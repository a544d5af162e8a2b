"""Merge the outputs of several `skyroute bench` runs on the same queries into one report.

Run: python benchmarks/merge_bench.py OUT_DIR RUN_DIR [RUN_DIR ...]
Each RUN_DIR holds results.csv and summary.json from `skyroute bench` (for example one run of
the fast planners and one of Informed RRT* in parallel, sharing a --queries-file). Writes
results.csv, summary.json, table.md and the plots to OUT_DIR.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

from skyroute.bench.report import write_report
from skyroute.bench.runner import BenchRun
from skyroute.common.atomic import atomic_write_text


def _row(raw: dict[str, str]) -> dict[str, object]:
    row: dict[str, object] = dict(raw)
    row["success"] = raw["success"] == "True"
    row["query"] = int(raw["query"])
    return row


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__)
        return 2
    out, runs = Path(argv[0]), [Path(a) for a in argv[1:]]
    merged = BenchRun()
    header: list[str] = []
    metas = []
    for run in runs:
        with open(run / "results.csv", newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            header = header or list(reader.fieldnames or [])
            merged.rows.extend(_row(r) for r in reader)
        summary = json.loads((run / "summary.json").read_text(encoding="utf-8"))
        for planner, builds in summary.get("builds", {}).items():
            merged.builds.setdefault(planner, {}).update(builds)
        merged.skipped.update(summary.get("skipped", {}))
        merged.wall_s += float(summary.get("wall_s", 0.0))
        metas.append({"run": str(run), **summary.get("meta", {})})
    out.mkdir(parents=True, exist_ok=True)
    lines = [",".join(header)]
    lines += [",".join(str(r[k]) for k in header) for r in merged.rows]
    atomic_write_text(out / "results.csv", "\n".join(lines) + "\n")
    write_report(merged, out, meta={"merged_from": metas})
    print((out / "table.md").read_text(encoding="utf-8"))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
