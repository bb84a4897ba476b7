"""Autograder for the assignment kit.

    python -m mrenvs.grade TASK path/to/controller.py [--exercise NAME]

The student's file defines ``class Controller`` with the experts' interface::

    Controller(public, agent_ids=None, num_envs=1)   # public: env.public (PublicInfo)
    reset(env_ids=None)
    act(obs)   # obs (num_envs, n, obs_dim) -> normalised actions (num_envs, n, act_dim)

Starter files with the structure of each expert and its law removed are in
``mrenvs/assignments/`` (``python -m mrenvs.grade --starter TASK`` prints the path).
Each exercise runs the controller on seeded scenarios the starter and the tutorials
do not use (seeds from 7919 on) and scores it against documented thresholds: the
paper's convergence properties and the shipped expert's metrics on the same episodes
(see :mod:`mrenvs.assignments`). A broken submission (import error, missing class,
wrong signature, NaN or wrongly shaped outputs, an exception while running) gets a
clear message and zero marks for the exercise; the grader itself does not crash.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import mrenvs
from mrenvs.assignments import EXERCISES, Check, Exercise, starter_path
from mrenvs.core.parallel import public_info
from mrenvs.core.sim import BatchedSim


class SubmissionError(Exception):
    """The submission cannot be run; the message says why, for the student."""


@dataclass
class ExerciseResult:
    exercise: str
    points: float
    total: float
    lines: list[str] = field(default_factory=list)
    error: str | None = None


def load_controller(path: str | Path) -> type:
    path = Path(path)
    if not path.is_file():
        raise SubmissionError(f"no such file: {path}")
    spec = importlib.util.spec_from_file_location(f"submission_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except Exception as err:  # the student's code: report, don't crash
        raise SubmissionError(f"importing {path.name} failed: {type(err).__name__}: {err}\n"
                              + _student_traceback(err, path)) from err
    ctrl = getattr(module, "Controller", None)
    if ctrl is None or not isinstance(ctrl, type):
        raise SubmissionError(f"{path.name} must define a class named Controller")
    return ctrl


def _student_traceback(err: BaseException, path: Path) -> str:
    frames = [f for f in traceback.extract_tb(err.__traceback__) if f.filename == str(path)]
    return "".join(traceback.format_list(frames[-3:]))


def run_episodes(task: str, controller_cls: type, config: dict[str, Any], seeds: list[int],
                 path: Path | None = None) -> list[dict[str, Any]]:
    """Run the controller on ``seeds`` (one batch); raise :class:`SubmissionError` if it breaks."""
    task_cls = mrenvs.task_module(task).Task
    sim = BatchedSim(task_cls, task_cls.Config.from_kwargs(**config), num_envs=len(seeds))
    public = public_info(sim.task)
    shape = (len(seeds), sim.task.n_agents, sim.task.act_high.shape[0])
    try:
        ctrl = controller_cls(public, agent_ids=None, num_envs=len(seeds))
        ctrl.reset()
    except TypeError as err:
        raise SubmissionError(
            "Controller must be constructed as Controller(public, agent_ids=None, num_envs=1) "
            f"and have reset(env_ids=None): {err}") from err
    except Exception as err:
        raise SubmissionError(f"Controller() raised {type(err).__name__}: {err}\n"
                              + (_student_traceback(err, path) if path else "")) from err
    obs = sim.reset(seed=seeds)
    summaries: list[dict[str, Any] | None] = [None] * len(seeds)
    step = 0
    with np.errstate(all="ignore"):
        while any(s is None for s in summaries):
            try:
                action = np.asarray(ctrl.act(obs), dtype=np.float64)
            except TypeError as err:
                raise SubmissionError(f"act(obs) must take the observation array: {err}") from err
            except Exception as err:
                raise SubmissionError(f"act() raised {type(err).__name__} at step {step}: {err}\n"
                                      + (_student_traceback(err, path) if path else "")) from err
            if action.shape != shape:
                raise SubmissionError(f"act() returned shape {action.shape}, expected {shape} "
                                      "(num_envs, n_agents, act_dim)")
            if not np.isfinite(action).all():
                raise SubmissionError(
                    f"act() returned NaN or inf at step {step} (t = {step * sim.task.dt:g} s)")
            obs, _, term, trunc = sim.step(action)
            step += 1
            for e in np.flatnonzero(term.any(axis=1) | trunc.all(axis=1)):
                if summaries[e] is None:
                    summaries[e] = sim.task.summary(int(e))
    return summaries


def _value(summaries: list[dict[str, Any]], check: Check) -> float:
    values = []
    for s in summaries:
        v = s[check.key]
        if check.index is not None:
            v = np.asarray(v, dtype=float)[check.index]
        v = np.asarray(v, dtype=float)
        finite = v[~np.isnan(v)]
        # a missing value (None: e.g. a settling time never reached) fails the check
        values.append(float(finite.max()) if finite.size == v.size and v.size else np.nan)
    if np.isnan(values).any():
        return np.nan
    return float(np.max(values)) if check.worst == "max" else float(np.min(values))


def grade_exercise(task: str, exercise: Exercise, controller_cls: type,
                   path: Path | None = None) -> ExerciseResult:
    total = float(sum(c.points for c in exercise.checks))
    result = ExerciseResult(exercise.name, 0.0, total)
    try:
        summaries = run_episodes(task, controller_cls, exercise.config, exercise.seeds, path)
    except SubmissionError as err:
        result.error = str(err)
        return result
    expert_summaries = None
    if any(c.relative_to_expert for c in exercise.checks):
        from baselines import EXPERTS

        expert_summaries = run_episodes(task, EXPERTS[task], exercise.config, exercise.seeds)
    for check in exercise.checks:
        value = _value(summaries, check)
        limit = check.limit
        if check.relative_to_expert:
            limit = check.limit * _value(expert_summaries, check) + check.slack
        ok = bool(np.isfinite(value) and (value <= limit if check.op == "<=" else value >= limit))
        result.points += check.points if ok else 0.0
        mark = "PASS" if ok else "fail"
        result.lines.append(f"  [{mark}] {check.description}: {value:.4g} {check.op} {limit:.4g} "
                            f"({check.points:g} pt)")
    return result


def grade(task: str, path: str | Path, exercise: str | None = None) -> list[ExerciseResult]:
    exercises = EXERCISES.get(task)
    if not exercises:
        raise SystemExit(f"no exercises for task {task!r}; tasks with exercises: {sorted(EXERCISES)}")
    chosen = [e for e in exercises if exercise in (None, e.name)]
    if not chosen:
        raise SystemExit(f"no exercise {exercise!r} for {task}; exercises: {[e.name for e in exercises]}")
    try:
        ctrl = load_controller(path)
    except SubmissionError as err:
        return [ExerciseResult(e.name, 0.0, float(sum(c.points for c in e.checks)), error=str(err))
                for e in chosen]
    return [grade_exercise(task, e, ctrl, Path(path)) for e in chosen]


def report(task: str, results: list[ExerciseResult]) -> str:
    lines = []
    for r in results:
        lines.append(f"{task} / {r.exercise}: {r.points:g} / {r.total:g}")
        if r.error:
            lines.append("  submission error: " + r.error.strip().replace("\n", "\n    "))
        lines.extend(r.lines)
    score = sum(r.points for r in results)
    total = sum(r.total for r in results)
    lines.append(f"score: {score:g} / {total:g} ({100 * score / total:.0f} %)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m mrenvs.grade", description=__doc__.split("\n\n")[0])
    p.add_argument("task", nargs="?", help="task name")
    p.add_argument("controller", nargs="?", help="path to the student's controller.py")
    p.add_argument("--exercise", default=None, help="grade one exercise only")
    p.add_argument("--starter", metavar="TASK", help="print the path of TASK's starter file")
    p.add_argument("--list", action="store_true", help="list the exercises and their thresholds")
    args = p.parse_args(argv)
    if args.starter:
        print(starter_path(args.starter))
        return 0
    if args.list:
        for task, exercises in EXERCISES.items():
            for e in exercises:
                print(f"{task} / {e.name}: {e.description}")
                for c in e.checks:
                    limit = f"{c.limit:g} x expert + {c.slack:g}" if c.relative_to_expert else f"{c.limit:g}"
                    print(f"    {c.description}: {c.op} {limit} ({c.points:g} pt)")
        return 0
    if not args.task or not args.controller:
        p.error("give TASK and the path of the controller file")
    results = grade(args.task, args.controller, args.exercise)
    print(report(args.task, results))
    return 0 if all(r.error is None for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
