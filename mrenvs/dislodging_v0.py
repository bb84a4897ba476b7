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
    # the Gymnasium ids draw a seeded random start (case="I", "II", "III": the paper's).
    # Dislodging-v0: the pursuer against the scripted enemy; the two sides of the adversarial
    # game (enemy="agent"): DislodgingEgo-v0, the pursuer against the expert-driven enemy (the
    # example's generator velocities), DislodgingEnemyEgo-v0, the enemy against the expert
    # pursuer; the residual ids correct the expert's action (mrenvs.core.residual)
    gym_ids={"mrenvs/Dislodging-v0": ("team", {"case": "random"}),
             "mrenvs/DislodgingEgo-v0": ("ego", {"case": "random", "enemy": "agent"}),
             "mrenvs/DislodgingEnemyEgo-v0": ("ego:enemy_0", {"case": "random", "enemy": "agent"}),
             "mrenvs/DislodgingResidual-v0": ("residual", {"case": "random"}),
             "mrenvs/DislodgingEnemyEgoResidual-v0": ("ego_residual:enemy_0",
                                                      {"case": "random", "enemy": "agent"})},
    benchmark_config={"case": "random"},
    main_metrics=("failure", "safety_cost", "steps_outside_band", "convergence_time",
                  "transmissions_v", "transmissions_omega", "effort"),
    main_series="band_violation",
)

__all__ = ["ENTRY", "parallel_env", "env", "raw_env", "Task"]
