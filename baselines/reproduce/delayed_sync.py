"""Reproducing the delayed_sync paper: its variants in one batch, and Figures 2-4.

The paper compares the controller with and without synchronization (Fig. 2, 3) and with and without the
sub-task (Fig. 4); docs/tasks/delayed_sync.md, "Departures from the paper" adds larger delays.
:func:`run_variants` runs such variants as the envs of one batched simulator (one ``delay_scale`` per env,
expert options per env) through the generic :func:`baselines.reproduce.run_expert`::

    run = run_variants([{"synchronization": True}, {"synchronization": False}], episode_time=5.0)
    run.summaries[1]["meet_before_track"], run.trace["tracking"].shape  # (T, 2, 3)
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mrenvs.tasks.delayed_sync import DelayedSync
from mrenvs.tasks.delayed_sync_draw import draw_circle

from . import ExpertRun, run_expert

#: Expert options that may differ between the envs of one batch, and their defaults.
PER_ENV_OPTIONS: dict[str, Any] = {"synchronization": True, "subtask": True}


def record(task: DelayedSync, expert: Any) -> dict[str, np.ndarray]:
    """What the figures and the reproduction tests read at one instant, batched over envs:
    ``x``, ``e`` ``(E, N, 2)``, ``q`` ``(E, N, 3)``, ``sync``, ``tracking``, ``subtask``
    ``(E, N)`` and ``max_pair`` ``(E,)`` (the largest EE distance)."""
    err = task.errors()
    return {"x": task.x_ee, "e": task.e, "q": task.q, "sync": err["sync"], "tracking": err["track"],
            "subtask": err["s"], "max_pair": err["pair"].max(axis=(1, 2))}


def run_variants(variants: Sequence[dict[str, Any]], episode_time: float = 25.0, seed: int = 0,
                 record_every: int = 10, **config: Any) -> ExpertRun:
    """Run the paper's controller on ``len(variants)`` envs of one batched simulator.

    Each variant is a dict of expert options (``synchronization`` and ``subtask`` per env;
    any other option, e.g. ``robust``, is taken from the first variant that names it) and
    may hold ``delay_scale`` (then every env gets one, default 1). ``config`` goes to the
    task over the paper's start (``init_noise_deg=0`` unless ``config`` says otherwise). The
    trace (every ``record_every`` env steps) holds :func:`record`'s arrays.
    """
    config = {"init_noise_deg": 0.0, **config, "episode_time": episode_time}
    if any("delay_scale" in v for v in variants):
        config["delay_scale"] = tuple(float(v.get("delay_scale", 1.0)) for v in variants)
    options: dict[str, Any] = {}
    for key in sorted({k for v in variants for k in v} - {"delay_scale"}):
        if key in PER_ENV_OPTIONS:
            options[key] = [v.get(key, PER_ENV_OPTIONS[key]) for v in variants]
        else:
            options[key] = next(v[key] for v in variants if key in v)
    return run_expert("delayed_sync", config, num_envs=len(variants), seed=seed,
                      expert_options=options, record=True, record_every=record_every)


def draw_paper_figures(out_dir: Path, **config: Any) -> list[Path]:
    """Run the expert and draw the paper's Figures 2-4 as PNG pages in ``out_dir``.

    Fig. 2: EE paths without / with synchronization; Fig. 3: tracking errors and delayed
    synchronization errors (with; dashed: without); Fig. 4: joint angles without / with
    the sub-task and the sub-task error ``s_i``. ``config`` overrides the paper's scenario
    (e.g. ``episode_time``, 25 s).
    """
    from mrenvs.plotting import figure_page

    out = Path(out_dir)
    config.setdefault("episode_time", 25.0)
    run = run_variants([{"synchronization": True}, {"synchronization": False},
                        {"synchronization": True, "subtask": False}], **config)
    with_sync, without_sync, without_subtask = 0, 1, 2  # the envs of the batch
    figs = _Panels(run)
    edges = run.summaries[with_sync]["edges"]
    return [
        figure_page([figs.paths(without_sync, "Fig. 2(a) EE paths without synchronization"),
                     figs.paths(with_sync, "Fig. 2(b) EE paths with synchronization")],
                    out / "fig2_paths.png", panel_size=(5.0, 4.6)),
        figure_page([figs.errors("tracking", (with_sync, without_sync),
                                 "Fig. 3(a) tracking errors |e_i| (dashed: no sync)", "|e_i| [m]",
                                 figs.names),
                     figs.errors("sync", (with_sync, without_sync),
                                 "Fig. 3(b) delayed sync errors (dashed: no sync)",
                                 "|e_i(t) - e_j(t - T_ij)| [m]", edges)], out / "fig3_errors.png"),
        figure_page([figs.joints(without_subtask, "Fig. 4(a) joint angles without sub-task"),
                     figs.joints(with_sync, "Fig. 4(b) joint angles with sub-task"),
                     figs.subtask((with_sync, without_subtask))], out / "fig4_joints.png"),
    ]


class _Panels:
    """The panels of Figures 2-4 from one traced run (each draws on one axes)."""

    def __init__(self, run: ExpertRun) -> None:
        self.trace, self.task = run.trace, run.sim.task
        self.t = self.trace["t"][:, 0]

        self.names = [f"arm {k}" for k in range(self.task.n_agents)]

    def paths(self, env: int, title: str):
        from mrenvs.plotting import color

        x, task = self.trace["x"][:, env], self.task

        def panel(ax):
            draw_circle(ax, task.center, task.config.radius)
            for k, name in enumerate(self.names):
                ax.plot(x[:, k, 0], x[:, k, 1], color=color(k), label=name)
                ax.plot(*x[0, k], "o", color=color(k))
                ax.plot(*task.bases[k], "s", color="k")
            ax.set_aspect("equal")
            ax.set(xlabel="x [m]", ylabel="y [m]", title=title)
            ax.legend(fontsize=7)
        return panel

    def errors(self, key: str, envs: tuple[int, int], title: str, ylabel: str, labels: list[str]):
        from mrenvs.plotting import color

        solid, dashed = (self.trace[key][:, env] for env in envs)

        def panel(ax):
            for k, label in enumerate(labels):
                ax.plot(self.t, solid[:, k], color=color(k), label=label)
                ax.plot(self.t, dashed[:, k], color=color(k), ls="--", lw=0.8)
            ax.set_yscale("log")
            ax.set(xlabel="t [s]", ylabel=ylabel, title=title)
            ax.legend(fontsize=7)
        return panel

    def joints(self, env: int, title: str):
        from mrenvs.plotting import color

        q = self.trace["q"][:, env]

        def panel(ax):
            for k, name in enumerate(self.names):
                for j, ls in enumerate(("-", "--", ":")):
                    label = f"{name}: q1 (-), q2 (--), q3 (:)" if j == 0 else None
                    ax.plot(self.t, q[:, k, j], color=color(k), ls=ls, label=label)
            ax.set(xlabel="t [s]", ylabel="q [rad]", title=title)
            ax.legend(fontsize=6, ncol=2)
        return panel

    def subtask(self, envs: tuple[int, int]):
        from mrenvs.plotting import color

        solid, dashed = (self.trace["subtask"][:, env] for env in envs)

        def panel(ax):
            for k, name in enumerate(self.names):
                ax.plot(self.t, solid[:, k], color=color(k), label=f"{name} with sub-task")
                ax.plot(self.t, dashed[:, k], color=color(k), ls="--", lw=0.8)
            ax.axhline(0.0, color="k", lw=0.5)
            ax.set(xlabel="t [s]", ylabel="s = q3 - q2 + 0.5 q1 [rad]",
                   title="sub-task error (dashed: without sub-task)")
            ax.legend(fontsize=7)
        return panel
