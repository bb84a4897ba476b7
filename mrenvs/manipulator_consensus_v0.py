from mrenvs.core.entry import task_entry_points
from mrenvs.core.metrics import Metric
from mrenvs.core.registry import TaskEntry
from mrenvs.tasks.manipulator_consensus import (
    ManipulatorConsensus,
    __doc__,  # noqa: F401  (the env's documentation)
)

parallel_env, env, raw_env = task_entry_points(ManipulatorConsensus)
Task = ManipulatorConsensus

#: the metrics the project compares policies on (mrenvs.core.metrics); a blown-up state ends
#: the episode, which then scores the comparison's worst value on every metric
METRICS = (
    Metric("error_at_T", "max |q - x0| at the prescribed time T", "rad"),
    Metric("error_at_5s", "max |q - x0| at t = 5 s", "rad"),
    Metric("rms_error_after_T", "RMS of q - x0 over [T, t_end], worst channel", "rad"),
    Metric("funnel_violations", "control periods with e_x outside the funnel", "control periods",
           kind="count"),
    Metric("tracking_error", "max over joints of |q - x0|", "rad"),
)

ENTRY = TaskEntry(
    task=ManipulatorConsensus,
    test_configs=(
        {"scenario": "paper"},
        {"scenario": "paper", "observer": "exact"},
        {"scenario": "paper", "quantizer": False},
        {"scenario": "paper", "observer": "exact", "quantizer": False},
        {"scenario": "random", "action_repeat": 10},
    ),
    # every face draws a seeded random start by default (scenario="paper": the paper's); Ego:
    # one arm (learner=, default 0) among expert arms; the residual ids correct the expert's
    # action (mrenvs.core.residual)
    gym_ids={"mrenvs/ManipulatorConsensus-v0": "team",
             "mrenvs/ManipulatorConsensusEgo-v0": "ego",
             "mrenvs/ManipulatorConsensusResidual-v0": "residual",
             "mrenvs/ManipulatorConsensusEgoResidual-v0": "ego_residual"},
    benchmark_config={"scenario": "random", "episode_time": 5.0},
    main_metrics=("error_at_T", "error_at_5s", "rms_error_after_T", "funnel_violations"),
    main_series="tracking_error",
    metrics=METRICS,
)

__all__ = ["ENTRY", "METRICS", "parallel_env", "env", "raw_env", "Task"]
