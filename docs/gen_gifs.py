"""Draw the animated GIF at the top of each task page: the expert on the paper's scenario.

Each GIF is the environment's own ``rgb_array`` rendering (:mod:`mrenvs.faces.render`) of
one seeded expert episode, recorded with :func:`mrenvs.recording.rollout` and written by
:func:`mrenvs.plotting.write_animation`, every ``frame_every``-th step, so the file stays
small enough to commit (under 1.5 MB; tests/test_docs.py checks the size), at 10 frames per
second. The white margin every frame shares is cropped away. Where the renderer's camera
follows the bodies (dislodging's follows the enemy, over some 30 m), the GIF puts beside
that close-up, with its bands and funnels, an overview with a fixed camera over the whole
path and the trails from the start, so that the motion shows as motion, not only in the
tick labels.

    python -m docs.gen_gifs [TASK ...]   # from the repository root; writes docs/img/<task>_expert.gif

Needs the ``render`` extra (matplotlib, imageio).
"""

from __future__ import annotations

import argparse
import sys
from collections import deque
from pathlib import Path

import numpy as np

import mrenvs
from baselines import make_expert
from mrenvs.plotting import write_animation
from mrenvs.recording import rollout

IMG = Path(__file__).resolve().parent / "img"
#: Largest GIF a page may carry (bytes).
MAX_GIF_BYTES = 1_500_000
#: Width of the GIFs (px).
GIF_PX = 360
#: Per task: the configuration drawn and how many frames it gives. The long 1 ms tasks
#: are cut to their interesting first seconds (the transient); the others run the whole
#: paper horizon.
SETTINGS: dict[str, dict] = {
    "target_enclosing": {"config": {"scenario": "paper", "episode_time": 60.0}, "frames": 60},
    "leader_following": {"config": {"scenario": "paper", "n_agents": 3}, "frames": 60},
    "manipulator_consensus": {"config": {"scenario": "paper", "episode_time": 3.0}, "frames": 50},
    "delayed_sync": {"config": {"init_noise_deg": 0.0, "episode_time": 8.0}, "frames": 50},
    "dislodging": {"config": {"example": 1, "case": "I", "episode_time": 20.0}, "frames": 60,
                   "overview": True},
}
#: the setting of a task not listed above: its default configuration, the whole horizon
DEFAULT_SETTING: dict = {"config": {}, "frames": 50}


def setting(task: str) -> dict:
    """How the GIF of ``task`` is drawn (:data:`SETTINGS`, else :data:`DEFAULT_SETTING`)."""
    return SETTINGS.get(task, DEFAULT_SETTING)
#: Frames per second of every GIF.
GIF_FPS = 10
#: A pixel is background when all its channels are at least this (the figures are white).
WHITE = 245
#: Background kept around the cropped content (px, before resampling).
CROP_PAD = 6


def _shrink(frame: np.ndarray, size_px: int) -> np.ndarray:
    """The frame resampled to ``size_px`` wide (the renderer draws at 480 px; a GIF of that
    size is four times the bytes, and antialiased resampling keeps the labels readable)."""
    from PIL import Image

    image = Image.fromarray(np.ascontiguousarray(frame[..., :3]))
    height = round(image.height * size_px / image.width)
    return np.asarray(image.resize((size_px, height), Image.LANCZOS))


def crop_margins(frames: list[np.ndarray], pad: int = CROP_PAD) -> list[np.ndarray]:
    """``frames`` cut to the smallest box holding every frame's non-white pixels, plus
    ``pad`` px of background (one box for all, so the picture does not jump)."""
    ink = np.any(np.stack(frames)[..., :3] < WHITE, axis=(0, 3))
    rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
    if rows.size == 0:
        return frames
    top, bottom = max(rows[0] - pad, 0), min(rows[-1] + pad + 1, ink.shape[0])
    left, right = max(cols[0] - pad, 0), min(cols[-1] + pad + 1, ink.shape[1])
    return [f[top:bottom, left:right] for f in frames]


def _record(task: str, seed: int, limits: tuple | None = None) -> tuple[list[np.ndarray], tuple]:
    """The expert's frames on ``task``, and the union of the axes limits its frames drew.
    With ``limits`` ``((x0, x1), (y0, y1))`` every frame is drawn with those limits instead
    of the task's own camera, and with the trails from the episode's start."""
    drawn = setting(task)
    env = mrenvs.parallel_env(task, render_mode="rgb_array", **drawn["config"])
    every = max(1, env.max_cycles // drawn["frames"])
    task_obj = env._renderer.task
    if limits is not None:
        env._renderer.trail = deque(maxlen=None)
    task_draw = task_obj.draw
    seen: list[tuple] = []

    def draw_with_camera(ax, env_id, trail=None):
        task_draw(ax, env_id, trail)
        seen.append((ax.get_xlim(), ax.get_ylim()))
        if limits is not None:
            ax.set_xlim(*limits[0])
            ax.set_ylim(*limits[1])

    task_obj.draw = draw_with_camera
    try:
        episode = rollout(env, make_expert(env), seed=seed, frame_every=every, record_states=False)
    finally:
        del task_obj.draw
        env.close()
    xs, ys = np.array([lim[0] for lim in seen]), np.array([lim[1] for lim in seen])
    union = ((xs.min(), xs.max()), (ys.min(), ys.max()))
    return list(episode.frames), union


def _square(limits: tuple) -> tuple:
    """``limits`` widened on the shorter axis to a square (the scenes are drawn 1:1)."""
    (x0, x1), (y0, y1) = limits
    half = max(x1 - x0, y1 - y0) / 2
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    return (cx - half, cx + half), (cy - half, cy + half)


def draw(task: str, out_dir: Path = IMG, seed: int = 0) -> Path:
    """Record the expert on ``task`` and write ``<out_dir>/<task>_expert.gif``."""
    frames, union = _record(task, seed)
    if setting(task).get("overview"):
        overview, _ = _record(task, seed, limits=_square(union))
        frames = [np.concatenate([a, b], axis=1)
                  for a, b in zip(crop_margins(overview), crop_margins(frames), strict=True)]
    frames = [_shrink(f, GIF_PX * (2 if setting(task).get("overview") else 1)) for f in crop_margins(frames)]
    path = write_animation(frames, out_dir / f"{task}_expert.gif", fps=GIF_FPS)
    size = path.stat().st_size
    if size > MAX_GIF_BYTES:
        raise RuntimeError(f"{path.name} is {size} bytes, over {MAX_GIF_BYTES}: draw fewer frames")
    return path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("tasks", nargs="*", default=list(mrenvs.TASKS), help="tasks to draw (default: all)")
    p.add_argument("--out", type=Path, default=IMG, help="folder of the GIFs (default: docs/img)")
    args = p.parse_args(argv)
    for task in args.tasks:
        path = draw(task, args.out)
        print(f"{path} ({path.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
