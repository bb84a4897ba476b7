"""Gymnasium faces over the batched core.

* :class:`TeamEnv` - one agent commands the whole team: stacked observations and
  actions (agents in ``possible_agents`` order), reward = sum of the agents'.
* :class:`EgoEnv` - the learner commands the first agent; its teammates run a
  policy over their own observations (the task's expert by default).
* :class:`TeamVectorEnv` - ``gymnasium.make_vec`` natively: ``num_envs`` teams
  stepped as one batch (next-step autoreset, Gymnasium's default).
* :class:`EgoVectorEnv` - ``num_envs`` ego envs in one batch.

The ego faces take ``teammates=``: ``"expert"`` (default: the expert registered for the
task, see :mod:`mrenvs.core.policies`; the core never imports the expert package), a
batched policy with ``act(obs)`` (and optionally ``reset(env_ids=None)``), or a factory
``teammates(public, agent_ids=..., num_envs=...)`` returning one. The teammates' policy
sees observations ``(num_envs, N-1, obs_dim)`` and returns normalised actions
``(num_envs, N-1, act_dim)``; ``gymnasium.make("mrenvs/...Ego-v0", teammates=...)``
passes it through.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from .linalg import reduce_short_axis
from .parallel import RENDER_MODES, check_render_mode, public_info
from .policies import make_teammates
from .render import FrameRenderer, render_frame
from .sim import BatchedSim
from .task import Task
from .validation import as_action_array


def _info_arrays(task: Task, env_id: int) -> dict[str, Any]:
    info: dict[str, Any] = {"metrics": {k: v[env_id].copy() for k, v in task.metrics().items()}}
    cost = task.cost()
    if cost is not None:
        info["cost"] = float(cost[env_id].sum())
    return info


def ego_spaces(task: Task) -> tuple[spaces.Box, spaces.Box]:
    """Observation and action space of the ego agent (the first); raises for a one-agent task."""
    if task.n_agents < 2:
        raise ValueError("the ego face needs at least two agents")
    return (spaces.Box(task.obs_low, task.obs_high, dtype=np.float32),
            spaces.Box(-1.0, 1.0, shape=task.act_high.shape, dtype=np.float32))


def teammate_policy(task: Task, num_envs: int, teammates: Any = "expert") -> Any:
    """The batched policy of every agent but the first (the ego faces' teammates)."""
    return make_teammates(teammates, public_info(task), np.arange(1, task.n_agents), num_envs)


class _SingleFace(gym.Env):
    """Shared plumbing of the single-env Gymnasium faces."""

    metadata: dict[str, Any] = {"render_modes": list(RENDER_MODES), "render_fps": 20}

    def __init__(self, task_cls: type[Task], render_mode: str | None = None, **config: Any):
        self.render_mode = check_render_mode(render_mode)
        self.metadata = {"render_modes": list(RENDER_MODES), "render_fps": task_cls.render_fps,
                         "task": task_cls.name}
        cfg = task_cls.Config.from_kwargs(**config)
        self.sim = BatchedSim(task_cls, cfg, num_envs=1)
        self.task_config = cfg
        self.possible_agents = list(self.sim.task.agents)
        self._renderer = FrameRenderer(self.sim.task) if render_mode is not None else None
        self._done = True
        self._started = False

    @property
    def public(self):
        return public_info(self.sim.task)

    def _reset_sim(self, seed: int | None) -> np.ndarray:
        super().reset(seed=seed)
        obs = self.sim.reset(seed=seed)
        self._done = False
        self._started = True
        if self._renderer is not None:
            self._renderer.clear()
            self._renderer.record()
        return obs

    def _check_can_step(self) -> None:
        if not self._started:
            raise RuntimeError("step() called before reset()")
        if self._done:
            raise RuntimeError("step() called after the episode ended; call reset()")

    def _finish(self, term: np.ndarray, trunc: np.ndarray, info: dict) -> tuple[bool, bool]:
        terminated = bool(term[0].any())
        truncated = bool(trunc[0].all()) and not terminated
        if terminated or truncated:
            info["episode"] = self.sim.task.summary(0)
            self._done = True
        if self._renderer is not None:
            self._renderer.record()
            if self.render_mode == "human":
                self.render()
        return terminated, truncated

    def render(self):
        return render_frame(self._renderer, self.render_mode, self.metadata["render_fps"])

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()


class TeamEnv(_SingleFace):
    """One agent commands every robot; observations and actions are stacked."""

    def __init__(self, task_cls: type[Task], render_mode: str | None = None, **config: Any):
        super().__init__(task_cls, render_mode, **config)
        task = self.sim.task
        n, act_dim = task.n_agents, task.act_high.shape[0]
        self.observation_space = spaces.Box(
            np.tile(task.obs_low, n), np.tile(task.obs_high, n), dtype=np.float32
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n * act_dim,), dtype=np.float32)
        self._shape = (1, n, act_dim)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs = self._reset_sim(seed)
        return obs.reshape(-1), _info_arrays(self.sim.task, 0)

    def step(self, action):
        self._check_can_step()
        a = as_action_array(action, self.action_space.shape, "team action")
        obs, rew, term, trunc = self.sim.step(a.reshape(self._shape))
        info = _info_arrays(self.sim.task, 0)
        terminated, truncated = self._finish(term, trunc, info)
        return obs.reshape(-1), float(rew[0].sum()), terminated, truncated, info


class EgoEnv(_SingleFace):
    """The learner is the first agent; the teammates run ``teammates``.

    ``teammates`` is ``"expert"`` (the expert registered for the task), a batched policy
    or a factory (see the module docs); it sees the teammates' observations
    ``(1, N-1, obs_dim)`` and is reset with the env.
    """

    def __init__(self, task_cls: type[Task], render_mode: str | None = None,
                 teammates: Any = "expert", **config: Any):
        super().__init__(task_cls, render_mode, **config)
        task = self.sim.task
        self.observation_space, self.action_space = ego_spaces(task)
        self._action = np.zeros((1, task.n_agents, task.act_high.shape[0]))
        self.teammates = teammate_policy(task, 1, teammates)
        self._obs = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs = self._reset_sim(seed)
        if hasattr(self.teammates, "reset"):
            self.teammates.reset()
        self._obs = obs
        return obs[0, 0], _info_arrays(self.sim.task, 0)

    def step(self, action):
        self._check_can_step()
        self._action[0, 0] = as_action_array(action, self.action_space.shape, "ego action")
        # teammates' commands pass through the float32 action space like any policy's
        self._action[0, 1:] = np.asarray(self.teammates.act(self._obs[:, 1:]), dtype=np.float32)
        obs, rew, term, trunc = self.sim.step(self._action)
        self._obs = obs
        info = _info_arrays(self.sim.task, 0)
        terminated, truncated = self._finish(term, trunc, info)
        return obs[0, 0], float(rew[0, 0]), terminated, truncated, info


class TeamVectorEnv(VectorEnv):
    """``num_envs`` teams in one batched simulator (no copies, no subprocesses).

    Infos: ``info["metrics"][name]`` is ``(num_envs, n_agents)``; at an episode's
    end ``info["episode"]`` holds the summary dict of each finished env (``None``
    elsewhere) with the mask ``info["_episode"]``. Autoreset follows Gymnasium's
    next-step mode: the step after an env finishes resets it and ignores its action.
    """

    def __init__(self, task_cls: type[Task], num_envs: int = 1, render_mode: str | None = None,
                 **config: Any):
        self.render_mode = check_render_mode(render_mode)
        self.metadata = {"render_modes": list(RENDER_MODES), "render_fps": task_cls.render_fps,
                         "autoreset_mode": AutoresetMode.NEXT_STEP, "task": task_cls.name}
        cfg = task_cls.Config.from_kwargs(**config)
        self.sim = BatchedSim(task_cls, cfg, num_envs=num_envs)
        self.task_config = cfg
        task = self.sim.task
        self.num_envs = num_envs
        self.possible_agents = list(task.agents)
        n, act_dim = task.n_agents, task.act_high.shape[0]
        self.single_observation_space = spaces.Box(
            np.tile(task.obs_low, n), np.tile(task.obs_high, n), dtype=np.float32
        )
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(n * act_dim,), dtype=np.float32)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self._shape = (num_envs, n, act_dim)
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._started = False
        self._last_obs = None
        self._renderer = FrameRenderer(task) if render_mode is not None else None

    @property
    def public(self):
        return public_info(self.sim.task)

    # ---- what one row of the batch is (the ego face overrides these) ----------------
    def _view(self, obs: np.ndarray) -> np.ndarray:
        return obs.reshape(self.num_envs, -1)

    def _command(self, actions: np.ndarray) -> np.ndarray:
        return actions.reshape(self._shape)

    def _reward(self, rew: np.ndarray) -> np.ndarray:
        return reduce_short_axis(np.add, rew, 1)

    def _on_reset(self, obs: np.ndarray, env_ids: np.ndarray | None) -> None:
        pass

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        obs = self.sim.reset(seed=seed)
        self._autoreset[:] = False
        self._started = True
        self._on_reset(obs, None)
        if self._renderer is not None:
            self._renderer.clear()
            self._renderer.record()
        return self._view(obs), self._infos(None)

    def step(self, actions):
        if not self._started:
            raise RuntimeError("step() called before reset()")
        a = as_action_array(actions, self.action_space.shape, "vector action")
        rew, term, trunc = self.sim.advance(self._command(a))
        reward = self._reward(rew)
        terminated = reduce_short_axis(np.logical_or, term, 1)
        truncated = reduce_short_axis(np.logical_and, trunc, 1) & ~terminated
        done = terminated | truncated
        again = self._autoreset
        ids = np.flatnonzero(again) if again.any() else None
        if ids is not None:
            # the rows stepped after their episode ended start again; the batch is then
            # observed once (the stepped rows' values are the same either way)
            self.sim.reset(env_ids=ids, observe=False)
            reward[ids] = 0.0
            terminated[ids] = False
            truncated[ids] = False
            done[ids] = False
        obs = self.sim.observe()
        if ids is not None:
            self._on_reset(obs, ids)
        infos = self._infos(np.flatnonzero(done))
        self._autoreset = done
        self._last_obs = obs
        if self._renderer is not None:
            self._renderer.record()
        return self._view(obs), reward, terminated, truncated, infos

    def _infos(self, finished: np.ndarray | None) -> dict[str, Any]:
        task = self.sim.task
        info: dict[str, Any] = {"metrics": task.metrics()}
        cost = task.cost()
        if cost is not None:
            info["cost"] = reduce_short_axis(np.add, cost, 1)
            info["_cost"] = np.ones(self.num_envs, dtype=bool)
        if finished is not None and len(finished):
            episode = np.empty(self.num_envs, dtype=object)  # None everywhere
            for i, summary in zip(finished.tolist(), task.summaries(finished)):
                episode[i] = summary  # item by item: no array built from the list of dicts
            mask = np.zeros(self.num_envs, dtype=bool)
            mask[finished] = True
            info["episode"], info["_episode"] = episode, mask
        return info

    def render(self):
        return render_frame(self._renderer, self.render_mode, self.metadata["render_fps"])

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()


class EgoVectorEnv(TeamVectorEnv):
    """``num_envs`` ego envs in one batch: row ``e`` is the first agent of env ``e``; the
    teammates of every env run one batched policy, ``teammates`` (the task's registered
    expert by default, see the module docs; ``gymnasium.make_vec`` on the Ego ids)."""

    def __init__(self, task_cls: type[Task], num_envs: int = 1, render_mode: str | None = None,
                 teammates: Any = "expert", **config: Any):
        super().__init__(task_cls, num_envs, render_mode, **config)
        task = self.sim.task
        self.single_observation_space, self.single_action_space = ego_spaces(task)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self.teammates = teammate_policy(task, num_envs, teammates)
        self._last_obs = np.zeros((num_envs, task.n_agents, task.obs_low.shape[0]), np.float32)

    def _view(self, obs: np.ndarray) -> np.ndarray:
        return obs[:, 0]

    def _command(self, actions: np.ndarray) -> np.ndarray:
        full = np.empty(self._shape)
        full[:, 0] = actions
        full[:, 1:] = np.asarray(self.teammates.act(self._last_obs[:, 1:]), dtype=np.float32)
        return full

    def _reward(self, rew: np.ndarray) -> np.ndarray:
        return rew[:, 0]

    def _on_reset(self, obs: np.ndarray, env_ids: np.ndarray | None) -> None:
        if hasattr(self.teammates, "reset"):
            self.teammates.reset(env_ids)
        self._last_obs = obs
