"""The assignment kit: starter files and graded exercises, in increasing difficulty.

Every exercise runs the student's ``Controller`` (the experts' interface, see
:mod:`mrenvs.grade`) on seeded episodes that the starters and tutorials do not use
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
    name: str
    description: str
    config: dict[str, Any]
    seeds: list[int]
    checks: tuple[Check, ...] = field(default_factory=tuple)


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
}


def starter_path(task: str) -> Path:
    """The starter file of ``task`` (the expert's structure, the law left to write)."""
    path = Path(__file__).with_name(f"{task}_starter.py")
    if not path.exists():
        raise FileNotFoundError(f"no starter file for {task!r}")
    return path
