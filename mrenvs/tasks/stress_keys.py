"""Configuration keys for conditions beyond the paper's: plant mismatch, sensor noise, lost messages.

Shared by every task (the stress suite, :mod:`mrenvs.stress`, builds its conditions from them):

- ``plant_scale``: ``None`` or a mapping ``{parameter: factor}`` that multiplies the named
  physical parameters of the *simulated* plant only (``{"mass": 1.3}``: the robots are 30 %
  heavier than the model). ``env.public`` (what the expert knows) keeps the nominal values, so
  the expert meets a model mismatch it does not know. Each task names its parameters
  (``PLANT_PARAMETERS`` beside its config); factors lie in ``[0.1, 10]``.
- ``obs_noise``: ``None`` or a mapping ``{observation field: std}``: zero-mean Gaussian noise
  added to the named fields of the task's ``obs_layout`` at every observation, the standard
  deviation in the field's physical units (one number for the field, or one per column). It is
  the short form of ``obs_channel={"noise": ...}``: the simulator's observation channel
  (:mod:`mrenvs.core.channels`, :mod:`mrenvs.network.effects.noise`) applies it to every task.
  The noise of an instant is drawn once (after a reset and after every env step) from a
  generator spawned from each env's seeded generator: seeded-reproducible, independent of the
  env's own draws, and row ``i`` of a batch gets the noise of the single env seeded ``seed + i``.
  A std of 0 draws nothing: bit for bit nominal.
- ``message_loss``: ``None`` (the paper's network), a drop probability ``p`` or a mapping of
  Gilbert-Elliott burst parameters: messages lost on the edges the task declares
  (:mod:`mrenvs.network.loss`); the short form of ``message_channel={"loss": ...}``. A task
  that exchanges no messages (target enclosing: its robots only measure) refuses it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..core.config import ConfigError, is_number, plain

#: the range of a plant-parameter factor
SCALE_RANGE = (0.1, 10.0)


def _mapping(cfg: Any, name: str) -> Mapping | None:
    value = getattr(cfg, name)
    if value is None:
        return None
    if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
        raise ConfigError(f"{name} must be None or a mapping from names to numbers, got {value!r}")
    return value


def check_plant_scale(cfg: Any, allowed: Sequence[str], name: str = "plant_scale") -> None:
    """Raise :class:`ConfigError` unless ``cfg.<name>`` is ``None`` or maps names of ``allowed``
    to factors in :data:`SCALE_RANGE`."""
    value = _mapping(cfg, name)
    if value is None:
        return
    unknown = sorted(set(value) - set(allowed))
    if unknown:
        raise ConfigError(f"{name}: unknown plant parameter(s) {unknown}; this task scales {list(allowed)}")
    low, high = SCALE_RANGE
    for key, factor in value.items():
        factor = plain(factor)
        if not is_number(factor) or not low <= factor <= high:
            raise ConfigError(f"{name}[{key!r}] must be a factor in [{low:g}, {high:g}], got {factor!r}")


def plant_factor(cfg: Any, parameter: str, name: str = "plant_scale") -> float:
    """The factor of one plant parameter (1.0 where ``plant_scale`` does not name it)."""
    value = getattr(cfg, name)
    return 1.0 if value is None or parameter not in value else float(plain(value[parameter]))


def unicycle_input_gain(cfg: Any) -> np.ndarray | None:
    """The factors ``(v, omega)`` by which a two-wheeled unicycle's plant turns the commanded
    speeds into its own under ``plant_scale`` (``wheel_radius`` scales both, ``axle_length``
    divides omega), or ``None`` for the nominal plant."""
    gain = plant_factor(cfg, "wheel_radius") * np.array([1.0, 1.0 / plant_factor(cfg, "axle_length")])
    return None if np.all(gain == 1.0) else gain
