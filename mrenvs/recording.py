"""Record an episode of a parallel env under any policy (for figures, tests, benchmarks).

Recording reads the simulator for diagnostics only (positions, applied commands);
policies never see it. :func:`pettingzoo_summary` and :func:`vector_summaries` read the
task's episode summary back out of a face's infos (see :mod:`mrenvs.faces.infos`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .faces.infos import SUMMARY_KEY, nan_as_none


def pettingzoo_summary(infos: dict[str, dict[str, Any]]) -> dict[str, Any] | None:
    """The episode summary in a PettingZoo step's ``infos`` (``None`` while the episode runs).

    Every agent carries the same summary at the last step; the first agent that has one
    is read, so the infos of a subset of agents (an AEC ``last()``'s) work as well.
    """
    for info in infos.values():
        if SUMMARY_KEY in info:
            return info[SUMMARY_KEY]
    return None


def vector_summaries(infos: dict[str, Any]) -> dict[int, dict[str, Any]]:
    """The summaries of the envs that finished in one step of a Gymnasium vector env.

    Gymnasium's ``VectorEnv._add_info`` (native env and ``SyncVectorEnv`` alike) batches
    the per-env summary dicts into one dict of per-env arrays, each key with its ``_key``
    mask, and marks the finished envs in ``infos["_episode_summary"]``. This undoes it:
    ``{env_index: summary}`` with the per-env values as the single env reported them
    (NumPy scalars back to Python numbers, nested dicts rebuilt, keys an env lacked left
    out, a ``None`` that Gymnasium's merge turned into NaN back to ``None``). Empty when no
    env finished.
    """
    mask = infos.get(f"_{SUMMARY_KEY}")
    if mask is None:
        return {}
    batched = nan_as_none(dict(infos[SUMMARY_KEY]))  # SyncVectorEnv's NaN for a None
    return {int(i): _unbatch(batched, int(i)) for i in np.flatnonzero(mask)}


def _unbatch(batched: dict[str, Any], i: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in batched.items():
        mask = batched.get(f"_{key}")
        if mask is None or not mask[i]:
            continue  # a mask itself (masks have none), or a key env i's summary lacked
        if isinstance(value, dict):
            out[key] = _unbatch(value, i)
        else:
            item = value[i]
            out[key] = item.item() if isinstance(item, np.generic) else item
    return out


@dataclass
class Episode:
    """Time series of one episode: ``times (T+1,)``, ``metrics[name] (T+1, N)``,
    ``positions (T+1, K, 2)``, ``states[name] (T+1, ...)`` (the task's state dict),
    ``actions (T, N, A)`` (physical, applied), ``rewards (T, N)``, ``summary``."""

    times: np.ndarray
    metrics: dict[str, np.ndarray]
    positions: np.ndarray | None
    states: dict[str, np.ndarray]
    actions: np.ndarray
    rewards: np.ndarray
    summary: dict[str, Any]
    frames: list[np.ndarray] = field(default_factory=list)


class ZeroPolicy:
    """All-zero normalised actions (the mid-point of every action range)."""

    def __init__(self, env: Any) -> None:
        self.env = env

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {a: np.zeros(self.env.action_space(a).shape, np.float32) for a in observations}


class RandomPolicy:
    """Uniform random normalised actions from a seeded generator."""

    def __init__(self, env: Any, seed: int | None = None) -> None:
        self.env = env
        self.rng = np.random.default_rng(seed)

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self.rng = np.random.default_rng(seed)

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {a: self.rng.uniform(-1, 1, self.env.action_space(a).shape).astype(np.float32)
                for a in observations}


def rollout(env: Any, policy: Any, seed: int | None = None, frame_every: int = 0,
            record_states: bool = True) -> Episode:
    """Run one episode of the parallel ``env`` under ``policy`` (``act(obs_dict)``)."""
    obs, infos = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset(seed=seed)
    task = env.sim.task
    agents = list(env.possible_agents)
    names = list(task.metrics())  # the flat per-step keys of the infos that are metrics
    times, metrics, positions, actions, rewards, frames = [0.0], [], [], [], [], []
    states: dict[str, list[np.ndarray]] = {k: [] for k in task.x} if record_states else {}

    def snapshot(info: dict) -> None:
        metrics.append({k: [info[a][k] for a in agents] for k in names})
        pos = task.positions()
        if pos is not None:
            positions.append(np.array(pos[0]))
        for k in states:
            states[k].append(np.array(task.x[k][0]))

    snapshot(infos)
    if frame_every and env.render_mode == "rgb_array":
        frames.append(env.render())
    summary: dict[str, Any] = {}
    step = 0
    while env.agents:
        obs, rew, term, trunc, infos = env.step(policy.act(obs))
        step += 1
        times.append(float(task.t[0]))
        actions.append(np.array(env.sim.last_action[0]))
        rewards.append([rew[a] for a in agents])
        snapshot(infos)
        if frame_every and env.render_mode == "rgb_array" and step % frame_every == 0:
            frames.append(env.render())
        found = pettingzoo_summary(infos)
        if found is not None:
            summary = found
    return Episode(
        times=np.array(times),
        metrics={k: np.array([m[k] for m in metrics]) for k in metrics[0]},
        positions=np.array(positions) if positions else None,
        states={k: np.array(v) for k, v in states.items()},
        actions=np.array(actions),
        rewards=np.array(rewards),
        summary=summary,
        frames=frames,
    )
