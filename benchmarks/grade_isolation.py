"""What grading a submission in its own locked-down process costs, against grading it in-process.

    python -m benchmarks.grade_isolation [--task target_enclosing] [--submission FILE]
                                         [--repeats 2] [--sandbox auto]

Grades a full-marks solution (by default the target-enclosing starter completed with
the paper's law, as in the grader's tests) in this process both ways, alternately:
``isolate=False`` (the submission loaded into the grader, as graders without isolation
do) and the isolated grade (its own process, one round trip per env step for the whole
batch, under ``--sandbox``). The shipped expert's episodes, which the relative checks
compare with, are run once beforehand so that both sides measure the submission's
grade only. Prints each time, the best of each and their ratio.
"""

from __future__ import annotations

import argparse
import importlib.util
import tempfile
import time
from pathlib import Path

from mrenvs.apps import grade
from mrenvs.apps.grading.sandbox import SANDBOX_MODES

ROOT = Path(__file__).resolve().parents[1]


def default_solution(out: Path) -> Path:
    """The target-enclosing starter completed with the paper's law (from the grader's tests)."""
    spec = importlib.util.spec_from_file_location("_grading_tests", ROOT / "tests" / "test_grading.py")
    tests = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tests)
    path = out / "solution.py"
    path.write_text(tests._te_solution())
    return path


def main(argv: list[str] | None = None) -> float:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", default="target_enclosing")
    p.add_argument("--submission", default=None, help="a full solution (default: see above)")
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--sandbox", choices=SANDBOX_MODES, default="auto")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(args.submission) if args.submission else default_solution(Path(tmp))
        kwargs = {"secret": "benchmark", "sandbox": args.sandbox}
        warm = grade.grade(args.task, path, isolate=False, **kwargs)  # the expert's episodes, cached
        print(f"{path.name}: {warm.points:g} / {warm.total:g} in-process (warm-up, expert included)")
        times: dict[str, list[float]] = {"in-process": [], "isolated": []}
        for _ in range(args.repeats):
            for name, isolate in (("in-process", False), ("isolated", True)):
                start = time.perf_counter()
                result = grade.grade(args.task, path, isolate=isolate, **kwargs)
                times[name].append(time.perf_counter() - start)
                if result.points != warm.points:
                    raise SystemExit(f"{name}: {result.points:g} points, in-process {warm.points:g}:\n"
                                     + result.report())
                print(f"{name:>10}: {times[name][-1]:6.2f} s  {result.points:g} / {result.total:g}"
                      + (f"  ({result.isolation})" if isolate else ""))
    ratio = min(times["isolated"]) / min(times["in-process"])
    print(f"best of {args.repeats}: in-process {min(times['in-process']):.2f} s, isolated "
          f"{min(times['isolated']):.2f} s: ratio {ratio:.2f}")
    return ratio


if __name__ == "__main__":
    main()
