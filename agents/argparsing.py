"""Command lines that fail like Unix tools: one line on stderr naming the problem, exit status 2.

argparse prints its usage block before an error; :class:`Parser` prints only
``PROG: error: MESSAGE`` (``--help`` still shows the usage), and every flag's help
ends with its default. :func:`fail` is the same one-line exit for problems found
after parsing (an unknown configuration key, a run folder that is not there).
The value types (:func:`positive_int`, ...) name the accepted range.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any, NoReturn

USAGE_ERROR = 2  # the exit status of a command-line mistake (argparse's and BSD's EX_USAGE convention)


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Appends ``(default: X)`` to every flag's help (``off`` for a ``store_true`` flag), except
    where the help already says what the default is (or that the flag is required)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" in text or "required" in text or action.default is argparse.SUPPRESS:
            return text
        if action.default is False and action.nargs == 0:
            return f"{text} (default: off)"
        return super()._get_help_string(action) or ""


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line on stderr and exit status 2."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        fail(message, self.prog)


def fail(message: str, prog: str | None = None) -> NoReturn:
    """Print ``PROG: error: MESSAGE`` (newlines folded) to stderr and exit with status 2."""
    prog = prog or _prog()
    one_line = " ".join(str(message).split())
    print(f"{prog}: error: {one_line}", file=sys.stderr, flush=True)
    raise SystemExit(USAGE_ERROR)


def program(default: str) -> str:
    """The name to report errors under: an installed console script's own (``mrenvs-train``),
    else ``default`` (``train.py``, ``python -m agents.evaluation.benchmark``)."""
    from pathlib import Path

    name = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else ""
    return name if name.startswith("mrenvs-") else default


def _prog() -> str:
    return program("mrenvs")


def _int_at_least(low: int, text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {value}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1."""
    return _int_at_least(1, text)


def non_negative_int(text: str) -> int:
    """An integer >= 0."""
    return _int_at_least(0, text)


def non_negative_float(text: str) -> float:
    """A finite number >= 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text!r}") from None
    if not (value >= 0 and value != float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value


class UsageError(ValueError):
    """A flag value a trainer cannot use; the message names the flag and the value."""


def key_values(flag: str, items: list[str] | None) -> list[tuple[str, str]]:
    """``KEY=VALUE`` items of a repeatable flag, refused when the ``=`` or the key is missing."""
    out = []
    for kv in items or []:
        key, sep, value = kv.partition("=")
        if not sep or not key:
            raise UsageError(f"{flag} {kv!r}: expected KEY=VALUE")
        out.append((key, value))
    return out


def check_value_kind(key: str, default: Any, value: Any) -> None:
    """Refuse an ``--hp`` value of another kind than its default's (the libraries check few of
    them and would fail only inside training, e.g. ``batch_size=1.5`` as a slice index)."""
    if isinstance(default, bool):
        ok, kind = isinstance(value, bool), "true or false"
    elif isinstance(default, int):
        ok, kind = isinstance(value, int) and not isinstance(value, bool), "an integer"
    elif isinstance(default, float):
        ok, kind = isinstance(value, (int, float)) and not isinstance(value, bool), "a number"
    elif isinstance(default, (list, tuple)):
        ok, kind = isinstance(value, list), "a JSON list"
    else:
        return
    if not ok:
        raise UsageError(f"--hp {key}={json.dumps(value)}: must be {kind} (default {default!r})")
