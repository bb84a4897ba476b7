"""What a student reads when the submission breaks: its own frames, once, with the caret.

The submission is loaded under its resolved path, so its code objects, and with them
every traceback, name the file the same way whether the grader was given
``my_controller.py`` or ``/home/me/my_controller.py``; frames are kept when their
resolved file is one of the submission's.
"""

from __future__ import annotations

import traceback
from collections.abc import Iterable
from pathlib import Path

#: the student's frames shown per error, innermost last
FRAMES = 4


def _resolved(name: str) -> str:
    try:
        return str(Path(name).resolve())
    except (OSError, RuntimeError, ValueError):  # "<string>" and the like
        return name


def student_traceback(err: BaseException, files: Iterable[str | Path]) -> str:
    """The frames of ``err``'s traceback that lie in ``files``, formatted like Python's."""
    wanted = {_resolved(str(f)) for f in files}
    frames = [f for f in traceback.extract_tb(err.__traceback__) if _resolved(f.filename) in wanted]
    return "".join(traceback.format_list(frames[-FRAMES:]))


def describe_exception(err: BaseException, files: Iterable[str | Path], context: str) -> str:
    """``context raised Type: message`` and the student's frames below it."""
    frames = student_traceback(err, files)
    head = f"{context} raised {type(err).__name__}: {err}"
    return head + ("\n" + frames.rstrip("\n") if frames else "")


def describe_syntax_error(err: SyntaxError) -> str:
    """The file, line, source line and caret of a syntax error (Python's own layout)."""
    return "".join(traceback.format_exception_only(type(err), err)).rstrip("\n")
