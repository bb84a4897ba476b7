"""The answer of docs/RESULTS.md: where a learned method beats the expert and where not.

Read from each task's ``aggregate.csv`` (:func:`agents.reporting.statistics.aggregate_rows`):
a learned method is *better* than the expert on a metric where the 95 % interval of its mean
over seeds (hierarchical seed-then-episode bootstrap, failure-aware scores) lies entirely on
the better side of the expert's mean, *worse* where it lies entirely on the other side, and
*not distinguishable* (≈) where it contains the expert's mean.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal

import numpy as np

import mrenvs

from .lineup import METHOD_LABELS, METHOD_NAME
from .statistics import NOT_DISTINGUISHABLE, Estimate, metric_of

REFERENCE = "expert"
Verdict = Literal["better", "same", "worse", "n/a"]


@dataclass(frozen=True)
class Comparison:
    """One learned method against the expert on one metric of a task."""

    task: str
    method: str
    metric: str
    mean: Estimate
    expert: Estimate
    poi: Estimate
    verdict: Verdict


def is_learned(method: str) -> bool:
    """A zoo method (trained seeds), not the expert, a variant of it, zero or random."""
    return method.startswith("zoo:")


def method_name(method: str) -> str:
    """``zoo:task/ppo_shared`` -> ``ppo_shared``."""
    return method.rsplit("/", 1)[-1]


def number(x: float) -> str:
    """``x`` to 3 significant digits, without an exponent between 1e-4 and 1e6."""
    text = f"{x:.3g}"
    if "e" in text and 1e-4 <= abs(x) < 1e6:
        v = float(text)
        text = f"{v:.0f}" if abs(v) >= 1 else f"{v:.7f}".rstrip("0")
    return text


def cell(e: Estimate) -> str:
    """``value [low, high]``, each to 3 significant digits (the value alone for a point)."""
    if e.low == e.high or not (np.isfinite(e.low) and np.isfinite(e.high)):
        return number(e.value)
    return f"{number(e.value)} [{number(e.low)}, {number(e.high)}]"


def _estimate(row: dict[str, object], stat: str) -> Estimate:
    return Estimate(*(float(row[k]) for k in (stat, f"{stat}_low", f"{stat}_high")))  # type: ignore[arg-type]


def verdict(task: str, metric: str, mean: Estimate, expert: Estimate) -> Verdict:
    """How ``mean`` (a learned method's mean over seeds with its interval) compares with the
    expert's mean on ``metric``: the interval on the better side, the worse side, or around it."""
    if not (np.isfinite(mean.low) and np.isfinite(mean.high) and np.isfinite(expert.value)):
        return "n/a"
    if mean.contains(expert.value):
        return "same"
    above = mean.low > expert.value
    return "worse" if above == metric_of(task, metric).lower_is_better else "better"


def comparisons(task: str, rows: Iterable[dict[str, object]]) -> list[Comparison]:
    """Every learned method of ``rows`` (one task's parsed ``aggregate.csv``) against the expert
    on each of the task's main metrics, in the rows' method order."""
    at = {(str(r["method"]), str(r["metric"])): r for r in rows}
    methods = [m for m in dict.fromkeys(m for m, _ in at) if is_learned(m)]
    out = []
    for key in mrenvs.task_entry(task).main_metrics:
        ref = at.get((REFERENCE, key))
        if ref is None:
            continue
        expert = _estimate(ref, "mean")
        for method in methods:
            row = at.get((method, key))
            if row is None:
                continue
            mean = _estimate(row, "mean")
            out.append(Comparison(task, method, key, mean, expert, _estimate(row, "poi"),
                                  verdict(task, key, mean, expert)))
    return out


def _label(method: str) -> str:
    """A method's label in the answer: its name in :data:`METHOD_LABELS`, with the budget of
    a matched-budget export and ", last checkpoint" for a ``_final`` one."""
    parts = METHOD_NAME.fullmatch(method_name(method))
    label = METHOD_LABELS.get(parts["base"], parts["base"].replace("_", " "))
    if parts["budget"]:
        label += f", {parts['budget']} agent-steps"
    return f"{label}, last checkpoint" if parts["final"] else label


def _unit(task: str, key: str) -> str:
    return metric_of(task, key).unit


def wins_lines(found: dict[str, list[Comparison]]) -> list[str]:
    """A bullet per (task, method, metric) where the learned method is better than the expert."""
    lines = []
    for task, comps in found.items():
        for c in comps:
            if c.verdict != "better":
                continue
            poi = f"; it beats the expert on an episode with probability {cell(c.poi)}" \
                if np.isfinite(c.poi.value) else ""
            lines.append(f"- **{task}**, {_label(c.method)}, `{c.metric}`: {cell(c.mean)} "
                         f"{_unit(task, c.metric)} over seeds against the expert's {cell(c.expert)}{poi}.")
    return lines or ["- nowhere: no learned method's interval lies on the better side of the expert's mean."]


def summary_table(found: dict[str, list[Comparison]]) -> list[str]:
    """Per task: the first main metric's expert value and best learned method (mean over seeds
    [95 % CI], P of beating the expert), and how the learned rows compare on every main metric."""
    lines = ["| task | first main metric | expert | best learned method, mean over seeds | "
             "P(better than the expert) | learned method x main metric: better / ≈ / worse |",
             "|---|---|---|---|---|---|"]
    for task, comps in found.items():
        if not comps:
            continue
        first = comps[0].metric
        info = metric_of(task, first)
        ranked = [c for c in comps if c.metric == first and np.isfinite(c.mean.value)]
        best = (min if info.lower_is_better else max)(ranked, key=lambda c: c.mean.value) if ranked else None
        counts = {v: sum(c.verdict == v for c in comps) for v in ("better", "same", "worse")}
        best_text = f"{_label(best.method)}: {cell(best.mean)}" if best else "—"
        poi = cell(best.poi) if best and np.isfinite(best.poi.value) else "—"
        mark = f"{NOT_DISTINGUISHABLE} " if best and best.verdict == "same" else ""
        lines.append(f"| [{task}](results/{task}.md) | `{first}` ({info.unit}, {info.direction} is better) | "
                     f"{cell(comps[0].expert)} | {mark}{best_text} | {poi} | "
                     f"{counts['better']} / {counts['same']} / {counts['worse']} |")
    return lines


def task_verdict_table(comps: list[Comparison]) -> list[str]:
    """One task's learned methods (rows) x main metrics (columns): the verdict and the mean over
    seeds [95 % CI]."""
    if not comps:
        return []
    keys = list(dict.fromkeys(c.metric for c in comps))
    task = comps[0].task
    expert = {c.metric: c.expert for c in comps}
    word = {"better": "**better**", "same": NOT_DISTINGUISHABLE, "worse": "worse", "n/a": "n/a"}
    lines = ["| method | " + " | ".join(f"`{k}` ({_unit(task, k)})" for k in keys) + " |",
             "|---|" + "---|" * len(keys),
             "| expert | " + " | ".join(cell(expert[k]) for k in keys) + " |"]
    at = {(c.method, c.metric): c for c in comps}
    for method in dict.fromkeys(c.method for c in comps):
        cells = [f"{word[at[(method, k)].verdict]} {cell(at[(method, k)].mean)}"
                 if (method, k) in at else "—" for k in keys]
        lines.append(f"| {_label(method)} | " + " | ".join(cells) + " |")
    return lines
