"""The pictures over training seeds: performance profiles and learning curves.

``<task>_profile.png`` shows, per method, the fraction of episodes better than tau, averaged
over the method's seeds, of the failure-aware scores (95 % hierarchical-bootstrap bands,
:func:`agents.reporting.statistics.performance_profile`); ``<task>_learning.png``
the zoo's evaluation curves vs environment steps and vs wall-clock. Both show the task's first
main metric, and the second too where the first is a 0/1 outcome (dislodging's ``failure``).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

import mrenvs

from .plots import axis_label, better_text


def plotted_metrics(task: str, scores: dict[str, dict[str, np.ndarray]]) -> list[str]:
    """The main metrics the profile and learning-curve pictures show: the first, and the
    second too where the first is a per-episode outcome (every value 0 or 1, like
    dislodging's ``failure``), whose profile alone says only how often it happens."""
    main = mrenvs.task_entry(task).main_metrics
    first = np.concatenate([v[main[0]].ravel() for v in scores.values()]) if scores else np.array([])
    outcome = len(first) > 0 and bool(np.all(np.isin(first, (0.0, 1.0))))
    return list(main[:2]) if outcome and len(main) > 1 else [main[0]]


def is_outcome(values: np.ndarray) -> bool:
    """True where ``values`` are rates of an outcome (all in [0, 1], some 0): linear axes, since
    a log axis drops the zeros that matter most."""
    values = values[np.isfinite(values)]
    return len(values) > 0 and bool(np.all((values >= 0) & (values <= 1)) and np.any(values == 0))


def write_robust_plots(scores: dict[str, dict[str, dict[str, np.ndarray]]], out: Path) -> list[Path]:
    """Per task ``<task>_profile.png`` (performance profiles of the first main metric, and of the
    second where the first is a 0/1 outcome (:func:`plotted_metrics`): the fraction of runs x
    episodes better than tau averaged over seeds, 95 % hierarchical bands) and, where the zoo
    holds evaluation curves,
    ``<task>_learning.png`` (those metrics on the evaluation seeds vs agent-steps and vs
    wall-clock, mean and 95 % band over seeds, each seed thin). ``scores``: per task
    ``{method: {metric: (runs, episodes)}}``, failure-aware
    (:func:`agents.evaluation.benchmark.failure_method_scores`)."""
    from mrenvs.plotting import figure_page

    paths = []
    for task, all_scores in scores.items():
        panels, metrics = [], []
        for metric in plotted_metrics(task, all_scores):
            scores = {m: v[metric] for m, v in all_scores.items() if np.all(np.isfinite(v[metric]))}
            panel = profile_panel(task, metric, scores)
            if panel is not None:
                panels.append(panel)
                metrics.append(metric)
        if not panels:
            continue
        paths.append(figure_page(panels, out / f"{task}_profile.png", ncols=1,
                                 panel_size=(7.0, 4.2)))
        zoo_methods = [m for m in all_scores if m.startswith("zoo:")]
        # a method's last checkpoint comes from the same runs as its best: one curve each
        zoo_methods = [m for m in zoo_methods
                       if not (m.endswith("_final") and m.removesuffix("_final") in zoo_methods)]
        curves = {metric: learning_curves(task, zoo_methods, metric) for metric in metrics}
        if any(curves.values()):
            refs = {metric: reference_levels(all_scores, metric) for metric in metrics}
            paths.append(plot_learning_curves(task, curves, out / f"{task}_learning.png", refs))
    return paths


def profile_panel(task: str, metric: str, scores: dict[str, np.ndarray]):
    """A panel drawing the performance profiles of ``metric`` (``None`` when no value is
    positive, so there is nothing to draw): log tau, or linear for a 0/1 outcome."""
    from mrenvs.plotting import policy_color, policy_linestyle

    from .statistics import lower_is_better, performance_profile

    lower = lower_is_better(task, metric)

    values = np.concatenate([v.ravel() for v in scores.values()]) if scores else np.array([])
    positive = values[values > 0]
    if len(positive) == 0:
        return None
    linear = is_outcome(values)
    if linear:
        taus = np.linspace(0.0, 1.0, 201)
    else:
        taus = np.geomspace(positive.min() * 0.9, positive.max() * 1.1, 200)

    def draw(ax):
        for m, v in scores.items():
            prof, lo, hi = performance_profile(v, taus, lower)
            runs = f"{v.shape[0]} run{'s' if v.shape[0] > 1 else ''}"
            ax.plot(taus, prof, color=policy_color(m), ls=policy_linestyle(m), lw=1.4,
                    label=f"{m} ({runs})")
            ax.fill_between(taus, lo, hi, color=policy_color(m), alpha=0.2, lw=0)
        if not linear:
            ax.set_xscale("log")
        side = "below" if lower else "above"
        ax.set_xlabel(f"tau: {axis_label(task, metric)}{'' if linear else ', log scale'}")
        ax.set_ylabel(f"fraction of episodes {side} tau\n(mean over seeds)")
        ax.set_title(f"{task}: performance profiles\n{metric}: {better_text(task, metric)}, "
                     f"so the {'higher' if side == 'below' else 'lower'} curve is better")
        ax.legend(fontsize=7)
    return draw


def learning_curves(task: str, methods: list[str], metric: str) -> dict[str, dict[str, np.ndarray]]:
    """Per zoo method its seeds' evaluation curves: ``steps`` (points,), ``wall`` and
    ``values`` (seeds, points), cut to the shortest seed's curve."""
    from ..policies.zoo import read_config, seed_folders

    out = {}
    for method in methods:
        name = method.split(":", 1)[1].split("/", 1)[1]
        steps, walls, values = [], [], []
        for folder in seed_folders(task, name):
            path = folder / "eval.csv"
            if not path.exists():
                continue
            with open(path, newline="") as f:
                rows = list(csv.DictReader(f))
            record = read_config(folder)["zoo"]
            segments = record.get("segments") or [[record["started_unix"], np.inf]]
            steps.append([int(r["timesteps"]) for r in rows])
            # training time only: a resumed run's pause between its segments does not count
            walls.append([sum(float(np.clip(float(r["unix_time"]) - a, 0.0, b - a)) for a, b in segments)
                          for r in rows])
            values.append([float(r[metric]) for r in rows])
        if not values:
            continue
        n = min(len(v) for v in values)
        out[method] = {"steps": np.array(steps[0][:n]), "wall": np.array([w[:n] for w in walls]),
                       "values": np.array([v[:n] for v in values])}
    return out


#: the fixed policies drawn as reference levels on the learning curves
REFERENCE_POLICIES = ("expert", "zero")


def reference_levels(scores: dict[str, dict[str, np.ndarray]], metric: str) -> dict[str, float]:
    """The benchmark's mean (failure-aware) score of each :data:`REFERENCE_POLICIES` row that
    ``scores`` holds for ``metric``: the levels a learning curve is read against."""
    return {m: float(np.mean(scores[m][metric])) for m in REFERENCE_POLICIES
            if m in scores and metric in scores[m] and np.all(np.isfinite(scores[m][metric]))}


def plot_learning_curves(task: str, curves: dict[str, dict[str, dict[str, np.ndarray]]],
                         path: Path, references: dict[str, dict[str, float]] | None = None) -> Path:
    """One row per metric of ``curves`` (metric -> :func:`learning_curves`): the metric vs
    agent-steps (the sample-efficiency picture: every method of the task on one log axis) and
    vs wall-clock; log scale, or linear for a 0/1 outcome's rate.
    ``references`` (metric -> :func:`reference_levels`) are drawn as dashed horizontal lines:
    the expert's and the zero policy's mean over the benchmark's episodes (not the evaluation
    seeds the curves are measured on)."""
    from mrenvs.plotting import figure_page, policy_color

    from .statistics import curve_band

    def panel(metric: str, x_key: str):
        by_method = curves[metric]
        values = np.concatenate([c["values"].ravel() for c in by_method.values()])

        def draw(ax):
            for m, c in by_method.items():
                mean, lo, hi = curve_band(c["values"])
                x = c["steps"] if x_key == "steps" else c["wall"].mean(axis=0)
                ax.plot(x, mean, color=policy_color(m), lw=1.4, marker=".",
                        label=f"{m} ({len(c['values'])} seeds)")
                ax.fill_between(x, lo, hi, color=policy_color(m), alpha=0.2, lw=0)
                for k, seed_curve in enumerate(c["values"]):  # each seed thin: the mean hides divergence
                    xs = c["steps"] if x_key == "steps" else c["wall"][k]
                    ax.plot(xs, seed_curve, color=policy_color(m), lw=0.6, alpha=0.45)
            for ref, level in (references or {}).get(metric, {}).items():
                ax.axhline(level, color=policy_color(ref), ls="--", lw=1.0,
                           label=f"{ref} (benchmark mean)")
            if not is_outcome(values) and np.all(values[np.isfinite(values)] > 0):
                ax.set_yscale("log")
            elif np.any(values > 0):
                ax.set_yscale("symlog", linthresh=1.0)  # zeros stay on the axis
            if x_key == "steps":  # every method on one axis: budgets from 1e5 to 5e7 side by side
                ax.set_xscale("log")
            ax.set_xlabel("agent-steps (log scale)" if x_key == "steps"
                          else "wall-clock [s] (mean over seeds)")
            ax.set_ylabel(f"{metric} (evaluation seeds)")
            ax.set_title(f"{task}: learning curves")
            ax.legend(fontsize=7)
        return draw

    panels = [panel(metric, x) for metric in curves if curves[metric] for x in ("steps", "wall")]
    return figure_page(panels, path, ncols=2, panel_size=(5.5, 4.0))
