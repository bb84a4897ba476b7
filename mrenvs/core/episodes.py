"""The episode runner: a batch of seeded episodes under one batched policy, to their ends.

Every consumer that runs whole episodes on a :class:`~mrenvs.core.sim.BatchedSim` (the
benchmark, the stress suite, the grader, the paper reproductions) runs them here::

    sim = BatchedSim(task_cls, config, num_envs=len(seeds))
    batch = run_episodes(sim, policy, seeds)
    batch.summaries[i], batch.ended_early[i], batch.lengths[i]

Env ``i`` is reset with ``seeds[i]`` (an integer ``seed`` gives env ``i`` the seed
``seed + i``, :func:`~mrenvs.core.sim.make_rngs`). The whole batch steps until every env's
episode ended: a termination (``terminated`` of any agent, the task's failure) or the
horizon (:attr:`Task.horizon_steps <mrenvs.core.task.Task.horizon_steps>`). An env whose
episode ended keeps stepping with the batch, its summary taken at its own last step, so
each episode is exactly the one a single env reset with its seed would run. The summaries
come from :meth:`Task.summaries <mrenvs.core.task.Task.summaries>`, once per step for the
envs that ended on it, the same hook every face reports under ``"episode_summary"``.

A policy is an object with ``act(obs)`` or a callable ``obs -> action``: observations
``(E, N, obs_dim)`` to normalised actions ``(E, N, act_dim)``. Optional hooks:
``record(task)`` returns named per-env arrays to keep at the start and every
``record_every`` steps (and at the last step) as :attr:`EpisodeBatch.trace`;
``on_end(env_ids, summaries)`` sees (and may extend) the summaries of the envs that ended
on a step, while the simulator is still at that step.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .sim import BatchedSim
from .task import Task

Policy = Any  # an object with act(obs), or a callable obs -> action
Recorder = Callable[[Task], Mapping[str, Any]]
EndHook = Callable[[np.ndarray, list[dict[str, Any]]], None]


@dataclass
class EpisodeBatch:
    """The episodes of one :func:`run_episodes` call, one entry per env.

    ``summaries``: each episode's summary, taken at its last step; ``ended_early``: whether it
    terminated before the horizon (the task's failure) rather than being truncated at it;
    ``lengths``: the env steps it ran; ``trace``: per recorded instant the recorder's arrays
    stacked along a new first axis, plus ``t`` ``(T, E)`` (empty without a recorder).
    """

    summaries: list[dict[str, Any]]
    ended_early: np.ndarray
    lengths: np.ndarray
    trace: dict[str, np.ndarray] = field(default_factory=dict)


def _acting(policy: Policy) -> Callable[[np.ndarray], Any]:
    act = getattr(policy, "act", None)
    if callable(act):
        return act
    if callable(policy):
        return policy
    raise TypeError(f"policy must have act(obs) or be callable obs -> action, got {policy!r}")


def run_episodes(sim: BatchedSim, policy: Policy, seeds: int | Sequence[int] | None, *,
                 record: Recorder | None = None, record_every: int = 1,
                 on_end: EndHook | None = None) -> EpisodeBatch:
    """Reset ``sim`` with ``seeds`` and step it under ``policy`` until every env's episode ended.

    See the module docs. Floating-point warnings are silenced while the batch runs: an env
    that failed (a non-finite state) keeps stepping until the others are done, and its rows
    are never read again.
    """
    if isinstance(record_every, bool) or not isinstance(record_every, int) or record_every < 1:
        raise ValueError(f"record_every must be an integer >= 1, got {record_every!r}")
    act = _acting(policy)
    num_envs = sim.num_envs
    rows: list[dict[str, np.ndarray]] = []

    def keep() -> None:
        row = {"t": sim.task.t.copy()}
        row.update({k: np.array(v, copy=True) for k, v in record(sim.task).items()})
        rows.append(row)

    summaries: list[dict[str, Any] | None] = [None] * num_envs
    ended_early = np.zeros(num_envs, dtype=bool)
    lengths = np.zeros(num_envs, dtype=np.int64)
    done = np.zeros(num_envs, dtype=bool)
    step = 0
    with np.errstate(all="ignore"):
        obs = sim.reset(seed=seeds)
        if record is not None:
            keep()
        while not done.all():
            obs, _, term, trunc = sim.step(np.asarray(act(obs), dtype=np.float64))
            step += 1
            failed = term.any(axis=1)
            end = (failed | trunc.all(axis=1)) & ~done
            if end.any():
                ids = np.flatnonzero(end)
                ended = sim.task.summaries(ids)
                for i, summary in zip(ids.tolist(), ended):
                    summaries[i] = summary
                ended_early[ids] = failed[ids]
                lengths[ids] = step
                done |= end
                if on_end is not None:
                    on_end(ids, ended)
            if record is not None and (step % record_every == 0 or done.all()):
                keep()
    trace = {k: np.stack([r[k] for r in rows]) for k in rows[0]} if rows else {}
    return EpisodeBatch(summaries, ended_early, lengths, trace)  # type: ignore[arg-type]


__all__ = ["EpisodeBatch", "run_episodes"]
