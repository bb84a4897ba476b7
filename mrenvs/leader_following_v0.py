from mrenvs.core.entry import task_entry_points
from mrenvs.core.metrics import Metric
from mrenvs.core.registry import TaskEntry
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

ENTRY = TaskEntry(
    task=LeaderFollowing,
    test_configs=tuple(
        {"scenario": "paper", "n_agents": n, "sampling": s} for n in (1, 3) for s in ("periodic", "random")
    ) + ({"n_agents": 3, "sampling": "random", "scenario": "random", "leader": "time_varying"},),
    # every face draws a seeded random start by default (scenario="paper": the paper's); the
    # ego ids need teammates (three followers); the residual ids correct the expert's action
    # (mrenvs.core.residual)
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
