"""stable-baselines3 ``VecEnv`` views over the batched core (no subprocesses, no env copies).

This face needs stable-baselines3 (the ``rl`` extra), which is why it lives outside
:mod:`mrenvs.core`: nothing in the simulation core imports an RL library.
:func:`mrenvs.make_vec` builds it.

Modes (what one SB3 row is):

* ``"shared"`` — every (env, agent) pair is a row: parameter sharing,
  ``num_envs * n_agents`` rows, each with its own agent's observation, action and
  reward;
* ``"team"`` — every env is a row: stacked observations and actions, summed reward;
* ``"ego"`` — every env is a row: the first agent's observation, action and
  reward; its teammates run the task's expert.

``residual=True`` turns any mode into a residual policy: the applied action is the
expert's action plus ``residual_scale`` times the learner's (clipped to
``[-1, 1]``), so a zero correction reproduces the expert exactly and learning
starts from the expert's performance.

When an env finishes, its rows report ``done`` together, carry
``terminal_observation`` and the task's ``episode_summary`` in their infos and come
back already reset (SB3's same-step convention). Seeds: SB3's ``seed(s)`` gives row
``r`` the seed ``s + r``; env ``e`` is reset with the seed of its first row. The expert
of the ego and residual modes is the one registered for the task
(:mod:`mrenvs.faces.policies`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from .catalog import task_module
from .core.copies import ExactCopy
from .core.sim import BatchedSim
from .core.validation import as_action_array
from .faces.infos import SUMMARY_KEY
from .faces.parallel import public_info
from .faces.policies import make_expert

MODES = ("shared", "team", "ego")


def rows_from_batch(mode: str, obs: np.ndarray) -> np.ndarray:
    """Batch observations ``(E, N, obs_dim)`` -> the SB3 rows of ``mode``."""
    e, n = obs.shape[:2]
    if mode == "shared":
        return obs.reshape(e * n, -1)
    if mode == "team":
        return obs.reshape(e, -1)
    return obs[:, 0]


def compose_actions(mode: str, learner: np.ndarray, shape: tuple[int, int, int],
                    expert: np.ndarray | None = None, residual_scale: float | None = None
                    ) -> np.ndarray:
    """The batch action ``shape = (E, N, act_dim)`` from the learner's SB3 rows.

    Ego mode fills the teammates from ``expert``; ``residual_scale`` (not ``None``)
    adds the learner's action, scaled, to the expert's (clipped to ``[-1, 1]``).
    """
    e, n, a = shape
    if mode == "ego":
        own = learner.reshape(e, 1, a)
        if residual_scale is not None:
            own = np.clip(expert[:, :1] + residual_scale * own, -1.0, 1.0)
        return np.concatenate([own, expert[:, 1:]], axis=1)
    full = learner.reshape(e, n, a)
    if residual_scale is not None:
        full = np.clip(expert + residual_scale * full, -1.0, 1.0)
    return full


class BatchedVecEnv(ExactCopy, VecEnv):
    """``num_envs`` copies of ``task`` as one SB3 ``VecEnv`` in the given ``mode``."""

    def __init__(self, task: str, num_envs: int = 1, mode: str = "shared", residual: bool = False,
                 residual_scale: float = 0.3, **config: Any) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if not residual_scale > 0:
            raise ValueError(f"residual_scale must be > 0, got {residual_scale!r}")
        task_cls = task_module(task).Task
        cfg = task_cls.Config.from_kwargs(**config)
        self.sim = BatchedSim(task_cls, cfg, num_envs=num_envs)
        t = self.sim.task
        if mode == "ego" and t.n_agents < 2:
            raise ValueError("ego mode needs at least two agents")
        self.task_name, self.mode, self.residual = task, mode, residual
        self.residual_scale = float(residual_scale)
        self.n_envs, self.n_agents = num_envs, t.n_agents
        self.act_dim = t.act_high.shape[0]
        self.render_mode = None
        self.public = public_info(t)
        per_row = {"shared": 1, "team": t.n_agents, "ego": 1}[mode]
        obs_space = spaces.Box(np.tile(t.obs_low, per_row), np.tile(t.obs_high, per_row),
                               dtype=np.float32)
        act_space = spaces.Box(-1.0, 1.0, shape=(per_row * self.act_dim,), dtype=np.float32)
        rows = num_envs * t.n_agents if mode == "shared" else num_envs
        super().__init__(rows, obs_space, act_space)
        self._expert = None
        if residual or mode == "ego":
            self._expert = make_expert(self.public, None, num_envs)
        self._obs = np.zeros((num_envs, t.n_agents, t.obs_low.shape[0]), np.float32)
        self._actions = np.zeros((num_envs, t.n_agents, self.act_dim))

    def rows_from_batch(self, obs: np.ndarray) -> np.ndarray:
        return rows_from_batch(self.mode, obs)

    def _env_seeds(self) -> list[int | None]:
        per_env = self.n_agents if self.mode == "shared" else 1
        return [self._seeds[e * per_env] for e in range(self.n_envs)]

    def reset(self) -> np.ndarray:
        seeds = self._env_seeds()
        self._obs = self.sim.reset(seed=None if all(s is None for s in seeds) else seeds)
        if self._expert is not None:
            self._expert.reset()
        self._reset_seeds()
        return self.rows_from_batch(self._obs)

    def step_async(self, actions: np.ndarray) -> None:
        a = as_action_array(actions, (self.num_envs,) + self.action_space.shape, "SB3 actions")
        expert = None
        if self._expert is not None:
            expert = np.asarray(self._expert.act(self._obs), dtype=np.float64)
        self._actions = compose_actions(
            self.mode, a, (self.n_envs, self.n_agents, self.act_dim), expert,
            self.residual_scale if self.residual else None)

    def step_wait(self):
        obs, rew, term, trunc = self.sim.step(self._actions)
        done_env = term.any(axis=1) | trunc.all(axis=1)
        if self.mode == "shared":
            reward = rew.reshape(-1)
        elif self.mode == "team":
            reward = rew.sum(axis=1)
        else:
            reward = rew[:, 0]
        rows = self.rows_from_batch(obs)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if done_env.any():
            per_env = self.n_agents if self.mode == "shared" else 1
            ids = np.flatnonzero(done_env)
            for e, summary in zip(ids, self.sim.task.summaries(ids)):
                truncated = bool(trunc[e].all() and not term[e].any())
                for r in range(e * per_env, (e + 1) * per_env):
                    infos[r] = {"terminal_observation": rows[r].copy(), SUMMARY_KEY: summary,
                                "TimeLimit.truncated": truncated}
            obs[ids] = self.sim.reset(env_ids=ids)[ids]
            if self._expert is not None:
                self._expert.reset(ids)
            rows = self.rows_from_batch(obs)
        self._obs = obs
        dones = np.repeat(done_env, self.n_agents) if self.mode == "shared" else done_env
        return rows, reward.astype(np.float32), dones, infos

    # ---- the rest of SB3's VecEnv interface --------------------------------------
    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        return [getattr(self, method_name)(*args, **kwargs)] * len(self._indices(indices))

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)


def SharedPolicyVecEnv(task: str, num_envs: int = 1, **config: Any) -> BatchedVecEnv:
    """Parameter sharing: every (env, agent) pair one row (``BatchedVecEnv(mode="shared")``)."""
    return BatchedVecEnv(task, num_envs, mode="shared", **config)
