from mrenvs.core.entry import task_entry_points
from mrenvs.core.metrics import Metric
from mrenvs.core.registry import TaskEntry
from mrenvs.tasks.dislodging import (
    Dislodging,
    __doc__,  # noqa: F401  (the env's documentation)
)

parallel_env, env, raw_env = task_entry_points(Dislodging)
Task = Dislodging

#: the metrics the project compares policies on (mrenvs.core.metrics). A failure (the enemy lost
#: from the funnel) ends the episode; every cost and count then scores the comparison's worst
#: value, so that no policy saves effort, transmissions or band violations by failing sooner;
#: the stress suite's rms_z_v is reported conditional on success, beside its failure rate
METRICS = (
    Metric("failure", "episodes that left the funnel", "fraction of episodes", kind="binary",
           on_failure="outcome"),
    Metric("safety_cost", "steps outside the hard band after the grace period", "steps", kind="count"),
    Metric("steps_outside_band", "steps outside the hard band from t = 0", "steps", kind="count"),
    Metric("convergence_time", "enter-and-stay time in the band (never: the worst)", "s"),
    Metric("transmissions_v", "event-triggered sends, channel v", "transmissions", kind="count"),
    Metric("transmissions_omega", "event-triggered sends, channel ω", "transmissions", kind="count"),
    Metric("effort", "∫ (u1² + u2²) dt, wheel torques", "N²m²·s"),
    Metric("band_violation", "distance of z outside the band, worst channel", "m or rad"),
    Metric("rms_z_v", "RMS of the distance-channel error z_v after the grace period", "m",
           on_failure="conditional"),
)

ENTRY = TaskEntry(
    task=Dislodging,
    test_configs=({"case": "I"}, {"case": "I", "enemy": "agent"}, {"example": 2, "case": "random"}),
    # every face draws a seeded random start by default (case="I", "II", "III": the paper's).
    # Dislodging-v0: the pursuer against the scripted enemy; the two sides of the adversarial
    # game (enemy="agent"): DislodgingEgo-v0, the pursuer against the expert-driven enemy (the
    # example's generator velocities), DislodgingEnemyEgo-v0, the enemy against the expert
    # pursuer; the residual ids correct the expert's action (mrenvs.core.residual)
    gym_ids={"mrenvs/Dislodging-v0": "team",
             "mrenvs/DislodgingEgo-v0": ("ego", {"enemy": "agent"}),
             "mrenvs/DislodgingEnemyEgo-v0": ("ego:enemy_0", {"enemy": "agent"}),
             "mrenvs/DislodgingResidual-v0": "residual",
             "mrenvs/DislodgingEnemyEgoResidual-v0": ("ego_residual:enemy_0", {"enemy": "agent"})},
    benchmark_config={"case": "random"},
    main_metrics=("failure", "safety_cost", "steps_outside_band", "convergence_time",
                  "transmissions_v", "transmissions_omega", "effort"),
    main_series="band_violation",
    metrics=METRICS,
)

__all__ = ["ENTRY", "METRICS", "parallel_env", "env", "raw_env", "Task"]
