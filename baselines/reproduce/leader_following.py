"""leader_following: what an expert run records, and the paper's figures (Figs. 2-4).

``record`` gives, per recorded instant ``t_j``: ``X`` ``(E, N, 3)`` the current error
(eq. 9), ``U`` ``(E, N, 2)`` the deviation held over the step that ended at ``t_j``
(``U[0] = 0``: nothing held yet), ``fresh`` ``(E, N)`` the
sampling instants, ``leader`` ``(E, 3)`` and ``pose`` ``(E, N, 3)``::

    from baselines.reproduce import run_expert
    run = run_expert("leader_following", {"sampling": "random"}, record=True)
    run.trace["X"].shape, run.summaries[0]["formation_error_at"]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mrenvs.tasks.leader_following import LeaderFollowingConfig

from . import run_expert

#: The paper's scenario of Figs. 2-4 (docs/tasks/leader_following.md, "The paper's case"): one follower,
#: periodic 0.8 s sampling.
PAPER_SCENARIO: dict[str, Any] = {"scenario": "paper", "n_agents": 1, "sampling": "periodic",
                                  "episode_time": 60.0}
#: The off-paper formation figure: three followers, random sampling (docs/tasks/leader_following.md, "What
#: the expert achieves").
FORMATION_SCENARIO: dict[str, Any] = {"n_agents": 3, "sampling": "random", "episode_time": 150.0}
ERROR_NAMES = ("x_e - l_x [m]", "y_e - l_y [m]", "theta_e - l_theta [rad]")


def record(task: Any, expert: Any) -> dict[str, np.ndarray]:
    """The per-instant arrays of the figures and the reproduction tests (see the module docs)."""
    return {"X": task.X, "U": task.hold.value, "fresh": task.clock.fresh,
            "leader": task.x["leader"], "pose": task.x["pose"]}


def draw_paper_figures(out_dir: Path, **config: Any) -> list[Path]:
    """Run the expert on the paper scenario and write the paper's figures as PNG.

    ``leader_following_error.png`` (Fig. 2, error response, with ``||X||`` on a log
    scale), ``leader_following_inputs.png`` (Fig. 3, held inputs with their bounds),
    ``leader_following_positions.png`` (Fig. 4, positions at ``t = 0, 10, 50 s``), and
    ``leader_following_formation.png`` (off-paper: three followers, docs/tasks/leader_following.md, "What the
    expert achieves", with and
    without feed-forward). ``config`` overrides the paper scenario (one follower,
    periodic 0.8 s sampling, 60 s); an ``episode_time`` also shortens the formation runs
    (150 s).
    """
    from mrenvs.plotting import figure_page

    out = Path(out_dir)
    cfg = PAPER_SCENARIO | config
    trace = run_expert("leader_following", cfg, record=True).trace
    u_max = np.array(LeaderFollowingConfig.from_kwargs(**cfg).input_box)
    error, inputs, positions = _paper_panels(trace, u_max)
    pages = [
        figure_page(error, out / "leader_following_error.png"),
        figure_page(inputs, out / "leader_following_inputs.png"),
        figure_page(positions, out / "leader_following_positions.png", ncols=3, panel_size=(3.6, 3.6)),
    ]
    formation = FORMATION_SCENARIO | {k: v for k, v in config.items() if k == "episode_time"}
    runs = {ff: run_expert("leader_following", formation | {"feedforward": ff}, record=True).trace
            for ff in (True, False)}
    pages.append(figure_page(_formation_panels(runs), out / "leader_following_formation.png"))
    return pages


def _paper_panels(trace: dict[str, np.ndarray], u_max: np.ndarray) -> tuple[list, list, list]:
    """The panels of Figs. 2, 3 and 4 from the trace of env 0."""
    from mrenvs.plotting import color, draw_unicycles

    t, X, fresh = trace["t"][:, 0], trace["X"][:, 0], trace["fresh"][:, 0]
    U = np.concatenate([trace["U"][1:, 0], trace["U"][-1:, 0]])  # U[i]: held over [t_i, t_i+1)
    lead, pose = trace["leader"][:, 0], trace["pose"][:, 0]
    n = X.shape[1]

    def error_panel(j: int):
        def panel(ax):
            for k in range(n):
                ax.plot(t, X[:, k, j], color=color(k), lw=1.2, label=f"follower {k}")
            ax.axhline(0.0, color="k", lw=0.5)
            ax.set_xlabel("t [s]")
            ax.set_ylabel(ERROR_NAMES[j])
            ax.set_title(f"error {ERROR_NAMES[j].split(' [')[0]} (Fig. 2)", fontsize=9)
        return panel

    def norm_panel(ax):
        for k in range(n):
            ax.semilogy(t, np.maximum(np.linalg.norm(X[:, k], axis=-1), 1e-16), color=color(k), lw=1.2)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("||X|| ")
        ax.set_title("||X_1(t)|| (log scale)", fontsize=9)

    def input_panel(j: int):
        def panel(ax):
            for k in range(n):
                ax.step(t, U[:, k, j], where="post", color=color(k), lw=1.2)
            for s in (-1, 1):
                ax.axhline(s * u_max[j], color="r", ls="--", lw=0.8)
            ax.set_xlabel("t [s]")
            ax.set_ylabel(("v - v_hat [m/s]", "w - w_hat [rad/s]")[j])
            ax.set_title(f"held input U_{j + 1} with bounds (Fig. 3)", fontsize=9)
            ax.set_ylim(-1.3 * u_max[j], 1.3 * u_max[j])
        return panel

    def zoom_panel(ax):
        sel = t <= 10.0
        for j in range(2):
            ax.step(t[sel], U[sel, 0, j], where="post", lw=1.2, label=("U_1", "U_2")[j])
        ax.axhline(u_max[0], color="r", ls="--", lw=0.8)
        ax.axhline(-u_max[0], color="r", ls="--", lw=0.8)
        ax.plot(t[sel][fresh[sel, 0]], np.zeros(int(fresh[sel, 0].sum())), "k|", label="sampling instants")
        ax.set_xlabel("t [s]")
        ax.set_title("first 10 s: zero-order hold", fontsize=9)
        ax.legend(fontsize=7)

    def snapshot(ts: float):
        def panel(ax):
            i = int(np.argmin(np.abs(t - ts)))
            ax.plot(lead[: i + 1, 0], lead[: i + 1, 1], color="k", lw=0.8)
            poses = np.vstack([lead[i][None], pose[i]])
            trail = np.concatenate([lead[: i + 1, None, :2], pose[: i + 1, :, :2]], axis=1)
            draw_unicycles(ax, poses, trail, size=0.12, labels=["r"] + [str(k + 1) for k in range(n)])
            ax.set_xlim(-1.6, 1.6)
            ax.set_ylim(-1.2, 2.2)
            ax.set_aspect("equal")
            ax.set_title(f"t = {ts:g} s (Fig. 4)", fontsize=9)
        return panel

    return ([error_panel(0), error_panel(1), error_panel(2), norm_panel],
            [input_panel(0), input_panel(1), zoom_panel],
            [snapshot(0.0), snapshot(10.0), snapshot(50.0)])


def _formation_panels(runs: dict[bool, dict[str, np.ndarray]]) -> list:
    """``||X_i||`` with and without feed-forward, and the trajectories with it."""
    from mrenvs.plotting import color, draw_unicycles

    def formation_norm(ff: bool):
        def panel(ax):
            r = runs[ff]
            for k in range(r["X"].shape[2]):
                ax.semilogy(r["t"][:, 0], np.maximum(np.linalg.norm(r["X"][:, 0, k], axis=-1), 1e-16),
                            color=color(k), lw=1.2, label=f"follower {k}")
            ax.set_xlabel("t [s]")
            ax.set_ylabel("||X_i||")
            ax.set_title(f"three followers, random h, feedforward={ff}", fontsize=9)
            ax.legend(fontsize=7)
        return panel

    def formation_xy(ax):
        r = runs[True]
        lead, pose = r["leader"][:, 0], r["pose"][:, 0]
        trail = np.concatenate([lead[:, None, :2], pose[..., :2]], axis=1)
        draw_unicycles(ax, np.vstack([lead[-1][None], pose[-1]]), trail, size=0.12,
                       labels=["r"] + [str(k + 1) for k in range(pose.shape[1])])
        ax.set_aspect("equal")
        ax.set_title(f"trajectories, feedforward=True, t = 0..{r['t'][-1, 0]:g} s", fontsize=9)

    return [formation_norm(True), formation_norm(False), formation_xy]
