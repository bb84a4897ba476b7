"""mrenvs as TorchRL environments: a native batched ``EnvBase`` and the PettingZoo route.

:class:`MultiRobotEnv` steps ``num_envs`` copies of a task in the batched core
(:class:`~mrenvs.core.sim.BatchedSim`), with no per-env or per-agent Python path, the way
VMAS's TorchRL env steps its vectorised simulator. One step of the batch is one TorchRL
step of ``batch_size=[num_envs]``::

    >>> from mrenvs.integrations.torchrl import MultiRobotEnv
    >>> env = MultiRobotEnv("target_enclosing", num_envs=32, seed=0)
    >>> td = env.rollout(10)
    >>> td["next", "agents", "reward"].shape              # (num_envs, steps, n_agents, 1)
    torch.Size([32, 10, 6, 1])

The tensordict, per agent group ``g`` (:attr:`MultiRobotEnv.group_map`; every robot of a task
is one kind, in the group ``"agents"``; the dislodging task's adversarial enemy,
``enemy="agent"``, is a group of its own, ``"enemy"``):

* ``(g, "observation")`` float32 ``(n_g, obs_dim)``, bounded by the task's observation bounds
  (``task.obs_low/obs_high``, the columns named by ``task.obs_layout``);
* ``(g, "action")`` float32 ``(n_g, act_dim)`` in ``[-1, 1]``, mapped onto the task's physical
  bounds as in every other face (out-of-range actions saturate);
* ``(g, "reward")`` float32 ``(n_g, 1)``, each agent's own reward;
* ``(g, "info", name)`` float32 ``(n_g, 1)`` for every per-step metric of the task and its
  constraint ``cost`` (:func:`mrenvs.faces.infos.step_values`): fixed keys from reset on;
* ``"state"`` float32 ``(state_dim,)``, the task's global state for centralised critics;
* ``"done"``, ``"terminated"`` (a failure: the state turned non-finite) and ``"truncated"``
  (the horizon, ``max_cycles`` or ``episode_time``), bool ``(1,)``, for the whole env, as
  every agent of an env ends together.

The episode summary (lists, strings, nested dicts) has no fixed spec, so it stays out of the
tensordict: after each step :attr:`MultiRobotEnv.episode_summaries` maps the rows whose
episode ended on that step to their summary, and :attr:`MultiRobotEnv.last_summaries` keeps
each row's latest one.

Seeding: ``seed=s`` (or ``env.set_seed(s)``) makes the next reset restart row ``i`` with
``s + i``, so row ``i`` replays ``mrenvs.parallel_env(name).reset(seed=s + i)`` step for step;
without a seed each row draws fresh entropy. Partial resets (``"_reset"`` masks, TorchRL's
autoreset in ``rollout`` and the collectors) restart the masked rows only, continuing their
generators as the single env's ``reset()`` without a seed does.

Normalisation: :func:`normalized` (or :func:`normalization_transforms`, for BenchMARL's task
transforms) puts TorchRL's own transforms in front of the learner: a running observation
normaliser (:class:`RunningObservationNorm`, TorchRL's ``VecNormV2``) and a ``RewardScaling`` by
a constant factor. A trained policy acts on ``(observation - loc) / scale`` with the statistics
of :meth:`RunningObservationNorm.loc_scale` at the time its weights were taken.

:func:`make_env` is the other route: TorchRL's own ``PettingZooWrapper`` over the parallel env
(one env per instance, a Python loop per agent).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

try:
    import torch
    from tensordict import TensorDict, TensorDictBase
    from torchrl.data import Bounded, Categorical, Composite, Unbounded
    from torchrl.envs import EnvBase, TransformedEnv
    from torchrl.envs.transforms import Compose, RewardScaling, VecNormV2
    from torchrl.envs.utils import MarlGroupMapType, check_marl_grouping
except ImportError as exc:  # torch is optional for mrenvs
    raise ImportError(f"mrenvs.integrations.torchrl needs torchrl and tensordict, the marl extra "
                      f"(pip install \"mrenvs[marl]\", see the README): {exc}") from exc

from ..catalog import task_module
from ..core.sim import BatchedSim
from ..core.validation import ActionError, as_action_array
from ..faces.infos import step_values

#: the group of the robots every task has (BenchMARL's and VMAS's default group name)
AGENTS_GROUP = "agents"

_CPU = torch.device("cpu")
FLOAT32_MAX = float(np.finfo(np.float32).max)
_KIND = re.compile(r"^(.*?)(?:_\d+)?$")


def agent_kind(agent: str) -> str:
    """The kind of an agent: its name without the ``_<index>`` suffix (``robot_3`` -> ``robot``)."""
    match = _KIND.match(agent)
    return match.group(1) if match else agent


def default_group_map(agents: Sequence[str]) -> dict[str, list[str]]:
    """One group per agent kind: the first agent's kind (the task's robots) is ``"agents"``;
    an agent of another kind (dislodging's adversarial ``enemy``) is in a group named after
    its kind."""
    robots = agent_kind(agents[0])
    groups: dict[str, list[str]] = {}
    for agent in agents:
        kind = agent_kind(agent)
        groups.setdefault(AGENTS_GROUP if kind == robots else kind, []).append(agent)
    return groups


def _as_group_map(group_map: Any, agents: list[str]) -> dict[str, list[str]]:
    if group_map is None:
        return default_group_map(agents)
    if isinstance(group_map, MarlGroupMapType):
        return group_map.get_group_map(agents)
    if not isinstance(group_map, Mapping):
        raise TypeError("group_map must be None, a torchrl MarlGroupMapType or a dict {group: [agents]}, "
                        f"got {type(group_map).__name__}")
    groups = {str(g): list(members) for g, members in group_map.items()}
    for group in groups:
        if group in ("state", "done", "terminated", "truncated", "_reset"):
            raise ValueError(f"group name {group!r} is a key of the env's own tensordict entries")
    check_marl_grouping(groups, agents)  # every agent exactly once, no empty group
    return groups


class MultiRobotEnv(EnvBase):
    """The native batched TorchRL env of a task (see the module docs for its tensordict).

    Args:
        task: a task name of ``mrenvs.TASKS``.
        num_envs: the batch size (``batch_size=[num_envs]``).
        seed: seed of the first reset (row ``i`` gets ``seed + i``); ``None`` for fresh entropy.
        device: where the tensors are delivered (the simulation runs in NumPy on the CPU).
        group_map: ``None`` (one group per agent kind, :func:`default_group_map`), a
            ``torchrl.envs.utils.MarlGroupMapType`` or a dict ``{group: [agent names]}``.
        **config: the task's configuration keywords (those of ``mrenvs.parallel_env(task)``);
            a bad key or value raises :class:`mrenvs.ConfigError`.
    """

    batch_locked = True

    def __init__(self, task: str, num_envs: int = 1, *, seed: int | None = None,
                 device: Any = None, group_map: Any = None, **config: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        num_envs = int(num_envs)
        task_cls = task_module(task).Task  # raises for an unknown task, naming the tasks
        cfg = task_cls.Config.from_kwargs(**config)
        super().__init__(device=torch.device("cpu") if device is None else device,
                         batch_size=torch.Size([num_envs]))
        self.task_name = task
        self.task_config = cfg
        self.num_envs = num_envs
        self.sim = BatchedSim(task_cls, cfg, num_envs=num_envs)
        sim_task = self.sim.task
        self.agent_names: list[str] = list(sim_task.agents)
        self.n_agents = len(self.agent_names)
        self.group_map: dict[str, list[str]] = _as_group_map(group_map, self.agent_names)
        index = {a: i for i, a in enumerate(self.agent_names)}
        # an index per group, or a slice when the group is a contiguous run (no copies)
        self._rows: dict[str, slice | np.ndarray] = {}
        for group, members in self.group_map.items():
            ids = np.array([index[a] for a in members])
            contiguous = np.array_equal(ids, np.arange(ids[0], ids[0] + len(ids)))
            self._rows[group] = slice(int(ids[0]), int(ids[0]) + len(ids)) if contiguous else ids
        self._act_dim = int(sim_task.act_high.shape[0])
        self._action = np.zeros((num_envs, self.n_agents, self._act_dim), dtype=np.float32)
        #: rows whose episode ended on the last step, and their summaries
        self.episode_summaries: dict[int, dict[str, Any]] = {}
        #: every row's latest episode summary (``None`` until its first episode ends)
        self.last_summaries: list[dict[str, Any] | None] = [None] * num_envs
        # the metric keys are the task's after a reset; the probe's generators are replaced by
        # the first reset's (``_pending_seed``), so it draws nothing a user sees
        self.sim.reset(seed=0, observe=False)
        self.metric_names: tuple[str, ...] = tuple(step_values(sim_task))
        self._pending_seed: tuple[bool, int | None] = (True, None)
        self._has_reset = False  # the probe reset above is not the user's: step() needs reset() first
        self._make_specs()
        if seed is not None:
            self.set_seed(seed)

    # ---- specs ---------------------------------------------------------------------
    def _make_specs(self) -> None:
        task = self.sim.task
        low = torch.as_tensor(np.asarray(task.obs_low, np.float32))
        high = torch.as_tensor(np.asarray(task.obs_high, np.float32))
        obs, act, rew = Composite(), Composite(), Composite()
        for group, members in self.group_map.items():
            n = len(members)
            info = Composite({name: Unbounded(shape=(n, 1), dtype=torch.float32)
                              for name in self.metric_names}, shape=(n,))
            obs[group] = Composite(
                observation=Bounded(low.expand(n, -1).clone(), high.expand(n, -1).clone(),
                                    shape=(n, low.shape[0]), dtype=torch.float32),
                info=info, shape=(n,))
            act[group] = Composite(action=Bounded(-1.0, 1.0, shape=(n, self._act_dim), dtype=torch.float32),
                                   shape=(n,))
            rew[group] = Composite(reward=Unbounded(shape=(n, 1), dtype=torch.float32), shape=(n,))
        obs["state"] = Bounded(torch.as_tensor(np.asarray(task.state_low, np.float32)),
                               torch.as_tensor(np.asarray(task.state_high, np.float32)),
                               shape=(int(np.asarray(task.state_low).shape[0]),), dtype=torch.float32)
        done = Composite({key: Categorical(2, shape=(1,), dtype=torch.bool)
                          for key in ("done", "terminated", "truncated")})
        self.full_observation_spec_unbatched = obs.to(self.device)
        self.full_action_spec_unbatched = act.to(self.device)
        self.full_reward_spec_unbatched = rew.to(self.device)
        self.full_done_spec_unbatched = done.to(self.device)

    # ---- seeding -------------------------------------------------------------------
    def _set_seed(self, seed: int | None) -> None:
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))
                                 or seed < 0):
            raise ValueError(f"seed must be a non-negative integer or None, got {seed!r}")
        self._pending_seed = (True, None if seed is None else int(seed))

    def _seeds_for(self, env_ids: np.ndarray | None) -> int | list[int | None] | None:
        """The seeds of the rows about to reset: the pending seed once, else none (continue)."""
        pending, seed = self._pending_seed
        if not pending:
            return None
        self._pending_seed = (False, None)
        ids = np.arange(self.num_envs) if env_ids is None else env_ids
        if seed is None:  # fresh entropy for every row (BatchedSim keeps its generators otherwise)
            return [None] * len(ids)
        return seed if env_ids is None else [seed + int(i) for i in ids]

    # ---- reset and step ------------------------------------------------------------
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        env_ids = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(self.num_envs).cpu().numpy()
            if not mask.all():
                env_ids = np.flatnonzero(mask)
        if env_ids is None or len(env_ids):  # an all-False mask restarts nothing
            self.sim.reset(seed=self._seeds_for(env_ids), env_ids=env_ids, observe=False)
        self._has_reset = True
        none = torch.zeros((self.num_envs, 1), dtype=torch.bool)
        return self._output(None, none, none.clone(), none.clone())

    def _group_action(self, tensordict: TensorDictBase, group: str, n: int) -> np.ndarray:
        """Group ``group``'s action, checked as every face checks one: the exact shape
        ``(num_envs, n, act_dim)`` (no broadcasting), a real number dtype (booleans refused),
        finite and within float32 before it is cast (:class:`ActionError` otherwise)."""
        key = (group, "action")
        value = tensordict.get(key, None)
        where = f"action {key}"
        if value is None:
            given = sorted(k for k in tensordict.keys(include_nested=True, leaves_only=True)
                           if isinstance(k, tuple) and k[-1] == "action")
            raise ActionError(f"{where} is missing: the env's action keys are "
                              f"{[(g, 'action') for g in self.group_map]}, the tensordict has "
                              f"{given or 'none'}")
        if not isinstance(value, torch.Tensor):
            raise ActionError(f"{where} must be a tensor, got {type(value).__name__}")
        if value.dtype == torch.bool or value.is_complex():
            raise ActionError(f"{where}: action dtype must be a real number type, got {value.dtype}")
        arr = as_action_array(value.detach().cpu().numpy(), (self.num_envs, n, self._act_dim), where)
        if np.abs(arr).max(initial=0.0) > FLOAT32_MAX:
            raise ActionError(f"{where}: entries beyond float32's range (|a| <= {FLOAT32_MAX:.3g}), "
                              f"largest {np.abs(arr).max():.3g}")
        return arr

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        if not self._has_reset:
            raise RuntimeError("step() called before reset()")
        action = self._action
        for group, rows in self._rows.items():
            action[:, rows] = self._group_action(tensordict, group, len(self.group_map[group]))
        reward, term, trunc = self.sim.advance(action)
        terminated = term.any(axis=1)
        truncated = trunc.all(axis=1) & ~terminated
        done = terminated | truncated
        self.episode_summaries = {}
        if done.any():
            finished = np.flatnonzero(done)
            for i, summary in zip(finished.tolist(), self.sim.task.summaries(finished)):
                self.episode_summaries[i] = self.last_summaries[i] = summary
        return self._output(reward, torch.from_numpy(done[:, None]), torch.from_numpy(terminated[:, None]),
                            torch.from_numpy(truncated[:, None]))

    def _output(self, reward: np.ndarray | None, done: torch.Tensor, terminated: torch.Tensor,
                truncated: torch.Tensor) -> TensorDictBase:
        cpu = _CPU
        obs = torch.from_numpy(self.sim.observe())
        values = step_values(self.sim.task)
        # every metric in one float32 block: one conversion per step, then per-group views
        block = np.empty((len(values), self.num_envs, self.n_agents, 1), dtype=np.float32)
        for k, v in enumerate(values.values()):
            block[k, ..., 0] = v
        metrics = torch.from_numpy(block)
        rewards = None if reward is None else torch.from_numpy(reward.astype(np.float32))[..., None]
        source: dict[str, Any] = {"done": done, "terminated": terminated, "truncated": truncated,
                                  "state": torch.from_numpy(self.sim.state())}
        for group, rows in self._rows.items():
            n = len(self.group_map[group])
            info = TensorDict({name: metrics[k, :, rows] for k, name in enumerate(values)},
                              batch_size=(self.num_envs, n), device=cpu)
            entry = {"observation": obs[:, rows], "info": info}
            if rewards is not None:
                entry["reward"] = rewards[:, rows]
            source[group] = TensorDict(entry, batch_size=(self.num_envs, n), device=cpu)
        out = TensorDict(source, batch_size=self.batch_size, device=cpu)
        return out if self.device == cpu else out.to(self.device)

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(task={self.task_name!r}, num_envs={self.num_envs}, "
                f"group_map={self.group_map}, device={self.device})")


class RunningObservationNorm(VecNormV2):
    """TorchRL's ``VecNormV2`` over the agents' observations, with SB3 ``VecNormalize``'s
    memory: every frame weighs the same (``decay=1``), the batch (the envs) pooled into one
    update per step (``reduce_batch_dims``), so the statistics are per agent and per
    observation value, ``(n_agents, obs_dim)``.

    ``VecNormV2`` keeps the running mean of ``x`` and of ``x**2`` and takes their difference as
    the variance; for an observation value that is constant (or nearly) that difference can
    round below zero in float32, and its square root is NaN. Here it is clamped at zero first,
    so such a value is centred and divided by ``eps``, as for an exactly constant one.
    :meth:`loc_scale` is the normalisation ``(x - loc) / scale`` applied at that moment.
    """

    def __init__(self, in_keys: Sequence[Any], eps: float = 1e-4) -> None:
        super().__init__(in_keys=list(in_keys), decay=1.0, eps=eps, reduce_batch_dims=True)

    def _get_loc_scale(self, loc_only: bool = False) -> tuple:
        loc = self._loc  # decay 1: no bias correction
        if loc_only:
            return loc, None
        var = (self._var - loc.pow(2)).apply(lambda v: v.clamp_min(0.0))
        return loc, var.sqrt().apply(lambda v: v.clamp_min(self.eps))

    def _norm(self, data: TensorDictBase, loc: Any, var: Any, count: Any) -> TensorDictBase:
        loc, scale = self._get_loc_scale()
        if self.missing_tolerance:
            keys = list(data.keys(True, True))
            loc, scale = loc.select(*keys), scale.select(*keys)
            if loc.is_empty():
                return data
        return (data - loc) / scale

    def loc_scale(self) -> dict[Any, tuple[np.ndarray, np.ndarray]]:
        """``{observation key: (loc, scale)}`` as float32 arrays ``(n_agents, obs_dim)``; a
        ``RuntimeError`` before the first reset (no statistics yet)."""
        if not bool(self.initialized):
            raise RuntimeError("the observation statistics are empty: the env has not been reset yet")
        loc, scale = self._get_loc_scale()
        def array(td: TensorDictBase, key: Any) -> np.ndarray:
            return td.get(key).detach().cpu().numpy().copy()

        return {key: (array(loc, key), array(scale, key)) for key in self.in_keys}


def normalization_transforms(group_map: Mapping[str, Sequence[str]], *, observations: bool = True,
                             reward_scale: float | None = None) -> list[Any]:
    """TorchRL transforms that normalise a :class:`MultiRobotEnv`'s learning signals.

    ``observations``: a :class:`RunningObservationNorm` over every group's ``(g, "observation")``
    and the global ``"state"`` (a centralised critic's input; running mean and variance,
    updated on every reset and step it sees). ``reward_scale``:
    a ``RewardScaling`` multiplying every group's ``(g, "reward")`` by that positive factor, with
    no shift (adding a constant to every step would change what ending an episode early is
    worth); ``None`` leaves the rewards as they are. ``ValueError`` for a scale that is not a
    finite number > 0.
    """
    out: list[Any] = []
    if observations:
        out.append(RunningObservationNorm([*((g, "observation") for g in group_map), "state"]))
    if reward_scale is not None:
        if isinstance(reward_scale, bool) or not isinstance(reward_scale, (int, float, np.floating)) \
                or not np.isfinite(reward_scale) or reward_scale <= 0:
            raise ValueError(f"reward_scale must be a finite number > 0, got {reward_scale!r}")
        out.append(RewardScaling(loc=0.0, scale=float(reward_scale),
                                 in_keys=[(g, "reward") for g in group_map]))
    return out


def normalized(env: MultiRobotEnv, *, observations: bool = True, reward_scale: float | None = None) -> Any:
    """``env`` as a ``TransformedEnv`` behind :func:`normalization_transforms`::

        >>> env = normalized(MultiRobotEnv("manipulator_consensus", num_envs=16, seed=0), reward_scale=0.01)
        >>> td = env.rollout(50)   # observations centred and scaled by their running statistics
        >>> stats = observation_norm(env).loc_scale()   # what a trained policy needs to act
    """
    return TransformedEnv(env, Compose(*normalization_transforms(
        env.group_map, observations=observations, reward_scale=reward_scale)))


def observation_norm(env: Any) -> RunningObservationNorm | None:
    """The :class:`RunningObservationNorm` among ``env``'s transforms (through nested
    ``TransformedEnv`` wrappers and ``Compose``), or ``None``."""
    while env is not None:
        transform = getattr(env, "transform", None)
        if transform is not None:
            for module in transform.modules():
                if isinstance(module, RunningObservationNorm):
                    return module
        env = getattr(env, "base_env", None)
    return None


def make_env(name: str, **kwargs: Any):
    """The PettingZoo-wrapper route: TorchRL's ``PettingZooWrapper`` over ``mrenvs.parallel_env``.

    One env (``batch_size=[]``), stepped agent by agent in Python; ``kwargs`` are the task's
    configuration. The summary stays out of the infos (``summary_in_infos=False``: TorchRL builds
    fixed info specs from the reset infos) and is read from the parallel env's ``last_summary``
    (``wrapped._env.last_summary``).
    """
    from torchrl.envs import PettingZooWrapper

    parallel = task_module(name).parallel_env(summary_in_infos=False, **kwargs)
    return PettingZooWrapper(parallel, use_mask=False)


__all__ = ["AGENTS_GROUP", "MultiRobotEnv", "RunningObservationNorm", "agent_kind", "default_group_map",
           "make_env", "normalization_transforms", "normalized", "observation_norm"]
