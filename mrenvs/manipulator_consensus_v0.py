from mrenvs.core.entry import task_entry_points
from mrenvs.tasks.manipulator_consensus import (
    ManipulatorConsensus,
    __doc__,  # noqa: F401  (the env's documentation)
)

parallel_env, env, raw_env = task_entry_points(ManipulatorConsensus)
Task = ManipulatorConsensus

__all__ = ["parallel_env", "env", "raw_env", "Task"]
