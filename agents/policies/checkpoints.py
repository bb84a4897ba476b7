"""Checkpoints that survive a kill: atomic writes, a resumable training state, intact-or-next.

A checkpoint is stable-baselines3's own zip (read back by :mod:`agents.policies.sb3_load`, which
never unpickles its entries) with two extra members, ``mrenvs_resume.json`` and
``mrenvs_resume.npz``: everything else a resumed run needs to continue the same schedule
as an uninterrupted one — the training environments mid-episode and the ``VecNormalize``
statistics (their state as JSON and arrays, :mod:`agents.policies.env_state`), the Python, NumPy
and torch random states, the last observations and the callback's evaluation and
checkpoint schedule. Nothing in a run folder is a pickle: a run folder is input, and
loading one runs no code from it. SB3 ignores members that are not ``.pth`` files, and
keeping the state inside the one zip means the model and its state can never come from
two different moments.

Checkpoints of older versions carry the state as a pickle (``mrenvs_resume.pkl``); it is
read only when the caller trusts the run (``trust_pickles``), else ignored.

Every file is written to a temporary name in the same folder and renamed onto its
final name (``os.replace`` is atomic on POSIX and Windows), so a run killed at any
instant leaves either the previous file or the new one, never a truncated one.
:func:`newest_intact` picks the newest checkpoint that opens and passes its
CRC checks, and says which ones it skipped and why.
"""

from __future__ import annotations

import contextlib
import io
import json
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

from .env_state import StateMismatch, capture

RESUME_MEMBER = "mrenvs_resume.json"
RESUME_ARRAYS = "mrenvs_resume.npz"
LEGACY_MEMBER = "mrenvs_resume.pkl"  # older versions: a pickle, read only for a trusted run
STATE_FORMAT = 2
LAST = ("_last_obs", "_last_episode_starts", "_last_original_obs")  # SB3's rollout position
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

    return {"python": random.getstate(), "numpy": np.random.get_state(),
            "torch": torch.get_rng_state().numpy()}


def set_rng_state(state: dict[str, Any]) -> None:
    import torch

    version, internal, gauss = state["python"]
    random.setstate((version, tuple(internal), gauss))
    np.random.set_state(tuple(state["numpy"]))
    torch.set_rng_state(torch.from_numpy(np.array(state["torch"], dtype=np.uint8)))


def training_state(model: Any, venv: Any, schedule: dict[str, Any]) -> dict[str, Any]:
    """What a checkpoint needs beside SB3's zip to continue exactly (see the module docstring).

    The result is JSON plus the arrays it names (under ``"arrays"``). ``venv`` is the
    unwrapped training env (``None`` in the state where its state cannot be captured); a
    ``VecNormalize`` wrapper is captured without its venv and restored onto a fresh one.
    """
    arrays: dict[str, np.ndarray] = {}

    def part(obj: Any, prefix: str, exclude: frozenset[str] = frozenset()) -> Any:
        tree, found = capture(obj, exclude, prefix=prefix)
        arrays.update(found)
        return tree

    vn = model.get_vec_normalize_env()
    try:
        env = part(venv, "env")
    except StateMismatch:
        env = None  # an env whose state cannot be captured restarts on resume (the resume says so)
    return {"format": STATE_FORMAT, "num_timesteps": int(model.num_timesteps),
            "n_updates": int(getattr(model, "_n_updates", 0)), "env": env,
            "vec_normalize": None if vn is None else part(vn, "vn", frozenset({"venv"})),
            "rng": part(rng_state(), "rng"), "last": part({k: getattr(model, k, None) for k in LAST}, "last"),
            "schedule": dict(schedule), "arrays": arrays}


def save_sb3_checkpoint(model: Any, path: Path, state: dict[str, Any] | None) -> None:
    """SB3's zip of ``model`` at ``path``, with ``state`` as :data:`RESUME_MEMBER` (JSON) and
    :data:`RESUME_ARRAYS` (``.npz``) when given."""
    with atomic_path(path) as tmp:
        model.save(tmp)
        if state is not None:
            meta = {k: v for k, v in state.items() if k != "arrays"}
            buf = io.BytesIO()
            np.savez(buf, **state["arrays"])
            with zipfile.ZipFile(tmp, "a", compression=zipfile.ZIP_DEFLATED) as zf:
                zf.writestr(RESUME_MEMBER, json.dumps(meta))
                zf.writestr(RESUME_ARRAYS, buf.getvalue())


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


class UntrustedState(ValueError):
    """A checkpoint's resume state is a pickle (an older version) and the run is not trusted."""


def read_state(path: Path, trust_pickles: bool = False) -> dict[str, Any] | None:
    """The resume state inside checkpoint ``path`` (None for a checkpoint written without one).

    The state is JSON with its arrays (``np.load`` without pickles) under ``"arrays"``. An
    older checkpoint's pickled state is unpickled only with ``trust_pickles``; otherwise
    :class:`UntrustedState` is raised. Raises ``ValueError`` for a malformed state.
    """
    with zipfile.ZipFile(path) as zf:
        names = zf.namelist()
        if RESUME_MEMBER in names:
            meta = json.loads(zf.read(RESUME_MEMBER))
            if not isinstance(meta, dict) or meta.get("format") != STATE_FORMAT:
                found = meta.get("format") if isinstance(meta, dict) else "?"
                raise ValueError(f"resume state of format {found}, this version reads {STATE_FORMAT}")
            with np.load(io.BytesIO(zf.read(RESUME_ARRAYS)), allow_pickle=False) as f:
                meta["arrays"] = {k: f[k] for k in f.files}
            int(meta["num_timesteps"])
            return meta
        if LEGACY_MEMBER in names:
            if not trust_pickles:
                raise UntrustedState(f"{path.name} holds its resume state as a pickle (written by an "
                                     "older version)")
            return pickle.loads(zf.read(LEGACY_MEMBER))
        return None


def saved_timesteps(path: Path, state: dict[str, Any] | None = None) -> int:
    """The step count a checkpoint was saved at (from its resume state, else SB3's data)."""
    if state is not None:
        return int(state["num_timesteps"])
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
    state: dict[str, Any] | str | None  # LEGACY_UNTRUSTED: a pickled state left unread
    skipped: list[tuple[Path, str]]


LEGACY_UNTRUSTED = "pickled"  # Choice.state of an older checkpoint whose pickled state was not read


class NoIntactCheckpoint(Exception):
    """A run folder has no checkpoint to resume from (the message says what was found)."""


def newest_intact(folder: Path, exclude: set[Path] | frozenset[Path] = frozenset(),
                  trust_pickles: bool = False) -> Choice:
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
                try:
                    state = read_state(path, trust_pickles)
                except UntrustedState:
                    state = LEGACY_UNTRUSTED
                found.append((saved_timesteps(path, state if isinstance(state, dict) else None), path, state))
                continue
            except (pickle.UnpicklingError, EOFError, ValueError, KeyError, AttributeError, TypeError,
                    OSError, zipfile.BadZipFile) as exc:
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
