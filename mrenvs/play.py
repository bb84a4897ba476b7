"""Interactive viewer: watch a task live, switch policies, perturb the system.

    python -m mrenvs.play TASK [--policy expert|zero|random|ppo:RUN] [--config KEY=VALUE ...]

Keys: ``1`` expert, ``2`` zero, ``3`` random, ``4`` the ``--checkpoint`` policy;
``p`` push a robot, ``d`` add a disturbance, ``c`` cut a link (where the task
supports it); ``space`` pause; ``r`` reset; ``q`` quit.

Headless (no display, or ``--headless``): runs ``--frames`` frames on matplotlib's
Agg canvas, applies ``--keys`` (e.g. ``"p@10,2@20"``: key ``p`` at frame 10) and
writes the frames to ``--out`` (GIF) if given.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

import mrenvs
from mrenvs.core.parallel import public_info
from mrenvs.core.render import FrameRenderer, _has_display
from mrenvs.core.sim import BatchedSim

POLICY_KEYS = {"1": "expert", "2": "zero", "3": "random"}
PERTURB_KEYS = {"p": "push", "d": "disturbance", "c": "cut_link"}


class Viewer:
    """One env of a task, a switchable policy, perturbations, frames."""

    def __init__(self, task: str, policy: str = "expert", checkpoint: str | None = None,
                 steps_per_frame: int | None = None, seed: int = 0, **config: Any) -> None:
        task_cls = mrenvs.task_module(task).Task
        self.sim = BatchedSim(task_cls, task_cls.Config.from_kwargs(**config), num_envs=1)
        self.task = self.sim.task
        self.public = public_info(self.task)
        self.checkpoint = checkpoint
        self.rng = np.random.default_rng(seed)
        self.seed = seed
        # about 20 frames per simulated second
        self.steps_per_frame = steps_per_frame or max(1, int(round(0.05 / self.task.dt)))
        self.renderer = FrameRenderer(self.task)
        self.messages: list[str] = []
        self.paused = False
        self.reset()
        self.set_policy(policy)

    def reset(self) -> None:
        self.obs = self.sim.reset(seed=self.seed)
        self.renderer.clear()
        self.renderer.record()
        if hasattr(self, "policy") and hasattr(self.policy, "reset"):
            self.policy.reset()

    def set_policy(self, spec: str) -> None:
        from agents.benchmark import make_batch_policy

        self.policy = make_batch_policy(spec, self.public, 1, seed=self.seed)
        self.policy_name = spec
        self.messages.append(f"policy: {spec}")

    def key(self, key: str) -> None:
        if key in POLICY_KEYS:
            self.set_policy(POLICY_KEYS[key])
        elif key == "4" and self.checkpoint:
            self.set_policy(self.checkpoint)
        elif key in PERTURB_KEYS:
            try:
                self.messages.append(self.task.perturb(PERTURB_KEYS[key], 0, self.rng))
            except NotImplementedError as err:
                self.messages.append(str(err))
        elif key == " ":
            self.paused = not self.paused
        elif key == "r":
            self.reset()

    def advance(self) -> None:
        if self.paused:
            return
        for _ in range(self.steps_per_frame):
            self.obs, _, term, trunc = self.sim.step(np.asarray(self.policy.act(self.obs), float))
            if term.any() or trunc.all():
                self.messages.append(f"episode ended at t = {self.task.t[0]:.2f} s; reset")
                self.reset()
                break
        self.renderer.record()

    def frame(self) -> np.ndarray:
        return self.renderer.rgb_array()


def run_headless(viewer: Viewer, frames: int, keys: dict[int, str], out: str | None) -> list[np.ndarray]:
    images = []
    for k in range(frames):
        if k in keys:
            for ch in keys[k]:
                viewer.key(ch)
        viewer.advance()
        images.append(viewer.frame())
    if out:
        from mrenvs.plotting import write_animation

        write_animation(images, out)
    return images


def run_window(viewer: Viewer) -> None:  # pragma: no cover - needs a display
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 6))
    ax.axis("off")
    image = ax.imshow(viewer.frame())
    text = fig.text(0.01, 0.01, "", fontsize=8)
    fig.canvas.mpl_connect("key_press_event", lambda ev: ev.key and viewer.key(ev.key))
    plt.show(block=False)
    while plt.fignum_exists(fig.number):
        viewer.advance()
        image.set_data(viewer.frame())
        text.set_text(f"{viewer.policy_name} | " + (viewer.messages[-1] if viewer.messages else ""))
        fig.canvas.draw_idle()
        plt.pause(0.001)


def parse_keys(text: str) -> dict[int, str]:
    out: dict[int, str] = {}
    for item in filter(None, text.split(",")):
        key, _, frame = item.partition("@")
        out[int(frame)] = out.get(int(frame), "") + key
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m mrenvs.play", description=__doc__.split("\n\n")[0])
    p.add_argument("task", choices=mrenvs.TASKS)
    p.add_argument("--policy", default="expert")
    p.add_argument("--checkpoint", default=None, help="a learned policy for key 4 (ppo:RUN)")
    p.add_argument("--config", action="append", default=[], help="KEY=VALUE task configuration")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--headless", action="store_true")
    p.add_argument("--frames", type=int, default=100)
    p.add_argument("--keys", default="", help='headless key presses, e.g. "p@10,2@20"')
    p.add_argument("--out", default=None, help="headless: write the frames to this GIF")
    args = p.parse_args(argv)
    config = {}
    for kv in args.config:
        key, _, value = kv.partition("=")
        try:
            config[key] = json.loads(value)
        except json.JSONDecodeError:
            config[key] = value
    viewer = Viewer(args.task, args.policy, args.checkpoint, seed=args.seed, **config)
    if args.headless or not _has_display():
        run_headless(viewer, args.frames, parse_keys(args.keys), args.out)
        for m in viewer.messages:
            print(m)
    else:
        run_window(viewer)


if __name__ == "__main__":
    main()
