"""What the consensus figure needs, and the figure (a real task: ``baselines/reproduce/<task>.py``).

``record`` keeps, per instant, the states and the disagreement; ``draw_paper_figures``
runs the expert with the generic driver :func:`baselines.reproduce.run_expert` and draws the
disagreement against the bound ``exp(-k lambda_2 t) delta(0)`` of (3) and the trajectories.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from mrenvs.tasks.consensus import Consensus  # imported by the package (examples/new_task/__init__.py)

from baselines.reproduce import run_expert
from mrenvs.plotting import color, figure_page


def record(task: Consensus, expert: Any) -> dict[str, np.ndarray]:
    """Per-env arrays at the current instant: ``position`` ``(E, N, d)`` and the
    ``disagreement`` ``(E,)`` (the generic driver adds ``t`` and stacks the instants)."""
    return {"position": task.x["position"], "disagreement": task.disagreement}


def draw_paper_figures(out_dir: Path, **config: Any) -> list[Path]:
    """Run the expert (``config`` overrides the defaults, e.g. ``u_max``) and write
    ``consensus_disagreement.png`` into ``out_dir``; returns its path."""
    run = run_expert("consensus", config, record=True)
    t, delta, x = run.trace["t"][:, 0], run.trace["disagreement"][:, 0], run.trace["position"][:, 0]
    p = run.sim.task.params
    bound = np.exp(-p.gain * p.lambda_2 * t) * delta[0]

    def disagreement(ax: Any) -> None:
        ax.semilogy(t, delta, label="delta(t)")
        ax.semilogy(t, bound, "k--", lw=0.8, label="exp(-k lambda_2 t) delta(0), (3)")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("disagreement [m]")
        ax.legend(fontsize=7)

    def trajectories(ax: Any) -> None:
        for i in range(x.shape[1]):
            ax.plot(t, x[:, i, 0], color=color(i), lw=1, label=f"agent {i}")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("x_i (first coordinate) [m]")
        ax.legend(fontsize=6, ncol=2)

    return [figure_page([disagreement, trajectories], Path(out_dir) / "consensus_disagreement.png")]
