"""Frames for ``rgb_array``/``human`` rendering, drawn by each task's ``draw`` hook.

matplotlib is imported lazily (it is only needed when something is drawn) and
always through the non-interactive Agg canvas, so rendering works headless. It comes with
the ``render`` extra: without it the faces declare no render modes (``metadata["render_modes"]``
is empty, so Gymnasium's and PettingZoo's checkers skip their render checks) and a
``render_mode`` is refused at construction, naming the extra.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from collections import deque
from typing import Any

import numpy as np

#: the render modes of every face, where matplotlib is installed
RENDER_MODES = ("human", "rgb_array")
#: how to get them
RENDER_EXTRA = 'pip install "mrenvs[render]"'


def can_render() -> bool:
    """Whether matplotlib (the ``render`` extra) can be imported; nothing is imported here."""
    try:
        return importlib.util.find_spec("matplotlib") is not None
    except (ImportError, ValueError):  # a broken install, or a finder that refuses it
        return False


def render_modes() -> list[str]:
    """The render modes that work here: both with the ``render`` extra, none without it."""
    return list(RENDER_MODES) if can_render() else []


def check_render_mode(render_mode: str | None) -> str | None:
    """``render_mode`` if it is None or a mode that works here; raises otherwise, at a face's
    construction (not at its first frame), naming the ``render`` extra where it is missing."""
    if render_mode is None:
        return None
    if render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be one of {RENDER_MODES} or None, got {render_mode!r}")
    try:  # the modules a frame needs: a missing or broken matplotlib fails here, not mid-episode
        from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: F401
        from matplotlib.figure import Figure  # noqa: F401
    except ImportError as exc:
        raise ImportError(f"render_mode={render_mode!r} needs matplotlib, which the core install "
                          f"leaves out: {RENDER_EXTRA} ({exc})") from exc
    return render_mode


def _has_display() -> bool:
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def render_frame(renderer: FrameRenderer | None, mode: str | None, fps: float) -> np.ndarray | None:
    """A face's ``render()``: ``rgb_array`` returns the frame; ``human`` shows it (where a
    display exists) and returns None; no renderer (``render_mode=None``) returns None."""
    if renderer is None:
        return None
    if mode == "rgb_array":
        return renderer.rgb_array()
    renderer.show(fps)
    return None


class FrameRenderer:
    """Draws env ``env_id`` of a task into a uint8 RGB frame; keeps short trails."""

    def __init__(self, task: Any, env_id: int = 0, size_px: int = 480, trail_len: int = 60):
        self.task = task
        self.env_id = env_id
        self.size_px = size_px
        self.trail: deque[np.ndarray] = deque(maxlen=trail_len)
        self._fig = None
        self._window = None

    def __getstate__(self) -> dict[str, Any]:
        # the figure and window are caches of drawing state, not env state: a copy of the env
        # (mrenvs.core.copies) draws its own on its first frame
        return {**self.__dict__, "_fig": None, "_window": None}

    def record(self) -> None:
        pos = self.task.positions()
        if pos is not None:
            self.trail.append(np.array(pos[self.env_id]))

    def clear(self) -> None:
        self.trail.clear()

    def _figure(self):
        if self._fig is None:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            dpi = 100
            self._fig = Figure(figsize=(self.size_px / dpi, self.size_px / dpi), dpi=dpi)
            FigureCanvasAgg(self._fig)
        return self._fig

    def rgb_array(self) -> np.ndarray:
        fig = self._figure()
        fig.clear()
        ax = fig.add_axes((0.11, 0.09, 0.86, 0.84))  # room for the axis labels (metres)
        trail = np.stack(self.trail, axis=0) if self.trail else None
        self.task.draw(ax, self.env_id, trail)
        fig.canvas.draw()
        frame = np.asarray(fig.canvas.buffer_rgba())[..., :3]
        return np.ascontiguousarray(frame, dtype=np.uint8)

    def show(self, fps: float) -> None:
        """Show the frame in a window where a display exists; headless, draw nothing."""
        if not _has_display():
            return
        import matplotlib.pyplot as plt

        frame = self.rgb_array()
        if self._window is None or not plt.fignum_exists(self._window[0].number):
            fig, ax = plt.subplots()
            ax.axis("off")
            self._window = (fig, ax.imshow(frame))
            plt.show(block=False)
        else:
            self._window[1].set_data(frame)
        self._window[0].canvas.draw_idle()
        plt.pause(1.0 / fps)

    def close(self) -> None:
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None
        self._fig = None
