"""Benchmark report: summary.json, the Table I layout (table.md) and plots.

Figures follow the paper's Table I: success rate over all queries, then time,
peak risk, cumulative risk and length as mean +- std over the successful
queries. One-time builds (decomposition, graph) are reported apart.
"""

from __future__ import annotations

import io
import json
import logging
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from skyroute.bench.runner import ALL_PLANNERS, WEIGHTED, BenchRun, split_weighted
from skyroute.common.atomic import atomic_write_bytes, atomic_write_text

__all__ = [
    "LABELS", "METRICS", "pareto_points", "plot_pareto", "plot_results", "summarize", "table_markdown",
    "write_report",
]  # fmt: skip

log = logging.getLogger(__name__)

LABELS = {
    "adaptive": "adaptive (exact bound)",
    "adaptive-paper": "adaptive (paper bound)",
    "grid": "fixed grid",
    "apf": "M-APF",
    "irrt": "Informed RRT*",
    "larp-peer": "larp 0.3.1 (authors' package, peer)",
}
"""Row labels of the tables."""
METRICS = (("time_s", "time [s]"), ("peak_risk", "peak risk"), ("cumulative_risk", "cumulative risk"),
           ("length_m", "length [m]"))  # fmt: skip


def _stats(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"mean": None, "std": None, "median": None, "n": 0}
    a = np.asarray(values, dtype=np.float64)
    return {"mean": float(a.mean()), "std": float(a.std()), "median": float(np.median(a)), "n": len(a)}


def _group(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    ok = [r for r in rows if r["success"]]
    reasons: dict[str, int] = {}
    for r in rows:
        if not r["success"]:
            reasons[r["reason"]] = reasons.get(r["reason"], 0) + 1
    out: dict[str, Any] = {
        "queries": len(rows),
        "successes": len(ok),
        "success_rate": len(ok) / len(rows) if rows else None,
        "failures": reasons,
        "time_all_s": _stats([float(r["time_s"]) for r in rows]),
    }
    for key, _ in METRICS:
        out[key] = _stats([float(r[key]) for r in ok])
    return out


def _order(names: Sequence[str]) -> list[str]:
    known = [p for p in ALL_PLANNERS if p in names]
    return known + sorted(p for p in names if p not in known)


def summarize(run: BenchRun, *, meta: dict[str, Any] | None = None) -> dict[str, Any]:
    """A JSON-serialisable summary: overall and per-map figures per planner, builds, metadata."""
    planners = _order(sorted({r["planner"] for r in run.rows}))
    maps = list(dict.fromkeys(r["map"] for r in run.rows))
    overall = {p: _group([r for r in run.rows if r["planner"] == p]) for p in planners}
    per_map = {
        m: {p: _group([r for r in run.rows if r["map"] == m and r["planner"] == p]) for p in planners}
        for m in maps
    }
    return {
        "meta": dict(meta or {}),
        "planners": planners,
        "maps": maps,
        "overall": overall,
        "per_map": per_map,
        "builds": run.builds,
        "skipped": run.skipped,
        "interrupted": run.interrupted,
        "rows": len(run.rows),
        "wall_s": run.wall_s,
    }


def _pm(s: dict[str, Any], digits: int) -> str:
    if not s or s.get("mean") is None:
        return "-"
    return f"{s['mean']:.{digits}f} +- {s['std']:.{digits}f}"


def _time_pm(s: dict[str, Any]) -> str:
    if not s or s.get("mean") is None:
        return "-"
    m, sd = s["mean"], s["std"]
    digits = 4 if m < 0.01 else 3 if m < 1 else 2
    return f"{m:.{digits}f} +- {sd:.{digits}f}"


def _table(groups: dict[str, Any], planners: Sequence[str]) -> list[str]:
    lines = [
        "| planner | success | time [s] | peak risk | cumulative risk | length [m] |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for p in planners:
        g = groups.get(p)
        if not g or not g["queries"]:
            continue
        rate = f"{100 * g['success_rate']:.1f}% ({g['successes']}/{g['queries']})"
        lines.append(
            f"| {LABELS.get(p, p)} | {rate} | {_time_pm(g['time_s'])} | {_pm(g['peak_risk'], 3)} | "
            f"{_pm(g['cumulative_risk'], 2)} | {_pm(g['length_m'], 1)} |"
        )
    return lines


def table_markdown(summary: dict[str, Any]) -> str:
    """The Table I layout over all maps, then one table per map, failures and builds (Markdown)."""
    planners = summary["planners"]
    n_q = sum(g["queries"] for g in summary["overall"].values()) if summary["overall"] else 0
    out = [f"## All maps ({len(summary['maps'])} maps, {n_q} planner-queries)", ""]
    if summary.get("interrupted"):
        out += ["**Interrupted run: partial results.**", ""]
    out += _table(summary["overall"], planners)
    out += [
        "",
        "Time, risks and length: mean +- std over the successful queries",
        "(time is wall time per query; one-time builds are listed below).",
        "",
    ]
    for m in summary["maps"]:
        out += [f"### {m}", "", *_table(summary["per_map"][m], planners), ""]
    out += ["## Failure reasons", "", "| planner | reasons |", "| --- | --- |"]
    for p in planners:
        f = summary["overall"][p]["failures"]
        text = ", ".join(f"{k}: {v}" for k, v in sorted(f.items(), key=lambda kv: -kv[1])) or "none"
        out.append(f"| {LABELS.get(p, p)} | {text} |")
    out += [
        "",
        "## One-time builds",
        "",
        "| map | planner | build [s] | leaves | smallest cell [m] |",
        "| --- | --- | --- | --- | --- |",
    ]
    for m, per in summary["builds"].items():
        for p in _order(list(per)):
            b = per[p]
            leaves = b.get("leaves", "-")
            cell = f"{b['smallest_cell_m']:.3f}" if "smallest_cell_m" in b else "-"
            out.append(f"| {m} | {LABELS.get(p, p)} | {b.get('build_s', 0.0):.3f} | {leaves} | {cell} |")
    if summary.get("skipped"):
        out += ["", "Skipped planners: " + "; ".join(f"{k}: {v}" for k, v in summary["skipped"].items())]
    return "\n".join(out) + "\n"


def _png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    return buf.getvalue()


def plot_results(run: BenchRun, summary: dict[str, Any], out_dir: str | os.PathLike[str]) -> list[Path]:
    """PNG plots (success bars, time on a log axis, cumulative risk and length distributions).

    Needs matplotlib (``skyroute[viz]``); without it nothing is written and a
    warning is logged.
    """
    try:
        from matplotlib.figure import Figure
    except ImportError:
        log.warning("matplotlib is not installed (pip install 'skyroute[viz]'): plots skipped")
        return []
    out = Path(out_dir)
    planners = summary["planners"]
    labels = [
        LABELS.get(p, p).split(" (")[0] if p != "adaptive-paper" else "adaptive (paper)" for p in planners
    ]
    written: list[Path] = []

    fig = Figure(figsize=(7, 3.5))
    ax = fig.subplots()
    rates = [100 * (summary["overall"][p]["success_rate"] or 0.0) for p in planners]
    ax.bar(labels, rates, color="tab:blue")
    for i, v in enumerate(rates):
        ax.text(i, v + 1, f"{v:.1f}%", ha="center", fontsize=8)
    ax.set_ylim(0, 110)
    ax.set_ylabel("success [%]")
    ax.set_title("Success rate over all queries")
    ax.tick_params(axis="x", labelsize=8)
    written.append(out / "success.png")
    atomic_write_bytes(written[-1], _png(fig))

    for key, title, log_axis, ok_only, name in (
        ("time_s", "Compute time per query [s]", True, False, "time.png"),
        ("cumulative_risk", "Cumulative risk (successful queries)", False, True, "cumulative_risk.png"),
        ("length_m", "Path length [m] (successful queries)", False, True, "length.png"),
    ):
        data = []
        for p in planners:
            vals = [float(r[key]) for r in run.rows if r["planner"] == p and (r["success"] or not ok_only)]
            vals = [v for v in vals if math.isfinite(v) and (v > 0 or not log_axis)]
            data.append(vals if vals else [math.nan])
        fig = Figure(figsize=(7, 3.5))
        ax = fig.subplots()
        ax.boxplot(data, tick_labels=labels, showfliers=True, flierprops={"markersize": 2})
        if log_axis:
            ax.set_yscale("log")
        ax.set_title(title)
        ax.tick_params(axis="x", labelsize=8)
        written.append(out / name)
        atomic_write_bytes(written[-1], _png(fig))
    return written


def pareto_points(summary: dict[str, Any]) -> dict[str, list[tuple[float, float, float | None]]]:
    """Mean (length [m], cumulative risk, risk weight) of each planner, grouped by planner family.

    ``NAME@w=W`` rows join NAME's series at weight W (the plain NAME row at the run's
    ``risk_weight``); baselines are single points (weight None). Means over successful queries.
    """
    weight = (summary.get("meta") or {}).get("config", {}).get("risk_weight")
    series: dict[str, list[tuple[float, float, float | None]]] = {}
    for p in summary["planners"]:
        g = summary["overall"][p]
        length, cum = g["length_m"]["mean"], g["cumulative_risk"]["mean"]
        if length is None or cum is None:
            continue
        w = split_weighted(p)
        if w is not None:
            series.setdefault(w[0], []).append((float(length), float(cum), w[1]))
        elif p in WEIGHTED:
            series.setdefault(p, []).append((float(length), float(cum), weight))
        else:
            series.setdefault(p, []).append((float(length), float(cum), None))
    for pts in series.values():
        pts.sort(key=lambda t: math.inf if t[2] is None else t[2])
    return series


def plot_pareto(summary: dict[str, Any], out_dir: str | os.PathLike[str]) -> Path | None:
    """``pareto.png``: mean length vs mean cumulative risk, one line per planner over its risk
    weights (``--risk-weights``), baselines as points. None without matplotlib or weights."""
    series = pareto_points(summary)
    if not any(len(v) > 1 for v in series.values()):
        return None
    try:
        from matplotlib.figure import Figure
    except ImportError:
        log.warning("matplotlib is not installed (pip install 'skyroute[viz]'): Pareto plot skipped")
        return None
    fig = Figure(figsize=(6.5, 4.5))
    ax = fig.subplots()
    for name, pts in series.items():
        xs = [p[0] for p in pts]
        ys = [p[1] for p in pts]
        label = LABELS.get(name, name)
        if len(pts) > 1:
            ax.plot(xs, ys, marker="o", label=label)
            for x, y, w in pts:
                if w is not None:
                    ax.annotate(f"w={w:g}", (x, y), textcoords="offset points", xytext=(4, 3), fontsize=7)
        else:
            ax.plot(xs, ys, marker="s", linestyle="none", label=label)
    ax.set_yscale("log")
    ax.set_xlabel("mean path length [m] (successful queries)")
    ax.set_ylabel("mean cumulative risk [risk x m]")
    ax.set_title("Length vs cumulative risk over the risk weight w")
    ax.legend(fontsize=7)
    path = Path(out_dir) / "pareto.png"
    atomic_write_bytes(path, _png(fig))
    return path


def write_report(
    run: BenchRun, out_dir: str | os.PathLike[str], *, meta: dict[str, Any] | None = None
) -> dict[str, Any]:
    """Write summary.json, table.md and the plots to ``out_dir`` (atomically); return the summary."""
    out = Path(out_dir)
    summary = summarize(run, meta=meta)
    summary["plots"] = []
    table = table_markdown(summary)
    try:
        summary["plots"] = [p.name for p in plot_results(run, summary, out)]
        pareto = plot_pareto(summary, out)
        if pareto is not None:
            summary["plots"].append(pareto.name)
    except Exception as exc:  # a plotting failure must not lose the numbers
        log.warning("plots failed: %s", exc)
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1, default=str) + "\n")
    atomic_write_text(out / "table.md", table)
    return summary
