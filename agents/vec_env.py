"""A stable-baselines3 ``VecEnv`` over the batched core, for parameter sharing.

Every (env, agent) pair is one row of the batch: ``num_envs * n_agents`` rows, each
with its own agent's observation, action and reward, all stepped in one call of the
batched simulator (no subprocesses, no per-env objects). When an env finishes, its
rows report ``done`` together, carry ``terminal_observation`` in their infos and
come back already reset (SB3's same-step convention).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

import mrenvs
from mrenvs.core.parallel import public_info
from mrenvs.core.sim import BatchedSim
from mrenvs.core.validation import as_action_array


class SharedPolicyVecEnv(VecEnv):
    """``num_envs`` copies of a task, flattened to ``num_envs * n_agents`` SB3 rows."""

    def __init__(self, task: str, num_envs: int = 1, **config: Any) -> None:
        task_cls = mrenvs.task_module(task).Task
        cfg = task_cls.Config.from_kwargs(**config)
        self.sim = BatchedSim(task_cls, cfg, num_envs=num_envs)
        t = self.sim.task
        self.n_envs, self.n_agents = num_envs, t.n_agents
        self.act_dim = t.act_high.shape[0]
        self.render_mode = None
        obs_space = spaces.Box(t.obs_low, t.obs_high, dtype=np.float32)
        act_space = spaces.Box(-1.0, 1.0, shape=(self.act_dim,), dtype=np.float32)
        super().__init__(num_envs * t.n_agents, obs_space, act_space)
        self.public = public_info(t)
        self._actions = np.zeros((num_envs, t.n_agents, self.act_dim))

    def _env_seeds(self) -> list[int | None]:
        return [self._seeds[e * self.n_agents] for e in range(self.n_envs)]

    def reset(self) -> np.ndarray:
        seeds = self._env_seeds()
        obs = self.sim.reset(seed=None if all(s is None for s in seeds) else seeds)
        self._reset_seeds()
        return obs.reshape(self.num_envs, -1)

    def step_async(self, actions: np.ndarray) -> None:
        a = as_action_array(actions, (self.num_envs, self.act_dim), "shared-policy actions")
        self._actions = a.reshape(self.n_envs, self.n_agents, self.act_dim)

    def step_wait(self):
        obs, rew, term, trunc = self.sim.step(self._actions)
        metrics = self.sim.task.metrics()
        done_env = term.any(axis=1) | trunc.all(axis=1)
        infos: list[dict[str, Any]] = [
            {"metrics": {k: float(v[e, j]) for k, v in metrics.items()}}
            for e in range(self.n_envs) for j in range(self.n_agents)
        ]
        if done_env.any():
            ids = np.flatnonzero(done_env)
            for e in ids:
                summary = self.sim.task.summary(int(e))
                for j in range(self.n_agents):
                    row = e * self.n_agents + j
                    infos[row]["terminal_observation"] = obs[e, j].copy()
                    infos[row]["episode_summary"] = summary
                    infos[row]["TimeLimit.truncated"] = bool(trunc[e, j] and not term[e, j])
            obs[ids] = self.sim.reset(env_ids=ids)[ids]
        dones = np.repeat(done_env, self.n_agents)
        return (obs.reshape(self.num_envs, -1), rew.reshape(-1).astype(np.float32), dones, infos)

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
