"""Tutorial 2: write your own controller against the PettingZoo API and benchmark it.

    python examples/02_custom_controller.py             # 5 episodes of 150 s, random starts
    python examples/02_custom_controller.py --quick     # 2 episodes of 20 s

The task is target_enclosing (docs/tasks/target_enclosing.md): six unicycles must
circle a target at radius r = 2 m, counter-clockwise and evenly spaced, under unknown
input disturbances. Each robot observes (body frame, no absolute pose) the fields of the
task's published layout ``env.public.obs_layout``::

    e (2 columns), phi_pp, phi_p, phi_m, phi_mm, u_applied (2 columns)

with ``e + (0, r)`` the target's position in the robot's frame and ``phi_p`` /
``phi_m`` the counter-clockwise angles to the next robot / from the previous one. The
controller reads each field by name (``layout.get(obs, "phi_p")``), never by column, so it
keeps working if a later version of the task adds or reorders fields.

Our controller is a plain proportional law (no disturbance observer, unlike the paper):

* bearing: the target should sit on the robot's left (bearing pi/2) at distance r;
  aim at the bearing ``beta* = pi/2 - atan(k_r (d - r))`` (turn in when too far, out when
  too close), ``omega = v / d + k_b wrap(beta - beta*)`` (``v / d`` is the turn rate of a
  circle of radius d around the target);
* spacing: ``v = v0 + k_s (phi_p - phi_m)`` (speed up when the gap ahead is larger than
  the gap behind).

The same law is used twice: in a PettingZoo loop (one dict of observations per step)
and, vectorised, as a batched policy for :func:`agents.evaluation.benchmark.evaluate`, which runs
it next to the paper's expert and the zero policy on the same seeded episodes and
prints the benchmark table (mean and 95 % bootstrap CI).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import mrenvs
from agents.evaluation.benchmark import evaluate, tabulate, write_tables
from mrenvs.recording import pettingzoo_summary


class ProportionalEnclosing:
    """A batched proportional law: ``act(obs (E, N, 8)) -> normalised actions (E, N, 2)``.

    ``public`` is ``env.public`` (the task's public parameters and action bounds); the
    constructor signature ``(public, num_envs)`` is what ``evaluate`` expects of a
    policy factory.
    """

    name = "proportional"

    def __init__(self, public, num_envs: int = 1, k_r: float = 1.0, k_b: float = 2.0,
                 k_s: float = 1.0) -> None:
        self.r = public.params.radius
        self.v0 = public.params.v0
        self.k_r, self.k_b, self.k_s = k_r, k_b, k_s
        self.act_high = public.act_high  # physical bounds of (v, omega)
        self.layout = public.obs_layout  # the task's named observation fields

    def reset(self, env_ids=None) -> None:  # no internal state
        pass

    def act(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=float)
        e = self.layout.get(obs, "e")  # (..., 2): the target's offset from the circle point
        px, py = e[..., 0], e[..., 1] + self.r  # target in the body frame
        d = np.maximum(np.hypot(px, py), 1e-6)
        bearing = np.arctan2(py, px)
        bearing_ref = np.pi / 2 - np.arctan(self.k_r * (d - self.r))
        err = np.angle(np.exp(1j * (bearing - bearing_ref)))  # wrap to (-pi, pi]
        gap_ahead, gap_behind = self.layout.get(obs, "phi_p"), self.layout.get(obs, "phi_m")
        v = np.clip(self.v0 + self.k_s * (gap_ahead - gap_behind), 0.2, self.act_high[0])
        omega = v / np.maximum(d, 0.5) + self.k_b * err
        action = np.stack([v, omega], axis=-1) / self.act_high  # physical -> [-1, 1]
        return np.clip(action, -1.0, 1.0)


def pettingzoo_episode(max_cycles: int, seed: int = 0) -> dict:
    """One episode of the law through the PettingZoo parallel API."""
    env = mrenvs.parallel_env("target_enclosing", scenario="random", max_cycles=max_cycles)
    law = ProportionalEnclosing(env.public)
    obs, infos = env.reset(seed=seed)
    while env.agents:
        actions = {agent: law.act(o[None])[0].astype(np.float32) for agent, o in obs.items()}
        obs, rewards, terms, truncs, infos = env.step(actions)
    return pettingzoo_summary(infos)  # at the last step, under "episode_summary"


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="2 episodes of 400 steps (20 s)")
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--max-cycles", type=int, default=None, help="steps per episode (default 150 s)")
    p.add_argument("--out", default="out/custom_controller", help="benchmark.md / .csv go here")
    args = p.parse_args(argv)
    episodes, max_cycles = (2, 400) if args.quick else (args.episodes, args.max_cycles)

    summary = pettingzoo_episode(max_cycles or 3000)
    print(f"PettingZoo loop, seed 0: t = {summary['time']:g} s, "
          f"worst radius error {summary['radius_error_max']:.3f} m, "
          f"worst spacing error {summary['spacing_error_deg_max']:.2f} deg")

    config = {"scenario": "random", "n_agents": 6}
    if max_cycles:
        config["max_cycles"] = max_cycles
    seeds = list(range(episodes))
    results = [evaluate("target_enclosing", "expert", seeds, config=config),
               evaluate("target_enclosing", ProportionalEnclosing, seeds, config=config),
               evaluate("target_enclosing", "zero", seeds, config=config)]
    rows = tabulate(results)
    print()
    print(write_tables(rows, Path(args.out)))
    return rows


if __name__ == "__main__":
    main()
