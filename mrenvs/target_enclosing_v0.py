from mrenvs.core.entry import task_entry_points
from mrenvs.core.metrics import Metric
from mrenvs.core.registry import TaskEntry
from mrenvs.tasks.target_enclosing import (
    TargetEnclosing,
    __doc__,  # noqa: F401  (the env's documentation)
)

parallel_env, env, raw_env = task_entry_points(TargetEnclosing)
Task = TargetEnclosing

#: the metrics the project compares policies on (mrenvs.core.metrics): the episode ends at the
#: horizon (no termination), so the failure rule matters only where a variant terminates
METRICS = (
    Metric("radius_error_max", "final | |p_i - p_0| - r |, worst robot", "m"),
    Metric("spacing_error_deg_max", "final spacing-angle error, worst robot", "deg"),
    Metric("control_effort", "sum over robots of ∫ (v² + ω²) dt", "m²/s + rad²/s"),
    Metric("min_distance", "closest approach of two robots", "m", direction="higher"),
    Metric("radius_error", "| |p_i - p_0| - r |", "m"),
)

ENTRY = TaskEntry(
    task=TargetEnclosing,
    test_configs=tuple(
        {"scenario": s, "n_agents": n} for s in ("paper", "random") for n in (3, 6, 9)
    ),
    # every face draws a seeded random start by default (scenario="paper": the paper's); the
    # residual ids correct the expert's action (mrenvs.core.residual)
    gym_ids={"mrenvs/TargetEnclosing-v0": "team",
             "mrenvs/TargetEnclosingEgo-v0": "ego",
             "mrenvs/TargetEnclosingResidual-v0": "residual",
             "mrenvs/TargetEnclosingEgoResidual-v0": "ego_residual"},
    benchmark_config={"scenario": "random", "n_agents": 6},
    main_metrics=("radius_error_max", "spacing_error_deg_max", "control_effort", "min_distance"),
    main_series="radius_error",
    metrics=METRICS,
)

__all__ = ["ENTRY", "METRICS", "parallel_env", "env", "raw_env", "Task"]
