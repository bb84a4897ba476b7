"""dislodging's scene: the pursuer, the enemy, the hard band and the PPF funnel around the enemy."""

from __future__ import annotations

from typing import Any

import numpy as np

from .dislodging_scenario import BAND


def draw_scene(ax: Any, r: np.ndarray, d: np.ndarray, funnel: np.ndarray, t: float, e_v: float,
               e_omega: float, trail: np.ndarray | None) -> None:
    """Draw the robot ``r`` ``(5,)`` and the enemy ``d`` ``(3,)``, the hard band ``H`` and the
    funnel ``(B_1v, B_2v, B_1w, B_2w)`` as the robot positions they admit around the enemy,
    and the trails; the title gives ``t``, ``e_v`` and ``e_omega``."""
    from matplotlib.patches import Circle, Wedge

    from ..plotting import color, draw_unicycles, robot_label, set_scene

    phi = float(r[2])
    # admissible robot positions relative to the enemy: distance in (E2v, E1v), bearing in
    # (E2w, E1w) seen from the robot, i.e. the robot lies at angle phi + e_w + pi from the enemy
    a0 = np.rad2deg(phi + np.pi + BAND["E2w"])
    a1 = np.rad2deg(phi + np.pi + BAND["E1w"])
    ax.add_patch(Circle((d[0], d[1]), BAND["E1v"], fill=False, ls="--", color="0.6", lw=0.8))
    ax.add_patch(Circle((d[0], d[1]), BAND["E2v"], fill=False, ls="--", color="0.6", lw=0.8))
    ax.add_patch(Wedge((d[0], d[1]), BAND["E1v"], a0, a1, width=BAND["E1v"] - BAND["E2v"],
                       color="tab:green", alpha=0.45, label="hard band"))
    B = funnel
    ax.add_patch(Wedge((d[0], d[1]), BAND["Ebar_v"] + B[0],
                       np.rad2deg(phi + np.pi - B[3]), np.rad2deg(phi + np.pi + B[2]),
                       width=B[0] + B[1], color="tab:blue", alpha=0.12, label="PPF funnel"))
    poses = np.stack([r[:3], d])
    draw_unicycles(ax, poses, trail, size=0.18, labels=[f"{robot_label(0)} (pursuer)", "enemy"],
                   colors=[color(0), "tab:red"])
    ax.legend(fontsize=7, loc="upper right")
    # the scene: both bodies, their trails and the outer band circle around the enemy
    outer = max(BAND["E1v"], BAND["Ebar_v"] + B[0])
    scene = [poses[:, :2], d[:2] + outer * np.array([[-1.0, -1.0], [1.0, 1.0]])]
    if trail is not None:
        scene.append(trail)
    set_scene(ax, np.concatenate([np.reshape(a, (-1, 2)) for a in scene]), margin=0.5, min_half=2.0,
              step=0.5)
    ax.set_title(f"dislodging  t = {t:.2f} s  e_v = {e_v:.3f} m  e_w = {e_omega:.3f} rad", fontsize=8)


__all__ = ["draw_scene"]
