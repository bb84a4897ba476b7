"""``consensus_v0``: the walk-through task's versioned module (``mrenvs/consensus_v0.py`` in the
package): its entry points, registry entry and the declarations of its docs card. The module
docs are the task's (:mod:`mrenvs.tasks.consensus`)."""

from mrenvs.tasks.consensus import (
    Consensus,
    __doc__,  # noqa: F401  (the env's documentation)
)

from mrenvs.core.metrics import Metric
from mrenvs.core.registry import TaskEntry
from mrenvs.faces.entry import task_entry_points

parallel_env, env, raw_env = task_entry_points(Consensus)
Task = Consensus

ENTRY = TaskEntry(
    task=Consensus,
    test_configs=({}, {"graph": "complete", "n_agents": 4, "dim": 1}),
    gym_ids={"mrenvs/Consensus-v0": "team", "mrenvs/ConsensusEgo-v0": "ego",
             "mrenvs/ConsensusResidual-v0": "residual", "mrenvs/ConsensusEgoResidual-v0": "ego_residual"},
    benchmark_config={"n_agents": 8},
    main_metrics=("disagreement_final", "settling_time", "control_effort"),
    main_series="deviation",
    # each metric's label, unit, direction, kind and how an episode that ended early scores
    metrics=(Metric("disagreement_final", "delta at the end", "m"),
             Metric("settling_time", "first time delta stays within the tolerance", "s"),
             Metric("control_effort", "int sum_i |u_i|^2 dt", "m²/s"),
             Metric("deviation", "|x_i - x_bar|", "m")),
    # optional: the expert, by name (not imported here: the expert registry imports it when asked)
    expert="examples.new_task.consensus_expert:ConsensusExpert",
)

#: the observation's fields for the docs' card: ``{field: (unit, meaning)}``
OBSERVATION = {
    "position": ("m", "own state x_i"),
    "neighbour_offsets": ("m", "x_j - x_i for every neighbour j, in ascending order, d columns each"),
}
#: the action's columns (of the default dim = 2): ``(name, unit, meaning)``
ACTION = (
    ("u_1", "m/s", "velocity along the first coordinate (bound u_max)"),
    ("u_2", "m/s", "velocity along the second coordinate (bound u_max)"),
)
#: the configuration keys beyond the time keys every task has: ``{key: description}``
CONFIGURATION = {
    "n_agents": "number of agents, >= 3",
    "dim": "dimension d of each state",
    "graph": '"ring" or "complete"',
    "gain": "gain k of the consensus protocol (2)",
    "u_max": "bound of each input coordinate (m/s)",
    "spread": "initial states uniform in [-spread, spread]^d (m)",
    "settle_tolerance": "disagreement below which the team counts as settled (m)",
}

__all__ = ["ENTRY", "parallel_env", "env", "raw_env", "Task"]
