"""Drawing delayed_sync: the arms, the desired circle and the end-effector trails."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: Trail sampling period (s): a picture needs no finer path.
TRAIL_PERIOD = 0.01


class EndEffectorTrail:
    """The end-effector path of every env, one sample per ``TRAIL_PERIOD``, for frames.

    Kept in float32: at 8192 envs and 20 s float64 paths alone would take 790 MiB.
    """

    def __init__(self, num_envs: int, n_agents: int, dt: float, horizon: float) -> None:
        self.every = max(1, int(round(TRAIL_PERIOD / dt)))  # control periods per sample
        self.length = int(math.ceil(horizon / (self.every * dt))) + 2
        self.points = np.zeros((num_envs, self.length, n_agents, 2), dtype=np.float32)
        self.count = np.zeros(num_envs, dtype=np.int64)
        self.ticks = np.zeros(num_envs, dtype=np.int64)  # control periods since reset

    def reset(self, env_ids: np.ndarray, x_ee: np.ndarray) -> None:
        """Start the rows ``env_ids`` at the current end-effector positions ``x_ee`` ``(E, N, 2)``."""
        self.ticks[env_ids] = 0
        self.points[env_ids, 0] = x_ee[env_ids]
        self.count[env_ids] = 1

    def tick(self, x_ee: np.ndarray) -> None:
        """One control period has passed: sample the envs whose sampling instant it is."""
        self.ticks += 1
        due = (self.ticks % self.every) == 0
        if due.any():
            idx = np.flatnonzero(due)
            slot = np.minimum(self.count[idx], self.length - 1)
            self.points[idx, slot] = x_ee[idx]
            self.count[idx] += 1

    def path(self, env_id: int) -> np.ndarray:
        """The samples of env ``env_id`` so far, ``(T, N, 2)``."""
        return self.points[env_id, :int(min(self.count[env_id], self.length))]


def joint_points(q: np.ndarray, lengths: np.ndarray, bases: np.ndarray) -> np.ndarray:
    """Base, joints and EE of every arm, ``(..., N, 4, 2)``, from ``q`` ``(..., N, 3)``."""
    phi = np.cumsum(q, axis=-1)
    seg = lengths[..., None] * np.stack([np.cos(phi), np.sin(phi)], axis=-1)
    pts = np.cumsum(seg, axis=-2) + bases[:, None, :]
    base = np.broadcast_to(bases[:, None, :], pts[..., :1, :].shape)
    return np.concatenate([base, pts], axis=-2)


def draw_circle(ax: Any, center: np.ndarray, radius: float) -> None:
    """The desired circle, dashed."""
    from matplotlib.patches import Circle

    ax.add_patch(Circle(tuple(center), radius, fill=False, linestyle="--", color="0.4"))


def draw_arms(ax: Any, task: Any, env_id: int) -> None:
    """Env ``env_id`` of a :class:`~mrenvs.tasks.delayed_sync.DelayedSync` task: the circle,
    each arm with its trail, the bases and the desired point."""
    from ..plotting import color, robot_label, set_scene

    r = task.config.radius
    draw_circle(ax, task.center, r)
    path = task.trail.path(env_id)
    pts = joint_points(task.q[env_id], task.lengths, task.bases)
    for k in range(task.n_agents):
        col = color(k)
        if len(path) > 1:
            ax.plot(path[:, k, 0], path[:, k, 1], color=col, lw=1, alpha=0.7)
        ax.plot(pts[k, :, 0], pts[k, :, 1], "-o", color=col, lw=3, ms=3, label=robot_label(k))
        ax.plot(*task.bases[k], marker="s", color="k", ms=6)
    ax.plot(*task.xd[env_id], marker="*", color="k", ms=10, ls="none", label="desired point")
    ax.legend(fontsize=7, loc="upper right")
    # the scene: the bases, the circle and where the arms are (a stretched arm reaches out of both)
    scene = [task.bases, task.center + r * np.array([[-1.0, -1.0], [1.0, 1.0]]), pts[:, :, :]]
    set_scene(ax, np.concatenate([np.reshape(a, (-1, 2)) for a in scene]), margin=0.08, step=0.05)
    ax.set_title(f"delayed sync  t = {task.t[env_id]:.2f} s")
