from mrenvs.core.entry import task_entry_points
from mrenvs.core.registry import TaskEntry
from mrenvs.tasks.target_enclosing import (
    TargetEnclosing,
    __doc__,  # noqa: F401  (the env's documentation)
)

parallel_env, env, raw_env = task_entry_points(TargetEnclosing)
Task = TargetEnclosing

ENTRY = TaskEntry(
    task=TargetEnclosing,
    test_configs=tuple(
        {"scenario": s, "n_agents": n} for s in ("paper", "random") for n in (3, 6, 9)
    ),
    # the Gymnasium ids draw a seeded random start (scenario="paper": the paper's); the
    # residual ids correct the expert's action (mrenvs.core.residual)
    gym_ids={"mrenvs/TargetEnclosing-v0": ("team", {"scenario": "random"}),
             "mrenvs/TargetEnclosingEgo-v0": ("ego", {"scenario": "random"}),
             "mrenvs/TargetEnclosingResidual-v0": ("residual", {"scenario": "random"}),
             "mrenvs/TargetEnclosingEgoResidual-v0": ("ego_residual", {"scenario": "random"})},
    benchmark_config={"scenario": "random", "n_agents": 6},
    main_metrics=("radius_error_max", "spacing_error_deg_max", "control_effort", "min_distance"),
    main_series="radius_error",
)

__all__ = ["ENTRY", "parallel_env", "env", "raw_env", "Task"]
