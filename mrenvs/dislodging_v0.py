from mrenvs.core.entry import task_entry_points
from mrenvs.core.registry import TaskEntry
from mrenvs.tasks.dislodging import (
    Dislodging,
    __doc__,  # noqa: F401  (the env's documentation)
)

parallel_env, env, raw_env = task_entry_points(Dislodging)
Task = Dislodging

ENTRY = TaskEntry(
    task=Dislodging,
    test_configs=({}, {"enemy": "agent"}, {"example": 2, "case": "random"}),
    # the Gymnasium id draws a seeded random start (case="I", "II", "III": the paper's)
    gym_ids={"mrenvs/Dislodging-v0": ("team", {"case": "random"})},
    benchmark_config={"case": "random"},
    main_metrics=("failure", "safety_cost", "steps_outside_band", "convergence_time",
                  "transmissions_v", "transmissions_omega", "effort"),
    main_series="band_violation",
)

__all__ = ["ENTRY", "parallel_env", "env", "raw_env", "Task"]
