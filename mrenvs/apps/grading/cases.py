"""The episodes an exercise is graded on: shown cases, hidden cases, the instructor's cases.

Every exercise of :mod:`mrenvs.apps.assignments` lists the seeds a student may see (``--list``
prints them; the report names them). On top of those the grader draws
:data:`HIDDEN_SEEDS` *hidden* seeds per exercise from ``secret`` (``--secret TEXT`` or the
environment variable ``MRENVS_GRADE_SECRET``), run in the exercise's configuration updated
by its ``hidden_config`` (a scenario the student is not shown, for the exercises that
have one): reports call them "hidden case" and never print the seeds or the scenario,
and with a secret of the instructor's the seeds cannot be known in advance. Without a
secret there are no hidden cases (the report says so): the seeds of an empty secret are
public. The secret stays in the grader's process; the submission's never sees it.
An instructor adds cases (seeds and scenarios: any configuration keys of the task) from a
TOML or JSON file (``--cases FILE``)::

    # cases.toml: each [[case]] adds episodes to one exercise's checks
    [[case]]
    exercise = "1_no_disturbance"      # the exercise whose checks grade these episodes
    seeds = [101, 102, 103]
    config = { n_agents = 5 }          # merged over the exercise's configuration
    label = "five robots"              # optional; the report's name for the case
    hidden = true                      # optional, default true: the report hides the seeds

(JSON: ``{"case": [{"exercise": ..., "seeds": [...], "config": {...}}]}``.) A check's
value is the worst over every episode of every case of its exercise. Check a new case
with the shipped expert first: ``python -m mrenvs.apps.grade TASK --expert --cases FILE``.
"""

from __future__ import annotations

import hashlib
import json
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: hidden seeds drawn per exercise
HIDDEN_SEEDS = 2
#: the environment variable the secret of the hidden seeds is read from
SECRET_VARIABLE = "MRENVS_GRADE_SECRET"
#: the hidden seeds lie in [HIDDEN_BASE, HIDDEN_BASE + 2**31), away from every shown seed
HIDDEN_BASE = 1_000_000
CASE_KEYS = {"exercise", "seeds", "config", "label", "hidden"}


class CasesError(ValueError):
    """A cases file that cannot be used; the message names the file and the problem."""


@dataclass(frozen=True)
class Case:
    """Episodes of one exercise: a configuration (the exercise's, updated) and seeds."""

    label: str
    seeds: tuple[int, ...]
    config: dict[str, Any] = field(default_factory=dict)
    hidden: bool = False

    def describe(self, seed: int | None = None) -> str:
        """How the report names this case (the seed only if the case is shown)."""
        if self.hidden or seed is None:
            return self.label
        return f"{self.label}, seed {seed}"


def secret_from_env(secret: str | None) -> str:
    """``secret``, else ``$MRENVS_GRADE_SECRET``, else ``""`` (no secret)."""
    return secret if secret is not None else os.environ.get(SECRET_VARIABLE, "")


def hidden_seeds(task: str, exercise: str, secret: str = "", n: int = HIDDEN_SEEDS) -> tuple[int, ...]:
    """``n`` seeds for ``task``/``exercise`` from ``secret`` (the same secret, the same seeds)."""
    digest = hashlib.sha256(f"{secret}\0{task}\0{exercise}".encode()).digest()
    return tuple(HIDDEN_BASE + int.from_bytes(digest[4 * k:4 * k + 4], "little") % 2**31
                 for k in range(n))


def exercise_cases(task: str, exercise: Any, secret: str | None,
                   extra: list[tuple[str, Case]] | None = None) -> list[Case]:
    """The cases of ``exercise``: the shown seeds, the hidden ones (none without a secret:
    their seeds would be public), the instructor's."""
    cases = [Case("shown case", tuple(exercise.seeds), dict(exercise.config), hidden=False)]
    if HIDDEN_SEEDS and secret:
        hidden = {**exercise.config, **getattr(exercise, "hidden_config", {})}
        cases.append(Case("hidden case", hidden_seeds(task, exercise.name, secret), hidden, hidden=True))
    for name, case in extra or []:
        if name == exercise.name:
            cases.append(Case(case.label, case.seeds, {**exercise.config, **case.config}, case.hidden))
    return cases


def load_cases(path: str | Path, exercises: list[str]) -> list[tuple[str, Case]]:
    """Read a cases file (TOML, or JSON by its ``.json`` suffix): ``[(exercise, case)]``.

    Raises :class:`CasesError` naming the file and the entry for an unreadable file, an
    unknown exercise or key, or seeds that are not a non-empty list of integers.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise CasesError(f"cannot read the cases file {path}: {err}") from err
    try:
        data = json.loads(text) if path.suffix == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as err:
        kind = "JSON" if path.suffix == ".json" else "TOML"
        raise CasesError(f"{path} is not valid {kind}: {err}") from err
    entries = data.get("case") if isinstance(data, dict) else None
    if not isinstance(entries, list) or not entries:
        raise CasesError(f"{path}: expected a list of cases under the key 'case' ([[case]] in TOML)")
    out = []
    for k, entry in enumerate(entries, 1):
        where = f"{path}, case {k}"
        if not isinstance(entry, dict):
            raise CasesError(f"{where}: a case is a table of {sorted(CASE_KEYS)}, got {entry!r}")
        unknown = set(entry) - CASE_KEYS
        if unknown:
            raise CasesError(f"{where}: unknown keys {sorted(unknown)}; a case has {sorted(CASE_KEYS)}")
        name = entry.get("exercise")
        if name not in exercises:
            raise CasesError(f"{where}: exercise {name!r} is not one of {exercises}")
        seeds = entry.get("seeds")
        if (not isinstance(seeds, list) or not seeds
                or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)):
            raise CasesError(f"{where}: seeds must be a non-empty list of integers >= 0, got {seeds!r}")
        config = entry.get("config", {})
        if not isinstance(config, dict):
            raise CasesError(f"{where}: config must be a table of the task's keys, got {config!r}")
        hidden = entry.get("hidden", True)
        if not isinstance(hidden, bool):
            raise CasesError(f"{where}: hidden must be true or false, got {hidden!r}")
        label = str(entry.get("label", f"instructor case {k}"))
        out.append((name, Case(label, tuple(seeds), dict(config), hidden)))
    return out
