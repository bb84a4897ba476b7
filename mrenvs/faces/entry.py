"""Entry points of a versioned task module (MPE2 style): ``parallel_env``, ``env``, ``raw_env``."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..core.task import Task
from .parallel import MultiRobotParallelEnv, make_aec, parallel_class


def task_entry_points(task_cls: type[Task]) -> tuple[Callable[..., Any], ...]:
    """``(parallel_env, env, raw_env)`` for a task.

    ``parallel_env`` is the native parallel env; ``env`` its AEC view with
    PettingZoo's order enforcing; ``raw_env`` the AEC view without it.
    """
    cls = parallel_class(task_cls)

    def parallel_env(**kwargs: Any) -> MultiRobotParallelEnv:
        return cls(**kwargs)

    def env(**kwargs: Any):
        return make_aec(cls(**kwargs))

    def raw_env(**kwargs: Any):
        return make_aec(cls(**kwargs), ordered=False)

    for fn, what in ((parallel_env, "parallel"), (env, "AEC"), (raw_env, "unwrapped AEC")):
        fn.__doc__ = f"The {what} {task_cls.name}_v{task_cls.version} environment (see module docs)."
    return parallel_env, env, raw_env
