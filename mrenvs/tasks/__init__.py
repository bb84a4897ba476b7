"""The task modules: each paper's dynamics, observations, rewards and statistics over batched arrays.

A task imports the core, the robot models and the network models; the versioned modules
(``mrenvs/<task>_v0.py``) import the tasks, and nothing here imports them, the experts
(:mod:`baselines`), the learning code (:mod:`agents`) or the apps (the contracts are in
``pyproject.toml``, ``[tool.importlinter]``).
"""

from ..network import effects as _effects  # noqa: F401  (the channels' effects, known to every task)
