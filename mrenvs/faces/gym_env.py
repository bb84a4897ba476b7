"""Gymnasium faces over the batched core.

* :class:`TeamEnv` - one agent commands the whole team: stacked observations and
  actions (agents in ``possible_agents`` order), reward = sum of the agents'.
* :class:`EgoEnv` - the learner commands one agent (``learner=``: its index or name, the
  first by default); its teammates run a policy over their own observations (the task's
  expert by default).
* :class:`TeamVectorEnv` - ``gymnasium.make_vec`` natively: ``num_envs`` teams
  stepped as one batch (Gymnasium's autoreset modes, next-step by default).
* :class:`EgoVectorEnv` - ``num_envs`` ego envs in one batch.

The ego faces take ``teammates=``: ``"expert"`` (default: the expert registered for the
task, see :mod:`mrenvs.faces.policies`; the core never imports the expert package), a
batched policy with ``act(obs)`` (and optionally ``reset(env_ids=None)``), or a factory
``teammates(public, agent_ids=..., num_envs=...)`` returning one. The teammates' policy
sees observations ``(num_envs, N-1, obs_dim)`` and returns normalised actions
``(num_envs, N-1, act_dim)``; ``gymnasium.make("mrenvs/...Ego-v0", teammates=...)``
passes it through.

Infos (formats in :mod:`mrenvs.faces.infos`): per step the task's metrics and ``cost`` as flat
numbers (team: ``(n_agents,)`` arrays; ego: the learner's floats), the summary under
``"episode_summary"`` at the end; the vector faces give exactly what
``gymnasium.vector.SyncVectorEnv`` makes of those.

Episode length: one horizon, the task's settings (``max_cycles``, else ``episode_time``). The
env truncates itself there, with its summary; ``gymnasium.make`` returns it inside a
``TimeLimit`` at that same step (the ids register no limit of their own), so
``env.spec.max_episode_steps`` is the configured horizon: ``gymnasium.make(id, max_cycles=5000)``
has a limit of 5000 and its summary at step 5000, in the single faces, in a
``SyncVectorEnv`` of them and in the native vector faces alike. An explicit
``max_episode_steps`` shorter than the horizon is Gymnasium's ``TimeLimit`` on top: it cuts
the episode there, truncated and without the summary, in every face (the native vector faces
do what ``SyncVectorEnv`` does, and warn); set the horizon with ``max_cycles`` instead.

Vector autoreset (:mod:`mrenvs.faces.vector`): ``autoreset_mode=`` ``AutoresetMode.NEXT_STEP``
(the default), ``SAME_STEP`` (the finished rows' last observation and info under
``final_obs`` and ``final_info``) or ``DISABLED`` (``reset(options={"reset_mask": mask})``
restarts the finished rows), or their values (``"SameStep"``, ...), with Gymnasium's
semantics, as ``gymnasium.make_vec(id, n, autoreset_mode=...)`` (``vector_kwargs`` is for
``vectorization_mode="sync"``, whose ``SyncVectorEnv`` takes it); ``metadata["autoreset_mode"]``
says which. The residual vector faces restart rows only
inside a step (next-step), since their batched expert proposes once per step.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from ..core.columns import add_summary_columns
from ..core.copies import ExactCopy
from ..core.linalg import reduce_short_axis
from ..core.sim import BatchedSim
from ..core.task import Task
from ..core.validation import as_action_array, check_options, check_seed, check_started
from .infos import SUMMARY_KEY, add_vector_infos, batched_info, ego_info, nan_as_none, step_values, team_info
from .parallel import public_info
from .policies import make_teammates
from .render import FrameRenderer, check_render_mode, render_frame, render_modes
from .vector import (
    VECTOR_RESET_OPTIONS,
    check_autoreset_mode,
    masked_seeds,
    only_rows,
    reset_mask,
    time_limit,
)


def ego_spaces(task: Task) -> tuple[spaces.Box, spaces.Box]:
    """Observation and action space of the ego agent (the first); raises for a one-agent task."""
    if task.n_agents < 2:
        raise ValueError("the ego face needs at least two agents")
    return (spaces.Box(task.obs_low, task.obs_high, dtype=np.float32),
            spaces.Box(-1.0, 1.0, shape=task.act_high.shape, dtype=np.float32))


def learner_index(task: Task, learner: int | str = 0) -> int:
    """The agent index of an ego face's learner, given as an index or an agent name."""
    agents = list(task.agents)
    if isinstance(learner, str):
        if learner not in agents:
            raise ValueError(f"learner {learner!r} is not an agent of {task.name}; agents: {agents}")
        return agents.index(learner)
    if isinstance(learner, bool) or not isinstance(learner, (int, np.integer)) \
            or not 0 <= learner < len(agents):
        raise ValueError(f"learner must be an agent index in [0, {len(agents)}) or one of {agents}, "
                         f"got {learner!r}")
    return int(learner)


def teammate_ids(task: Task, learner: int = 0) -> np.ndarray:
    """The agent indices of an ego face's teammates: every agent but the learner, in order."""
    return np.delete(np.arange(task.n_agents), learner)


def teammate_policy(task: Task, num_envs: int, teammates: Any = "expert", learner: int = 0) -> Any:
    """The batched policy of every agent but the learner (the ego faces' teammates)."""
    return make_teammates(teammates, public_info(task), teammate_ids(task, learner), num_envs)


@dataclasses.dataclass(frozen=True)
class FaceFactory:
    """A Gymnasium entry point: ``FaceFactory(TeamEnv, task_cls)(**kwargs)`` is
    ``TeamEnv(task_cls, **kwargs)``. A module-level class (not a closure), so that the
    ``spec`` that ``gymnasium.make`` puts on every env pickles with it."""

    face: type
    task: type[Task]

    def __call__(self, **kwargs: Any) -> Any:
        env = self.face(self.task, **kwargs)
        if isinstance(env, gym.Env):
            # the id registers no limit of its own: this one is the configured horizon, so the
            # spec's max_episode_steps follows max_cycles / episode_time (the env truncates itself
            # at the same step, with its summary)
            return gym.wrappers.TimeLimit(env, env.sim.max_cycles)
        return env

    def __repr__(self) -> str:
        return f"{self.face.__name__}_{self.task.name}"


class _SingleFace(ExactCopy, gym.Env):
    """Shared plumbing of the single-env Gymnasium faces."""

    metadata: dict[str, Any] = {"render_modes": render_modes(), "render_fps": 20}

    def _info(self) -> dict[str, Any]:
        raise NotImplementedError

    def __init__(self, task_cls: type[Task], render_mode: str | None = None, **config: Any):
        self.render_mode = check_render_mode(render_mode)
        self.metadata = {"render_modes": render_modes(), "render_fps": task_cls.render_fps,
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
        seed = check_seed(seed)  # before gymnasium's own seeding, which has its own errors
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
            info[SUMMARY_KEY] = self.sim.task.summary(0)
            self._done = True
        if self._renderer is not None:
            self._renderer.record()
            if self.render_mode == "human":
                self.render()
        return terminated, truncated

    def render(self):
        if self.render_mode is not None:
            check_started(self._started, "render()")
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

    def _info(self) -> dict[str, Any]:
        return team_info(self.sim.task, 0)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        check_options(options)
        obs = self._reset_sim(seed)
        return obs.reshape(-1), self._info()

    def step(self, action):
        self._check_can_step()
        a = as_action_array(action, self.action_space.shape, "team action")
        obs, rew, term, trunc = self.sim.step(a.reshape(self._shape))
        info = self._info()
        terminated, truncated = self._finish(term, trunc, info)
        return obs.reshape(-1), float(rew[0].sum()), terminated, truncated, info


class EgoEnv(_SingleFace):
    """The learner is agent ``learner`` (an index or an agent name; the first by default);
    the teammates (every other agent, in order) run ``teammates``.

    ``teammates`` is ``"expert"`` (the expert registered for the task), a batched policy
    or a factory (see the module docs); it sees the teammates' observations
    ``(1, N-1, obs_dim)`` and is reset with the env.
    """

    def __init__(self, task_cls: type[Task], render_mode: str | None = None,
                 teammates: Any = "expert", learner: int | str = 0, **config: Any):
        super().__init__(task_cls, render_mode, **config)
        task = self.sim.task
        self.observation_space, self.action_space = ego_spaces(task)
        self.learner = learner_index(task, learner)
        self._mates = teammate_ids(task, self.learner)
        self._action = np.zeros((1, task.n_agents, task.act_high.shape[0]))
        self.teammates = teammate_policy(task, 1, teammates, self.learner)
        self._obs = None

    def _info(self) -> dict[str, Any]:
        return ego_info(self.sim.task, 0, self.learner)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        check_options(options)
        obs = self._reset_sim(seed)
        if hasattr(self.teammates, "reset"):
            self.teammates.reset()
        self._obs = obs
        return obs[0, self.learner], self._info()

    def step(self, action):
        self._check_can_step()
        me, mates = self.learner, self._mates
        self._action[0, me] = as_action_array(action, self.action_space.shape, "ego action")
        # teammates' commands pass through the float32 action space like any policy's
        self._action[0, mates] = np.asarray(self.teammates.act(self._obs[:, mates]), dtype=np.float32)
        obs, rew, term, trunc = self.sim.step(self._action)
        self._obs = obs
        info = self._info()
        terminated, truncated = self._finish(term, trunc, info)
        return obs[0, me], float(rew[0, me]), terminated, truncated, info


class TeamVectorEnv(ExactCopy, VectorEnv):
    """``num_envs`` teams in one batched simulator (no copies, no subprocesses).

    Infos are those of ``gymnasium.vector.SyncVectorEnv`` over the single team env, key for
    key, dtype for dtype (:mod:`mrenvs.faces.infos`): ``info[name]`` ``(num_envs, n_agents)``
    with the mask ``info["_" + name]``; where episodes ended, ``info["episode_summary"]`` (the
    dict of arrays ``VectorEnv._add_info`` makes) and its mask. Autoreset is Gymnasium's, in
    the mode ``autoreset_mode`` (see the module docs); ``reset(options={"reset_mask": mask})``
    restarts the masked envs only. ``max_episode_steps`` shorter than the configured horizon
    cuts the episodes there, as the ``TimeLimit`` of the ``"sync"`` mode would, with a warning.
    """

    #: the per-step infos hold the learner's values only (the ego face)
    _ego_info = False
    #: the agent whose values the ego face's infos hold
    learner = 0

    #: whether rows may restart outside a next-step autoreset (same-step and disabled modes,
    #: ``reset_mask``): a face whose observation holds a batched expert's proposal may not
    _partial_resets = True

    def __init__(self, task_cls: type[Task], num_envs: int = 1, render_mode: str | None = None,
                 max_episode_steps: int | None = None, *,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP, **config: Any):
        self.render_mode = check_render_mode(render_mode)
        self.autoreset_mode = check_autoreset_mode(autoreset_mode, self._partial_resets, type(self).__name__)
        self.metadata = {"render_modes": render_modes(), "render_fps": task_cls.render_fps,
                         "autoreset_mode": self.autoreset_mode, "task": task_cls.name}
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
        #: the step of gymnasium's ``TimeLimit`` over each single env of a ``SyncVectorEnv``: the
        #: horizon, or a shorter ``max_episode_steps``
        self._time_limit = time_limit(max_episode_steps, self.sim.max_cycles, task_cls.name) \
            or self.sim.max_cycles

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
        """Reset every env, or with ``options={"reset_mask": mask}`` (a bool array
        ``(num_envs,)``) only the masked ones, as ``SyncVectorEnv`` does: the other rows keep
        their observation and episode, and the infos hold the reset rows only."""
        check_options(options, VECTOR_RESET_OPTIONS)
        mask = reset_mask(options, self.num_envs)
        if mask is None:
            obs = self.sim.reset(seed=seed)
            self._autoreset[:] = False
            self._started = True
            self._on_reset(obs, None)
            if self._renderer is not None:
                self._renderer.clear()
                self._renderer.record()
            return self._view(obs), self._infos(None)
        if not self._started:
            raise RuntimeError("reset(options={'reset_mask': ...}) before the first full reset()")
        if not self._partial_resets:
            raise ValueError(f"{type(self).__name__} resets every env or none: its expert proposes once "
                             f"per step for the whole batch (reset_mask needs vectorization_mode='sync')")
        ids = np.flatnonzero(mask)
        self.sim.reset(seed=masked_seeds(seed, ids, self.num_envs), env_ids=ids, observe=False)
        self._autoreset[ids] = False
        obs = self.sim.observe()
        self._on_reset(obs, ids)
        if self._renderer is not None and 0 in ids:
            self._renderer.clear()
            self._renderer.record()
        # SyncVectorEnv keeps the other rows' last observation (the batch is observed again
        # here, and an unreset row's observation is what its last step returned)
        return self._view(obs), only_rows(self._infos(None), ids, self.num_envs)

    def step(self, actions):
        if not self._started:
            raise RuntimeError("step() called before reset()")
        again = self._autoreset
        if self.autoreset_mode == AutoresetMode.DISABLED and again.any():
            raise RuntimeError(
                f"step() on env(s) {np.flatnonzero(again).tolist()} whose episode ended, with "
                f"autoreset_mode=DISABLED: reset them first with reset(options={{'reset_mask': mask}})")
        a = as_action_array(actions, self.action_space.shape, "vector action")
        rew, term, trunc = self.sim.advance(self._command(a))
        reward = self._reward(rew)
        terminated = reduce_short_axis(np.logical_or, term, 1)
        truncated = reduce_short_axis(np.logical_and, trunc, 1) & ~terminated
        ended = terminated | truncated  # by the env itself: these rows have their summary
        # gymnasium's TimeLimit: truncated at its step, also where the episode terminated there
        # (a cut before the horizon has no summary)
        truncated |= self.sim.steps >= self._time_limit
        done = terminated | truncated
        ids = np.flatnonzero(again) if again.any() else None
        if ids is not None:
            # next-step mode: the rows stepped after their episode ended start again; the
            # batch is then observed once (the stepped rows' values are the same either way)
            self.sim.reset(env_ids=ids, observe=False)
            reward[ids] = 0.0
            terminated[ids] = False
            truncated[ids] = False
            done[ids] = False
            ended[ids] = False
        obs = self.sim.observe()
        if ids is not None:
            self._on_reset(obs, ids)
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            return self._same_step_reset(obs, reward, terminated, truncated, done, ended)
        infos = self._infos(np.flatnonzero(ended))
        self._autoreset = done
        self._last_obs = obs
        if self._renderer is not None:
            self._renderer.record()
        return self._view(obs), reward, terminated, truncated, infos

    def _same_step_reset(self, obs, reward, terminated, truncated, done, ended):
        """Same-step autoreset, as ``SyncVectorEnv`` does it: the finished rows' last
        observation and info go under ``final_obs`` / ``final_info`` (masked to those rows),
        the rows restart at once, and the observation and per-step infos they return are
        those of the new episode."""
        ids = np.flatnonzero(done)
        final_view = self._view(obs)
        final_info = only_rows(self._infos(np.flatnonzero(ended)), ids, self.num_envs)
        final_obs = np.full(self.num_envs, None, dtype=object)
        for i in ids.tolist():
            final_obs[i] = final_view[i].copy()
        if self._renderer is not None:
            self._renderer.record()
        self.sim.reset(env_ids=ids, observe=False)
        obs = self.sim.observe()
        self._on_reset(obs, ids)
        if self._renderer is not None and 0 in ids:
            self._renderer.clear()
            self._renderer.record()
        step_info = self._infos(None)
        finals = {"final_obs": final_obs, "_final_obs": done.copy(),
                  "final_info": final_info, "_final_info": done.copy()}
        # key order of SyncVectorEnv's merge: env 0's keys come first
        infos = {**finals, **step_info} if done[0] else {**step_info, **finals}
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._last_obs = obs
        return self._view(obs), reward, terminated, truncated, infos

    def _infos(self, finished: np.ndarray | None) -> dict[str, Any]:
        """The infos ``SyncVectorEnv`` would build, batched: the per-step values as whole
        arrays, and the summaries of the envs that finished merged as Gymnasium's
        ``_add_info`` would (:func:`~mrenvs.faces.infos.add_vector_infos`, one key at a time),
        so a step where none ends has no per-env Python work."""
        task = self.sim.task
        info = batched_info(step_values(task), self._ego_info, self.learner)
        if finished is not None and len(finished):
            columns = task.summary_columns(finished)
            if columns is not None:
                info = add_summary_columns(info, SUMMARY_KEY, columns, finished, self.num_envs)
            else:
                summaries = [{SUMMARY_KEY: s} for s in task.summaries(finished)]
                info = add_vector_infos(info, summaries, finished.tolist(), self.num_envs)
                nan_as_none(info[SUMMARY_KEY])  # a None stays None beside another env's number
        return info

    def render(self):
        if self.render_mode is not None:
            check_started(self._started, "render()")
        return render_frame(self._renderer, self.render_mode, self.metadata["render_fps"])

    def close_extras(self, **kwargs: Any) -> None:
        # getattr: VectorEnv.__del__ closes an env whose __init__ raised before this was set
        renderer = getattr(self, "_renderer", None)
        if renderer is not None:
            renderer.close()


class EgoVectorEnv(TeamVectorEnv):
    """``num_envs`` ego envs in one batch: row ``e`` is agent ``learner`` (index or name, the
    first by default) of env ``e``; the teammates of every env run one batched policy,
    ``teammates`` (the task's registered expert by default, see the module docs;
    ``gymnasium.make_vec`` on the Ego ids). Infos hold the learner's values, ``(num_envs,)``
    per name, as ``SyncVectorEnv`` over the ego env."""

    _ego_info = True

    def __init__(self, task_cls: type[Task], num_envs: int = 1, render_mode: str | None = None,
                 teammates: Any = "expert", max_episode_steps: int | None = None,
                 learner: int | str = 0, **config: Any):
        super().__init__(task_cls, num_envs, render_mode, max_episode_steps, **config)
        task = self.sim.task
        self.single_observation_space, self.single_action_space = ego_spaces(task)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self.learner = learner_index(task, learner)
        self._mates = teammate_ids(task, self.learner)
        self.teammates = teammate_policy(task, num_envs, teammates, self.learner)
        self._last_obs = np.zeros((num_envs, task.n_agents, task.obs_low.shape[0]), np.float32)

    def _view(self, obs: np.ndarray) -> np.ndarray:
        return obs[:, self.learner]

    def _command(self, actions: np.ndarray) -> np.ndarray:
        full = np.empty(self._shape)
        full[:, self.learner] = actions
        full[:, self._mates] = np.asarray(self.teammates.act(self._last_obs[:, self._mates]),
                                          dtype=np.float32)
        return full

    def _reward(self, rew: np.ndarray) -> np.ndarray:
        return rew[:, self.learner]

    def _on_reset(self, obs: np.ndarray, env_ids: np.ndarray | None) -> None:
        if hasattr(self.teammates, "reset"):
            self.teammates.reset(env_ids)
        self._last_obs = obs
