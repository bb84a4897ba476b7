"""Tutorial 1: run a task with the paper's controller and draw the paper's figures.

    python examples/01_paper_figure.py                          # target_enclosing, full 150 s
    python examples/01_paper_figure.py --task leader_following
    python examples/01_paper_figure.py --quick                  # 10 s of simulated time

Two steps:

1. Run one episode of the task's paper scenario under the expert with
   :func:`mrenvs.recording.rollout`, which records every per-step metric, and draw the
   task's main error signal per agent with matplotlib (``<task>_main_error.png``).
2. Call the reproduction app, ``baselines.reproduce.draw_paper_figures(task, out_dir)``,
   which re-runs the expert on the paper's scenario (keywords override it) and writes the
   paper's figures as PNG pages (``python -m baselines.reproduce TASK OUT_DIR`` from a shell).

``--quick`` shortens the episode (``--episode-time``, default 10 s) and passes the same
horizon to ``draw_paper_figures``. Prints the episode summary's main metrics and the path
and size of every PNG written.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import baselines.reproduce
import mrenvs
from baselines import make_expert
from mrenvs.recording import rollout

#: keywords that select each task's paper scenario
PAPER_CONFIG = {
    "target_enclosing": {"scenario": "paper"},
    "leader_following": {"scenario": "paper"},
    "manipulator_consensus": {"scenario": "paper"},
    "delayed_sync": {},
    "dislodging": {"example": 1, "case": "I"},
}


def main_error_figure(task: str, episode, path: Path) -> Path:
    """The task's main error signal (its registry entry's ``main_series``) of every agent over time."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    key = mrenvs.task_entry(task).main_series or next(iter(episode.metrics))
    values = episode.metrics[key]
    fig = Figure(figsize=(6.5, 3.8), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for k in range(values.shape[1]):
        ax.plot(episode.times[: len(values)], values[:, k], lw=1, label=f"agent {k}")
    if np.all(values[1:] > 0):
        ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(key)
    ax.set_title(f"{task}: {key} under the expert")
    ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def main(argv: list[str] | None = None) -> list[Path]:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", default="target_enclosing", choices=mrenvs.TASKS)
    p.add_argument("--out", default="out/paper_figures", help="folder for the PNG files")
    p.add_argument("--quick", action="store_true", help="short episode (--episode-time)")
    p.add_argument("--episode-time", type=float, default=10.0, help="seconds, with --quick")
    p.add_argument("--no-paper-figures", action="store_true", help="skip draw_paper_figures")
    args = p.parse_args(argv)
    out = Path(args.out)

    config = dict(PAPER_CONFIG[args.task])
    if args.quick:
        config["episode_time"] = args.episode_time
    env = mrenvs.parallel_env(args.task, **config)
    episode = rollout(env, make_expert(env), seed=0, record_states=False)
    print(f"{args.task}: {len(episode.times) - 1} steps, t_end = {episode.times[-1]:g} s")
    for key in mrenvs.task_entry(args.task).main_metrics:
        value = episode.summary.get(key)
        print(f"  {key:28s} {value:.4g}" if isinstance(value, (int, float)) else f"  {key:28s} {value}")
    written = [main_error_figure(args.task, episode, out / f"{args.task}_main_error.png")]

    if not args.no_paper_figures:
        horizon = {"episode_time": args.episode_time} if args.quick else {}
        written += baselines.reproduce.draw_paper_figures(args.task, out, **horizon)
    for path in written:
        print(f"wrote {path} ({Path(path).stat().st_size // 1024} KB)")
    return written


if __name__ == "__main__":
    main()
