from mrenvs.core.metrics import Metric
from mrenvs.core.registry import TaskEntry
from mrenvs.faces.entry import task_entry_points
from mrenvs.tasks.manipulator_consensus import (
    ManipulatorConsensus,
    __doc__,  # noqa: F401  (the env's documentation)
)

parallel_env, env, raw_env = task_entry_points(ManipulatorConsensus)
Task = ManipulatorConsensus

#: the metrics the project compares policies on (mrenvs.core.metrics); a blown-up state ends
#: the episode, which then scores the comparison's worst value on every metric
METRICS = (
    Metric("error_at_T", "max |q - x0| at the prescribed time T", "rad"),
    Metric("error_at_5s", "max |q - x0| at t = 5 s", "rad"),
    Metric("rms_error_after_T", "RMS of q - x0 over [T, t_end], worst channel", "rad"),
    Metric("funnel_violations", "control periods with e_x outside the funnel", "control periods",
           kind="count"),
    Metric("tracking_error", "max over joints of |q - x0|", "rad"),
)

#: the observation's fields for the docs' card: ``{field: (unit, meaning)}`` (module docs)
OBSERVATION = {
    "q": ("rad", "own joint angles"),
    "dq": ("rad/s", "own joint velocities"),
    "a_row": ("-", "graph row a_i. in force now (a_ii = 0)"),
    "b": ("0/1", "pinning b_i: 1 if the arm receives the leader"),
    "neighbours": ("rad, rad/s", "(q_j, q_j') of every arm j in slot j; zeros unless a_ij > 0"),
    "x0": ("rad", "the leader's angles if b_i > 0, else zeros"),
    "v0": ("rad/s", "the leader's velocities if b_i > 0, else zeros"),
    "x_hat": ("rad", "own estimate of the leader's angles (eqs. 11-12)"),
    "v_hat": ("rad/s", "own estimate of the leader's velocities"),
    "a_hat": ("rad/s²", "own estimate of the leader's accelerations"),
    "t": ("s", "episode time"),
    "r_bar": ("1/s", "the capped time-scale ratio r_bar(t) of the prescribed-time gains"),
    "eta_l": ("rad", "lower funnel bound at t (eqs. 15-19)"),
    "eta_u": ("rad", "upper funnel bound at t"),
    "deta_l": ("rad/s", "rate of the lower funnel bound"),
    "deta_u": ("rad/s", "rate of the upper funnel bound"),
    "torque": ("N m", "quantized torques Q(u_i) applied over the last period"),
}
#: the action's columns: ``(name, unit, meaning)``
ACTION = (
    ("u_1", "N m", "joint 1 torque before quantization (bound torque_limit)"),
    ("u_2", "N m", "joint 2 torque before quantization (bound torque_limit)"),
)
#: the configuration keys beyond the time keys every task has: ``{key: description}``
CONFIGURATION = {
    "observer": '"prescribed_time": the paper\'s distributed observer; "exact": the true leader state',
    "quantizer": "the hysteresis quantizer Q(u) of eq. 6 on every torque (False: Q(u) = u)",
    "quantizer_delta": "quantizer ratio Delta (eq. 6)",
    "quantizer_eps": "quantizer dead zone eps (N m)",
    "disturbance": "the external torque disturbance of eq. 55 on",
    "gravity": "gravity in the arm model on",
    "graphs": "the switching graph sequence (None: the two graphs G_a, G_b)",
    "switching_period": "time each graph stays in force (s)",
    "scenario": '"random": a seeded random start; "paper" or "follower_major": the paper\'s starts',
    "torque_limit": "bound of the torque action (N m)",
    "prescribed_time": "prescribed time T of the observer (s)",
    "h": "gain h of the ratio r_bar(t) = min(h / (T - t), r_max)",
    "r_max": "cap r_max of r_bar (1/s)",
    "post_T": '"paper": r_bar = 0 after T; "hold": r_bar = r_max after T',
    "eta_l0": "initial lower funnel bound (rad)",
    "eta_u0": "initial upper funnel bound (rad)",
    "eta_linf": "final lower funnel bound (rad)",
    "eta_uinf": "final upper funnel bound (rad)",
    "upsilon": "funnel shape parameter Upsilon",
    "t_f": "time the funnel reaches its final bounds (s)",
    "velocity_weight": "weight of the squared velocity error in the reward",
    "effort_weight": "weight of |Q(u)|^2 in the reward",
    "funnel_penalty": "reward penalty per period outside the funnel",
    "reward_version": "0: v0's reward; 1: capped per-step cost plus the failure cost (see Reward)",
    "require_spanning_tree": "reject graphs without a directed spanning tree rooted at the leader",
}

ENTRY = TaskEntry(
    task=ManipulatorConsensus,
    test_configs=(
        {"scenario": "paper"},
        {"scenario": "paper", "observer": "exact"},
        {"scenario": "paper", "quantizer": False},
        {"scenario": "paper", "observer": "exact", "quantizer": False},
        {"scenario": "random", "action_repeat": 10},
    ),
    # every face draws a seeded random start by default (scenario="paper": the paper's); Ego:
    # one arm (learner=, default 0) among expert arms; the residual ids correct the expert's
    # action (mrenvs.faces.residual)
    gym_ids={"mrenvs/ManipulatorConsensus-v0": "team",
             "mrenvs/ManipulatorConsensusEgo-v0": "ego",
             "mrenvs/ManipulatorConsensusResidual-v0": "residual",
             "mrenvs/ManipulatorConsensusEgoResidual-v0": "ego_residual"},
    benchmark_config={"scenario": "random", "episode_time": 5.0},
    main_metrics=("error_at_T", "error_at_5s", "rms_error_after_T", "funnel_violations"),
    main_series="tracking_error",
    metrics=METRICS,
)

__all__ = ["ENTRY", "METRICS", "parallel_env", "env", "raw_env", "Task"]
