"""``delayed_sync_v0``: PettingZoo entry points (module docs: :mod:`mrenvs.tasks.delayed_sync`).

With ``privileged_info=True`` the parallel env adds the privileged signals (joint and EE
velocities, the neighbours' undelayed messages, the delays, the true parameters) to
``infos[agent]["privileged"]``; they are never part of an observation. Off by default: they
are nested arrays in every step's infos, which spec builders (TorchRL) and loggers would take
for per-step metrics.
"""

from __future__ import annotations

from typing import Any

from mrenvs.core.metrics import Metric
from mrenvs.core.parallel import make_aec, parallel_class
from mrenvs.core.registry import TaskEntry
from mrenvs.tasks.delayed_sync import (
    DelayedSync,
    __doc__,  # noqa: F401  (the env's documentation)
)

Task = DelayedSync

#: the metrics the project compares policies on (mrenvs.core.metrics); a task failure (singular,
#: too fast, non-finite) ends the episode, which then scores the comparison's worst value (a
#: failure before the metric window leaves the RMS values undefined: imputed the same way)
METRICS = (
    Metric("rms_tracking_error", "RMS |e_i| over the last window, worst arm", "m"),
    Metric("rms_sync_error", "RMS |e_i - e_j(t - T_ij)|, worst edge", "m"),
    Metric("rms_subtask_error", "RMS s_i = q3 - q2 + 0.5 q1, worst arm", "rad"),
    Metric("max_tracking_error", "peak |e_i| over the last window", "m"),
    Metric("tracking_error", "end-effector error |e_i|", "m"),
)

ENTRY = TaskEntry(
    task=DelayedSync,
    test_configs=({"init_noise_deg": 0.0}, {"n_agents": 5},
                  {"n_agents": 2, "init_noise_deg": 15.0, "action_repeat": 10}),
    # every face draws a seeded random start by default (init_noise_deg=0: the paper's
    # evaluation start); Ego: one arm (learner=, default 0) among expert arms; the residual
    # ids correct the expert's action (mrenvs.core.residual)
    gym_ids={"mrenvs/DelayedSync-v0": "team",
             "mrenvs/DelayedSyncEgo-v0": "ego",
             "mrenvs/DelayedSyncResidual-v0": "residual",
             "mrenvs/DelayedSyncEgoResidual-v0": "ego_residual"},
    benchmark_config={"episode_time": 10.0, "init_noise_deg": 5.0, "metric_window": 5.0},
    main_metrics=("rms_tracking_error", "rms_sync_error", "rms_subtask_error", "max_tracking_error"),
    main_series="tracking_error",
    metrics=METRICS,
)


class DelayedSyncParallelEnv(parallel_class(DelayedSync)):  # type: ignore[misc]
    __doc__ = DelayedSync.__doc__

    def _add_privileged(self, infos: dict[str, dict[str, Any]]) -> None:
        if not self.task_config.privileged_info:
            return
        priv = self.sim.task.privileged()
        for agent in infos:
            k = self._index[agent]
            infos[agent]["privileged"] = {name: value[0, k].copy() for name, value in priv.items()}

    def reset(self, seed: int | None = None, options: dict | None = None):
        observations, infos = super().reset(seed=seed, options=options)
        self._add_privileged(infos)
        return observations, infos

    def step(self, actions: dict[str, Any]):
        out = super().step(actions)
        self._add_privileged(out[4])
        return out


def parallel_env(**kwargs: Any) -> DelayedSyncParallelEnv:
    """The parallel delayed_sync_v0 environment (see module docs)."""
    return DelayedSyncParallelEnv(**kwargs)


def env(**kwargs: Any):
    """The AEC delayed_sync_v0 environment (see module docs)."""
    return make_aec(DelayedSyncParallelEnv(**kwargs))


def raw_env(**kwargs: Any):
    """The unwrapped AEC delayed_sync_v0 environment (see module docs)."""
    return make_aec(DelayedSyncParallelEnv(**kwargs), ordered=False)


__all__ = ["ENTRY", "METRICS", "parallel_env", "env", "raw_env", "Task"]
