"""Reproducing "Cooperative Target Enclosing Control of Multiple Mobile Robots Subject to
Input Disturbances": what its figures read, and the figures.

``record`` keeps, per instant, the poses and what Figs. 2-7 plot; ``draw_paper_figures``
runs the expert on the paper's scenario (Section IV) and draws

- page 1 (``target_enclosing_signals.png``): distances to the target (Fig. 2), to the
  next robot (Fig. 3), separation angles (Fig. 6), inputs ``v``, ``omega`` (Figs. 4-5);
- page 2 (``target_enclosing_positions.png``): positions at ``t = 0, 5, 10, 15, 30, 60,
  90, 120, 150`` s with the last 5 s of trail (Fig. 7).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from mrenvs.plotting import color, draw_unicycles, figure_page, robot_label
from mrenvs.tasks.target_enclosing import TargetEnclosing, target_circle

from . import run_expert

#: Instants of the position snapshots of Fig. 7 (s).
SNAPSHOT_TIMES = (0, 5, 10, 15, 30, 60, 90, 120, 150)


def record(task: TargetEnclosing, expert: Any) -> dict[str, np.ndarray]:
    """Per-env arrays at the current instant: ``pose`` ``(E, N, 3)``, the command ``u``
    ``(E, N, 2)`` held over the step that just ended (zero at the start), ``distance`` to
    the target, ``next_distance`` and ``separation_angle`` ``phi_(i+)i`` ``(E, N)``."""
    geo = task.geo
    return {
        "pose": task.x["pose"],
        "u": task.u,
        "distance": geo.dist,
        "next_distance": geo.next_distance,
        "separation_angle": geo.phi_p,
    }


def _series(t: np.ndarray, values: np.ndarray, ylabel: str, title: str,
            ref: float | None = None) -> Callable[[Any], None]:
    """A panel of one signal per robot, ``values`` ``(len(t), N)``, with a reference line."""
    def panel(ax: Any) -> None:
        for k in range(values.shape[1]):
            ax.plot(t, values[:, k], color=color(k), lw=1, label=robot_label(k))
        if ref is not None:
            ax.axhline(ref, color="k", ls="--", lw=0.8)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.legend(fontsize=6, ncol=3)
    return panel


def _snapshot(t: np.ndarray, pose: np.ndarray, radius: float, at: float) -> Callable[[Any], None]:
    """A panel of the robots at time ``at`` with their trails over the 5 s before."""
    def panel(ax: Any) -> None:
        i = int(np.argmin(np.abs(t - at)))
        j = int(np.argmin(np.abs(t - max(0.0, at - 5.0))))
        ax.add_patch(target_circle(np.zeros(2), radius))
        ax.plot(0, 0, "k*", ms=10)
        draw_unicycles(ax, pose[i], pose[j: i + 1, :, :2], size=0.35)
        ax.set_xlim(-5.5, 5.5)
        ax.set_ylim(-5.5, 5.5)
        ax.set_aspect("equal")
        ax.set_title(f"t = {at:g} s (last 5 s of trail)", fontsize=9)
    return panel


def draw_paper_figures(out_dir: Path, **config: Any) -> list[Path]:
    """Run the expert on the paper scenario (``config`` overrides it, e.g. ``episode_time``)
    and write the paper's figures as two PNG pages into ``out_dir``; returns their paths."""
    run = run_expert("target_enclosing", {"scenario": "paper", **config}, record=True)
    trace = {name: values[:, 0] for name, values in run.trace.items()}  # the one env
    t = trace["t"]
    r = run.sim.task.config.radius
    n = trace["pose"].shape[1]
    u = trace["u"][1:]  # the command held from t[k] on, plotted at t[k]
    out = Path(out_dir)
    signals = figure_page(
        [
            _series(t, trace["distance"], "||p_i - p_0|| [m]", "distance to the target (Fig. 2)", r),
            _series(t, trace["next_distance"], "||p_i - p_i+|| [m]",
                    "distance to the next robot (Fig. 3)", 2 * r * np.sin(np.pi / n)),
            _series(t, np.rad2deg(trace["separation_angle"]), "phi_(i+)i [deg]",
                    "separation angles (Fig. 6)", 360.0 / n),
            _series(t[:-1], u[..., 0], "v_i [m/s]", "linear velocity input (Fig. 4)"),
            _series(t[:-1], u[..., 1], "omega_i [rad/s]", "angular velocity input (Fig. 5)"),
        ],
        out / "target_enclosing_signals.png",
    )
    positions = figure_page([_snapshot(t, trace["pose"], r, at) for at in SNAPSHOT_TIMES],
                            out / "target_enclosing_positions.png", ncols=3, panel_size=(3.4, 3.4))
    return [signals, positions]
