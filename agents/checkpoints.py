"""Checkpoints that survive a kill: atomic writes, a resumable training state, intact-or-next.

A checkpoint is stable-baselines3's own zip (``PPO.load`` / ``SAC.load`` read it
unchanged) with one extra member, ``mrenvs_resume.pkl``: everything else a resumed
run needs to continue the same schedule as an uninterrupted one — the training
environments mid-episode (the batched simulator pickles exactly), the
``VecNormalize`` statistics, the Python, NumPy and torch random states and the
callback's evaluation and checkpoint schedule. SB3 ignores members that are not
``.pth`` files, and keeping the state inside the one zip means the model and its
state can never come from two different moments.

Every file is written to a temporary name in the same folder and renamed onto its
final name (``os.replace`` is atomic on POSIX and Windows), so a run killed at any
instant leaves either the previous file or the new one, never a truncated one.
:func:`newest_intact` picks the newest checkpoint that opens and passes its
CRC checks, and says which ones it skipped and why.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import random
import shutil
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

RESUME_MEMBER = "mrenvs_resume.pkl"
STATE_FORMAT = 1
TMP_MARK = ".tmp"


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temporary path beside ``path``, renamed onto ``path`` when the block succeeds.

    The temporary name keeps ``path``'s suffix (SB3 appends ``.zip`` to a path without
    one, NumPy ``.npz``); it starts with a dot so no checkpoint glob matches it. On an
    exception the temporary file is removed and ``path`` is untouched.
    """
    tmp = path.with_name(f".{path.name}.{os.getpid()}{TMP_MARK}{path.suffix}")
    try:
        yield tmp
        with open(tmp, "rb+") as f:  # the data reaches the disk before the rename publishes it
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_copy(src: Path, dst: Path) -> None:
    """Copy ``src`` onto ``dst`` atomically (``dst`` is the old file or the whole new one)."""
    with atomic_path(dst) as tmp:
        shutil.copyfile(src, tmp)


def remove_stale_temporaries(folder: Path) -> list[Path]:
    """Delete the temporary files a killed run left in ``folder``; returns them."""
    stale = [p for p in folder.glob(f".*{TMP_MARK}*") if p.is_file()]
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


def rng_state() -> dict[str, Any]:
    """The global random states SB3 draws from (action noise, minibatch order, buffer samples)."""
    import torch

    return {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state()}


def set_rng_state(state: dict[str, Any]) -> None:
    import torch

    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])


def training_state(model: Any, venv: Any, schedule: dict[str, Any]) -> dict[str, Any]:
    """What a checkpoint needs beside SB3's zip to continue exactly (see the module docstring).

    ``venv`` is the unwrapped training env (``None`` in the state if it cannot be pickled);
    a ``VecNormalize`` wrapper pickles without its venv (SB3's own ``__getstate__``) and
    is re-attached on load.
    """
    vn = model.get_vec_normalize_env()
    try:
        env = pickle.dumps(venv)
    except (pickle.PicklingError, TypeError, AttributeError):
        env = None  # an env that cannot be pickled restarts on resume (the resume says so)
    return {"format": STATE_FORMAT, "num_timesteps": int(model.num_timesteps),
            "n_updates": int(getattr(model, "_n_updates", 0)), "env": env,
            "vec_normalize": None if vn is None else pickle.dumps(vn), "rng": rng_state(),
            "schedule": dict(schedule)}


def save_sb3_checkpoint(model: Any, path: Path, state: dict[str, Any] | None) -> None:
    """SB3's zip of ``model`` at ``path``, with ``state`` as :data:`RESUME_MEMBER` when given."""
    with atomic_path(path) as tmp:
        model.save(tmp)
        if state is not None:
            with zipfile.ZipFile(tmp, "a", compression=zipfile.ZIP_DEFLATED) as zf:
                zf.writestr(RESUME_MEMBER, pickle.dumps(state))


def defect(path: Path) -> str | None:
    """Why ``path`` is not an intact SB3 checkpoint (None when it is): unreadable, a bad CRC,
    or a member SB3 needs missing."""
    try:
        with zipfile.ZipFile(path) as zf:
            bad = zf.testzip()
            if bad is not None:
                return f"member {bad} fails its CRC check"
            names = set(zf.namelist())
    except (OSError, zipfile.BadZipFile, EOFError) as exc:
        return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    missing = {"data", "policy.pth"} - names
    return f"missing {', '.join(sorted(missing))}" if missing else None


def read_state(path: Path) -> dict[str, Any] | None:
    """The resume state inside checkpoint ``path`` (None for a checkpoint written without one)."""
    with zipfile.ZipFile(path) as zf:
        if RESUME_MEMBER not in zf.namelist():
            return None
        return pickle.loads(zf.read(RESUME_MEMBER))


def saved_timesteps(path: Path) -> int:
    """The step count a checkpoint was saved at (from its resume state, else SB3's data)."""
    state = read_state(path)
    if state is not None:
        return int(state["num_timesteps"])
    import json

    with zipfile.ZipFile(path) as zf:
        return int(json.loads(zf.read("data")).get("num_timesteps", 0))


def candidates(folder: Path) -> list[Path]:
    """The checkpoints a run can resume from: ``latest.zip`` and every ``step_N.zip``."""
    out = [folder / "latest.zip"] if (folder / "latest.zip").exists() else []
    steps = sorted(folder.glob("step_*.zip"), key=lambda p: _step_of(p), reverse=True)
    return out + steps


def _step_of(path: Path) -> int:
    try:
        return int(path.stem.split("_", 1)[1])
    except (IndexError, ValueError):
        return -1


@dataclass
class Choice:
    """The checkpoint a resume uses and the ones it passed over (path, reason)."""

    path: Path
    timesteps: int
    state: dict[str, Any] | None
    skipped: list[tuple[Path, str]]


class NoIntactCheckpoint(Exception):
    """A run folder has no checkpoint to resume from (the message says what was found)."""


def newest_intact(folder: Path, exclude: set[Path] | frozenset[Path] = frozenset()) -> Choice:
    """The intact checkpoint with the most timesteps in ``folder`` (not one in ``exclude``:
    those a caller found it could not load after all).

    Raises :class:`NoIntactCheckpoint` when there is none (no files, or all damaged).
    """
    skipped: list[tuple[Path, str]] = []
    found: list[tuple[int, Path, dict[str, Any] | None]] = []
    for path in candidates(folder) if folder.is_dir() else []:
        if path in exclude:
            continue
        reason = defect(path)
        if reason is None:
            try:
                state = read_state(path)
                found.append((saved_timesteps(path), path, state))
                continue
            except (pickle.UnpicklingError, EOFError, ValueError, KeyError, AttributeError) as exc:
                reason = f"unreadable resume state ({type(exc).__name__}: {exc})"
        skipped.append((path, reason))
    if not found:
        if skipped:
            raise NoIntactCheckpoint(f"no intact checkpoint in {folder} ("
                                     + "; ".join(f"{p.name}: {r}" for p, r in skipped) + ")")
        raise NoIntactCheckpoint(f"no checkpoint in {folder}")
    # most timesteps first; among equals latest.zip (listed first) wins
    order = {p: k for k, p in enumerate(p for _, p, _ in found)}
    steps, path, state = max(found, key=lambda f: (f[0], -order[f[1]]))
    return Choice(path, steps, state, skipped)
