"""Gymnasium's vector-env conventions for the native vector faces: autoreset modes, reset
masks, per-row seeds and the ``TimeLimit`` of ``max_episode_steps``, each as
``gymnasium.vector.SyncVectorEnv`` has it, so the native batch and a ``SyncVectorEnv`` over the
single faces give the same transitions."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

from ..core.config import MAX_EPISODE_STEPS, ConfigError

#: the ``options`` keys the native vector faces' ``reset`` understands
VECTOR_RESET_OPTIONS: tuple[str, ...] = ("reset_mask",)


def check_autoreset_mode(mode: Any, partial_resets: bool = True,
                         face: str = "the vector env") -> AutoresetMode:
    """The :class:`~gymnasium.vector.AutoresetMode` of ``mode``: the enum, its value as
    ``SyncVectorEnv`` takes it (``"SameStep"``) or its name (``"same_step"``). Raises
    ``ValueError`` naming the modes otherwise, or for any mode but next-step on a face whose
    rows restart only inside a step (``partial_resets=False``)."""
    names = {m.name: m for m in AutoresetMode}
    if isinstance(mode, AutoresetMode):
        resolved = mode
    elif isinstance(mode, str) and mode in {m.value for m in AutoresetMode}:
        resolved = AutoresetMode(mode)
    elif isinstance(mode, str) and mode.upper().replace("-", "_") in names:
        resolved = names[mode.upper().replace("-", "_")]
    else:
        modes = ", ".join(f"{m.value!r} ({m.name})" for m in AutoresetMode)
        raise ValueError(f"autoreset_mode must be an AutoresetMode, one of {modes} or its name, "
                         f"got {mode!r}")
    if resolved != AutoresetMode.NEXT_STEP and not partial_resets:
        raise ValueError(f"{face} supports autoreset_mode NEXT_STEP only (its expert proposes once per "
                         f"step for the whole batch); for {resolved.value!r} use gymnasium.make_vec(..., "
                         f"vectorization_mode='sync', "
                         f"vector_kwargs={{'autoreset_mode': {resolved.value!r}}})")
    return resolved


def reset_mask(options: dict | None, num_envs: int) -> np.ndarray | None:
    """``options["reset_mask"]``, checked as ``SyncVectorEnv`` checks it, or None."""
    if options is None or "reset_mask" not in options:
        return None
    mask = options["reset_mask"]
    if not isinstance(mask, np.ndarray):
        raise TypeError(f"options['reset_mask'] must be a numpy array, got {type(mask).__name__}")
    if mask.shape != (num_envs,):
        raise ValueError(f"options['reset_mask'] must have shape ({num_envs},), got {mask.shape}")
    if mask.dtype != np.bool_:
        raise TypeError(f"options['reset_mask'] must have dtype np.bool_, got {mask.dtype}")
    if not mask.any():
        raise ValueError("options['reset_mask'] must hold at least one True value")
    return mask


def masked_seeds(seed: int | Sequence[int | None] | None, env_ids: np.ndarray,
                 num_envs: int) -> list[int | None] | None:
    """The seeds of the rows ``env_ids`` that a reset with ``seed`` resets: row ``i`` gets
    ``seed + i`` (or ``seed[i]``), as in a full reset; None keeps the rows' generators."""
    if seed is None:
        return None
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
        return [int(seed) + i for i in env_ids.tolist()]
    if isinstance(seed, (str, bytes, dict)) or not isinstance(seed, (Sequence, np.ndarray)):
        return seed  # BatchedSim.reset refuses it, naming seed
    if len(seed) != num_envs:
        raise ValueError(f"a list of seeds must have one per env ({num_envs}), got {len(seed)}")
    return [seed[i] for i in env_ids.tolist()]


def only_rows(info: dict[str, Any], env_ids: np.ndarray, num_envs: int) -> dict[str, Any]:
    """A vector info restricted to the rows ``env_ids``, as ``SyncVectorEnv``'s merge of
    those rows' infos alone: other rows zero (``None`` in object arrays), masks False."""
    keep = np.zeros(num_envs, dtype=np.bool_)
    keep[env_ids] = True
    out: dict[str, Any] = {}
    for key, value in info.items():
        if isinstance(value, dict):
            out[key] = only_rows(value, env_ids, num_envs)
        elif key.startswith("_") and key[1:] in info:
            out[key] = value & keep
        else:
            array = np.array(value, copy=True)
            array[~keep] = None if array.dtype == object else 0
            out[key] = array
    return out


def time_limit(max_episode_steps: int | None, horizon: int, task: str) -> int | None:
    """The step at which gymnasium's ``TimeLimit`` of ``max_episode_steps`` cuts an episode of
    ``horizon`` steps, or None where it never does (None, ``-1``, or at least the horizon).

    A cut ends the episode as ``SyncVectorEnv`` over ``TimeLimit``-wrapped single envs ends it:
    truncated, without the task's summary; a warning says so once, at construction."""
    if max_episode_steps is None or max_episode_steps == -1:
        return None
    steps = max_episode_steps
    if isinstance(steps, (bool, np.bool_)) or not isinstance(steps, (int, np.integer)) \
            or not 1 <= steps <= MAX_EPISODE_STEPS:
        raise ConfigError(f"max_episode_steps must be an integer in [1, {MAX_EPISODE_STEPS}] or -1 or None, "
                          f"got {max_episode_steps!r}")
    if max_episode_steps >= horizon:
        return None
    warnings.warn(
        f"{task}: max_episode_steps={max_episode_steps} cuts the episodes of {horizon} steps (the task's "
        f"horizon) short, as gymnasium's TimeLimit does: truncated and without their 'episode_summary'; "
        f"set the horizon with max_cycles={max_episode_steps} instead", UserWarning, stacklevel=4)
    return int(max_episode_steps)


__all__ = ["VECTOR_RESET_OPTIONS", "check_autoreset_mode", "masked_seeds", "only_rows", "reset_mask",
           "time_limit"]
