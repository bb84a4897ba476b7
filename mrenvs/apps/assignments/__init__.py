"""The assignment kit: starter files and graded exercises, in increasing difficulty.

Every exercise runs the student's ``Controller`` (the experts' interface, see
:mod:`mrenvs.apps.grade`) on seeded episodes that the starters and tutorials do not use
(seeds from 7919 on) and checks documented thresholds: the paper's convergence
properties, and where marked, the shipped expert's own metrics on the same episodes
(``limit x expert + slack``). The shipped experts get full marks (a test checks it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class Check:
    """``summary[key]`` (worst over agents and episodes) compared with ``limit``."""

    key: str
    op: str
    limit: float
    points: float
    description: str
    index: Any = None            # an index into a per-agent list, e.g. slice(0, 5)
    worst: str = "max"           # "max" for lower-is-better, "min" for higher-is-better
    relative_to_expert: bool = False
    slack: float = 0.0


@dataclass(frozen=True)
class Exercise:
    """An exercise: its configuration, the seeds it shows, its checks.

    The grader adds hidden cases (:mod:`mrenvs.apps.grading.cases`): seeds the student does not
    see, run with ``config`` updated by ``hidden_config`` (a scenario the student does not
    see either, where one is given; the shipped expert passes it, a test checks it).
    """

    name: str
    description: str
    config: dict[str, Any]
    seeds: list[int]
    checks: tuple[Check, ...] = field(default_factory=tuple)
    hidden_config: dict[str, Any] = field(default_factory=dict)


HIDDEN = 7919  # first grading seed

EXERCISES: dict[str, list[Exercise]] = {
    "target_enclosing": [
        Exercise(
            "1_no_disturbance",
            "Cyclic pursuit without disturbances (eqs. 16-18 with the observer states at zero "
            "disturbance): 4 robots from random starts, 150 s.",
            {"scenario": "random", "n_agents": 4, "disturbance": False},
            [HIDDEN, HIDDEN + 1, HIDDEN + 2],
            (
                Check("radius_error_max", "<=", 0.1, 2, "radius error at 150 s [m]"),
                Check("spacing_error_deg_max", "<=", 2.0, 2, "spacing error at 150 s [deg]"),
                Check("min_distance", ">=", 0.05, 1, "closest approach of two robots [m]",
                      worst="min"),
            ),
        ),
        Exercise(
            "2_disturbance_rejection",
            "The full law with the disturbance observers (eqs. 16-21): 4 robots, sinusoidal and "
            "constant input disturbances, 150 s.",
            {"scenario": "random", "n_agents": 4},
            [HIDDEN + 3, HIDDEN + 4, HIDDEN + 5],
            (
                Check("radius_error_max", "<=", 0.1, 3, "radius error at 150 s [m]"),
                Check("spacing_error_deg_max", "<=", 2.0, 2, "spacing error at 150 s [deg]"),
            ),
        ),
        Exercise(
            "3_paper_scenario",
            "Section IV of the paper: 6 robots, robot 6 with a constant (unobservable) disturbance.",
            {"scenario": "paper"},
            [HIDDEN],
            (
                Check("radius_error", "<=", 0.05, 2, "radius error of robots 1-5 at 150 s [m]",
                      index=slice(0, 5)),
                Check("radius_error", "<=", 0.5, 1, "radius error of robot 6 at 150 s [m]", index=5),
                Check("spacing_error_deg_max", "<=", 1.5, 2, "spacing error at 150 s [deg]"),
                Check("control_effort", "<=", 1.5, 1, "control effort (x the expert's)",
                      relative_to_expert=True),
            ),
        ),
    ],
    # Sampled-data leader following (eq. 6 with the published gain, eq. 33). The paper's
    # property: X -> 0 under any sampling with h <= h_max = 0.8 s (the leader_following page,
    # "Departures from the paper"); the reference simulation's ||X(50)|| ~ 2e-6 from
    # X(0) = (1, 1, 0). Measured with the expert on
    # these seeds: ||X(50)|| <= 2.1e-5 (exercises 1, 2), <= 1.8e-3 at 60 s with the
    # time-varying leader (exercise 3); settling (||X|| <= 0.01) <= 25.5 s.
    "leader_following": [
        Exercise(
            "1_periodic_sampling",
            "One follower from a random start, periodic sampling h = 0.8 s (eq. 6 with the "
            "gain of eq. 33, held between samples), 50 s.",
            {"scenario": "random", "sampling": "periodic", "episode_time": 50.0},
            [HIDDEN + k for k in range(6)],
            (
                Check("formation_error_max", "<=", 1e-3, 3, "formation error ||X|| at 50 s"),
                Check("settling_time_0.01", "<=", 35.0, 1, "settling time to ||X|| <= 0.01 [s]"),
                Check("cost_mean", "<=", 1.1, 1, "cost J of eq. 14 (x the expert's)",
                      relative_to_expert=True, slack=0.1),
            ),
            hidden_config={"w_r": 0.15},  # a leader turning more slowly
        ),
        Exercise(
            "2_random_sampling",
            "One follower, random sampling intervals h_k in (0, 0.8] s, 50 s.",
            {"scenario": "random", "sampling": "random", "episode_time": 50.0},
            [HIDDEN + 6 + k for k in range(6)],
            (
                Check("formation_error_max", "<=", 1e-3, 3, "formation error ||X|| at 50 s"),
                Check("settling_time_0.01", "<=", 35.0, 1, "settling time to ||X|| <= 0.01 [s]"),
                Check("cost_mean", "<=", 1.1, 1, "cost J of eq. 14 (x the expert's)",
                      relative_to_expert=True, slack=0.1),
            ),
            hidden_config={"h_max": 0.6},  # sampling intervals up to 0.6 s
        ),
        Exercise(
            "3_formation",
            "Three followers with formation offsets behind a leader with a "
            "time-varying w_r(t) = 0.2 + 0.03 sin(0.1 t), random sampling, 60 s.",
            {"scenario": "random", "n_agents": 3, "sampling": "random",
             "leader": "time_varying", "episode_time": 60.0},
            [HIDDEN + 12 + k for k in range(6)],
            (
                Check("formation_error_max", "<=", 1e-2, 3, "formation error ||X_i|| at 60 s"),
                Check("settling_time_0.01", "<=", 40.0, 1,
                      "settling time to ||X_i|| <= 0.01 [s]"),
                Check("cost_mean", "<=", 1.1, 2, "cost J of eq. 14 (x the expert's)",
                      relative_to_expert=True, slack=0.1),
            ),
            hidden_config={"n_agents": 2},  # two followers
        ),
    ],
    # Prescribed-time H-infinity consensus (eqs. 13-14, 22-24, 31, 34, 37). The paper's
    # properties: the tracking errors are small at the prescribed time T = 0.5 s (Tables 2
    # and 4: order 1e-3 rad; 4.7e-3 for this discretisation,
    # the manipulator_consensus page) and e_x never leaves
    # the funnel (eq. 15). Measured with the expert on these seeds: max |q - x0| at T
    # <= 1.9e-3 (exercise 1), 2.5e-3 (2), 2.3e-3 (3); max |q' - v0| at T <= 0.054 (1),
    # 0.14 (2); no funnel violation; max |q - x0| on [1, 2] s with post_T="hold" 1.9e-3
    # (reference: 1.3e-3 at 1 s); the zero policy violates the funnel before 1 s.
    "manipulator_consensus": [
        Exercise(
            "1_exact_observer",
            "Exact leader state (observer='exact'), no quantizer, random initial angles: "
            "the errors at the prescribed time T = 0.5 s and the funnel, 1 s.",
            {"scenario": "random", "observer": "exact", "quantizer": False, "episode_time": 1.0},
            [HIDDEN + k for k in range(6)],
            (
                Check("error_at_T", "<=", 1e-2, 3, "max |q_i - x0| at T [rad]"),
                Check("velocity_error_at_T", "<=", 0.3, 1, "max |q_i' - v0| at T [rad/s]"),
                Check("funnel_violations", "<=", 0, 1, "control periods with e_x outside the funnel"),
            ),
        ),
        Exercise(
            "2_observer_and_quantizer",
            "The paper's setting: the prescribed-time leader observer (eqs. 11-12) and the "
            "hysteresis quantizer (eq. 6), random initial angles, 1 s.",
            {"scenario": "random", "episode_time": 1.0},
            [HIDDEN + 6 + k for k in range(6)],
            (
                Check("error_at_T", "<=", 1e-2, 3, "max |q_i - x0| at T [rad]"),
                Check("velocity_error_at_T", "<=", 0.3, 1, "max |q_i' - v0| at T [rad/s]"),
                Check("funnel_violations", "<=", 0, 1, "control periods with e_x outside the funnel"),
                Check("peak_torque", "<=", 1.2, 1, "peak |Q(u)| (x the expert's)",
                      relative_to_expert=True),
            ),
        ),
        Exercise(
            "3_hold_and_switching",
            "r_bar held at r_max after T (post_T='hold'), the graph switching every 0.5 s, "
            "observer and quantizer on: the error must stay small after T, 2 s.",
            {"scenario": "random", "post_T": "hold", "switching_period": 0.5, "episode_time": 2.0},
            [HIDDEN + 12 + k for k in range(6)],
            (
                Check("error_at_T", "<=", 1e-2, 1, "max |q_i - x0| at T [rad]"),
                Check("max_error_after_1s", "<=", 1e-2, 3, "max |q_i - x0| on [1, 2] s [rad]"),
                Check("funnel_violations", "<=", 0, 1, "control periods with e_x outside the funnel"),
            ),
        ),
    ],
    # Fixed-time adaptive event-triggered tracking (eqs. 29, 32-33, 36, 44-45, 59-60). The
    # paper's properties: z never leaves the PPF funnel (eqs. 14-15), it enters the hard band
    # H in fixed time (Example 1: about 0.52 s / 0.66 s; Example 2: within 1 s / 0.8 s) and
    # stays there, and the event trigger saves most transmissions (Table 4: 78 %; Table 7:
    # 63 %). Measured with the expert on these seeds: no failure, convergence time <= 0.89 s
    # (exercises 1, 2) and <= 1.09 s (3), saving >= 0.69 over 20 s (2). Entering the band by
    # 1.5 s (2 s) and staying implies the safety cost (band after 2 s) is 0; it is not a check
    # of its own because an episode that fails before 2 s has zero cost too.
    "dislodging": [
        Exercise(
            "1_example1_random_starts",
            "Example 1 (enemy on the R = 20 m circle) from random initial conditions, 5 s: "
            "stay in the funnel, reach the hard band in fixed time and stay there.",
            {"example": 1, "case": "random", "episode_time": 5.0},
            [HIDDEN + k for k in range(6)],
            (
                Check("failure", "<=", 0, 2, "failure (funnel left or enemy behind)"),
                Check("convergence_time", "<=", 1.5, 3,
                      "time to enter and stay in the hard band [s]"),
            ),
            hidden_config={"enemy_v_max": 4.0},  # a slower enemy
        ),
        Exercise(
            "2_event_triggered_saving",
            "Example 1 from random initial conditions, 20 s: the same guarantees, and the "
            "event trigger (eq. 36) must save most transmissions.",
            {"example": 1, "case": "random", "episode_time": 20.0},
            [HIDDEN + 6 + k for k in range(6)],
            (
                Check("failure", "<=", 0, 2, "failure (funnel left or enemy behind)"),
                Check("convergence_time", "<=", 1.5, 2,
                      "time to enter and stay in the hard band [s]"),
                Check("saving", ">=", 0.6, 1, "fraction of transmissions saved", worst="min"),
            ),
        ),
        Exercise(
            "3_example2_wheel_radius",
            "Example 2 (two-section path, switch at 5 pi s) with the wheel radius redrawn "
            "from U[0.12, 0.18] m every second (Fig. 8), random initial conditions, 18 s.",
            {"example": 2, "case": "random", "wheel_radius_disturbance": True, "r_hold": 1.0,
             "episode_time": 18.0},
            [HIDDEN + 12 + k for k in range(6)],
            (
                Check("failure", "<=", 0, 2, "failure (funnel left or enemy behind)"),
                Check("convergence_time", "<=", 2.0, 3,
                      "time to enter and stay in the hard band [s]"),
            ),
        ),
    ],
    # Robust output-feedback synchronization over delayed links (eqs. 7-8, 12-14). The
    # paper's properties (the delayed_sync page, "What the expert achieves"): tracking
    # and delayed synchronization errors are UUB
    # (reference RMS over the last 10 s: 1.0-1.3 cm and 2.2-4.4 mm with the wrong model),
    # the end-effectors meet before they track (t_meet 0.86 s < t_track 1.28 s), and the
    # sub-task s = q3 - q2 + 0.5 q1 settles to a band of +-0.07 rad within about 5 s.
    # Episodes are shortened (4-6 s, RMS over the last 2 s) and the policy acts every 10 ms
    # (action_repeat = 10: the same results as 1 ms). Measured with the expert on
    # these seeds: RMS tracking <= 2.7e-3 m with the exact model (exercise 1), <= 1.2e-2 m
    # with the published one (2, 3); RMS delayed sync <= 6.2e-3 m; meet before track in every
    # episode (t_track <= 1.75 s); five arms: RMS s <= 0.071 rad on [4, 6] s.
    "delayed_sync": [
        Exercise(
            "1_exact_model_tracking",
            "Exact parameter estimates (estimate='exact'), joint angles perturbed by up to "
            "10 deg: track the circle with the filter-based output feedback, 5 s.",
            {"estimate": "exact", "init_noise_deg": 10.0, "action_repeat": 10,
             "episode_time": 5.0, "metric_window": 2.0},
            [HIDDEN + k for k in range(6)],
            (
                Check("rms_tracking_error", "<=", 5e-3, 3, "RMS tracking error on [3, 5] s [m]"),
                Check("t_track", "<=", 2.0, 1, "first time max |e_i| < 0.05 m [s]"),
                Check("failed", "<=", 0, 1, "failure (joint speed, singularity, non-finite)"),
            ),
        ),
        Exercise(
            "2_delayed_synchronization",
            "The paper's setting: under-estimated parameters (20, 30, 15 %) and the "
            "time-varying delays T_ij(t) on the ring; synchronize before tracking, 4 s.",
            {"init_noise_deg": 10.0, "action_repeat": 10, "episode_time": 4.0,
             "metric_window": 2.0},
            [HIDDEN + 6 + k for k in range(6)],
            (
                Check("rms_tracking_error", "<=", 0.02, 1, "RMS tracking error on [2, 4] s [m]"),
                Check("rms_sync_error", "<=", 0.01, 2,
                      "RMS delayed synchronization error on [2, 4] s [m]"),
                Check("meet_before_track", ">=", 1, 2,
                      "end-effectors meet (< 0.05 m) before they track", worst="min"),
            ),
        ),
        Exercise(
            "3_five_arms_subtask",
            "Five arms in a ring, joint angles perturbed by up to 15 deg: the "
            "sub-task must settle as well, 6 s.",
            {"n_agents": 5, "init_noise_deg": 15.0, "action_repeat": 10, "episode_time": 6.0,
             "metric_window": 2.0},
            [HIDDEN + 12 + k for k in range(6)],
            (
                Check("rms_subtask_error", "<=", 0.15, 2, "RMS sub-task error s_i on [4, 6] s [rad]"),
                Check("rms_tracking_error", "<=", 0.02, 1, "RMS tracking error on [4, 6] s [m]"),
                Check("rms_sync_error", "<=", 0.01, 1,
                      "RMS delayed synchronization error on [4, 6] s [m]"),
                Check("meet_before_track", ">=", 1, 1,
                      "end-effectors meet (< 0.05 m) before they track", worst="min"),
                Check("failed", "<=", 0, 1, "failure (joint speed, singularity, non-finite)"),
            ),
        ),
    ],
}


def starter_path(task: str) -> Path:
    """The starter file of ``task`` (the expert's structure, the law left to write)."""
    path = Path(__file__).with_name(f"{task}_starter.py")
    if not path.exists():
        raise FileNotFoundError(f"no starter file for {task!r}")
    return path
