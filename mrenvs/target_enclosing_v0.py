from mrenvs.core.metrics import Metric
from mrenvs.core.registry import TaskEntry
from mrenvs.faces.entry import task_entry_points
from mrenvs.tasks.target_enclosing import (
    TargetEnclosing,
    __doc__,  # noqa: F401  (the env's documentation)
)

parallel_env, env, raw_env = task_entry_points(TargetEnclosing)
Task = TargetEnclosing

#: the metrics the project compares policies on (mrenvs.core.metrics): the episode ends at the
#: horizon (no termination), so the failure rule matters only where a variant terminates
METRICS = (
    Metric("radius_error_max", "final | |p_i - p_0| - r |, worst robot", "m"),
    Metric("spacing_error_deg_max", "final spacing-angle error, worst robot", "deg"),
    Metric("control_effort", "sum over robots of ∫ (v² + ω²) dt", "m²/s + rad²/s"),
    Metric("min_distance", "closest approach of two robots", "m", direction="higher"),
    Metric("radius_error", "| |p_i - p_0| - r |", "m"),
)

#: the observation's fields for the docs' card: ``{field: (unit, meaning)}`` (module docs)
OBSERVATION = {
    "e": ("m", "target position in the robot's body frame minus (0, r) (eq. 10); zero on the circle"),
    "phi_pp": ("rad", "counter-clockwise separation angle to the next-but-one robot, in [0, 2 pi)"),
    "phi_p": ("rad", "counter-clockwise separation angle to the next robot"),
    "phi_m": ("rad", "counter-clockwise angle from the previous robot"),
    "phi_mm": ("rad", "counter-clockwise angle from the previous-but-one robot"),
    "u_applied": ("m/s, rad/s", "the command (v, omega) applied over the last step"),
}
#: the action's columns: ``(name, unit, meaning)``
ACTION = (
    ("v", "m/s", "forward speed command (bound v_max)"),
    ("omega", "rad/s", "turn rate command (bound omega_max)"),
)
#: the configuration keys beyond the time keys every task has: ``{key: description}``
CONFIGURATION = {
    "n_agents": "number of robots N on the circle",
    "scenario": '"random": a seeded random start in a square; "paper": the paper\'s start (Section IV)',
    "disturbance": "the exosystem input disturbances (eq. 2) on (False: none)",
    "z0_reading": "how the paper's initial exosystem state is read: sqrt(i) or sqrt(2) scaling",
    "radius": "enclosing radius r (m)",
    "v0": "nominal forward speed v_0 of the controller (m/s)",
    "k_v": "speed gain k_v of the spacing law",
    "k_omega": "turn-rate gain k_omega",
    "observer_gain": "disturbance-observer gain K_i = gain * I",
    "v_max": "bound of the forward-speed action (m/s)",
    "omega_max": "bound of the turn-rate action (rad/s)",
    "spacing_weight": "weight of the squared spacing error in the reward",
    "effort_weight": "weight of v^2 + omega^2 in the reward",
    "disturbance_scale": "factor on the disturbance amplitudes (stress suite)",
    "start_half_width": "half width of the square the random starts are drawn in (m)",
}

ENTRY = TaskEntry(
    task=TargetEnclosing,
    test_configs=tuple(
        {"scenario": s, "n_agents": n} for s in ("paper", "random") for n in (3, 6, 9)
    ),
    # every face draws a seeded random start by default (scenario="paper": the paper's); the
    # residual ids correct the expert's action (mrenvs.faces.residual)
    gym_ids={"mrenvs/TargetEnclosing-v0": "team",
             "mrenvs/TargetEnclosingEgo-v0": "ego",
             "mrenvs/TargetEnclosingResidual-v0": "residual",
             "mrenvs/TargetEnclosingEgoResidual-v0": "ego_residual"},
    benchmark_config={"scenario": "random", "n_agents": 6},
    main_metrics=("radius_error_max", "spacing_error_deg_max", "control_effort", "min_distance"),
    main_series="radius_error",
    metrics=METRICS,
)

__all__ = ["ENTRY", "METRICS", "parallel_env", "env", "raw_env", "Task"]
