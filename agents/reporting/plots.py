"""The benchmark's pictures: per task a bar page, a time-series page and the expert's last frame.

``write_plots(results, out)`` writes, under ``out``,

- ``<task>_bars.png``: one panel per main metric, the mean over episodes per policy with its
  95 % bootstrap confidence interval (the benchmark table's ``ci_low``/``ci_high``) as
  whiskers; the metric's unit on the y axis and which way is better in the panel's title
  (the task's declared metrics, ``TaskEntry.metrics``). Episodes that ended early score by
  their metric's declared rule (:func:`agents.evaluation.benchmark.scored_values`). A panel whose values
  span more than :data:`LOG_SPAN` uses a log axis
  (a 1e-4 next to a 3 stays visibly non-zero) and every bar carries its value; a zero is
  written "0" at the foot of the axis (a log axis cannot draw it) and a mean with no finite
  episode "n/a", so no policy silently goes missing;
- ``<task>_timeseries.png``: the task's main per-step error (max over robots) of each
  policy's first episode, with a marker where each episode ended (a cross where it ended
  before the longest one: a failure or termination). Zeros stay drawable: with a zero in the
  data the axis is symlog, linear below a marked threshold; and when some episodes end
  before a tenth of the longest, a second panel zooms onto their span;
- ``<task>_expert_frame.png``: the expert's last frame as the task's ``draw`` makes it.

Policies keep their colours across tasks and runs (:func:`mrenvs.plotting.policy_color`).
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any

import numpy as np

import mrenvs
from mrenvs.core.metrics import Metric

#: a panel whose positive values span more than this ratio gets a log axis
LOG_SPAN = 20.0
#: episodes shorter than this fraction of the longest get a zoomed panel of their own
ZOOM_FRACTION = 0.1


def metric_info(task: str, metric: str) -> Metric:
    """The task's declared :class:`~mrenvs.core.metrics.Metric` of ``metric`` (its
    ``TaskEntry.metrics``; an undeclared key gets the registry's default, whose unit says so)."""
    return mrenvs.task_entry(task).metric(metric)


def axis_label(task: str, metric: str) -> str:
    """``"metric [unit]"``, the unit the task declares."""
    return f"{metric} [{metric_info(task, metric).unit}]"


def better_text(task: str, metric: str) -> str:
    """``"↓ lower is better"`` / ``"↑ higher is better"``, the direction the task declares."""
    return "↓ lower is better" if metric_info(task, metric).lower_is_better else "↑ higher is better"


def _fmt(value: float) -> str:
    return "0" if value == 0 else f"{value:.3g}"


def bar_panel(ax: Any, task: str, metric: str, cells: list[dict[str, Any]]) -> None:
    """One metric's bars on ``ax``: ``cells`` are the benchmark table's rows of this (task,
    metric), one per policy (``policy``, ``mean``, ``ci_low``, ``ci_high``, ``episodes``,
    ``finite``). Every policy gets a tick and a text: its value, "0" or "n/a"."""
    from matplotlib.transforms import blended_transform_factory

    from mrenvs.plotting import policy_color

    means = np.array([float(c["mean"]) for c in cells])
    lows = np.array([float(c["ci_low"]) for c in cells])
    highs = np.array([float(c["ci_high"]) for c in cells])
    finite = np.isfinite(means)
    positive = finite & (means > 0)
    values = np.concatenate([means[finite], lows[np.isfinite(lows)], highs[np.isfinite(highs)]])
    log = bool(positive.any() and (values >= 0).all()
               and means[positive].max() / means[positive].min() > LOG_SPAN)
    if log:
        ends = np.concatenate([means[positive], lows[np.isfinite(lows) & (lows > 0)]])
        bottom = 10.0 ** np.floor(np.log10(ends.min()) - 0.3)
        top = 10.0 ** (np.log10(max(values.max(), bottom)) + 0.6)
        ax.set_yscale("log")
        ax.set_ylim(bottom, top)
    else:
        low = min(0.0, float(values.min())) if len(values) else 0.0
        high = max(0.0, float(values.max())) if len(values) else 0.0
        span = (high - low) or 1.0
        ax.set_ylim(low - (0.05 * span if low < 0 else 0.0), high + 0.2 * span)
        bottom = 0.0
    foot = blended_transform_factory(ax.transData, ax.transAxes)  # x in data, y in axes
    for i, c in enumerate(cells):
        col = policy_color(str(c["policy"]))
        mean, lo, hi = means[i], lows[i], highs[i]
        if not finite[i]:
            ax.text(i, 0.03, "n/a", transform=foot, ha="center", va="bottom", fontsize=8, color=col,
                    fontweight="bold")
            continue
        if mean == 0:
            ax.text(i, 0.03, "0", transform=foot, ha="center", va="bottom", fontsize=8, color=col,
                    fontweight="bold")
            ax.plot([i - 0.4, i + 0.4], [0.005, 0.005], transform=foot, color=col, lw=3, clip_on=False)
        else:
            ax.bar(i, mean - (bottom if log else 0.0), bottom=bottom if log else 0.0, color=col, width=0.7)
        if np.isfinite(lo) and np.isfinite(hi) and hi > lo and mean != 0:
            lo_drawn = max(lo, bottom) if log else lo  # a log axis clips the whisker at its foot
            ax.errorbar(i, mean, yerr=[[max(mean - lo_drawn, 0.0)], [max(hi - mean, 0.0)]],
                        fmt="none", ecolor="k", elinewidth=1, capsize=4)
        text = _fmt(mean)
        if int(c["finite"]) < int(c["episodes"]):
            text += f"\n({c['finite']}/{c['episodes']} finite)"
        if mean != 0:
            y = max(mean, hi if np.isfinite(hi) else mean)
            ax.annotate(text, (i, y), xytext=(0, 3), textcoords="offset points", ha="center",
                        va="bottom", fontsize=7)
        elif int(c["finite"]) < int(c["episodes"]):
            ax.text(i, 0.12, text[1:], transform=foot, ha="center", va="bottom", fontsize=6)
    ax.set_xlim(-0.6, len(cells) - 0.4)
    ax.set_xticks(range(len(cells)), [textwrap.fill(str(c["policy"]), 16) for c in cells], fontsize=7)
    ax.set_xlabel("policy", fontsize=8)
    ax.set_ylabel(axis_label(task, metric) + (", log scale" if log else ""), fontsize=8)
    ax.tick_params(axis="y", labelsize=7)
    ax.set_title(f"{metric}\n{better_text(task, metric)}", fontsize=9)


def _series_scale(values: list[np.ndarray]) -> tuple[str, float | None]:
    """``("linear" | "log" | "symlog", linthresh)`` for time series ``values`` (all >= 0 in
    the tasks): symlog as soon as a zero must be drawn, log over a wide positive span."""
    v = np.concatenate([x[np.isfinite(x)] for x in values]) if values else np.zeros(0)
    if len(v) == 0 or (v < 0).any():
        return "linear", None
    positive = v[v > 0]
    if len(positive) == 0:
        return "linear", None
    span = positive.max() / positive.min()
    if (v == 0).any():
        if span <= LOG_SPAN:
            return "linear", None
        # the linear part reaches from 0 up to the decade below the smallest positive
        # value that matters (at most 1e-4 of the peak, so the log part stays informative)
        floor = max(positive.min(), positive.max() * 1e-4)
        return "symlog", float(10.0 ** np.floor(np.log10(floor)))
    return ("log", None) if span > LOG_SPAN else ("linear", None)


def series_panel(ax: Any, task: str, series: str, results: list[Any], t_max: float | None = None,
                 title: str = "") -> None:
    """The first episode's ``series`` (max over robots) of each result on ``ax``, each ending
    with a marker (a cross where the episode ended before the longest); ``t_max`` zooms."""
    from matplotlib.lines import Line2D

    from mrenvs.plotting import policy_color, policy_linestyle

    horizon = max(float(r.times[-1]) for r in results)
    ended_early = [float(r.times[-1]) < horizon - 1e-9 for r in results]
    shown = []
    for r in results:
        keep = r.times <= (t_max if t_max is not None else np.inf)
        shown.append(np.asarray(r.series, dtype=float)[keep])
    scale, linthresh = _series_scale(shown)
    note = ""
    for r, early in zip(results, ended_early):
        col = policy_color(r.policy)
        y = np.asarray(r.series, dtype=float)
        t = np.asarray(r.times, dtype=float)
        end = float(t[-1])
        label = r.policy + (f" (ended at t = {end:.3g} s)" if early else "")
        ax.plot(t, y, color=col, ls=policy_linestyle(r.policy), lw=1.2, label=label)
        last = np.flatnonzero(np.isfinite(y))
        if len(last) and (t_max is None or t[last[-1]] <= t_max):  # unclipped: on the frame's edge too
            ax.plot(t[last[-1]], y[last[-1]], marker="X" if early else "o", ms=8 if early else 5, color=col,
                    mec="k", mew=0.6, ls="none", zorder=5, clip_on=False)
    if scale == "symlog":
        ax.set_yscale("symlog", linthresh=linthresh, linscale=0.5)
        ax.axhline(linthresh, color="0.5", lw=0.7, ls=":")
        note = f"\nsymlog axis: linear below {linthresh:g} (the dotted line), so 0 is drawn"
        ax.set_ylim(bottom=-0.3 * linthresh)  # a zero line clear of the axis spine
    elif scale == "log":
        ax.set_yscale("log")
    else:
        top = ax.get_ylim()[1]
        ax.set_ylim(bottom=min(-0.02 * top, ax.get_ylim()[0]))
    if t_max is not None:
        ax.set_xlim(0.0, t_max)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"max over robots of\n{axis_label(task, series)}"
                  + (f", {scale} scale" if scale != "linear" else ""), fontsize=8)
    ax.set_title((title or f"{task}: episode 0 of each policy  ({better_text(task, series)})") + note,
                 fontsize=9)
    handles, _ = ax.get_legend_handles_labels()
    handles += [Line2D([], [], marker="o", color="0.3", ls="none", ms=5, label="episode end (horizon)"),
                Line2D([], [], marker="X", color="0.3", ls="none", ms=7, label="episode ended early")]
    ax.legend(handles=handles, fontsize=7, loc="best")


def write_plots(results: list[Any], out: Path, rows: list[dict[str, Any]]) -> list[Path]:
    """Write every task's pictures (module docs) under ``out`` and return their paths.

    ``results`` are :class:`agents.evaluation.benchmark.Result` s (``task``, ``policy``, ``summaries``,
    ``times``, ``series``, ``frame``); ``rows`` the benchmark table's rows of them
    (:func:`agents.evaluation.benchmark.tabulate`: ``mean``, ``ci_low``, ``ci_high``, ``episodes``,
    ``finite`` per task, policy and metric), whose intervals the whiskers draw.
    """
    from mrenvs.plotting import figure_page

    out = Path(out)
    paths = []
    for task in dict.fromkeys(r.task for r in results):
        entry = mrenvs.task_entry(task)
        rs = [r for r in results if r.task == task]
        policies = [r.policy for r in rs]
        episodes = max(len(r.summaries) for r in rs)

        def bars(metric: str) -> Any:
            cells = [next(x for x in rows if x["task"] == task and x["policy"] == p and x["metric"] == metric)
                     for p in policies]
            return lambda ax: bar_panel(ax, task, metric, cells)

        paths.append(figure_page(
            [bars(k) for k in entry.main_metrics], out / f"{task}_bars.png",
            ncols=min(3, len(entry.main_metrics)), panel_size=(3.8, 3.4),
            title=f"{task}: mean over {episodes} episode{'s' * (episodes != 1)} per policy; "
                  + ("whiskers: 95 % bootstrap CI" if episodes > 1 else "one episode: no CI whiskers")
                  + "; ended early: the worst value"
                  + "; n/a: no episode has a finite value"))
        if all(len(r.times) for r in rs):  # results read back from episodes.csv have no series
            horizon = max(float(r.times[-1]) for r in rs)
            early = [float(r.times[-1]) for r in rs if float(r.times[-1]) < ZOOM_FRACTION * horizon]
            panels = [lambda ax: series_panel(ax, task, entry.main_series, rs)]
            if early:
                zoom = min(horizon, 2.0 * max(early))
                panels.append(lambda ax: series_panel(
                    ax, task, entry.main_series, rs, t_max=zoom,
                    title=f"{task}: zoom on t ≤ {zoom:.3g} s, the short episodes  "
                          f"({better_text(task, entry.main_series)})"))
            paths.append(figure_page(panels, out / f"{task}_timeseries.png", ncols=1,
                                     panel_size=(7.5, 4.0)))
        frame = next((r.frame for r in rs if r.frame is not None), None)
        if frame is not None:
            import imageio.v2 as imageio

            imageio.imwrite(out / f"{task}_expert_frame.png", frame)
            paths.append(out / f"{task}_expert_frame.png")
    return paths


__all__ = ["LOG_SPAN", "axis_label", "bar_panel", "better_text", "metric_info",
           "series_panel", "write_plots"]
