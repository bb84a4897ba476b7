"""Residual Gymnasium faces: the learner's action corrects the task's expert.

Residual learning keeps what the expert guarantees and learns only a bounded correction.
Every step, the expert registered for the task (:mod:`mrenvs.faces.policies`; batched, one
instance per face) reads the agents' observations and proposes its normalised action
``a_expert``; the face applies::

    a = clip(a_expert + residual_scale * correction, -1, 1)

``correction`` is the learner's action in ``[-1, 1]``, so ``residual_scale`` (a keyword of
every residual face, ``gymnasium.make(id, residual_scale=...)``; default
:data:`DEFAULT_RESIDUAL_SCALE`, the bound of ``train.py``'s residual mode) bounds how far
the applied action may move from the expert's, in normalised action units. The expert's
proposal passes through the float32 action space like any policy's (``clip`` of its float32
cast), so a zero correction applies exactly what the expert applies in
``mrenvs.parallel_env`` (same seed, same configuration): the same trajectories, bit for bit.

Observation: the face's usual observation with the expert's proposal for this step appended
(what the correction is relative to, in ``[-1, 1]``; a diverged expert's non-finite proposal
counts as 0):

* team form (:class:`ResidualTeamEnv`, :class:`ResidualTeamVectorEnv`): every agent's
  observation stacked (agents in ``possible_agents`` order), then every agent's
  ``a_expert`` stacked, ``N * obs_dim + N * act_dim`` values; the action is every agent's
  correction stacked, ``N * act_dim``; reward the sum of the agents';
* ego form (:class:`ResidualEgoEnv`, :class:`ResidualEgoVectorEnv`): the learner's
  observation then its own ``a_expert``, ``obs_dim + act_dim`` values; the action is the
  learner's correction; the teammates run ``teammates`` (the expert by default) as in
  :class:`~mrenvs.faces.gym_env.EgoEnv`, whose ``learner=`` keyword (index or agent name)
  picks the agent.

The expert is queried once per step, on the observation it is appended to, and reset with
its env (the vector forms: the rows that reset), exactly as a loop that runs the expert
would; infos, episode ends, autoreset and ``max_episode_steps`` are those of the plain faces.

Normalisation: the face's observation is the task's own (seconds, metres, velocities up to
~1e4, bounded by the task's observation bounds) beside a proposal already in ``[-1, 1]``, and
its reward is the task's. A learner normalises both as it does for the plain faces: the
rl-zoo3 hyperparameters of every residual id (``mrenvs.rl_zoo3``) train behind SB3's
``VecNormalize`` (observations and rewards), as ``train.py``'s residual mode does by default;
the statistics travel with the trained policy, not with the env, so the face itself stays
stationary and its zero correction stays the expert bit for bit.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

from ..core.task import Task
from ..core.validation import as_action_array, check_options
from .gym_env import EgoEnv, EgoVectorEnv, TeamEnv, TeamVectorEnv
from .parallel import public_info
from .policies import make_expert

#: the default bound of the correction, in normalised action units (as train.py's residual
#: mode: ``residual_scale`` in agents/training/hyperparams.toml)
DEFAULT_RESIDUAL_SCALE = 0.3


def check_residual_scale(residual_scale: Any) -> float:
    """``residual_scale`` as a float, or a ValueError naming it: a finite number > 0."""
    if isinstance(residual_scale, bool) or not isinstance(residual_scale, (int, float, np.number)):
        raise ValueError(f"residual_scale must be a number > 0, got {residual_scale!r}")
    scale = float(residual_scale)
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"residual_scale must be a finite number > 0, got {residual_scale!r}")
    return scale


def expert_proposal(expert: Any, obs: np.ndarray) -> np.ndarray:
    """The expert's normalised actions for ``obs (E, n, obs_dim)``, through the float32 action
    space (cast, then clipped to ``[-1, 1]`` as the simulator would; a non-finite value, which
    a diverged expert may give, as 0), as float64."""
    proposal = np.asarray(expert.act(obs), dtype=np.float32)
    # a diverged expert (non-finite proposal) proposes nothing: the observation stays inside
    # its space and the learner's correction alone acts
    proposal = np.nan_to_num(proposal, nan=0.0, posinf=0.0, neginf=0.0)
    return np.clip(proposal, -1.0, 1.0).astype(np.float64)


def apply_correction(proposal: np.ndarray, correction: np.ndarray, scale: float) -> np.ndarray:
    """``clip(proposal + scale * correction, -1, 1)``: the applied normalised action."""
    return np.clip(proposal + scale * correction, -1.0, 1.0)


def _with_proposal(space: spaces.Box, n: int, act_dim: int) -> spaces.Box:
    """``space`` with ``n * act_dim`` values in ``[-1, 1]`` appended (the expert's proposal)."""
    bound = np.ones(n * act_dim, np.float32)
    return spaces.Box(np.concatenate([space.low, -bound]), np.concatenate([space.high, bound]),
                      dtype=np.float32)


def _observation(obs: np.ndarray, proposal: np.ndarray) -> np.ndarray:
    """Rows ``(E, k, obs_dim)`` and proposals ``(E, k, act_dim)`` -> ``(E, k * (obs_dim + act_dim))``."""
    e = obs.shape[0]
    return np.concatenate([obs.reshape(e, -1), proposal.reshape(e, -1).astype(np.float32)], axis=1)


class ResidualTeamEnv(TeamEnv):
    """The team face, residual: the action corrects every agent's expert action (module docs)."""

    def __init__(self, task_cls: type[Task], render_mode: str | None = None,
                 residual_scale: float = DEFAULT_RESIDUAL_SCALE, **config: Any):
        self.residual_scale = check_residual_scale(residual_scale)
        super().__init__(task_cls, render_mode, **config)
        task = self.sim.task
        self.observation_space = _with_proposal(self.observation_space, task.n_agents,
                                                task.act_high.shape[0])
        self.expert = make_expert(public_info(task), None, 1)
        self._proposal = np.zeros(self._shape)

    def _observe(self, obs: np.ndarray) -> np.ndarray:
        self._proposal = expert_proposal(self.expert, obs)
        return _observation(obs, self._proposal)[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        check_options(options)
        obs = self._reset_sim(seed)
        self.expert.reset()
        return self._observe(obs), self._info()

    def step(self, action):
        self._check_can_step()
        correction = as_action_array(action, self.action_space.shape, "residual team action")
        applied = apply_correction(self._proposal, correction.reshape(self._shape), self.residual_scale)
        obs, rew, term, trunc = self.sim.step(applied)
        info = self._info()
        terminated, truncated = self._finish(term, trunc, info)
        return self._observe(obs), float(rew[0].sum()), terminated, truncated, info


class ResidualEgoEnv(EgoEnv):
    """The ego face, residual: the action corrects the learner's expert action; the teammates
    run ``teammates`` (module docs)."""

    def __init__(self, task_cls: type[Task], render_mode: str | None = None,
                 teammates: Any = "expert", learner: int | str = 0,
                 residual_scale: float = DEFAULT_RESIDUAL_SCALE, **config: Any):
        self.residual_scale = check_residual_scale(residual_scale)
        super().__init__(task_cls, render_mode, teammates, learner, **config)
        task = self.sim.task
        self.observation_space = _with_proposal(self.observation_space, 1, task.act_high.shape[0])
        self.expert = make_expert(public_info(task), np.array([self.learner]), 1)
        self._proposal = np.zeros((1, 1, task.act_high.shape[0]))

    def _observe(self, obs: np.ndarray) -> np.ndarray:
        self._proposal = expert_proposal(self.expert, obs[:, [self.learner]])
        return _observation(obs[:, [self.learner]], self._proposal)[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        _, info = super().reset(seed=seed, options=options)
        self.expert.reset()
        return self._observe(self._obs), info

    def step(self, action):
        self._check_can_step()
        me, mates = self.learner, self._mates
        correction = as_action_array(action, self.action_space.shape, "residual ego action")
        self._action[0, me] = apply_correction(self._proposal[0, 0], correction, self.residual_scale)
        self._action[0, mates] = np.asarray(self.teammates.act(self._obs[:, mates]), dtype=np.float32)
        obs, rew, term, trunc = self.sim.step(self._action)
        self._obs = obs
        info = self._info()
        terminated, truncated = self._finish(term, trunc, info)
        return self._observe(obs), float(rew[0, me]), terminated, truncated, info


class ResidualTeamVectorEnv(TeamVectorEnv):
    """``num_envs`` residual team envs in one batch: row ``e`` is :class:`ResidualTeamEnv`'s
    observation and action of env ``e``; one batched expert proposes for every env."""

    # the expert proposes once per step for the whole batch: rows restart only in a step
    _partial_resets = False

    def __init__(self, task_cls: type[Task], num_envs: int = 1, render_mode: str | None = None,
                 max_episode_steps: int | None = None,
                 residual_scale: float = DEFAULT_RESIDUAL_SCALE, **config: Any):
        self.residual_scale = check_residual_scale(residual_scale)
        super().__init__(task_cls, num_envs, render_mode, max_episode_steps, **config)
        task = self.sim.task
        n, act_dim = task.n_agents, task.act_high.shape[0]
        self.single_observation_space = _with_proposal(self.single_observation_space, n, act_dim)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.expert = make_expert(public_info(task), None, num_envs)
        self._proposal = np.zeros(self._shape)

    def _view(self, obs: np.ndarray) -> np.ndarray:
        # called once per reset and step, on the observation the rows return: the expert
        # proposes the next step's action here, after the rows that restarted were reset
        self._proposal = expert_proposal(self.expert, obs)
        return _observation(obs, self._proposal)

    def _command(self, actions: np.ndarray) -> np.ndarray:
        return apply_correction(self._proposal, actions.reshape(self._shape), self.residual_scale)

    def _on_reset(self, obs: np.ndarray, env_ids: np.ndarray | None) -> None:
        self.expert.reset(env_ids)


class ResidualEgoVectorEnv(EgoVectorEnv):
    """``num_envs`` residual ego envs in one batch: row ``e`` is :class:`ResidualEgoEnv`'s
    observation and action of env ``e``."""

    # the expert proposes once per step for the whole batch: rows restart only in a step
    _partial_resets = False

    def __init__(self, task_cls: type[Task], num_envs: int = 1, render_mode: str | None = None,
                 teammates: Any = "expert", max_episode_steps: int | None = None,
                 learner: int | str = 0, residual_scale: float = DEFAULT_RESIDUAL_SCALE,
                 **config: Any):
        self.residual_scale = check_residual_scale(residual_scale)
        super().__init__(task_cls, num_envs, render_mode, teammates, max_episode_steps, learner,
                         **config)
        task = self.sim.task
        act_dim = task.act_high.shape[0]
        self.single_observation_space = _with_proposal(self.single_observation_space, 1, act_dim)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.expert = make_expert(public_info(task), np.array([self.learner]), num_envs)
        self._proposal = np.zeros((num_envs, 1, act_dim))

    def _view(self, obs: np.ndarray) -> np.ndarray:
        # once per reset and step, after the restarted rows were reset (ResidualTeamVectorEnv)
        own = obs[:, [self.learner]]
        self._proposal = expert_proposal(self.expert, own)
        return _observation(own, self._proposal)

    def _command(self, actions: np.ndarray) -> np.ndarray:
        full = super()._command(actions)
        full[:, self.learner] = apply_correction(self._proposal[:, 0], full[:, self.learner],
                                                 self.residual_scale)
        return full

    def _on_reset(self, obs: np.ndarray, env_ids: np.ndarray | None) -> None:
        super()._on_reset(obs, env_ids)
        self.expert.reset(env_ids)


#: face name (:data:`mrenvs.core.registry.FACES`) -> (single env class, native vector env class)
FACE_CLASSES: dict[str, tuple[type, type]] = {
    "team": (TeamEnv, TeamVectorEnv),
    "ego": (EgoEnv, EgoVectorEnv),
    "residual": (ResidualTeamEnv, ResidualTeamVectorEnv),
    "ego_residual": (ResidualEgoEnv, ResidualEgoVectorEnv),
}

__all__ = ["DEFAULT_RESIDUAL_SCALE", "FACE_CLASSES", "ResidualEgoEnv", "ResidualEgoVectorEnv",
           "ResidualTeamEnv", "ResidualTeamVectorEnv", "apply_correction", "check_residual_scale",
           "expert_proposal"]
