from mrenvs.core.entry import task_entry_points
from mrenvs.tasks.dislodging import (
    Dislodging,
    __doc__,  # noqa: F401  (the env's documentation)
    draw_paper_figures,
)

parallel_env, env, raw_env = task_entry_points(Dislodging)
Task = Dislodging

__all__ = ["parallel_env", "env", "raw_env", "Task", "draw_paper_figures"]
