"""Autograder for the assignment kit.

    python -m mrenvs.apps.grade TASK path/to/controller.py [--exercise NAME] [--json OUT]
    python -m mrenvs.apps.grade TASK path/to/folder/ --csv grades.csv      # a whole class

The student's file defines ``class Controller`` with the experts' interface::

    Controller(public, agent_ids=None, num_envs=1)   # public: env.public (PublicInfo)
    reset(env_ids=None)
    act(obs)   # obs (num_envs, n, obs_dim) -> normalised actions (num_envs, n, act_dim)

Starter files with the structure of each expert and its law removed are in
``mrenvs/apps/assignments/`` (``python -m mrenvs.apps.grade --starter TASK`` prints the path).
Each exercise runs the controller on the seeded scenarios it shows (``--list``), on
hidden ones (:mod:`mrenvs.apps.grading.cases`; ``--cases FILE`` adds the instructor's) and
scores it against documented thresholds: the paper's convergence properties and the
shipped expert's metrics on the same episodes (see :mod:`mrenvs.apps.assignments`).

The submission runs in its own locked-down process (:mod:`mrenvs.apps.grading.sandbox`:
bubblewrap where it works, resource limits always); this process holds the
environment, the cases, the checks and the secret, sends the observations of each step
and scores the actions that come back. What a submission may import is checked in its
source (here) and while it runs (in its process; :mod:`mrenvs.apps.grading.imports`): numpy,
scipy, the standard library and the envs' public API; importing the experts, the agents
or the task internals gets a message and 0 points. Its similarity to the expert's
source is in the report, flagged above :data:`mrenvs.apps.grading.similarity.THRESHOLD`. A
broken submission (syntax error, import error, missing class, wrong signature, NaN or
wrongly shaped outputs, an exception while running) gets a clear message with its own
file and line and zero marks for the exercise; one whose process exits early, hangs
past a limit or floods its output could not run; the grader itself does not crash.

Exit statuses: 0 passed (score >= ``--pass-mark`` %, default 50), 1 ran but below the
pass mark, 2 could not run (bad command line, file, syntax error, import error or
refused import, no ``Controller``, a process that exited, hung or flooded). ``--json``
writes the result in the schema of :mod:`mrenvs.apps.grading.results`, after the
submission's process has ended. A folder is graded into ``--csv``, each submission in
its own process as for a single file; the exit status is then 0 once the CSV is written.
"""

from __future__ import annotations

import argparse
import hashlib
import inspect
import json
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import mrenvs
from mrenvs.apps.assignments import EXERCISES, Check, Exercise, starter_path
from mrenvs.apps.grading import cases as case_files
from mrenvs.apps.grading.cases import Case, CasesError
from mrenvs.apps.grading.feedback import describe_syntax_error
from mrenvs.apps.grading.imports import ImportPolicy, ImportRefused, static_refusals
from mrenvs.apps.grading.loading import Submission, SubmissionError, load_submission
from mrenvs.apps.grading.results import CheckResult, ExerciseResult, SubmissionResult, write_csv, write_json
from mrenvs.apps.grading.sandbox import SANDBOX_MODES, Limits, RemoteController, Sandbox, SandboxBroken
from mrenvs.apps.grading.similarity import similarity_to_file
from mrenvs.core.episodes import run_episodes as run_batch
from mrenvs.core.sim import BatchedSim
from mrenvs.faces.parallel import public_info
from mrenvs.faces.policies import NoExpertError, expert_factory

#: the default pass mark, percent of the total
PASS_MARK = 50.0
#: the default wall-clock limit of an episode (a case's batch), seconds
TIME_LIMIT = 600.0


class EpisodeTimeout(BaseException):
    """An episode ran past ``--time-limit`` (a BaseException: ``except Exception`` in the
    student's code does not swallow it)."""


class EpisodeOverTime(SubmissionError):
    """An episode ran past ``--time-limit``: the submission could not run."""


#: what ends the whole grade of a submission (it could not run), not just one exercise
FATAL = (SandboxBroken, EpisodeOverTime)


# ---- loading ----------------------------------------------------------------------------

def import_policy(task: str) -> ImportPolicy:
    try:
        starter = starter_path(task)
    except FileNotFoundError:
        starter = None
    versioned = [m for modules in mrenvs.TASK_VERSIONS.values() for m in modules]
    return ImportPolicy.for_task(task, mrenvs.TASKS, starter, versioned)


def check_source(task: str, path: Path) -> tuple[str, list[dict[str, Any]]]:
    """Read and statically check ``path``: its source and the refused imports in it.

    Raises :class:`SubmissionError` for a missing file or a syntax error (reported once,
    with the line and the caret).
    """
    if not path.is_file():
        raise SubmissionError(f"no such file: {path}")
    source = path.read_text(errors="replace")
    try:
        compile(source, str(path), "exec")
        refusals = static_refusals(source, str(path), import_policy(task))
    except SyntaxError as err:
        raise SubmissionError(describe_syntax_error(err)) from None
    except ValueError as err:  # null bytes: not Python source
        raise SubmissionError(f"{path.name} is not Python source: {err}") from None
    return source, [_refusal_json(r) for r in refusals]


def _refusal_json(r: Any) -> dict[str, Any]:
    return {"module": r.module, "how": r.how, "line": r.line, "message": r.message()}


def load_controller(path: str | Path, task: str | None = None,
                    refusals: list[Any] | None = None) -> Submission:
    """Execute the submission *in this process* under the import guard of ``task`` and return
    its ``Controller`` (what the isolated grade does in the submission's own process).

    Raises :class:`SubmissionError` if it cannot be loaded; the imports refused while it
    loaded are appended to ``refusals``.
    """
    return load_submission(path, import_policy(task) if task else None, refusals)


# ---- running --------------------------------------------------------------------------------

class _Deadline:
    """``--time-limit``: checked between steps, and a timer signal for a step that never ends."""

    def __init__(self, seconds: float | None) -> None:
        self.seconds = seconds
        self.end = None if seconds is None else time.perf_counter() + seconds
        self._armed = seconds is not None and threading.current_thread() is threading.main_thread() \
            and hasattr(signal, "setitimer")

    def _fire(self, signum: int, frame: Any) -> None:
        raise EpisodeTimeout()

    def __enter__(self) -> _Deadline:
        if self._armed:
            self._old = signal.signal(signal.SIGALRM, self._fire)
            signal.setitimer(signal.ITIMER_REAL, self.seconds)
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._armed:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, self._old)

    def check(self) -> None:
        if self.end is not None and time.perf_counter() > self.end:
            raise EpisodeTimeout()


def _make_sim(task: str, config: dict[str, Any], num_envs: int) -> BatchedSim:
    task_cls = mrenvs.task_module(task).Task
    return BatchedSim(task_cls, task_cls.Config.from_kwargs(**config), num_envs=num_envs)


def _checked_controller(sim: BatchedSim, submission: Submission, seeds: list[int],
                        deadline: _Deadline) -> Callable[[np.ndarray], np.ndarray]:
    """Build the controller and return ``act(obs)``: its action for one env step, checked
    (the deadline, refused imports, the shape, NaN or inf), for :func:`mrenvs.core.episodes.run_episodes`."""
    public = public_info(sim.task)
    shape = (len(seeds), sim.task.n_agents, sim.task.act_high.shape[0])
    try:
        ctrl = submission.controller(public, agent_ids=None, num_envs=len(seeds))
        ctrl.reset()
    except TypeError as err:
        raise SubmissionError(
            "Controller must be constructed as Controller(public, agent_ids=None, num_envs=1) "
            f"and have reset(env_ids=None): {err}\n" + submission.describe(err, "Controller()")) from err
    except (ImportRefused, EpisodeTimeout, SubmissionError):
        raise
    except Exception as err:
        raise SubmissionError(submission.describe(err, "Controller()")) from err
    _stop_if_refused(submission)
    state = {"step": 0}

    def act(obs: np.ndarray) -> np.ndarray:
        k = state["step"]
        deadline.check()
        context = f"act() at step {k} (t = {k * sim.task.step_dt:g} s)"
        try:
            if isinstance(ctrl, RemoteController):  # one round trip for the whole batch
                action = ctrl.act(obs, context)
            else:
                action = np.asarray(ctrl.act(obs), dtype=np.float64)
        except (ImportRefused, EpisodeTimeout, SubmissionError):
            raise
        except TypeError as err:
            raise SubmissionError(f"act(obs) must take the observation array: {err}\n"
                                  + submission.describe(err, "act()")) from err
        except Exception as err:
            raise SubmissionError(submission.describe(err, context)) from err
        _stop_if_refused(submission)
        if action.shape != shape:
            raise SubmissionError(f"act() returned shape {action.shape}, expected {shape} "
                                  "(num_envs, n_agents, act_dim)")
        if not np.isfinite(action).all():
            rows = np.argwhere(~np.isfinite(action))[0]
            raise SubmissionError(
                f"act() returned NaN or inf at step {k} (t = {k * sim.task.step_dt:g} s), "
                f"agent {public.agents[rows[1]]}")
        state["step"] = k + 1
        return action

    return act


def _stop_if_refused(submission: Submission) -> None:
    """A refused import ends the run, even if the submission caught the ImportError."""
    if submission.guard is not None and submission.guard.refusals:
        raise SubmissionError("refused while running: " + submission.guard.refusals[0].message())


def run_episodes(task: str, submission: Submission | Callable[..., Any], config: dict[str, Any],
                 seeds: list[int], time_limit: float | None = None) -> list[dict[str, Any]]:
    """Run the controller on ``seeds`` (one batch); raise :class:`SubmissionError` if it breaks.

    ``time_limit``: wall-clock seconds for the episodes; they run side by side in one
    batch, so it bounds the batch.
    """
    if not isinstance(submission, Submission):
        submission = Submission(submission)
    sim = _make_sim(task, config, len(seeds))
    deadline = _Deadline(time_limit)
    try:
        with deadline, submission.running(), np.errstate(all="ignore"):
            act = _checked_controller(sim, submission, seeds, deadline)
            summaries = run_batch(sim, act, seeds).summaries
    except EpisodeTimeout:
        raise EpisodeOverTime(f"an episode ran past the time limit of {time_limit:g} s "
                              f"(at t = {float(sim.task.t[0]):g} s of simulated time)") from None
    except ImportRefused as err:
        raise SubmissionError(f"refused while running: {err}") from None
    return summaries


_EXPERT_CACHE: dict[str, list[dict[str, Any]]] = {}


def expert_summaries(task: str, config: dict[str, Any], seeds: list[int]) -> list[dict[str, Any]]:
    """The shipped expert's summaries on these episodes (cached in the process)."""
    key = json.dumps([task, config, list(seeds)], sort_keys=True, default=str)
    if key not in _EXPERT_CACHE:
        _EXPERT_CACHE[key] = run_episodes(task, expert_factory(task), config, list(seeds))
    return _EXPERT_CACHE[key]


# ---- scoring --------------------------------------------------------------------------------

def _episode_value(summary: dict[str, Any], check: Check) -> tuple[float, int | None]:
    """The worst value of ``check`` in one episode and the agent it belongs to (or None)."""
    v = summary.get(check.key)
    if v is not None and check.index is not None:
        v = np.asarray(v, dtype=object)[check.index]
    arr = np.asarray(v if v is not None else np.nan, dtype=object).reshape(-1)
    arr = np.array([np.nan if a is None else float(a) for a in arr], dtype=float)
    if arr.size == 0 or np.isnan(arr).any():
        # a missing value (None: e.g. a settling time never reached) fails the check
        return np.nan, int(np.flatnonzero(np.isnan(arr))[0]) if arr.size > 1 else None
    k = int(np.argmax(arr) if check.worst == "max" else np.argmin(arr))
    return float(arr[k]), (k if arr.size > 1 else None)


def _agent_of(check: Check, k: int | None, agents: list[str], summary: dict[str, Any]) -> str | None:
    """The agent a check's worst value belongs to: by its index in a per-agent value, or for
    a scalar ``<name>_max``/``_min`` by the per-agent ``<name>`` list beside it."""
    if isinstance(check.index, int):
        return agents[check.index] if check.index < len(agents) else None
    if k is None:
        base = check.key.rsplit("_", 1)[0] if check.key.endswith(("_max", "_min")) else None
        per_agent = summary.get(base) if base else None
        if isinstance(per_agent, list | tuple) and len(per_agent) == len(agents) and len(agents) > 1:
            values = np.array([np.nan if v is None else float(v) for v in per_agent])
            if np.isfinite(values).any():
                pick = np.nanargmax if check.key.endswith("_max") else np.nanargmin
                return agents[int(pick(values))]
        return agents[0] if len(agents) == 1 else None
    if isinstance(check.index, slice):
        k = range(len(agents))[check.index][k]
    return agents[k] if k < len(agents) else None


@dataclass
class _Episode:
    case: Case
    seed: int
    summary: dict[str, Any]
    agents: list[str]


def worst(episodes: list[_Episode], check: Check) -> tuple[float, _Episode, str | None]:
    """The worst value of ``check`` over ``episodes``, the episode and the agent it came from."""
    best_bad = None
    for ep in episodes:
        value, k = _episode_value(ep.summary, check)
        agent = _agent_of(check, k, ep.agents, ep.summary)
        if np.isnan(value):
            return np.nan, ep, agent
        if best_bad is None or (value > best_bad[0] if check.worst == "max" else value < best_bad[0]):
            best_bad = (value, ep, agent)
    return best_bad


def _where(ep: _Episode, agent: str | None) -> dict[str, Any]:
    failure = ep.summary.get("failure_time")
    failed = isinstance(failure, int | float) and np.isfinite(failure)
    t = float(failure) if failed else ep.summary.get("time")
    return {"case": ep.case.label, "seed": None if ep.case.hidden else ep.seed, "agent": agent,
            "time": None if t is None else float(t),
            "when": "failed at" if failed else "at the episode's end,"}


def grade_exercise(task: str, exercise: Exercise, submission: Submission | Callable[..., Any],
                   cases: list[Case] | None = None, time_limit: float | None = None,
                   plots: Path | None = None, plot_name: str = "submission") -> ExerciseResult:
    """Run ``exercise``'s cases and score its checks (worst over every episode)."""
    if not isinstance(submission, Submission):
        submission = Submission(submission)
    cases = cases or [Case("shown case", tuple(exercise.seeds), dict(exercise.config))]
    total = float(sum(c.points for c in exercise.checks))
    result = ExerciseResult(exercise.name, 0.0, total)
    start = time.perf_counter()
    result.episodes = sum(len(c.seeds) for c in cases)
    episodes: list[_Episode] = []
    reference: list[_Episode] = []
    # cases with the same configuration share one batch (a seed more costs almost nothing)
    groups: dict[str, list[Case]] = {}
    for case in cases:
        groups.setdefault(json.dumps(case.config, sort_keys=True, default=str), []).append(case)
    try:
        for group in groups.values():
            config = group[0].config
            seeds = [s for c in group for s in c.seeds]
            labels = [c for c in group for _ in c.seeds]
            summaries = run_episodes(task, submission, config, seeds, time_limit)
            agents = list(public_info(_make_sim(task, config, 1).task).agents)
            episodes += [_Episode(c, s, m, agents) for c, s, m in zip(labels, seeds, summaries)]
            if any(c.relative_to_expert for c in exercise.checks):
                ref = expert_summaries(task, config, seeds)
                reference += [_Episode(c, s, m, agents) for c, s, m in zip(labels, seeds, ref)]
    except FATAL:
        raise
    except SubmissionError as err:
        result.error = str(err)
        result.seconds = time.perf_counter() - start
        return result
    failed: list[tuple[Check, dict[str, Any], _Episode]] = []
    for check in exercise.checks:
        value, ep, agent = worst(episodes, check)
        limit, suffix = check.limit, ""
        if check.relative_to_expert:
            ref_value = worst(reference, check)[0]
            limit = check.limit * ref_value + check.slack
            suffix = f" (= {check.limit:g} x the expert's {ref_value:.4g}" + (
                f" + {check.slack:g})" if check.slack else ")")
        ok = bool(np.isfinite(value) and (value <= limit if check.op == "<=" else value >= limit))
        result.points += check.points if ok else 0.0
        where = None if ok else _where(ep, agent)
        result.checks.append(CheckResult(
            check.description, check.key, check.op, float(limit),
            None if not np.isfinite(value) else float(value), ok,
            float(check.points if ok else 0.0), float(check.points), where, suffix))
        if not ok:
            failed.append((check, where, ep))
    if plots is not None and failed:
        result.plot = str(_plot_failure(task, exercise, submission, failed[0], plots, plot_name,
                                        time_limit))
    result.seconds = time.perf_counter() - start
    return result


def _plot_failure(task: str, exercise: Exercise, submission: Submission,
                  failure: tuple[Check, dict[str, Any], _Episode], out: Path, name: str,
                  time_limit: float | None = None) -> Path | str:
    """Replay the worst episode of the first failed check and draw it
    (see :mod:`mrenvs.apps.grading.plots`)."""
    from mrenvs.apps.grading import plots

    check, where, ep = failure
    sim = _make_sim(task, ep.case.config, 1)
    deadline = _Deadline(time_limit)
    try:
        with deadline, submission.running(), np.errstate(all="ignore"):
            act = _checked_controller(sim, submission, [ep.seed], deadline)
            trace = plots.trace_of(run_batch(sim, act, [ep.seed], record=plots.snapshot).trace)
    except (SubmissionError, ImportRefused, EpisodeTimeout) as err:
        return f"(no picture: the replay broke: {err or 'time limit'})"
    path = out / f"{name}_{exercise.name}.png"
    title = f"{task} / {exercise.name}: {ep.case.describe(None if ep.case.hidden else ep.seed)}"
    return plots.plot_failure(sim.task, trace, check, where, list(ep.agents), path, title)


# ---- a submission -----------------------------------------------------------------------------

def resolve_secret(secret: str | None) -> tuple[str | None, str | None]:
    """The secret of the hidden seeds (``--secret`` or ``$MRENVS_GRADE_SECRET``) and a note
    for the report when none was set.

    Without a secret the hidden cases are not run: their seeds would be the fixed ones
    anybody computes from an empty secret. (A random secret per run is no answer either:
    the exercises' thresholds are checked with the shipped expert on the seeds of a
    secret, and a regrade would draw other seeds.)
    """
    secret = case_files.secret_from_env(secret)
    if secret:
        return secret, None
    return None, (f"no secret set (${case_files.SECRET_VARIABLE} or --secret): the hidden cases were "
                  "not run, only the shown ones and the instructor's")


def grade(task: str, submission: str | Path | Callable[..., Any], exercise: str | None = None, *,
          cases_file: str | Path | None = None, secret: str | None = None,
          time_limit: float | None = None, pass_mark: float = PASS_MARK,
          plots: str | Path | None = None, limits: Limits | None = None, sandbox: str = "auto",
          isolate: bool = True, _secret_note: str | None = None) -> SubmissionResult:
    """Grade ``submission`` (a file; or, trusted, a controller class or factory) on ``task``'s exercises.

    A file is checked statically here and run in its own locked-down process
    (:mod:`mrenvs.apps.grading.sandbox`: ``limits``, ``sandbox`` = "auto", "bwrap" or "none")
    under the import guard; this process alone scores it. ``isolate=False`` runs the file
    in this process instead (for measuring what isolation costs: a submission can then
    reach the checks). A class (an instructor's reference, e.g. the shipped expert) is run
    as it is. Raises :class:`SystemExit` for an unknown task or exercise and
    :class:`CasesError` for a bad cases file.
    """
    exercises = EXERCISES.get(task)
    if not exercises:
        raise SystemExit(f"no exercises for task {task!r}; tasks with exercises: {sorted(EXERCISES)}")
    chosen = [e for e in exercises if exercise in (None, e.name)]
    if not chosen:
        raise SystemExit(f"no exercise {exercise!r} for {task}; exercises: {[e.name for e in exercises]}")
    extra = case_files.load_cases(cases_file, [e.name for e in exercises]) if cases_file else []
    secret, note = resolve_secret(secret)
    note = _secret_note or note
    start = time.perf_counter()
    trusted = callable(submission)
    label = (f"{submission.__module__}.{submission.__qualname__}" if trusted
             else str(Path(submission).resolve()))
    empty = [ExerciseResult(e.name, 0.0, float(sum(c.points for c in e.checks))) for e in chosen]
    result = SubmissionResult(task, label, empty, pass_mark, notes=[note] if note else [])
    result.grader_version = mrenvs.__version__
    if trusted:
        result.isolation = "trusted reference, run in the grader's process"
        _grade_exercises(task, chosen, Submission(submission), result, secret, extra, time_limit, plots,
                         "reference")
        result.seconds = time.perf_counter() - start
        return result
    path = Path(submission).resolve()
    if path.is_file():
        result.submission_sha256 = hashlib.sha256(path.read_bytes()).hexdigest()
    try:
        source, result.refusals = check_source(task, path)
        result.similarity = _similarity(task, source)
    except SubmissionError as err:
        result.error = str(err)
    if result.error or result.refusals:
        result.seconds = time.perf_counter() - start
        return result
    if not isolate:
        result.isolation = "none: run in the grader's process"
        guard_refusals: list[Any] = []
        try:
            loaded = load_controller(path, task, guard_refusals)
        except SubmissionError as err:
            result.error = str(err)
            result.refusals = [_refusal_json(r) for r in guard_refusals]
        else:
            _grade_exercises(task, chosen, loaded, result, secret, extra, time_limit, plots, path.stem)
            if loaded.guard.refusals:
                result.refusals = [_refusal_json(r) for r in loaded.guard.refusals]
        result.seconds = time.perf_counter() - start
        return result
    box = Sandbox(path, import_policy(task), limits=limits, mode=sandbox,
                  hidden=[cases_file] if cases_file else [])
    result.isolation = box.isolation
    try:
        with box:
            loaded = Submission(box.controller, (str(path),))
            _grade_exercises(task, chosen, loaded, result, secret, extra, time_limit, plots, path.stem,
                             box)
    except SubmissionError as err:  # while loading, or the process broke
        result.error = str(err)
    finally:
        result.output = box.output
        result.isolation = box.isolation  # with what starting it found out (the user it runs as)
    if box.flooded and not result.error:  # flooded after the last call
        result.error = box.flooded
    if box.refusals:
        result.refusals = [_refusal_json(r) for r in box.refusals]
        if result.error and result.error.startswith("refused while running"):
            result.error = None  # the refusal is the report's message
    result.seconds = time.perf_counter() - start
    return result


def _grade_exercises(task: str, chosen: list[Exercise], loaded: Submission, result: SubmissionResult,
                     secret: str | None, extra: list[Any], time_limit: float | None, plots: str | Path | None,
                     name: str, box: Sandbox | None = None) -> None:
    """Grade each exercise into ``result``; stop at a refused import or a fatal error."""
    plot_dir = Path(plots) if plots is not None else None
    for k, e in enumerate(chosen):
        cases = case_files.exercise_cases(task, e, secret, extra)
        try:
            result.exercises[k] = grade_exercise(task, e, loaded, cases, time_limit, plot_dir, name)
        except FATAL as err:
            result.error = str(err)
            return
        if box is not None and box.broken:  # interrupted mid-call: the exercise says why
            result.error = result.exercises[k].error or box.broken
            return
        if (loaded.guard is not None and loaded.guard.refusals) or (box is not None and box.refusals):
            return  # refused while running: nothing else counts


def _expert_source(task: str) -> Path | None:
    try:
        return Path(inspect.getsourcefile(expert_factory(task)))
    except (ImportError, NoExpertError, TypeError):
        return None


def _similarity(task: str, source: str) -> dict[str, Any] | None:
    reference = _expert_source(task)
    if reference is None:
        return None
    try:
        starter = starter_path(task)
    except FileNotFoundError:
        starter = None
    sim = similarity_to_file(source, reference, starter)
    return {"score": sim.score, "threshold": sim.threshold, "flagged": sim.flagged,
            "reference": sim.reference, "message": sim.message()}


def report(task: str, result: SubmissionResult) -> str:
    """The student's report (kept for callers of the old API: ``result.report()``)."""
    return result.report()


# ---- a class: a folder of submissions ---------------------------------------------------------

def grade_folder(task: str, folder: str | Path, csv_out: str | Path, *, quiet: bool = False,
                 **options: Any) -> list[dict[str, Any]]:
    """Grade every ``*.py`` in ``folder`` into the CSV ``csv_out``: :func:`grade` for each, so
    each submission runs in its own locked-down process and the rows are the single-file
    results. ``options``: :func:`grade`'s keywords (without a secret, no hidden cases).
    """
    files = sorted(p for p in Path(folder).iterdir() if p.suffix == ".py" and p.is_file())
    if not files:
        raise SystemExit(f"no submissions (*.py files) in {folder}")
    secret, note = resolve_secret(options.pop("secret", None))
    rows = []
    for path in files:
        result = grade(task, path, secret=secret, _secret_note=note, **options)
        rows.append(result.csv_row())
        if not quiet:
            print(f"{path.name}: {result.status} {result.points:g} / {result.total:g}")
    write_csv(rows, csv_out)
    return rows


# ---- the command line -------------------------------------------------------------------------

def _list_exercises() -> None:
    for task, exercises in EXERCISES.items():
        for e in exercises:
            print(f"{task} / {e.name}: {e.description}")
            hidden = " in a hidden scenario" if e.hidden_config else ""
            print(f"    shown seeds {list(e.seeds)}; {case_files.HIDDEN_SEEDS} hidden seeds{hidden}")
            for c in e.checks:
                limit = f"{c.limit:g} x expert + {c.slack:g}" if c.relative_to_expert else f"{c.limit:g}"
                print(f"    {c.description}: {c.op} {limit} ({c.points:g} pt)")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m mrenvs.apps.grade", description=__doc__.split("\n\n")[0])
    p.add_argument("task", nargs="?", help="task name")
    p.add_argument("controller", nargs="?", help="the student's controller.py, or a folder of them")
    p.add_argument("--exercise", default=None, help="grade one exercise only")
    p.add_argument("--starter", metavar="TASK", help="print the path of TASK's starter file")
    p.add_argument("--list", action="store_true", help="list the exercises and their thresholds")
    p.add_argument("--json", metavar="OUT", help="write the result as JSON to OUT ('-': stdout)")
    p.add_argument("--csv", metavar="OUT", help="grade a folder of submissions into the CSV OUT")
    p.add_argument("--cases", metavar="FILE", help="the instructor's extra cases (TOML or JSON)")
    p.add_argument("--secret", default=None, help="the secret the hidden seeds are drawn from "
                   f"(default: ${case_files.SECRET_VARIABLE}, which, unlike a command line, other "
                   "users' processes cannot read; with neither, the hidden cases are not run)")
    p.add_argument("--time-limit", type=float, default=TIME_LIMIT, metavar="S",
                   help="wall-clock seconds per episode (the episodes of a case run as one batch; "
                   f"default {TIME_LIMIT:g})")
    p.add_argument("--call-limit", type=float, default=Limits.call, metavar="S",
                   help="wall-clock seconds per call of the submission's Controller(), reset(), act() "
                   f"(default {Limits.call:g})")
    p.add_argument("--load-limit", type=float, default=Limits.load, metavar="S",
                   help="wall-clock seconds to start the submission's process and import the file "
                   f"(default {Limits.load:g})")
    p.add_argument("--cpu-limit", type=int, default=Limits.cpu, metavar="S",
                   help=f"CPU seconds of the submission's process (default {Limits.cpu})")
    p.add_argument("--memory-limit", type=int, default=Limits.memory_mb, metavar="MIB",
                   help=f"address space of the submission's process, MiB (default {Limits.memory_mb})")
    p.add_argument("--sandbox", choices=SANDBOX_MODES, default="auto",
                   help="isolate the submission with bubblewrap where it works (auto), always "
                   "(bwrap: fail where it does not) or with process limits only (none)")
    p.add_argument("--pass-mark", type=float, default=PASS_MARK, metavar="PERCENT",
                   help=f"the score that passes, percent (default {PASS_MARK:g})")
    p.add_argument("--plots", metavar="DIR", help="write a picture of each exercise's failing episode")
    p.add_argument("--expert", action="store_true",
                   help="grade the shipped expert (to check the thresholds and --cases)")
    p.add_argument("--quiet", action="store_true", help="no text report (with --json -)")
    args = p.parse_args(argv)
    if args.starter:
        print(starter_path(args.starter))
        return 0
    if args.list:
        _list_exercises()
        return 0
    for name in ("time_limit", "call_limit", "load_limit", "cpu_limit", "memory_limit"):
        if not getattr(args, name) > 0:
            p.error(f"--{name.replace('_', '-')} must be > 0, got {getattr(args, name):g}")
    limits = Limits(call=args.call_limit, load=args.load_limit, cpu=args.cpu_limit,
                    memory_mb=args.memory_limit)
    if not args.task or not (args.controller or args.expert):
        p.error("give TASK and the path of the controller file (or a folder, with --csv)")
    if args.task not in EXERCISES:
        p.error(f"no exercises for task {args.task!r}; tasks with exercises: {sorted(EXERCISES)}")
    options = {"cases_file": args.cases, "time_limit": args.time_limit, "pass_mark": args.pass_mark,
               "limits": limits, "sandbox": args.sandbox}
    if args.controller and Path(args.controller).is_dir():
        if not args.csv:
            p.error(f"{args.controller} is a folder: give --csv OUT to grade every submission in it")
        try:
            grade_folder(args.task, args.controller, args.csv, exercise=args.exercise, secret=args.secret,
                         **options)
        except (CasesError, SystemExit) as err:
            p.error(str(err))
        print(f"wrote {args.csv}")
        return 0
    if args.csv:
        p.error("--csv grades a folder: give the folder of submissions")
    if args.expert:
        submission: Any = expert_factory(args.task)
    else:
        submission = args.controller
    try:
        result = grade(args.task, submission, args.exercise, secret=args.secret, plots=args.plots,
                       **options)
    except CasesError as err:
        p.error(str(err))
    except SystemExit as err:
        p.error(str(err))
    if not (args.quiet and args.json == "-"):
        print(result.report(), file=sys.stderr if args.json == "-" else sys.stdout)
    if args.json:
        write_json(result, args.json)
    return result.exit_code


if __name__ == "__main__":
    sys.exit(main())
