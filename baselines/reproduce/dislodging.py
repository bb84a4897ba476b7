"""Reproducing "Fixed-Time Adaptive Event-Triggered Guaranteed Performance Tracking Control of
Nonholonomic Mobile Robots under Asymmetric State Constraints": the expert's runs and Fig. 3.

:func:`run_expert` runs the paper's expert (``baselines.dislodging``) through the generic
driver (:func:`baselines.reproduce.run_expert`); every summary then also holds
``expert_transmissions``, the expert's own transmission count per channel
(:func:`summary_extras`), which the env's count equals up to the samples at the wheel limit
(see :mod:`mrenvs.tasks.dislodging`)::

    from baselines.reproduce.dislodging import run_expert
    run = run_expert({"example": 1, "case": ("I", "II", "III")}, num_envs=3)
    run.summaries[0]["saving"], run.summaries[0]["expert_transmissions"]

:func:`record` keeps, per instant, what Fig. 3 plots; :func:`draw_paper_figures` runs the
expert on Example 1, Case I and draws its panels: (a) the trajectories of robot and enemy,
(b)/(c) distance and bearing errors inside the PPF funnel and the hard band, (d)/(e) held
(event-triggered) and continuous channel torques ``u_i`` / ``Omega_i`` during the transient
(symlog scale) and in steady state, (f) the inter-event intervals of both channels.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mrenvs.plotting import figure_page
from mrenvs.tasks.dislodging import Dislodging
from mrenvs.tasks.dislodging_scenario import BAND

from . import ExpertRun
from . import run_expert as run_task_expert


def record(task: Dislodging, expert: Any) -> dict[str, np.ndarray]:
    """Per-env arrays at the current instant: ``robot`` ``(E, 5)``, ``enemy`` ``(E, 3)``, the
    errors ``z`` ``(E, 2)`` and the funnel ``B`` ``(E, 4)``; the expert's channel torques of
    the sample that began the step just ended, ``held`` (sent) and ``omega`` (the continuous
    law ``Omega``), and the wheel torques ``u`` applied over it (zero at the start)."""
    return {"robot": task.x["robot"], "enemy": task.x["enemy"], "z": task.geom.z,
            "B": task.geom.funnel, "held": expert.held, "omega": expert.omega, "u": task.u}


def summary_extras(task: Dislodging, expert: Any, env_ids: np.ndarray) -> list[dict[str, Any]]:
    """At the end of the episodes of ``env_ids``: the expert's own transmissions per channel."""
    return [{"expert_transmissions": counts} for counts in expert.trigger.count[env_ids].tolist()]


def run_expert(config: dict[str, Any] | None = None, *, num_envs: int = 1, seed: int = 0,
               record: bool = False, record_every: int = 1, **expert_options: Any) -> ExpertRun:
    """The expert on ``num_envs`` envs of ``config`` (:func:`baselines.reproduce.run_expert`, with
    the expert's options as keywords, e.g. ``event_triggered=False``)."""
    return run_task_expert(Dislodging.name, config, num_envs=num_envs, seed=seed,
                           expert_options=expert_options, record=record, record_every=record_every)


def draw_paper_figures(out_dir: Path, **config: Any) -> list[Path]:
    """Run the expert on Example 1 Case I (``config`` overrides it, e.g. ``episode_time``) and
    write the four PNG pages of Fig. 3; returns their paths."""
    trace = run_expert({"example": 1, "case": "I", **config}, record=True).trace
    t = trace["t"][:, 0]
    robot, enemy, z, B = (trace[k][:, 0] for k in ("robot", "enemy", "z", "B"))
    # the expert's torques: row k + 1 holds those of the sample at t_k
    t_sample, held, omega = t[:-1], trace["held"][1:, 0], trace["omega"][1:, 0]
    band = {"v": (BAND["E2v"] - BAND["Ebar_v"], BAND["E1v"] - BAND["Ebar_v"]),
            "omega": (BAND["E2w"] - BAND["Ebar_w"], BAND["E1w"] - BAND["Ebar_w"])}
    late = max(0.0, min(30.0, float(t[-1]) - 2.0))  # the steady-state window: [30, 32] s
    out_dir = Path(out_dir)
    return [
        figure_page([_trajectories(robot, enemy)], out_dir / "dislodging_fig3a_trajectories.png",
                    ncols=1, panel_size=(6.0, 6.0)),
        figure_page([_error(t, z, B, k, name, band[name]) for k, name in enumerate(band)],
                    out_dir / "dislodging_fig3bc_errors.png"),
        figure_page([_torque(t_sample, held, omega, 0, "v", (0.0, 2.0), "d1"),
                     _torque(t_sample, held, omega, 1, "omega", (0.0, 2.0), "e1"),
                     _torque(t_sample, held, omega, 0, "v", (late, late + 2.0), "d2"),
                     _torque(t_sample, held, omega, 1, "omega", (late, late + 2.0), "e2")],
                    out_dir / "dislodging_fig3de_torques.png"),
        figure_page([_intervals(t_sample, held)], out_dir / "dislodging_fig3f_intervals.png", ncols=1,
                    panel_size=(7.0, 3.6)),
    ]


def _trajectories(robot: np.ndarray, enemy: np.ndarray) -> Any:
    def panel(ax: Any) -> None:
        ax.plot(enemy[:, 0], enemy[:, 1], "r--", label="enemy")
        ax.plot(robot[:, 0], robot[:, 1], "b-", lw=1, label="robot")
        ax.plot(robot[0, 0], robot[0, 1], "bo", ms=4)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title("(a) trajectories, Example 1 Case I")
        ax.legend(fontsize=7)
    return panel


def _error(t: np.ndarray, z: np.ndarray, B: np.ndarray, k: int, name: str,
           band: tuple[float, float]) -> Any:
    """Panel (b) / (c): ``z_i`` inside the funnel ``(-B_2i, B_1i)`` and the hard band ``H_i``."""
    def panel(ax: Any) -> None:
        ax.plot(t, z[:, k], "b-", lw=1, label=f"z_{name}")
        ax.plot(t, B[:, 2 * k], "k--", lw=0.8, label="PPF funnel")
        ax.plot(t, -B[:, 2 * k + 1], "k--", lw=0.8)
        ax.axhline(band[1], color="g", lw=0.8, label="hard band")
        ax.axhline(band[0], color="g", lw=0.8)
        ax.set_xlim(0, 5)
        ax.set_xlabel("t (s)")
        ax.set_title(f"({'b' if k == 0 else 'c'}) {'distance' if k == 0 else 'bearing'} error "
                     f"z_{name} (first 5 s)")
        ax.legend(fontsize=7)
    return panel


def _torque(t: np.ndarray, held: np.ndarray, omega: np.ndarray, k: int, name: str,
            window: tuple[float, float], label: str) -> Any:
    """Panels (d) / (e): the held (sent) and the continuous channel torque over ``window``."""
    def panel(ax: Any) -> None:
        sel = (t >= window[0]) & (t <= window[1])
        ax.plot(t[sel], omega[sel, k], color="0.6", lw=0.8, label=f"Omega_{name} (continuous law)")
        ax.step(t[sel], held[sel, k], "b-", where="post", lw=0.8, label=f"u_{name} (held, sent)")
        if window[0] == 0:
            ax.set_yscale("symlog", linthresh=100.0)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("N·m")
        ax.set_title(f"({label}) channel torque u_{name}, t in [{window[0]:g}, {window[1]:g}] s")
        ax.legend(fontsize=7)
    return panel


def _intervals(t: np.ndarray, held: np.ndarray) -> Any:
    """Panel (f): the time between successive transmissions of each channel."""
    def panel(ax: Any) -> None:
        for k, (name, c) in enumerate((("v", "tab:blue"), ("omega", "tab:orange"))):
            times = t[np.flatnonzero(np.r_[True, np.diff(held[:, k]) != 0])]
            ax.plot(times[1:], np.diff(times), ".", ms=2, color=c, label=f"u_{name}")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("inter-event interval (s)")
        ax.set_title("(f) inter-event intervals")
        ax.legend(fontsize=7)
    return panel
