"""Drawing helpers shared by the tasks: robots, trails, episode GIFs and figure pages.

One naming of robots: agent ``robot_k`` of the API (``pursuer_0`` in dislodging) is drawn in
:func:`color` ``(k)`` and labelled :func:`robot_label` ``(k)``, "robot k", counting from 0 as
the API does, in every scene, legend and grader picture (a paper's 1-based "robot k + 1" is
the same robot); the scripted or uncontrolled bodies keep their role's name ("leader",
"enemy", "target"). Policies have fixed colours
(:func:`policy_color`), the same in every figure, task and run. Scenes are drawn in metres
(:func:`set_scene`: equal aspect, cropped to what is drawn, ``x [m]`` / ``y [m]``).

matplotlib and imageio are optional (the ``render`` extra); they are imported only
when something is drawn.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
          "tab:pink", "tab:gray", "tab:olive", "tab:cyan")

#: The colour of each kind of policy (:func:`policy_kind`), fixed so that a policy looks the
#: same in every figure; kinds not listed get one of :data:`SPARE_POLICY_COLORS` by a stable
#: hash of their name (CRC-32, not Python's per-process salted ``hash``).
POLICY_COLORS: dict[str, str] = {
    "expert": "#1f77b4",         # blue
    "zero": "#7f7f7f",           # grey
    "random": "#ff7f0e",         # orange
    "ppo": "#2ca02c",            # green
    "sac": "#d62728",            # red
    "recurrent_ppo": "#9467bd",  # purple
    "td3": "#8c564b",            # brown
    "mappo": "#17becf",          # cyan
    "ippo": "#bcbd22",           # olive
    # the zoo's methods (zoo:TASK/METHOD): each algorithm's colour, the residual PPO its own
    "ppo_shared": "#2ca02c",
    "ppo_residual": "#98df8a",   # light green: PPO correcting the expert
    "recurrent_ppo_shared": "#9467bd",
    "mappo_shared": "#17becf",
    "ippo_shared": "#bcbd22",
    "masac_shared": "#e377c2",   # pink
}
SPARE_POLICY_COLORS = ("#393b79", "#637939", "#8c6d31", "#843c39", "#7b4173")


def color(k: int) -> str:
    """The colour of robot (or series) ``k``, cycling through :data:`COLORS`."""
    return COLORS[k % len(COLORS)]


def robot_label(k: int) -> str:
    """The label of agent ``robot_k`` (0-based, as in the API) in every picture: ``"robot {k}"``."""
    return f"robot {k}"


def policy_kind(spec: str) -> str:
    """The kind of a benchmark policy spec: ``expert[:opts]`` -> ``expert``, ``ppo:RUN`` ->
    ``ppo``, ``zoo:TASK/METHOD[/seed_K]`` -> ``METHOD``, ``zero``, ``random``, or the policy spec as given."""
    head, _, rest = spec.partition(":")
    if head == "zoo" and rest:
        parts = rest.split("/")
        return parts[1] if len(parts) > 1 else parts[0]
    return head


def policy_color(spec: str) -> str:
    """The fixed colour of a policy (by its :func:`policy_kind`), the same in every run."""
    kind = policy_kind(spec)
    if kind in POLICY_COLORS:
        return POLICY_COLORS[kind]
    return SPARE_POLICY_COLORS[zlib.crc32(kind.encode()) % len(SPARE_POLICY_COLORS)]


#: line styles of an expert's variants (``expert:KEY=VALUE``), which keep the expert's colour
VARIANT_LINESTYLES = ("--", ":", "-.", (0, (5, 1, 1, 1)))


def policy_linestyle(spec: str) -> Any:
    """The line style of a policy: solid, or for a variant of the expert (``expert:...``) one of
    :data:`VARIANT_LINESTYLES` by a stable hash of the spec, so that variants drawn in the
    expert's colour stay apart."""
    if policy_kind(spec) == "expert" and ":" in spec:
        return VARIANT_LINESTYLES[zlib.crc32(spec.encode()) % len(VARIANT_LINESTYLES)]
    return "-"


def set_scene(ax: Any, points: np.ndarray, margin: float = 0.3, min_half: float = 0.5,
              step: float = 0.1) -> None:
    """Crop ``ax`` to a square around ``points`` (``(..., 2)``, metres; non-finite rows ignored)
    plus ``margin``, at least ``2 min_half`` wide, its half-width rounded up to ``step`` (so an
    animation's limits change in steps, not every frame); equal aspect, axes labelled in metres."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    pts = pts[np.isfinite(pts).all(axis=1)]
    if len(pts) == 0:
        pts = np.zeros((1, 2))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    half = max(min_half, 0.5 * float((hi - lo).max()) + margin)
    half = step * np.ceil(half / step)
    centre = step * np.round(centre / step)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]", fontsize=8)
    ax.set_ylabel("y [m]", fontsize=8)
    ax.tick_params(labelsize=7)


def draw_unicycles(ax: Any, poses: np.ndarray, trail: np.ndarray | None = None,
                   size: float = 0.35, labels: Sequence[str] | None = None,
                   colors: Sequence[str] | None = None) -> None:
    """Robots as heading triangles ``poses (N, 3)``; ``trail (T, N, 2)`` as fading lines;
    body ``k`` in ``colors[k]`` (default :func:`color` ``(k)``), labelled ``labels[k]``."""
    from matplotlib.patches import Polygon

    for k, (x, y, th) in enumerate(poses):
        col = colors[k] if colors is not None else color(k)
        c, s = np.cos(th), np.sin(th)
        tip = (x + size * c, y + size * s)
        left = (x - 0.6 * size * c - 0.5 * size * s, y - 0.6 * size * s + 0.5 * size * c)
        right = (x - 0.6 * size * c + 0.5 * size * s, y - 0.6 * size * s - 0.5 * size * c)
        ax.add_patch(Polygon([tip, left, right], closed=True, color=col))
        if trail is not None and len(trail) > 1:
            ax.plot(trail[:, k, 0], trail[:, k, 1], color=col, lw=1, alpha=0.6)
        if labels is not None:
            ax.annotate(labels[k], (x, y), fontsize=7, xytext=(4, 4), textcoords="offset points")


def write_animation(frames: Sequence[np.ndarray], path: str | Path, fps: int = 20) -> Path:
    """Write uint8 RGB frames to a GIF (or MP4 when imageio-ffmpeg is installed), ``fps``
    frames per second. A GIF stores each frame's delay in hundredths of a second, so an
    ``fps`` that does not divide 100 is rounded to the nearest 10 ms per frame."""
    import imageio.v2 as imageio

    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        # imageio's pillow plugin reads a GIF's ``duration`` in milliseconds per frame.
        imageio.mimsave(path, list(frames), duration=1000.0 / fps, loop=0)
    else:
        imageio.mimsave(path, list(frames), fps=fps)
    return path


def figure_page(panels: Sequence[Callable[[Any], None]], path: str | Path,
                ncols: int = 2, panel_size: tuple[float, float] = (5.0, 3.6),
                title: str | None = None) -> Path:
    """Lay out ``panels`` (each draws on one axes) on a page, under ``title`` if given, and
    save it as PNG."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    nrows = int(np.ceil(len(panels) / ncols))
    fig = Figure(figsize=(panel_size[0] * ncols, panel_size[1] * nrows), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax, panel in zip(axes, panels):
        panel(ax)
    for ax in axes[len(panels):]:
        ax.axis("off")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def ring_bases(n_arms: int, reach: float) -> np.ndarray:
    """Where manipulator_consensus draws the leader's and the followers' bases, ``(n_arms, 2)``
    (m): the leader at the origin, the followers on a ring around it, clockwise from the upper
    left, far enough apart that no two reach discs overlap (a square scene: the frame is
    square)."""
    n = n_arms - 1
    if n < 1:
        return np.zeros((n_arms, 2))
    radius = 2.1 * reach if n == 1 else max(2.1 * reach, 1.05 * reach / np.sin(np.pi / n))
    angles = np.deg2rad(135.0) - 2.0 * np.pi * np.arange(n) / n
    ring = radius * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    return np.vstack([np.zeros((1, 2)), ring])
