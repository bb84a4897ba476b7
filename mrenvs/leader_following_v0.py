from mrenvs.core.metrics import Metric
from mrenvs.core.registry import TaskEntry
from mrenvs.faces.entry import task_entry_points
from mrenvs.tasks.leader_following import (
    LeaderFollowing,
    __doc__,  # noqa: F401  (the env's documentation)
)

parallel_env, env, raw_env = task_entry_points(LeaderFollowing)
Task = LeaderFollowing

#: the metrics the project compares policies on (mrenvs.core.metrics)
METRICS = (
    Metric("formation_error_max", "final ‖X_i‖, worst follower", "‖(m, m, rad)‖"),
    Metric("cost_mean", "J_i of eq. 14, ∫ (XᵀX + UᵀU) dt, mean over followers", "m²s + rad²s"),
    Metric("min_distance", "closest approach of two robots", "m", direction="higher"),
    Metric("formation_error", "‖X_i‖ = ‖(x_e, y_e, θ_e)‖", "‖(m, m, rad)‖"),
)

#: the observation's fields for the docs' card: ``{field: (unit, meaning)}`` (module docs)
OBSERVATION = {
    "X": ("m, m, rad", "last sampled error X_i(t_k): the leader's pose in the follower's frame minus "
                       "the offset"),
    "v_r": ("m/s", "the leader's speed v_r(t_k), received with the sample"),
    "w_r": ("rad/s", "the leader's turn rate w_r(t_k), received with the sample"),
    "U": ("m/s, rad/s", "the deviation (v - v_hat, w - w_hat) held now"),
    "fresh": ("0/1", "1 if a new sample arrived at this instant"),
    "age": ("s", "time since the last sample, in [0, h_max]"),
}
#: the action's columns: ``(name, unit, meaning)``; used only at a sampling instant
ACTION = (
    ("U_1", "m/s", "speed deviation v - v_hat (bound u_max[0])"),
    ("U_2", "rad/s", "turn-rate deviation w - w_hat (bound u_max[1])"),
)
#: the configuration keys beyond the time keys every task has: ``{key: description}``
CONFIGURATION = {
    "n_agents": "number of followers (the paper has one)",
    "scenario": '"random": a seeded random start; "paper": the paper\'s start',
    "offsets": "one formation offset (l_x, l_y, l_theta) per follower; None: the default formation",
    "correct_offsets": "replace an inconsistent l_theta by the consistent heading",
    "feedforward": "v_hat_i = v_r cos(l_theta) + w_r l_y (False: the paper's v_hat_i = v_r)",
    "leader": '"constant" w_r, or "time_varying" w_r(t)',
    "v_r": "leader speed (m/s), > 0",
    "w_r": "leader turn rate (rad/s)",
    "w_amplitude": "amplitude of the time-varying w_r(t) (rad/s)",
    "w_frequency": "angular frequency of the time-varying w_r(t) (rad/s)",
    "sampling": '"periodic" (h = h_max) or "random" intervals in (0, h_max]',
    "h_max": "(maximum) sampling interval (s), a multiple of the env step",
    "shared_clock": "one sampling clock for all followers",
    "u_max": "input box (u_1, u_2): |v - v_hat| <= u_1 (m/s), |w - w_hat| <= u_2 (rad/s)",
    "collision_distance": "distance below which a pair counts as a collision (m)",
}

ENTRY = TaskEntry(
    task=LeaderFollowing,
    test_configs=tuple(
        {"scenario": "paper", "n_agents": n, "sampling": s} for n in (1, 3) for s in ("periodic", "random")
    ) + ({"n_agents": 3, "sampling": "random", "scenario": "random", "leader": "time_varying"},),
    # every face draws a seeded random start by default (scenario="paper": the paper's); the
    # ego ids need teammates (three followers); the residual ids correct the expert's action
    # (mrenvs.faces.residual)
    gym_ids={"mrenvs/LeaderFollowing-v0": "team",
             "mrenvs/LeaderFollowingEgo-v0": ("ego", {"n_agents": 3}),
             "mrenvs/LeaderFollowingResidual-v0": "residual",
             "mrenvs/LeaderFollowingEgoResidual-v0": ("ego_residual", {"n_agents": 3})},
    benchmark_config={"scenario": "random", "n_agents": 3, "sampling": "random", "episode_time": 50.0},
    main_metrics=("formation_error_max", "cost_mean", "min_distance"),
    main_series="formation_error",
    metrics=METRICS,
)

__all__ = ["ENTRY", "METRICS", "parallel_env", "env", "raw_env", "Task"]
