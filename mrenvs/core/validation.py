"""Checks on what users pass in. Real checks, not ``assert`` (``python -O`` removes those)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .config import ConfigError

_FAST_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))


class ActionError(ValueError):
    """An action of the wrong shape or dtype, or with NaN/inf entries."""


class SeedError(TypeError, ValueError):
    """A seed that is neither ``None`` nor a non-negative integer (a ``TypeError``, and a
    ``ValueError`` for callers that caught the negative-seed error of earlier versions)."""


def check_seed(seed: Any, what: str = "seed") -> int | None:
    """``seed`` as a Python int (NumPy integers too), or ``None``; else :class:`SeedError`."""
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise SeedError(f"{what} must be None or a non-negative integer, got {seed!r} "
                        f"({type(seed).__name__})")
    if seed < 0:
        raise SeedError(f"{what} must be None or a non-negative integer, got {seed!r}")
    return int(seed)


def finite_or_replaced(x: np.ndarray, nan: float = 0.0, posinf: float | None = None,
                       neginf: float | None = None) -> np.ndarray:
    """``np.nan_to_num(x, nan, posinf, neginf)``, returning ``x`` itself when it is all finite.

    Observations, rewards and metrics are finite on almost every step; one ``isfinite``
    reduction is several times cheaper than ``nan_to_num``'s four masks on small arrays.
    """
    if np.isfinite(x).all():
        return x
    return np.nan_to_num(x, nan=nan, posinf=posinf, neginf=neginf)


def as_action_array(action: Any, shape: tuple[int, ...], where: str) -> np.ndarray:
    """Convert ``action`` to a float64 array of ``shape`` or raise :class:`ActionError`.

    Integer and float dtypes are accepted (PettingZoo's checkers pass float32 and
    float64); booleans, complex numbers, strings and objects are rejected.
    """
    if action is None:
        raise ActionError(f"{where}: action is None")
    arr = np.asarray(action)
    if arr.dtype not in _FAST_DTYPES and (arr.dtype == bool or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    )):
        raise ActionError(f"{where}: action dtype must be a real number type, got {arr.dtype}")
    if arr.shape != shape:
        raise ActionError(f"{where}: action shape must be {shape}, got {arr.shape}")
    arr = arr.astype(np.float64, copy=False)
    if not np.isfinite(arr).all():
        if arr.ndim == 3:  # a batch (num_envs, n_agents, act_dim): name the rows, as the core does
            rows = np.argwhere(~np.isfinite(arr).all(axis=-1))
            raise ActionError(f"{where}: action contains NaN or inf at (env, agent) "
                              f"{[tuple(r) for r in rows[:8].tolist()]}"
                              + (f" and {len(rows) - 8} more" if len(rows) > 8 else ""))
        raise ActionError(f"{where}: action contains NaN or inf: {arr!r}")
    return arr


#: the ``options`` keys a face's ``reset`` understands (none yet: every key is refused, so a
#: misspelt or unsupported option cannot be silently ignored)
RESET_OPTIONS: tuple[str, ...] = ()

#: the one key PettingZoo's own API tests (``parallel_api_test``, ``api_test``) reset with,
#: to check that ``reset`` takes ``options``; the PettingZoo faces accept and ignore it so those
#: tests pass, and refuse every other unknown key
PETTINGZOO_PROBE_OPTIONS: tuple[str, ...] = ("options",)


def check_options(options: Any, accepted: tuple[str, ...] = RESET_OPTIONS,
                  ignored: tuple[str, ...] = ()) -> dict:
    """``reset``'s ``options`` as a dict (``{}`` for None); ``ValueError`` for an unknown key,
    naming the accepted ones, ``TypeError`` for a non-mapping. Keys in ``ignored`` are accepted
    and dropped (see :data:`PETTINGZOO_PROBE_OPTIONS`)."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
    unknown = sorted(str(k) for k in options if k not in accepted and k not in ignored)
    if unknown:
        names = list(accepted) if accepted else "none"
        raise ValueError(f"unknown reset option(s) {unknown}; accepted options: {names}")
    return {k: v for k, v in options.items() if k not in ignored}


def check_started(started: bool, call: str) -> None:
    """``RuntimeError`` naming ``call`` when the env has not been reset yet."""
    if not started:
        raise RuntimeError(f"{call} called before reset()")



def check_step_size(cfg: Any, dt_max: float, h_max: float, reason: str) -> None:
    """Refuse a control period ``dt`` above ``dt_max`` or an RK4 step ``dt / substeps`` above
    ``h_max`` (seconds) with a :class:`~mrenvs.core.config.ConfigError` that names the keys,
    the limit and ``reason`` (why the task's dynamics need it; on the task's page)."""
    if cfg.dt > dt_max:
        raise ConfigError(f"dt must be <= {dt_max} s, got {cfg.dt!r}: {reason}")
    h = cfg.dt / cfg.substeps
    if h > h_max:
        raise ConfigError(f"dt / substeps (the RK4 step) must be <= {h_max} s, got {cfg.dt!r} / "
                          f"{cfg.substeps} = {h:.6g} s (raise substeps): {reason}")
