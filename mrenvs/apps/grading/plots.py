"""A picture of the failing episode: the scene at its end and the failing check's signal.

The grader replays the worst episode of a failed check (same seed and configuration, a
fresh ``Controller``) recording the task's per-step metrics (``task.metrics()``) and the
robots' positions, and draws two panels: the task's own drawing at the last step, with
the trails, and the per-step metric the check is about (the one whose name the check's
key starts with, e.g. ``radius_error`` for ``radius_error_max``; else the task's first)
for every agent, the failing agent in bold, the time it went wrong marked.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


@dataclass
class Trace:
    """One replayed episode: times, per-step metrics ``(T, N)`` by name, positions ``(T, K, 2)``."""

    times: np.ndarray
    metrics: dict[str, np.ndarray]
    positions: np.ndarray | None


def metric_for(check_key: str, names: list[str]) -> str:
    """The per-step metric a summary key is about: the longest name it starts with."""
    matches = [n for n in names if check_key.startswith(n)]
    return max(matches, key=len) if matches else names[0]


_METRIC = "metric:"  # the prefix of a per-step metric's name in the recorded rows


def snapshot(task: Any) -> dict[str, np.ndarray]:
    """What the replay records at each step (a recorder of :func:`mrenvs.core.episodes.run_episodes`):
    every per-step metric and the robots' positions, for every env."""
    row = {_METRIC + k: np.asarray(v, dtype=float) for k, v in task.metrics().items()}
    pos = task.positions()
    if pos is not None:
        row["positions"] = np.asarray(pos)
    return row


def trace_of(rows: dict[str, np.ndarray]) -> Trace:
    """The :class:`Trace` of env 0 from the recorded rows (:func:`snapshot` at every step)."""
    times = rows["t"][:, 0]
    metrics = {k[len(_METRIC):]: v[:, 0].reshape(len(times), -1) for k, v in rows.items()
               if k.startswith(_METRIC)}
    return Trace(times, metrics, rows["positions"][:, 0] if "positions" in rows else None)


def plot_failure(task: Any, trace: Trace, check: Any, where: dict[str, Any], agents: list[str],
                 path: Path, title: str) -> Path:
    """Draw the replayed episode into ``path`` (PNG) and return it."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.8), dpi=100)
    FigureCanvasAgg(fig)
    scene, signal = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.3]})
    task.draw(scene, 0, trace.positions[-60:] if trace.positions is not None else None)
    scene.set_title("the scene at the episode's end", fontsize=9)
    name = metric_for(check.key, list(trace.metrics))
    values = trace.metrics[name]
    bad = agents.index(where["agent"]) if where.get("agent") in agents else None
    n = min(len(trace.times), len(values))
    for k in range(values.shape[1]):
        label = agents[k] if k < len(agents) else f"{k}"
        signal.plot(trace.times[:n], values[:n, k], lw=2.2 if k == bad else 0.9,
                    alpha=1.0 if bad in (None, k) else 0.5, label=label)
    if check.key in (name, f"{name}_max") and not check.relative_to_expert:
        signal.axhline(check.limit, color="k", ls="--", lw=0.8, label=f"limit {check.limit:g}")
    if where.get("time") is not None:
        signal.axvline(where["time"], color="r", ls=":", lw=1.0, label=f"t = {where['time']:.3g} s")
    signal.set_xlabel("time [s]")
    signal.set_ylabel(name)
    signal.set_title(f"failed: {check.description}", fontsize=9)
    signal.legend(fontsize=7, loc="best")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path
