"""Loading a stable-baselines3 zip without running code from it.

SB3's ``save`` writes every attribute JSON cannot hold (the spaces, the policy class, the
learning-rate schedule, the last observation, ...) as a base64 cloudpickle under a
``":serialized:"`` key of the zip's ``data`` member, and its ``load`` unpickles each one: a
tampered zip runs whatever code its author put there. A run folder is input (shared between
people, copied from CI artifacts), so :func:`load_sb3` overrides *every* serialized entry
through SB3's ``custom_objects`` with a value rebuilt from the run's JSON configuration and
the task's spaces; SB3 then never reaches cloudpickle. A zip with a serialized entry this
module cannot rebuild is refused (:class:`UnsafeCheckpoint`) unless the caller trusts the
file's source (``trust_pickles=True``, the command lines' ``--trust-pickles``). The tensors
(``*.pth``) SB3 reads with ``torch.load(weights_only=True)``, which builds no objects.
"""

from __future__ import annotations

import inspect
import json
import zipfile
from pathlib import Path
from typing import Any

SERIALIZED = ":serialized:"
TRUST_HINT = ("pass --trust-pickles to load it anyway, only if you trust where the file came from "
              "(loading it can run code)")

# entries SB3 recomputes on load or at the start of learning when given None
_RECOMPUTED = ("rollout_buffer_class", "replay_buffer_class", "_last_obs", "_last_episode_starts",
               "_last_original_obs", "ep_info_buffer", "ep_success_buffer", "action_noise")


class UnsafeCheckpoint(ValueError):
    """An SB3 zip holds a pickled entry that cannot be rebuilt without unpickling it."""


def serialized_entries(path: str | Path) -> tuple[set[str], dict[str, Any]]:
    """The top-level ``data`` keys of an SB3 zip stored as pickles, and the JSON ``data``."""
    with zipfile.ZipFile(path) as zf:
        data = json.loads(zf.read("data"))
    if not isinstance(data, dict):
        raise UnsafeCheckpoint(f"{path}: its data member is not a JSON object")
    return {k for k, v in data.items() if isinstance(v, dict) and SERIALIZED in v}, data


def _constructor_default(cls: type, name: str) -> Any:
    param = inspect.signature(cls.__init__).parameters.get(name)
    return None if param is None or param.default is inspect.Parameter.empty else param.default


def safe_custom_objects(cls: type, policy_name: str, path: str | Path, observation_space: Any,
                        action_space: Any, algo_kwargs: dict[str, Any]) -> dict[str, Any]:
    """A ``custom_objects`` mapping for ``cls.load(path)`` that covers every pickled entry.

    Hyperparameters come from ``algo_kwargs`` (the run's ``config.json``) or the
    constructor's defaults; the spaces from the task. Raises :class:`UnsafeCheckpoint`
    naming an entry that has no safe rebuild.
    """
    from stable_baselines3.common.utils import FloatSchedule

    keys, data = serialized_entries(path)

    def hp(name: str) -> Any:
        if name in algo_kwargs:
            return algo_kwargs[name]
        if name in data and name not in keys:
            return data[name]
        return _constructor_default(cls, name)

    learning_rate = hp("learning_rate")
    rebuild: dict[str, Any] = {
        "observation_space": observation_space, "action_space": action_space,
        "policy_class": cls.policy_aliases[policy_name],
        "learning_rate": learning_rate, "lr_schedule": FloatSchedule(learning_rate),
        "clip_range": hp("clip_range"), "clip_range_vf": hp("clip_range_vf"),
        "train_freq": hp("train_freq"), "policy_kwargs": dict(algo_kwargs.get("policy_kwargs") or {}),
        "rollout_buffer_kwargs": {}, "replay_buffer_kwargs": {},
        **dict.fromkeys(_RECOMPUTED),
    }
    unknown = sorted(keys - rebuild.keys())
    if unknown:
        raise UnsafeCheckpoint(f"{path}: its SB3 data holds pickled entries that cannot be rebuilt "
                               f"safely ({', '.join(unknown)}): not a zip this project writes, or "
                               "altered since")
    return {k: rebuild[k] for k in keys}


def training_spaces(cfg: dict[str, Any]) -> tuple[Any, Any]:
    """The observation and action spaces of a train.py run's rows (from its configuration)."""
    from mrenvs.sb3 import BatchedVecEnv

    mode = "shared" if cfg["mode"] == "residual" else cfg["mode"]
    venv = BatchedVecEnv(cfg["task"], 1, mode=mode, residual=cfg.get("residual"),
                         residual_scale=cfg.get("residual_scale") or 0.3, **cfg.get("env", {}))
    try:
        return venv.observation_space, venv.action_space
    finally:
        venv.close()


def load_sb3(cls: type, policy_name: str, path: str | Path, cfg: dict[str, Any], env: Any = None,
             trust_pickles: bool = False, **kwargs: Any) -> Any:
    """``cls.load(path, env=env, **kwargs)`` with no pickle from ``path`` unpickled.

    ``cfg`` is the run's configuration (its ``algo_kwargs`` and task); ``env`` (optional)
    gives the spaces, else they are built from ``cfg``. With ``trust_pickles`` SB3's own
    loading runs unchanged (for zips this module refuses).
    """
    if trust_pickles:
        return cls.load(path, env=env, **kwargs)
    if env is not None:
        spaces = env.observation_space, env.action_space
    else:
        spaces = training_spaces(cfg)
    custom = safe_custom_objects(cls, policy_name, path, *spaces, cfg.get("algo_kwargs") or {})
    return cls.load(path, env=env, custom_objects=custom, **kwargs)
