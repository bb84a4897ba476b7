"""The batched simulator: one task, ``num_envs`` copies, one step path.

Every face (PettingZoo parallel/AEC, Gymnasium team/ego, vector envs) is a
view over a :class:`BatchedSim`. The action arrives normalised to ``[-1, 1]``,
is clipped there (documented behaviour: out-of-range actions saturate at the
bound), mapped affinely onto the task's physical bounds, handed to the task's
network layer and held over the control period while RK4 integrates.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .channels import ObservationChannel, refuse_undeclared_messages
from .copies import ExactCopy
from .envelope import keep_inside
from .task import Task
from .validation import ActionError, SeedError, check_seed


def make_rngs(seed: int | Sequence[int | None] | None, num_envs: int) -> list[np.random.Generator]:
    """Per-env generators: env ``i`` of a batch reset with ``seed=s`` gets ``s + i``.

    This matches Gymnasium's vector convention, so row ``i`` of a batch behaves as
    a single env reset with ``seed + i``. A seed is ``None`` or a non-negative integer
    (NumPy integers too), or a sequence of those, one per env; anything else raises
    :class:`~mrenvs.core.validation.SeedError` (a ``TypeError``) naming ``seed``.
    """
    if seed is None:
        base = np.random.SeedSequence()
        return [np.random.default_rng(s) for s in base.spawn(num_envs)]
    if isinstance(seed, (int, np.integer, bool, np.bool_)):
        base_seed = check_seed(seed)
        return [np.random.default_rng(base_seed + i) for i in range(num_envs)]
    if isinstance(seed, (str, bytes, dict)) or not isinstance(seed, (Sequence, np.ndarray)) \
            or np.ndim(seed) != 1:  # a 0-d array is not a sequence of seeds
        raise SeedError(f"seed must be None, a non-negative integer or a sequence of {num_envs} of "
                        f"them, got {seed!r} ({type(seed).__name__})")
    seeds = [check_seed(s, f"seed[{k}]") for k, s in enumerate(seed)]
    if len(seeds) != num_envs:
        raise SeedError(f"expected {num_envs} seeds, got {len(seeds)}")
    return [np.random.default_rng(s) for s in seeds]


class BatchedSim(ExactCopy):
    """Owns a task instance, its per-env generators, clocks and step counters.

    ``copy.deepcopy`` and ``pickle`` give an exact, independent twin (:mod:`mrenvs.core.copies`)."""

    def __init__(self, task_cls: type[Task], config: Any, num_envs: int = 1) -> None:
        if isinstance(num_envs, (bool, np.bool_)) or not isinstance(num_envs, (int, np.integer)) \
                or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        num_envs = int(num_envs)
        self.task = task_cls(config, num_envs)
        # the channels (mrenvs.core.channels): sensing on the task's observation fields, and the
        # messages the task declared (a configured message effect needs declared messages)
        self.obs_channel = ObservationChannel(config, getattr(self.task, "obs_layout", None), num_envs,
                                              self.task.n_agents)
        if self.task.messages is None:
            refuse_undeclared_messages(config, task_cls.name)
        self._obs_bounds32 = (np.asarray(self.task.obs_low, np.float32),
                              np.asarray(self.task.obs_high, np.float32))
        self.config = config
        self.num_envs = num_envs
        self.rngs = make_rngs(None, num_envs)
        self.steps = np.zeros(num_envs, dtype=np.int64)
        self.periods = np.zeros(num_envs, dtype=np.int64)  # control periods done
        self.action_repeat = int(config.action_repeat)
        task = self.task
        self._act_mid = 0.5 * (task.act_high + task.act_low)
        self._act_half = 0.5 * (task.act_high - task.act_low)
        # the same over a batch's action (E, N, A): the affine map is then one loop over the
        # batch, not one of A entries per (env, agent)
        batch = (num_envs, task.n_agents, task.act_high.shape[-1])
        self._act_batch = (np.broadcast_to(self._act_half, batch).copy(),
                           np.broadcast_to(self._act_mid, batch).copy())
        self.last_action = np.zeros((num_envs, task.n_agents, task.act_high.shape[0]))

    @property
    def max_cycles(self) -> int:
        """The horizon in env steps: the task's ``horizon_steps`` (:meth:`Task.horizon_steps_for`)."""
        return self.task.horizon_steps

    # ------------------------------------------------------------------
    def reset(
        self,
        seed: int | Sequence[int | None] | None = None,
        env_ids: np.ndarray | None = None,
        observe: bool = True,
    ) -> np.ndarray | None:
        """Reset ``env_ids`` (all by default); new generators only when ``seed`` is given.

        Returns the observation of every env, or None with ``observe=False`` (a vector env
        that resets a few rows after a step observes the whole batch once, afterwards).
        """
        if env_ids is None:
            env_ids = np.arange(self.num_envs)
        env_ids = np.asarray(env_ids, dtype=np.int64)
        if seed is not None or not hasattr(self, "_seeded"):
            new = make_rngs(seed, len(env_ids))
            for k, i in enumerate(env_ids):
                self.rngs[i] = new[k]
            self._seeded = True
        self.steps[env_ids] = 0
        self.periods[env_ids] = 0
        self.last_action[env_ids] = 0.0
        self.task.t[env_ids] = 0.0
        self.task.left_envelope[env_ids] = False
        rngs = self.rngs
        rows = [rngs[i] for i in env_ids.tolist()]
        self.task.reset(env_ids, rows)
        self.obs_channel.reset(env_ids, rows, self.task.observe)
        return self.observe() if observe else None

    def observe(self) -> np.ndarray:
        """The task's observation, saturated into its (finite) bounds, as float32."""
        low, high = self._obs_bounds32
        if not self.obs_channel.active:  # (a task's compiled step may form it in one pass)
            obs = self.task.saturated_observation(low, high)
            if obs is not None:
                return obs
        # float32 rounding is monotone, so clipping after the cast is the same, on half the
        # bytes; maximum/minimum saturate like np.clip (NaNs pass through), the first writing
        # the returned copy itself, without np.clip's temporaries
        obs = self.obs_channel.apply(self.task.observe())
        out = np.empty(obs.shape, dtype=np.float32)
        np.maximum(obs.astype(np.float32, copy=False), low, out=out)
        return np.minimum(out, high, out=out)

    def state(self) -> np.ndarray:
        """The task's global state, saturated into its bounds, as float32."""
        task = self.task
        return np.clip(task.global_state(), task.state_low, task.state_high).astype(np.float32)

    def to_physical(self, action: np.ndarray) -> np.ndarray:
        """Clip a normalised action to ``[-1, 1]`` and map it onto the physical bounds.

        Raises :class:`~mrenvs.core.validation.ActionError` naming the (env, agent) rows of a
        NaN or infinite action: the clip would turn an inf into a bound and pass a NaN into the
        state, and a diverged policy's episodes would then end as numbers that look like results.
        """
        if not np.isfinite(action).all():
            rows = np.argwhere(~np.isfinite(np.asarray(action)).all(axis=-1))
            raise ActionError(f"BatchedSim.step: action contains NaN or inf at (env, agent) "
                              f"{[tuple(r) for r in rows[:8].tolist()]}"
                              + (f" and {len(rows) - 8} more" if len(rows) > 8 else ""))
        # saturate at [-1, 1] in float64 whatever dtype arrives
        clipped = np.maximum(action, -1.0, dtype=np.float64)  # float64 whatever arrives
        np.minimum(clipped, 1.0, out=clipped)
        half, mid = self._act_batch if clipped.shape == self._act_batch[0].shape \
            else (self._act_half, self._act_mid)
        clipped *= half
        clipped += mid
        return clipped

    def step(self, action: np.ndarray) -> tuple[np.ndarray, ...]:
        """Advance every env one control period under the normalised ``action`` (E, N, A).

        Returns ``(obs, reward, terminated, truncated)``, per agent. Metrics are
        read afterwards with ``task.metrics()``.
        """
        reward, terminated, truncated = self.advance(action)
        return self.observe(), reward, terminated, truncated

    def advance(self, action: np.ndarray) -> tuple[np.ndarray, ...]:
        """:meth:`step` without the observation: ``(reward, terminated, truncated)``.

        A task's ``observe`` reads the state and changes nothing, so it may come after the
        reward (and after a reset of some rows: :meth:`step` is ``advance`` then
        :meth:`observe`).
        """
        task = self.task
        physical = self.to_physical(action)
        self.last_action = physical
        task.apply_action(physical)
        substeps, staged = self.config.substeps, task.staged
        envelope = task.state_envelope
        for _ in range(self.action_repeat):
            task.before_period()
            previous = task.x
            task.x = task.integrate_period(previous, substeps, staged)
            # (a period integrated in place, the same state back, keeps the envelope itself:
            # no last state inside is left to restore here)
            if envelope and task.x is not previous:
                task.left_envelope |= keep_inside(previous, task.x, envelope, self.num_envs)
            self.periods += 1
            task.t = self.periods * task.dt  # no drift from repeated addition
            task.after_period()
        self.steps += 1
        task.post_step()
        self.obs_channel.step(task.observe)
        reward = task.reward()
        terminated = task.terminated()
        truncated = np.repeat((self.steps >= self.max_cycles)[:, None], task.n_agents, axis=1)
        truncated &= ~terminated
        return reward, terminated, truncated
