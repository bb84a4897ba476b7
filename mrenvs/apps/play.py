"""Interactive viewer: watch a task live, switch policies, perturb the system.

    python -m mrenvs.apps.play TASK [--policy expert|zero|random|ppo:RUN] [--config KEY=VALUE ...]
                               [--speed 1.0]

Keys (listed in the window too): ``1`` expert, ``2`` zero, ``3`` random, ``4`` the
``--checkpoint`` policy; ``p`` push a robot, ``d`` add a disturbance, ``c`` cut a link
(where the task supports it); ``space`` pause, ``n`` one step while paused; ``+``/``-``
twice/half the speed; ``r`` reset; ``q`` quit. matplotlib's own key bindings (``p`` pan,
``c`` back, ``r`` home, ``s`` save, ...) are switched off in the viewer's window, so a
key does one thing only.

The window runs in real time by default (``--speed`` is the target factor of real
time): each frame advances the simulation by the wall-clock time since the last one,
so rendering fewer frames per second keeps the simulated time on pace, and the achieved
factor is shown on screen. A simulation slower than real time shows the factor it does
reach.

Headless (no display, or ``--headless``): runs ``--frames`` frames of a fixed number of
steps on matplotlib's Agg canvas, applies ``--keys`` (e.g. ``"p@10,2@20"``: key ``p`` at
frame 10) and writes the frames to ``--out`` (GIF) if given; ``--screenshot PNG`` saves
the window's picture (the frame, the keys legend and the status line) at the end.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import deque
from typing import Any

import numpy as np

import mrenvs
from mrenvs.core.sim import BatchedSim
from mrenvs.faces.parallel import public_info
from mrenvs.faces.policies import make_policy
from mrenvs.faces.render import FrameRenderer, _has_display

POLICY_KEYS = {"1": "expert", "2": "zero", "3": "random"}
PERTURB_KEYS = {"p": "push", "d": "disturbance", "c": "cut_link"}
PAUSE_KEYS = (" ", "space")
STEP_KEY, FASTER_KEYS, SLOWER_KEYS, RESET_KEY, QUIT_KEY = "n", ("+", "="), ("-",), "r", "q"
#: what the window's legend lists, in order
KEY_LEGEND = (
    ("1 2 3", "policy expert/zero/random"),
    ("4", "policy --checkpoint"),
    ("p", "push a robot"),
    ("d", "add a disturbance"),
    ("c", "cut a link"),
    ("space", "pause / resume"),
    ("n", "one step (paused)"),
    ("+ / -", "speed x2 / x0.5"),
    ("r", "reset"),
    ("q", "quit"),
)
#: the most steps one frame may take when catching up with the wall clock
MAX_STEPS_PER_FRAME = 500


class Viewer:
    """One env of a task, a switchable policy, perturbations, pacing, frames."""

    def __init__(self, task: str, policy: str = "expert", checkpoint: str | None = None,
                 steps_per_frame: int | None = None, seed: int = 0, speed: float = 1.0,
                 **config: Any) -> None:
        if not speed > 0:
            raise ValueError(f"speed (the factor of real time) must be > 0, got {speed!r}")
        task_cls = mrenvs.task_module(task).Task
        self.sim = BatchedSim(task_cls, task_cls.Config.from_kwargs(**config), num_envs=1)
        self.task = self.sim.task
        self.public = public_info(self.task)
        self.checkpoint = checkpoint
        self.rng = np.random.default_rng(seed)
        self.seed = seed
        # headless: about 20 frames per simulated second; the window paces by the clock
        self.steps_per_frame = steps_per_frame or max(1, int(round(0.05 / self.task.step_dt)))
        self.speed = float(speed)
        self.renderer = FrameRenderer(self.task)
        self.messages: list[str] = []
        self.paused = False
        self.quit = False
        self._single_step = False
        self.reset()
        self.set_policy(policy)

    @property
    def sim_time(self) -> float:
        return float(self.task.t[0])

    def reset(self) -> None:
        self.obs = self.sim.reset(seed=self.seed)
        self.renderer.clear()
        self.renderer.record()
        if hasattr(self, "policy") and hasattr(self.policy, "reset"):
            self.policy.reset()

    def set_policy(self, spec: str) -> None:
        # the expert, zero, random are the library's own; a learned policy (a checkpoint, a zoo
        # entry) comes from the installed loader of learned specs
        self.policy = make_policy(spec, self.public, 1, seed=self.seed)
        self.policy_name = spec
        self.messages.append(f"policy: {spec}")

    def key(self, key: str) -> None:
        """Act on one key press (the names matplotlib gives keys)."""
        if key in POLICY_KEYS:
            self.set_policy(POLICY_KEYS[key])
        elif key == "4" and self.checkpoint:
            self.set_policy(self.checkpoint)
        elif key in PERTURB_KEYS:
            try:
                self.messages.append(self.task.perturb(PERTURB_KEYS[key], 0, self.rng))
            except NotImplementedError as err:
                self.messages.append(str(err))
        elif key in PAUSE_KEYS:
            self.paused = not self.paused
            self.messages.append("paused (n: one step)" if self.paused else "running")
        elif key == STEP_KEY:
            self._single_step = True
        elif key in FASTER_KEYS or key in SLOWER_KEYS:
            self.speed = min(64.0, max(1 / 64, self.speed * (2.0 if key in FASTER_KEYS else 0.5)))
            self.messages.append(f"target speed {self.speed:g}x real time")
        elif key == RESET_KEY:
            self.reset()
        elif key == QUIT_KEY:
            self.quit = True

    def advance(self, steps: int | None = None) -> int:
        """Step the env ``steps`` times (default ``steps_per_frame``) unless paused; a pending
        single step (key ``n``) steps once even while paused. Returns the steps taken."""
        if self.paused and not self._single_step:
            return 0
        n = 1 if self.paused else (self.steps_per_frame if steps is None else steps)
        self._single_step = False
        taken = 0
        for _ in range(n):
            self.obs, _, term, trunc = self.sim.step(np.asarray(self.policy.act(self.obs), float))
            taken += 1
            self.renderer.record()
            if term.any() or trunc.all():
                self.messages.append(f"episode ended at t = {self.task.t[0]:.2f} s; reset")
                self.reset()
                break
        return taken

    def frame(self) -> np.ndarray:
        return self.renderer.rgb_array()


class Pacer:
    """Real-time pacing: how many steps the next frame takes, and the achieved speed."""

    def __init__(self, step_dt: float, window_s: float = 2.0) -> None:
        self.step_dt = step_dt
        self.window_s = window_s
        self.history: deque[tuple[float, float]] = deque()  # (wall, sim)
        self.last_wall: float | None = None
        self.owed = 0.0  # simulated seconds the clock is ahead of the simulation

    def steps(self, speed: float, now: float) -> int:
        """Steps to take now to keep ``speed`` x real time (none while the simulation is
        ahead of the clock; at most :data:`MAX_STEPS_PER_FRAME`)."""
        if self.last_wall is not None:
            self.owed += (now - self.last_wall) * speed
        self.last_wall = now
        n = min(MAX_STEPS_PER_FRAME, int(self.owed / self.step_dt + 1e-9))
        self.owed = max(0.0, self.owed - n * self.step_dt)
        if self.owed > 10 * MAX_STEPS_PER_FRAME * self.step_dt:
            self.owed = 0.0  # hopelessly behind: show the achieved speed instead of piling up
        return n

    def pause(self) -> None:
        """Forget the time spent paused."""
        self.last_wall = None
        self.owed = 0.0
        self.history.clear()

    def record(self, now: float, sim_time: float) -> float | None:
        """Add a sample; the achieved factor of real time over the last ``window_s`` seconds."""
        self.history.append((now, sim_time))
        while len(self.history) > 2 and now - self.history[0][0] > self.window_s:
            self.history.popleft()
        (w0, s0), (w1, s1) = self.history[0], self.history[-1]
        if w1 - w0 < 0.2 or s1 < s0:  # too short a window, or a reset in it
            if s1 < s0:
                self.history.clear()
            return None
        return (s1 - s0) / (w1 - w0)


def legend_text() -> str:
    width = max(len(k) for k, _ in KEY_LEGEND)
    return "keys\n" + "\n".join(f"{k:>{width}}  {v}" for k, v in KEY_LEGEND)


def status_text(viewer: Viewer, achieved: float | None) -> str:
    state = "PAUSED" if viewer.paused else "running"
    speed = "--" if achieved is None else f"{achieved:.2f}x"
    last = viewer.messages[-1] if viewer.messages else ""
    return (f"{viewer.task.name} | policy {viewer.policy_name} | t = {viewer.sim_time:7.2f} s | "
            f"{state} | speed {speed} (target {viewer.speed:g}x)\n{last}")


class ViewerFigure:
    """The viewer's figure: the frame, the keys legend beside it, a status line below.

    Built on any matplotlib figure (a pyplot window's, or an Agg ``Figure`` for a
    screenshot), so the picture saved headless is the window's.
    """

    def __init__(self, fig: Any, viewer: Viewer) -> None:
        self.fig = fig
        self.viewer = viewer
        self.ax = fig.add_axes((0.0, 0.1, 0.62, 0.9))
        self.ax.axis("off")
        self.image = self.ax.imshow(viewer.frame())
        self.legend = fig.text(0.64, 0.95, legend_text(), family="monospace", fontsize=8, va="top",
                               bbox={"boxstyle": "round", "facecolor": "#f4f4f4", "edgecolor": "#999"})
        self.status = fig.text(0.01, 0.015, status_text(viewer, None), family="monospace", fontsize=7.5)

    def update(self, achieved: float | None) -> None:
        self.image.set_data(self.viewer.frame())
        self.status.set_text(status_text(self.viewer, achieved))


def disable_matplotlib_keys(fig: Any) -> None:
    """Switch off matplotlib's default key bindings in ``fig``'s window (pan on ``p``, ...)."""
    manager = getattr(fig.canvas, "manager", None)
    handler = getattr(manager, "key_press_handler_id", None)
    if handler is not None:
        fig.canvas.mpl_disconnect(handler)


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


def screenshot(viewer: Viewer, path: str, achieved: float | None = None) -> str:
    """Save the window's picture (frame, keys legend, status line) to ``path`` on Agg."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.6, 5.6), dpi=100)
    FigureCanvasAgg(fig)
    ViewerFigure(fig, viewer).update(achieved)
    fig.savefig(path)
    return path


def run_window(viewer: Viewer, max_seconds: float | None = None, screenshot_path: str | None = None,
               scripted_keys: dict[float, str] | None = None) -> None:  # pragma: no cover - display
    """The live window: real-time pacing, keys, the legend. For scripted runs:
    ``scripted_keys`` presses keys at wall-clock seconds, ``max_seconds`` closes the window
    (saving ``screenshot_path`` of it first)."""
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(9.6, 5.6))
    disable_matplotlib_keys(fig)
    view = ViewerFigure(fig, viewer)
    fig.canvas.mpl_connect("key_press_event", lambda ev: ev.key and viewer.key(ev.key))
    pacer = Pacer(viewer.task.step_dt)
    plt.show(block=False)
    start = time.perf_counter()
    achieved = None
    pending = sorted((scripted_keys or {}).items())
    while plt.fignum_exists(fig.number) and not viewer.quit:
        now = time.perf_counter()
        while pending and now - start >= pending[0][0]:
            for ch in pending.pop(0)[1]:
                viewer.key(ch)
        if viewer.paused:
            pacer.pause()
            viewer.advance()  # a single step if one is pending
        else:
            steps = pacer.steps(viewer.speed, now)
            if steps == 0:  # ahead of the clock: wait for it rather than redraw the same frame
                plt.pause(max(0.001, viewer.task.step_dt / viewer.speed - pacer.owed / viewer.speed))
                continue
            viewer.advance(steps)
            achieved = pacer.record(now, viewer.sim_time)
        view.update(None if viewer.paused else achieved)
        fig.canvas.draw_idle()
        plt.pause(0.001)
        if max_seconds is not None and now - start > max_seconds:
            if screenshot_path:
                fig.savefig(screenshot_path)
            break
    plt.close(fig)


def parse_keys(text: str) -> dict[int, str]:
    out: dict[int, str] = {}
    for item in filter(None, text.split(",")):
        key, _, frame = item.partition("@")
        out[int(frame)] = out.get(int(frame), "") + key
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m mrenvs.apps.play", description=__doc__.split("\n\n")[0])
    p.add_argument("task", choices=mrenvs.TASKS)
    p.add_argument("--policy", default="expert")
    p.add_argument("--checkpoint", default=None, help="a learned policy for key 4 (ppo:RUN)")
    p.add_argument("--config", action="append", default=[], help="KEY=VALUE task configuration")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--speed", type=float, default=1.0, help="target factor of real time (window)")
    p.add_argument("--headless", action="store_true")
    p.add_argument("--frames", type=int, default=100)
    p.add_argument("--keys", default="", help='headless key presses, e.g. "p@10,2@20"')
    p.add_argument("--out", default=None, help="headless: write the frames to this GIF")
    p.add_argument("--screenshot", default=None, help="save the window's picture to this PNG")
    p.add_argument("--seconds", type=float, default=None, help="window: close after this many seconds")
    args = p.parse_args(argv)
    if not args.speed > 0:
        p.error(f"--speed must be > 0, got {args.speed:g}")
    config = {}
    for kv in args.config:
        key, _, value = kv.partition("=")
        try:
            config[key] = json.loads(value)
        except json.JSONDecodeError:
            config[key] = value
    viewer = Viewer(args.task, args.policy, args.checkpoint, seed=args.seed, speed=args.speed, **config)
    if args.headless or not _has_display():
        run_headless(viewer, args.frames, parse_keys(args.keys), args.out)
        if args.screenshot:
            screenshot(viewer, args.screenshot)
        for m in viewer.messages:
            print(m)
    else:
        run_window(viewer, args.seconds, args.screenshot)


if __name__ == "__main__":
    main()
