"""manipulator_consensus's scene: the leader arm and the followers on their drawn bases."""

from __future__ import annotations

from typing import Any

import numpy as np


def draw_arms(ax: Any, pts: np.ndarray, bases: np.ndarray, reach: float, trail: np.ndarray | None) -> None:
    """Draw the arms' joint points ``pts`` ``(N+1, 3, 2)`` (row 0 the leader) on their drawn
    ``bases`` ``(N+1, 2)``, the leader's pose as a ghost on every follower's base, and the
    tip trails; the scene spans at least one ``reach`` around the leader."""
    from ..plotting import color, robot_label, set_scene

    leader = pts[0]
    for k, arm in enumerate(pts):
        base = bases[k]
        if k > 0:  # the leader's pose on the follower's base: where it should be
            ghost = leader - bases[0] + base
            ax.plot(ghost[:, 0], ghost[:, 1], color="0.6", ls="--", lw=1.5)
        c = "k" if k == 0 else color(k - 1)
        ax.plot(arm[:, 0], arm[:, 1], "-o", color=c, lw=3, ms=4)
        ax.plot(*base, "s", color="0.3", ms=7)
        label = "leader" if k == 0 else robot_label(k - 1)
        ax.text(base[0], base[1] - 0.3, label, ha="center", va="top", fontsize=7,
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.7})
        if trail is not None and len(trail) > 1:
            ax.plot(trail[:, k, 0], trail[:, k, 1], color=c, lw=0.8, alpha=0.5)
    # the scene: the arms, the leader's ghosts, the trails (at least one reach around the leader)
    scene = [pts, leader[None] - bases[0] + bases[1:, None, :], bases[:1] + reach, bases[:1] - reach]
    if trail is not None:
        scene.append(trail)
    set_scene(ax, np.concatenate([np.reshape(a, (-1, 2)) for a in scene]), margin=0.6, step=0.5)
