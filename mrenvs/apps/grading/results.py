"""A graded submission, and its three forms: the student's report, JSON and a CSV row.

The JSON document (``python -m mrenvs.apps.grade TASK FILE --json OUT``; ``-`` for stdout),
schema ``mrenvs.grade/2``::

    {
      "schema": "mrenvs.grade/2",
      "grader_version": "0.1.0",             # the mrenvs that graded it
      "task": "target_enclosing",
      "submission": "/abs/path/controller.py",
      "submission_sha256": "9f2c..." | null,  # of the file's bytes (null: a trusted class)
      "isolation": "bubblewrap: ..." | "process limits only (...)" | ...,
      "notes": ["no secret set ...: the hidden seeds were drawn from a random secret ..."],
      "output": "what the submission printed (stdout and stderr, the start of it)",
      "status": "passed" | "below_passing" | "could_not_run",
      "exit_code": 0 | 1 | 2,
      "points": 11.0, "total": 16.0, "percent": 68.75, "pass_mark": 50.0,
      "seconds": 42.1,                       # wall-clock time of the whole grading
      "error": null | "why it could not run (syntax error with line and caret, ...)",
      "refused_imports": [{"module": "baselines", "how": "import", "line": 3, "message": "..."}],
      "similarity": {"score": 0.35, "threshold": 0.8, "flagged": false,
                     "reference": "baselines/target_enclosing.py", "message": "..."} | null,
      "exercises": [{
        "name": "1_no_disturbance", "points": 5.0, "total": 5.0, "seconds": 12.3,
        "error": null | "what broke, with the student's frames",
        "episodes": 5,                        # shown + hidden + instructor episodes
        "plot": null | "DIR/controller_1_no_disturbance.png",   # with --plots
        "checks": [{
          "description": "radius error at 150 s [m]", "key": "radius_error_max",
          "op": "<=", "expected": 0.1, "measured": 0.031, "passed": true,
          "points": 2.0, "max_points": 2.0,
          "expected_text": "" | " (= 1.5 x the expert's 3521)",
          "where": null | {"case": "hidden case", "seed": null, "agent": "robot_2",
                           "time": 150.0, "when": "at the episode's end,"}
                                              # the worst episode: the seed only if shown
        }]
      }]
    }

``measured`` is ``null`` when the episode never produced the value (a settling time
never reached). Exit statuses: 0 passed (``percent >= pass_mark``), 1 ran but below the
pass mark, 2 could not run (file, syntax error, import error or refused import, no
``Controller`` class, a process that exited, hung, flooded its output or ran past a time
or memory limit, bad command line). The document is written by the grader's process after
the submission's process has ended; nothing the submission prints is part of it but
``output``. A CSV of a batch has one row per submission:
:data:`CSV_FIELDS` and then one ``points:<exercise>`` column per exercise.
"""

from __future__ import annotations

import csv
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

SCHEMA = "mrenvs.grade/2"
PASSED, BELOW, COULD_NOT_RUN = "passed", "below_passing", "could_not_run"
EXIT_CODES = {PASSED: 0, BELOW: 1, COULD_NOT_RUN: 2}
CSV_FIELDS = ("submission", "status", "exit_code", "points", "total", "percent", "similarity",
              "flagged", "refused_imports", "error", "seconds")


@dataclass
class CheckResult:
    """One threshold of an exercise, as measured on the worst episode."""

    description: str
    key: str
    op: str
    expected: float
    measured: float | None
    passed: bool
    points: float
    max_points: float
    where: dict[str, Any] | None = None
    expected_text: str = ""

    def line(self) -> str:
        mark = "PASS" if self.passed else "fail"
        measured = "never reached" if self.measured is None else f"{self.measured:.4g}"
        text = (f"  [{mark}] {self.description}: expected {self.op} {self.expected:.4g}"
                f"{self.expected_text}, measured {measured} ({self.points:g}/{self.max_points:g} pt)")
        if not self.passed and self.where:
            w = self.where
            parts = [w["case"] + (f", seed {w['seed']}" if w.get("seed") is not None else "")]
            if w.get("agent"):
                parts.append(w["agent"])
            if w.get("time") is not None:
                parts.append(f"{w.get('when', 'at')} t = {w['time']:.3g} s")
            text += "\n         worst episode: " + "; ".join(parts)
        return text


@dataclass
class ExerciseResult:
    exercise: str
    points: float
    total: float
    checks: list[CheckResult] = field(default_factory=list)
    error: str | None = None
    seconds: float = 0.0
    episodes: int = 0
    plot: str | None = None

    @property
    def lines(self) -> list[str]:
        return [c.line() for c in self.checks]

    def to_json(self) -> dict[str, Any]:
        return {"name": self.exercise, "points": self.points, "total": self.total,
                "seconds": round(self.seconds, 3), "error": self.error, "episodes": self.episodes,
                "plot": self.plot, "checks": [asdict(c) for c in self.checks]}


@dataclass
class SubmissionResult:
    """Everything the grader found out about one submission."""

    task: str
    submission: str
    exercises: list[ExerciseResult]
    pass_mark: float
    error: str | None = None
    refusals: list[dict[str, Any]] = field(default_factory=list)
    similarity: dict[str, Any] | None = None
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)
    output: str = ""
    grader_version: str = ""
    submission_sha256: str | None = None
    isolation: str = ""

    @property
    def points(self) -> float:
        return 0.0 if self.could_not_run else float(sum(r.points for r in self.exercises))

    @property
    def total(self) -> float:
        return float(sum(r.total for r in self.exercises))

    @property
    def percent(self) -> float:
        return 100.0 * self.points / self.total if self.total else 0.0

    @property
    def could_not_run(self) -> bool:
        return self.error is not None or bool(self.refusals)

    @property
    def status(self) -> str:
        if self.could_not_run:
            return COULD_NOT_RUN
        return PASSED if self.percent >= self.pass_mark - 1e-9 else BELOW

    @property
    def exit_code(self) -> int:
        return EXIT_CODES[self.status]

    def to_json(self) -> dict[str, Any]:
        return {"schema": SCHEMA, "grader_version": self.grader_version, "task": self.task,
                "submission": self.submission, "submission_sha256": self.submission_sha256,
                "isolation": self.isolation, "notes": list(self.notes), "output": self.output,
                "status": self.status, "exit_code": self.exit_code, "points": self.points,
                "total": self.total, "percent": round(self.percent, 2), "pass_mark": self.pass_mark,
                "seconds": round(self.seconds, 3), "error": self.error,
                "refused_imports": self.refusals, "similarity": self.similarity,
                "exercises": [r.to_json() for r in self.exercises]}

    def report(self) -> str:
        """The text a student reads."""
        lines = []
        if self.output.strip():
            lines.append("your code's output (stdout and stderr):")
            lines.extend("  | " + line for line in self.output.rstrip("\n").splitlines())
        if self.error:
            lines.append(f"{self.task}: the submission could not run:")
            lines.append("  " + self.error.strip().replace("\n", "\n  "))
        for r in self.refusals:
            lines.append(f"refused import, {r['message']}")
        if self.similarity and self.similarity["flagged"]:  # the score is in the JSON and the CSV
            lines.append(self.similarity["message"])
        if not self.could_not_run:
            for r in self.exercises:
                lines.append(f"{self.task} / {r.exercise}: {r.points:g} / {r.total:g}"
                             f" ({r.episodes} episodes, {r.seconds:.1f} s)")
                if r.error:
                    lines.append("  submission error: " + r.error.strip().replace("\n", "\n    "))
                lines.extend(r.lines)
                if r.plot:
                    lines.append(f"  picture of the failing episode: {r.plot}")
        lines.extend(self.notes)
        lines.append(f"score: {self.points:g} / {self.total:g} ({self.percent:.0f} %, "
                     f"pass mark {self.pass_mark:g} %): {self.status.replace('_', ' ')}")
        return "\n".join(lines)

    def csv_row(self) -> dict[str, Any]:
        row = {"submission": self.submission, "status": self.status, "exit_code": self.exit_code,
               "points": self.points, "total": self.total, "percent": round(self.percent, 2),
               "similarity": "" if not self.similarity else self.similarity["score"],
               "flagged": bool(self.similarity and self.similarity["flagged"]),
               "refused_imports": "; ".join(f"{r['module']} (line {r['line']})" for r in self.refusals),
               "error": (self.error or "").strip().splitlines()[0] if self.error else "",
               "seconds": round(self.seconds, 2)}
        for r in self.exercises:
            row[f"points:{r.exercise}"] = 0.0 if self.could_not_run else r.points
        return row


def write_json(result: SubmissionResult, out: str) -> None:
    text = json.dumps(result.to_json(), indent=2)
    if out == "-":
        print(text)
    else:
        Path(out).write_text(text + "\n")


def write_csv(rows: list[dict[str, Any]], out: str | Path) -> None:
    """Write batch rows (:meth:`SubmissionResult.csv_row` or the batch's own) to ``out``."""
    extra = sorted({k for row in rows for k in row} - set(CSV_FIELDS))
    with open(out, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=[*CSV_FIELDS, *extra], restval="")
        writer.writeheader()
        writer.writerows(rows)
