"""Draw the animated GIF at the top of each task page: the expert on the paper's scenario.

Each GIF is the environment's own ``rgb_array`` rendering (:mod:`mrenvs.core.render`) of
one seeded expert episode, recorded with :func:`mrenvs.recording.rollout` and written by
:func:`mrenvs.plotting.write_animation`, every ``frame_every``-th step, so the file stays
small enough to commit (under 1.5 MB; tests/test_docs.py checks the size).

    python -m docs.gen_gifs [TASK ...]   # from the repository root; writes docs/img/<task>_expert.gif

Needs the ``render`` extra (matplotlib, imageio).
"""

from __future__ import annotations

import argparse
import sys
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
    "manipulator_consensus": {"config": {"episode_time": 3.0}, "frames": 50},
    "delayed_sync": {"config": {"episode_time": 8.0}, "frames": 50},
    "dislodging": {"config": {"example": 1, "case": "I", "episode_time": 20.0}, "frames": 60},
}


def _shrink(frame: np.ndarray, size_px: int) -> np.ndarray:
    """The frame resampled to ``size_px`` wide (the renderer draws at 480 px; a GIF of that
    size is four times the bytes, and antialiased resampling keeps the labels readable)."""
    from PIL import Image

    image = Image.fromarray(np.ascontiguousarray(frame[..., :3]))
    height = round(image.height * size_px / image.width)
    return np.asarray(image.resize((size_px, height), Image.LANCZOS))


def draw(task: str, out_dir: Path = IMG, seed: int = 0) -> Path:
    """Record the expert on ``task`` and write ``<out_dir>/<task>_expert.gif``."""
    setting = SETTINGS[task]
    env = mrenvs.parallel_env(task, render_mode="rgb_array", **setting["config"])
    every = max(1, env.max_cycles // setting["frames"])
    episode = rollout(env, make_expert(env), seed=seed, frame_every=every, record_states=False)
    env.close()
    frames = [_shrink(f, GIF_PX) for f in episode.frames]
    path = write_animation(frames, out_dir / f"{task}_expert.gif", fps=10)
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
