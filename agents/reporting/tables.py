"""The benchmark's tables: its rows read back from ``benchmark.csv`` and drawn as Markdown."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

import mrenvs


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of a ``benchmark.csv`` (as :func:`tabulate` made them)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for key in ("mean", "ci_low", "ci_high", "wall_s"):
            r[key] = float(r[key])
        r["episodes"], r["finite"] = int(r["episodes"]), int(r["finite"])
        r["ended_early"] = int(r.get("ended_early") or 0)
    return rows


def versus_expert(mean: float, expert: float) -> str:
    """How far a policy's main metric is from the expert's: a ratio, or a difference when
    the expert's value is 0 (a failure rate, a safety cost)."""
    if not (np.isfinite(mean) and np.isfinite(expert)):
        return "n/a"
    if expert == 0:
        return f"{mean - expert:+.3g}"
    return f"{mean / expert:.3g}x"


def _header(task: str, metric: str) -> str:
    """A table column: the metric's key, its declared unit and which way is better."""
    try:
        m = mrenvs.task_entry(task).metric(metric)
    except ValueError:  # not a registered task (a table of someone's own rows)
        return metric
    return f"{metric} [{m.unit}] {'↓' if m.lower_is_better else '↑'}"


def render_markdown(rows: list[dict[str, Any]]) -> str:
    """One table per task: mean [95 % CI] per main metric, the first main metric relative
    to the expert's (a ratio, or a difference where the expert's is 0), wall seconds."""
    lines = []
    for task in dict.fromkeys(r["task"] for r in rows):
        metrics = list(dict.fromkeys(r["metric"] for r in rows if r["task"] == task))
        policies = list(dict.fromkeys(r["policy"] for r in rows if r["task"] == task))

        def row(pol: str, metric: str) -> dict[str, Any]:
            return next(x for x in rows if x["task"] == task and x["policy"] == pol and x["metric"] == metric)
        expert = "expert" if "expert" in policies else None
        lines += [f"### {task}", "",
                  "| policy | " + " | ".join(_header(task, m) for m in metrics)
                  + (f" | {metrics[0]} vs expert" if expert else "") + " | wall [s] |",
                  "|---|" + "---|" * (len(metrics) + 1 + bool(expert))]
        for pol in policies:
            cells = []
            for m in metrics:
                r = row(pol, m)
                cell = f"{r['mean']:.4g}"
                if np.isfinite(r["ci_low"]) and r["ci_low"] != r["ci_high"]:
                    cell += f" [{r['ci_low']:.3g}, {r['ci_high']:.3g}]"
                if r["finite"] < r["episodes"]:
                    cell += f" ({r['finite']}/{r['episodes']} finite)"
                cells.append(cell)
            if expert:
                cells.append("—" if pol == expert else
                             versus_expert(row(pol, metrics[0])["mean"], row(expert, metrics[0])["mean"]))
            first = row(pol, metrics[0])
            early = (f" ({first['ended_early']}/{first['episodes']} ended early)"
                     if first.get("ended_early") else "")
            lines.append(f"| {pol}{early} | " + " | ".join(cells) + f" | {first['wall_s']} |")
        lines.append("")
    return "\n".join(lines)
