"""Loading a submission's ``Controller`` under the import guard (in the submission's process).

This module is what the submission's process imports of the grader besides the import
guard, the feedback and the wire: it holds no checks, no cases and no secret.
"""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mrenvs.apps.grading.feedback import describe_exception, describe_syntax_error
from mrenvs.apps.grading.imports import ImportGuard, ImportPolicy, ImportRefused


class SubmissionError(Exception):
    """The submission cannot be run; the message says why, for the student."""


@dataclass
class Submission:
    """A loaded submission: its ``Controller`` class, the files its frames lie in, its guard."""

    controller: Callable[..., Any]
    files: tuple[str, ...] = ()
    guard: ImportGuard | None = None

    def running(self):
        """The context the student's code runs in (the import guard; nothing if trusted)."""
        return self.guard if self.guard is not None else nullcontext()

    def describe(self, err: BaseException, context: str) -> str:
        return describe_exception(err, self.files, context)


def load_submission(path: str | Path, policy: ImportPolicy | None,
                    refusals: list[Any] | None = None) -> Submission:
    """Execute the submission under the import guard of ``policy`` and return its ``Controller``.

    The file is loaded under its resolved path, so tracebacks name it the same way
    whatever path was given. Raises :class:`SubmissionError` if it cannot be loaded;
    the imports refused while it loaded are appended to ``refusals``.
    """
    path = Path(path).resolve()
    if not path.is_file():
        raise SubmissionError(f"no such file: {path}")
    guard = ImportGuard([path], policy) if policy is not None else None
    name = f"submission_{path.stem}_{abs(hash(str(path))) % 10**8}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses and pickling look the module up here
    submission = Submission(None, (str(path),), guard)  # type: ignore[arg-type]
    try:
        with submission.running():
            spec.loader.exec_module(module)
    except SyntaxError as err:
        raise SubmissionError(describe_syntax_error(err)) from None
    except ImportRefused as err:
        raise SubmissionError(f"importing {path.name}: {err}") from None
    except Exception as err:  # the student's code: report, don't crash
        raise SubmissionError(submission.describe(err, f"importing {path.name}")) from None
    finally:
        refused = list(guard.refusals) if guard is not None else []
        if refusals is not None:
            refusals.extend(refused)
    if refused:  # refused while the module ran, the ImportError caught by the submission
        raise SubmissionError(f"importing {path.name}: {refused[0].message()}")
    ctrl = getattr(module, "Controller", None)
    if ctrl is None or not isinstance(ctrl, type):
        raise SubmissionError(f"{path.name} must define a class named Controller")
    submission.controller = ctrl
    return submission
