"""Reproducing ``manipulator_consensus``: the per-step record and the paper's figures.

Page 1: joint angles and velocities against the leader (Figs. 3, 5-8 of the paper);
page 2: neighbourhood errors ``e_x`` inside the funnel (Figs. 6-7, 15) and the tracking
errors ``|q - x0|`` on a log scale; page 3: the quantized torques ``Q(u)`` with a zoom
(Fig. 11)::

    from baselines.reproduce import draw_paper_figures
    draw_paper_figures("manipulator_consensus", "out/figures")              # 30 s, PTH
    draw_paper_figures("manipulator_consensus", "out", controller="pd_ct")  # the baseline
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from mrenvs.plotting import color, figure_page
from mrenvs.tasks.manipulator_consensus import ManipulatorConsensus

Panel = Callable[[Any], None]


def record(task: ManipulatorConsensus, expert: Any) -> dict[str, np.ndarray]:
    """What the figures read at each instant: joint angles and velocities ``(N, 2)``, the
    leader ``(2,)`` (eq. 54), the neighbourhood errors (eq. 13), the funnel bounds
    (eqs. 15-19) and the applied torques ``Q(u)`` (eq. 6), per env."""
    s = task.sample
    return {"q": task.x["q"], "dq": task.x["dq"], "x0": s.x0, "v0": s.v0, "ex": s.ex,
            "eta_l": s.eta_l, "eta_u": s.eta_u, "torque": task.u}


def draw_paper_figures(out_dir: Path, controller: str = "pth", **config: Any) -> list[Path]:
    """Run the expert (``controller``: ``"pth"`` or ``"pd_ct"``) on the paper scenario
    (``config`` overrides it, e.g. ``episode_time``) and draw the three pages; their paths."""
    from . import run_expert

    cfg = {"scenario": "paper", **config}
    run = run_expert(ManipulatorConsensus.name, cfg, num_envs=1, seed=0,
                     expert_options={"controller": controller}, record=True)
    r = {k: v[:, 0] for k, v in run.trace.items()}  # the one env
    T = run.sim.task.config.prescribed_time
    end = float(r["t"][-1])
    early = min(end, 3.0)
    zoom = min(max(end - 0.5, 0.0), 5.0)
    out = Path(out_dir)
    tag = "manipulator_consensus" + ("" if controller == "pth" else f"_{controller}")
    return [
        figure_page([_joints(r, "q", "x0", 0, "q_i1 [rad]", "joint 1 angles"),
                     _joints(r, "q", "x0", 1, "q_i2 [rad]", "joint 2 angles"),
                     _joints(r, "dq", "v0", 0, "dq_i1 [rad/s]", "joint 1 velocities", early),
                     _joints(r, "dq", "v0", 1, "dq_i2 [rad/s]", "joint 2 velocities", early)],
                    out / f"{tag}_angles_velocities.png"),
        figure_page([_funnel(r, 0, early, T), _funnel(r, 1, early, T), _log_error(r, 0, T),
                     _log_error(r, 1, T)], out / f"{tag}_errors_funnel.png"),
        figure_page([_torque(r, 0, 0.0, end), _torque(r, 1, 0.0, end),
                     _torque(r, 0, zoom, min(zoom + 0.5, end)), _torque(r, 1, zoom, min(zoom + 0.5, end))],
                    out / f"{tag}_quantized_torques.png"),
    ]


def _joints(r: dict[str, np.ndarray], key: str, leader: str, k: int, ylabel: str, title: str,
            t_max: float | None = None) -> Panel:
    """Every follower's joint ``k`` of ``r[key]`` against the leader's ``r[leader]``."""
    t = r["t"]

    def panel(ax: Any) -> None:
        sel = slice(None) if t_max is None else t <= t_max
        values = r[key]
        for i in range(values.shape[1]):
            ax.plot(t[sel], values[sel, i, k], color=color(i), lw=1, label=f"arm {i}")
        ax.plot(t[sel], r[leader][sel, k], "k--", lw=1, label="leader")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=6, ncol=3)
    return panel


def _funnel(r: dict[str, np.ndarray], k: int, t_max: float, T: float) -> Panel:
    """The neighbourhood errors of joint ``k`` between ``-eta_l`` and ``eta_u``."""
    t = r["t"]

    def panel(ax: Any) -> None:
        sel = t <= t_max
        for i in range(r["ex"].shape[1]):
            ax.plot(t[sel], r["ex"][sel, i, k], color=color(i), lw=1, label=f"e_x, arm {i}")
        ax.plot(t[sel], r["eta_u"][sel], "k-", lw=1, label="eta_u")
        ax.plot(t[sel], -r["eta_l"][sel], "k-", lw=1, label="-eta_l")
        ax.axvline(T, color="0.5", ls=":", lw=1)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"e_x joint {k + 1} [rad]")
        ax.set_title(f"neighbourhood errors inside the funnel, joint {k + 1}", fontsize=9)
        ax.legend(fontsize=6, ncol=3)
    return panel


def _log_error(r: dict[str, np.ndarray], k: int, T: float) -> Panel:
    """``|q_ik - x0_k|`` of every follower on a log scale, the prescribed time dotted."""
    t = r["t"]

    def panel(ax: Any) -> None:
        err = np.abs(r["q"][:, :, k] - r["x0"][:, None, k])
        for i in range(err.shape[1]):
            ax.semilogy(t[1:], np.maximum(err[1:, i], 1e-9), color=color(i), lw=1,
                        label=f"arm {i}")
        ax.axvline(T, color="0.5", ls=":", lw=1)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"|q_i{k + 1} - x0{k + 1}| [rad]")
        ax.set_title(f"tracking error, joint {k + 1} (T = {T} s dotted)", fontsize=9)
        ax.legend(fontsize=6, ncol=2)
    return panel


def _torque(r: dict[str, np.ndarray], k: int, t_lo: float, t_hi: float) -> Panel:
    """The quantized torques ``Q(u_ik)`` on ``[t_lo, t_hi]``, held over each period."""
    t = r["t"]

    def panel(ax: Any) -> None:
        sel = (t >= t_lo) & (t <= t_hi)
        for i in range(r["torque"].shape[1]):
            ax.step(t[sel], r["torque"][sel, i, k], where="pre", color=color(i), lw=0.8,
                    label=f"arm {i}")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"Q(u_i{k + 1}) [N m]")
        ax.set_title(f"quantized torque, joint {k + 1}, t in [{t_lo:g}, {t_hi:g}] s", fontsize=9)
        ax.legend(fontsize=6, ncol=2)
    return panel


__all__ = ["draw_paper_figures", "record"]
