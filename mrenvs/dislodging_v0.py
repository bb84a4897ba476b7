from mrenvs.core.metrics import Metric
from mrenvs.core.registry import TaskEntry
from mrenvs.faces.entry import task_entry_points
from mrenvs.tasks.dislodging import (
    Dislodging,
    __doc__,  # noqa: F401  (the env's documentation)
)

parallel_env, env, raw_env = task_entry_points(Dislodging)
Task = Dislodging

#: the metrics the project compares policies on (mrenvs.core.metrics). A failure (the enemy lost
#: from the funnel) ends the episode; every cost and count then scores the comparison's worst
#: value, so that no policy saves effort, transmissions or band violations by failing sooner;
#: the stress suite's rms_z_v is reported conditional on success, beside its failure rate
METRICS = (
    Metric("failure", "episodes that left the funnel", "fraction of episodes", kind="binary",
           on_failure="outcome"),
    Metric("safety_cost", "steps outside the hard band after the grace period", "steps", kind="count"),
    Metric("steps_outside_band", "steps outside the hard band from t = 0", "steps", kind="count"),
    Metric("convergence_time", "enter-and-stay time in the band (never: the worst)", "s"),
    Metric("transmissions_v", "event-triggered sends, channel v", "transmissions", kind="count"),
    Metric("transmissions_omega", "event-triggered sends, channel ω", "transmissions", kind="count"),
    Metric("effort", "∫ (u1² + u2²) dt, wheel torques", "N²m²·s"),
    Metric("band_violation", "distance of z outside the band, worst channel", "m or rad"),
    Metric("rms_z_v", "RMS of the distance-channel error z_v after the grace period", "m",
           on_failure="conditional"),
)

#: the observation's fields for the docs' card: ``{field: (unit, meaning)}`` (module docs)
OBSERVATION = {
    "t": ("s", "episode time (the funnels need it)"),
    "e_v": ("m", "relative distance to the enemy (eqs. 6-7)"),
    "e_omega": ("rad", "relative bearing of the enemy (eqs. 6-7)"),
    "z": ("m, rad", "tracking errors (z_v, z_omega) = e - E_bar (eq. 11)"),
    "sin_theta": ("-", "sine of the auxiliary angle of eq. 28"),
    "cos_theta": ("-", "cosine of the auxiliary angle of eq. 28"),
    "v": ("m/s", "robot linear velocity"),
    "omega": ("rad/s", "robot angular velocity"),
    "v_d": ("m/s", "enemy speed command in force"),
    "omega_d": ("rad/s", "enemy turn-rate command in force"),
    "funnel": ("m, m, rad, rad", "current funnel envelopes (B_1v, B_2v, B_1w, B_2w) (eq. 14)"),
    "channel_torque": ("N m", "channel torques (u_v, u_w) received over the last period"),
    "sin_phi": ("-", "sine of the robot heading"),
    "cos_phi": ("-", "cosine of the robot heading"),
    "sin_phi_d": ("-", "sine of the enemy heading"),
    "cos_phi_d": ("-", "cosine of the enemy heading"),
    "enemy_offset": ("m", "(x_d - x, y_d - y): the enemy relative to the robot, earth frame"),
}
#: the action's columns: ``(name, unit, meaning)`` (the pursuer's; the enemy's row maps onto its own
#: bounds, module docs)
ACTION = (
    ("u_v", "N m", "distance-channel torque (bound channel_bound)"),
    ("u_w", "N m", "bearing-channel torque (bound channel_bound)"),
)
#: the configuration keys beyond the time keys every task has: ``{key: description}``
CONFIGURATION = {
    "example": "1: the circle of R = 20 m (eq. 90); 2: the two-section path (eqs. 91-92)",
    "case": ('initial condition: "random" (seeded draw), "I", "II", "III" (the paper\'s), or a tuple '
             "cycled over the envs of a batch"),
    "enemy": ('"paper": the example\'s enemy; "line", "fast_circle", "weave": off-paper motions; '
              '"agent": a second, adversarial agent'),
    "torque_limit": "wheel torque limit (N m); None: no limit",
    "channel_bound": "bound of the channel-torque action (N m); None: 2 torque_limit",
    "wheel_radius_disturbance": "wheel radius r(t) ~ U[0.12, 0.18] m, redrawn every r_hold s",
    "r_hold": "redraw period of the disturbed wheel radius (s)",
    "include_Iw": "add the wheel inertia I_w to m1 (a choice)",
    "ppf_rate": "decay rate mu of the prescribed-performance funnel (None: 0.25 / 0.33, examples 1 / 2)",
    "grace_time": "start of the safety cost (s)",
    "enemy_v_min": "lowest speed of the adversarial enemy (m/s)",
    "enemy_v_max": "highest speed of the adversarial enemy (m/s)",
    "enemy_w_max": "bound of the adversarial enemy's |w_d| (rad/s)",
    "effort_weight": "weight of the torques in the reward",
    "comm_weight": "reward cost per channel transmission",
    "failure_penalty": "reward penalty of a failure (funnel left, enemy behind)",
    "reward_version": "0: v0's reward; 1: also the cost of the steps a failure leaves (see Reward)",
}

ENTRY = TaskEntry(
    task=Dislodging,
    test_configs=({"case": "I"}, {"case": "I", "enemy": "agent"}, {"example": 2, "case": "random"}),
    # every face draws a seeded random start by default (case="I", "II", "III": the paper's).
    # Dislodging-v0: the pursuer against the scripted enemy; the two sides of the adversarial
    # game (enemy="agent"): DislodgingEgo-v0, the pursuer against the expert-driven enemy (the
    # example's generator velocities), DislodgingEnemyEgo-v0, the enemy against the expert
    # pursuer; the residual ids correct the expert's action (mrenvs.faces.residual)
    gym_ids={"mrenvs/Dislodging-v0": "team",
             "mrenvs/DislodgingEgo-v0": ("ego", {"enemy": "agent"}),
             "mrenvs/DislodgingEnemyEgo-v0": ("ego:enemy_0", {"enemy": "agent"}),
             "mrenvs/DislodgingResidual-v0": "residual",
             "mrenvs/DislodgingEnemyEgoResidual-v0": ("ego_residual:enemy_0", {"enemy": "agent"})},
    benchmark_config={"case": "random"},
    main_metrics=("failure", "safety_cost", "steps_outside_band", "convergence_time",
                  "transmissions_v", "transmissions_omega", "effort"),
    main_series="band_violation",
    metrics=METRICS,
)

__all__ = ["ENTRY", "METRICS", "parallel_env", "env", "raw_env", "Task"]
