"""Drawing helpers shared by the tasks: robots, trails, episode GIFs and figure pages.

matplotlib and imageio are optional (the ``render`` extra); they are imported only
when something is drawn.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
          "tab:pink", "tab:gray", "tab:olive", "tab:cyan")


def color(k: int) -> str:
    return COLORS[k % len(COLORS)]


def draw_unicycles(ax: Any, poses: np.ndarray, trail: np.ndarray | None = None,
                   size: float = 0.35, labels: Sequence[str] | None = None) -> None:
    """Robots as heading triangles ``poses (N, 3)``; ``trail (T, N, 2)`` as fading lines."""
    from matplotlib.patches import Polygon

    for k, (x, y, th) in enumerate(poses):
        c, s = np.cos(th), np.sin(th)
        tip = (x + size * c, y + size * s)
        left = (x - 0.6 * size * c - 0.5 * size * s, y - 0.6 * size * s + 0.5 * size * c)
        right = (x - 0.6 * size * c + 0.5 * size * s, y - 0.6 * size * s - 0.5 * size * c)
        ax.add_patch(Polygon([tip, left, right], closed=True, color=color(k)))
        if trail is not None and len(trail) > 1:
            ax.plot(trail[:, k, 0], trail[:, k, 1], color=color(k), lw=1, alpha=0.6)
        if labels is not None:
            ax.annotate(labels[k], (x, y), fontsize=7, xytext=(4, 4), textcoords="offset points")


def write_animation(frames: Sequence[np.ndarray], path: str | Path, fps: int = 20) -> Path:
    """Write uint8 RGB frames to a GIF (or MP4 when imageio-ffmpeg is installed)."""
    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".gif":
        imageio.mimsave(path, list(frames), duration=1.0 / fps, loop=0)
    else:
        imageio.mimsave(path, list(frames), fps=fps)
    return path


def figure_page(panels: Sequence[Callable[[Any], None]], path: str | Path,
                ncols: int = 2, panel_size: tuple[float, float] = (5.0, 3.6)) -> Path:
    """Lay out ``panels`` (each draws on one axes) on a page and save it as PNG."""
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
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path
