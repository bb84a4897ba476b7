from mrenvs.core.entry import task_entry_points
from mrenvs.tasks.target_enclosing import (
    TargetEnclosing,
    __doc__,  # noqa: F401  (the env's documentation)
)

parallel_env, env, raw_env = task_entry_points(TargetEnclosing)
Task = TargetEnclosing

__all__ = ["parallel_env", "env", "raw_env", "Task"]
