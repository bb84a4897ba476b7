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
from mrenvs.core.registry import TaskEntry
from mrenvs.faces.parallel import make_aec, parallel_class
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

#: the observation's fields for the docs' card: ``{field: (unit, meaning)}`` (module docs)
OBSERVATION = {
    "q": ("rad", "joint angles (q_1 absolute, q_2, q_3 relative)"),
    "x": ("m", "end-effector position, world frame"),
    "e": ("m", "tracking error e_i = x_d - x_i"),
    "xd": ("m", "desired position x_d(t)"),
    "xd_dot": ("m/s", "desired velocity x_d'(t) (of the reference, not the arm)"),
    "xd_ddot": ("m/s²", "desired acceleration x_d''(t)"),
    "r_f": ("m", "own filter output r_fi (eq. 3), the surrogate velocity error"),
    "e_f": ("m", "own filter state e_fi (eq. 5)"),
    "neighbour_e": ("m", "delayed tracking error e_j(t - T_ij(t)) of the in-neighbour j"),
    "neighbour_r_f": ("m", "delayed filter output r_fj(t - T_ij(t)) of the in-neighbour j"),
}
#: the action's columns: ``(name, unit, meaning)``
ACTION = (
    ("tau_1", "N m", "joint 1 torque (bound torque_limit)"),
    ("tau_2", "N m", "joint 2 torque (bound torque_limit)"),
    ("tau_3", "N m", "joint 3 torque (bound torque_limit)"),
)
#: the configuration keys beyond the time keys every task has: ``{key: description}``
CONFIGURATION = {
    "dt": "control (sensing) period (s)",
    "n_agents": "number of arms on the ring (3: the paper's)",
    "ring": '"paper": arm i receives from arm i+1; "reverse": from arm i-1',
    "delay_scale": "factor c on every delay, T_ij -> c T_ij (a tuple: one per env of a batch)",
    "delays": "per-edge delay laws (T0, A, w): T = T0 + A sin(w t); None: the paper's",
    "filter_reading": '"reconstructed" reading of eq. 4, or "literal" (the ablation)',
    "estimate": 'published model parameters: "under" (1 - eps) theta, "over" (1 + eps) theta, "exact"',
    "estimate_error": "eps per arm; None: 0.20, 0.30, 0.15 (the paper's), 0.25, 0.10, cycled",
    "k1": "filter gain k_1 (eqs. 3-4)",
    "k2": "filter gain k_2 (eq. 4)",
    "k3": "filter gain k_3 (eq. 5)",
    "alpha": "filter gain alpha (eq. 4)",
    "torque_limit": "bound of the torque action (N m)",
    "init_noise_deg": "uniform joint noise on q(0) (deg), seeded; 0: the paper's start",
    "center": "centre of the desired circle (m)",
    "radius": "radius of the desired circle (m)",
    "omega": "rate along the desired circle (rad/s, clockwise)",
    "metric_window": "RMS window at the end of the horizon (s)",
    "effort_weight": "weight of the squared torques in the reward",
    "reward_version": "0: v0's reward; 1: capped per-step cost plus the failure cost (see Reward)",
    "max_joint_speed": "joint speed beyond which the episode ends as a failure (rad/s)",
    "min_singular_value": "Jacobian singular value below which the arm fails as singular (m)",
    "privileged_info": "add the true states to every step's infos, under ``infos[agent][\"privileged\"]``",
}

ENTRY = TaskEntry(
    task=DelayedSync,
    test_configs=({"init_noise_deg": 0.0}, {"n_agents": 5},
                  {"n_agents": 2, "init_noise_deg": 15.0, "action_repeat": 10}),
    # every face draws a seeded random start by default (init_noise_deg=0: the paper's
    # evaluation start); Ego: one arm (learner=, default 0) among expert arms; the residual
    # ids correct the expert's action (mrenvs.faces.residual)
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
