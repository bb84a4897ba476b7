"""The PettingZoo faces: a parallel env over a batch of one, and its AEC view."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from ..core.config import MAX_EPISODE_STEPS, ConfigError
from ..core.copies import ExactCopy
from ..core.layout import Layout
from ..core.sim import BatchedSim
from ..core.task import Task
from ..core.validation import (
    PETTINGZOO_PROBE_OPTIONS,
    ActionError,
    as_action_array,
    check_options,
    check_seed,
    check_started,
)
from .infos import SUMMARY_KEY, agent_infos
from .render import FrameRenderer, check_render_mode, render_frame, render_modes


@dataclass(frozen=True)
class PublicInfo:
    """What any policy may know about a task besides its observations.

    ``params`` is the task's public parameter set (gains, radii, exosystem
    matrices, reference trajectories); ``act_low``/``act_high`` are the physical
    bounds onto which the normalised ``[-1, 1]`` actions are mapped; ``obs_layout``
    names the observation's columns (:class:`mrenvs.core.layout.Layout`): a policy
    reads ``obs_layout.get(obs, "bearing")``, never a raw column index.

    Time reaches a policy here and only here: ``step_dt`` is one env step
    (``dt * action_repeat``), the time between two observations and so the sample period of
    a policy's discrete law (every expert's); ``dt`` is the control period the simulator holds
    an action over inside a step. A task's ``params`` carry neither.
    """

    task: str
    agents: tuple[str, ...]
    dt: float
    step_dt: float
    act_low: np.ndarray
    act_high: np.ndarray
    obs_dim: int
    params: Any
    obs_layout: Layout | None = None


def public_info(task: Task) -> PublicInfo:
    return PublicInfo(
        task=task.name,
        agents=tuple(task.agents),
        dt=task.dt,
        step_dt=task.step_dt,
        act_low=task.act_low.copy(),
        act_high=task.act_high.copy(),
        obs_dim=int(task.obs_low.shape[0]),
        params=task.params,
        obs_layout=task.obs_layout,
    )


class MultiRobotParallelEnv(ExactCopy, ParallelEnv):
    """PettingZoo parallel env over a :class:`BatchedSim` with one env.

    Subclasses set ``task_cls`` and ``metadata`` (see :func:`make_task_module`).

    At the end of an episode the task's summary joins every agent's info under
    ``"episode_summary"`` and is kept as :attr:`last_summary`. ``summary_in_infos=False``
    keeps it out of the infos (only :attr:`last_summary` has it), for consumers that build
    fixed specs from the reset infos and refuse keys that appear later, such as TorchRL's
    ``PettingZooWrapper`` rolling out past an episode end.
    """

    task_cls: type[Task]
    metadata: dict[str, Any] = {"render_modes": render_modes(), "is_parallelizable": True}

    def __init__(self, render_mode: str | None = None, summary_in_infos: bool = True,
                 **config: Any) -> None:
        self.render_mode = check_render_mode(render_mode)
        if not isinstance(summary_in_infos, bool):
            raise TypeError(f"summary_in_infos must be True or False, got {summary_in_infos!r}")
        self.summary_in_infos = summary_in_infos
        #: the summary of the last episode that ended (``None`` before the first end)
        self.last_summary: dict[str, Any] | None = None
        cfg = self.task_cls.Config.from_kwargs(**config)
        self.sim = BatchedSim(self.task_cls, cfg, num_envs=1)
        task = self.sim.task
        self.task_config = cfg
        self.possible_agents = list(task.agents)
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        obs_space = spaces.Box(task.obs_low, task.obs_high, dtype=np.float32)
        act_dim = task.act_high.shape[0]
        self._obs_spaces = {
            a: spaces.Box(obs_space.low, obs_space.high, dtype=np.float32)
            for a in self.possible_agents
        }
        self._act_spaces = {
            a: spaces.Box(-1.0, 1.0, shape=(act_dim,), dtype=np.float32)
            for a in self.possible_agents
        }
        #: PettingZoo's dicts of every agent's spaces (the same objects as the space methods')
        self.observation_spaces = dict(self._obs_spaces)
        self.action_spaces = dict(self._act_spaces)
        self.state_space = spaces.Box(task.state_low, task.state_high, dtype=np.float32)
        self._act_shape = (act_dim,)
        self._needs_reset = True
        self._renderer = FrameRenderer(task) if render_mode is not None else None
        self._action_buf = np.zeros((1, len(self.possible_agents), act_dim))

    # ---- spaces and public information ---------------------------------------
    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_spaces[self._check_agent(agent)]

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_spaces[self._check_agent(agent)]

    def _check_agent(self, agent: str) -> str:
        if agent not in self._index:
            raise KeyError(f"unknown agent {agent!r}; agents are {self.possible_agents}")
        return agent

    @property
    def public(self) -> PublicInfo:
        """Observations aside, everything a policy may use (see :class:`PublicInfo`)."""
        return public_info(self.sim.task)

    @property
    def max_cycles(self) -> int:
        """The horizon in env steps (the task's ``horizon_steps``)."""
        return self.sim.max_cycles

    @max_cycles.setter
    def max_cycles(self, value: int) -> None:
        """A new horizon goes through the configuration (``max_cycles``), as at construction, so
        that the task's windows, buffers and failure cost follow it: the simulator is rebuilt and
        the env must be reset before the next step."""
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) \
                or not 1 <= value <= MAX_EPISODE_STEPS:
            raise ConfigError(f"max_cycles must be an integer in [1, {MAX_EPISODE_STEPS}], got {value!r}")
        cfg = self.task_config.replace(max_cycles=int(value))
        self.sim = BatchedSim(self.task_cls, cfg, num_envs=1)
        self.task_config = cfg
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = FrameRenderer(self.sim.task)
        self.agents = []
        self._needs_reset = True

    # ---- API --------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode. ``seed``: None or a non-negative integer (numpy integers too).
        ``options``: no key is accepted (``ValueError`` naming the key) except ``"options"``,
        PettingZoo's API-test probe, which is ignored."""
        check_options(options, ignored=PETTINGZOO_PROBE_OPTIONS)
        obs = self.sim.reset(seed=check_seed(seed))[0]
        self.agents = list(self.possible_agents)
        self._needs_reset = False
        if self._renderer is not None:
            self._renderer.clear()
            self._renderer.record()
        observations = dict(zip(self.agents, obs))
        return observations, agent_infos(self.sim.task, 0, self.agents)

    def step(self, actions: dict[str, Any]):
        if self._needs_reset:
            raise RuntimeError("step() called before reset()")
        if not self.agents:
            raise RuntimeError("step() called after every agent is done; call reset()")
        if not isinstance(actions, dict):
            raise ActionError(f"actions must be a dict keyed by agent, got {type(actions).__name__}")
        index = self._index
        live = self.agents
        for agent in actions:
            if agent not in index:
                raise KeyError(f"unknown agent {agent!r} in actions; agents are {live}")
        if len(actions) != len(live):
            missing = [a for a in live if a not in actions]
            raise ActionError(f"missing action for agent(s) {missing}" if missing else
                              f"actions given for finished agents {sorted(set(actions) - set(live))}")
        buf = self._action_buf
        for agent, action in actions.items():
            buf[0, index[agent]] = as_action_array(action, self._act_shape, f"agent {agent!r}")
        obs, rew, term, trunc = self.sim.step(buf)
        agents = live
        task = self.sim.task
        observations = dict(zip(agents, obs[0]))
        rewards = dict(zip(agents, rew[0].tolist()))
        terminations = dict(zip(agents, term[0].tolist()))
        truncations = dict(zip(agents, trunc[0].tolist()))
        infos = agent_infos(task, 0, agents)
        if term[0].any() or trunc[0].any():
            summary = self.last_summary = task.summary(0)
            if self.summary_in_infos:
                for agent in agents:
                    infos[agent][SUMMARY_KEY] = summary
            self.agents = []
        if self._renderer is not None:
            self._renderer.record()
            if self.render_mode == "human":
                self.render()
        return observations, rewards, terminations, truncations, infos

    def state(self) -> np.ndarray:
        if self._needs_reset:
            raise RuntimeError("state() called before reset()")
        return self.sim.state()[0]

    def render(self) -> np.ndarray | None:
        if self.render_mode is not None:
            check_started(not self._needs_reset, "render()")
        return render_frame(self._renderer, self.render_mode, self.metadata.get("render_fps", 20))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()


class CheckedAECWrapper(parallel_to_aec_wrapper):
    """PettingZoo's AEC view of a parallel env that checks each action at the ``step`` that
    receives it.

    PettingZoo's conversion collects the actions and steps the parallel env at the last agent,
    so a NaN sent by the first robot would be refused only at the last robot's step, and again
    at every later step until a reset. Here the acting agent's bad action raises
    :class:`~mrenvs.core.validation.ActionError` at once and is not kept: the agent is still
    the one to act, and a good action then works.
    """

    def step(self, action: Any) -> None:
        agent = getattr(self, "agent_selection", None)
        terms, truncs = getattr(self, "terminations", {}), getattr(self, "truncations", {})
        if agent in terms and not (terms[agent] or truncs[agent]):  # a dead agent's action is None
            as_action_array(action, self.action_space(agent).shape, f"agent {agent!r}")
        elif agent in terms and action is not None:
            raise ActionError(f"agent {agent!r} is done (terminated or truncated): its only valid "
                              f"action is None (got {type(action).__name__}); step(None) removes it")
        super().step(action)


def make_aec(parallel: ParallelEnv, ordered: bool = True):
    """The AEC view of a parallel env (PettingZoo's conversion, actions checked at once)."""
    aec = CheckedAECWrapper(parallel)
    return OrderEnforcingWrapper(aec) if ordered else aec


@functools.cache
def parallel_class(task_cls: type[Task]) -> type[MultiRobotParallelEnv]:
    """The parallel env class of ``task_cls``, with its PettingZoo metadata.

    One class per task (cached), which pickles as the recipe ``parallel_class(task_cls)``
    (:mod:`mrenvs.core.copies`): it is made here, not found by name in a module.
    """
    name = f"{task_cls.name}_v{task_cls.version}"
    return type(
        f"{''.join(p.title() for p in task_cls.name.split('_'))}ParallelEnv",
        (MultiRobotParallelEnv,),
        {
            "task_cls": task_cls,
            "metadata": {
                "name": name,
                "render_modes": render_modes(),
                "render_fps": task_cls.render_fps,
                "is_parallelizable": True,
            },
            "__doc__": task_cls.__doc__,
            "__rebuild__": (parallel_class, (task_cls,)),
        },
    )
