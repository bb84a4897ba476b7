"""Configuration keys for conditions beyond the paper's: plant mismatch and sensor noise.

Shared by every task (the stress suite, :mod:`mrenvs.stress`, builds its conditions from them;
message loss is :mod:`mrenvs.network.loss`):

- ``plant_scale``: ``None`` or a mapping ``{parameter: factor}`` that multiplies the named
  physical parameters of the *simulated* plant only (``{"mass": 1.3}``: the robots are 30 %
  heavier than the model). ``env.public`` (what the expert knows) keeps the nominal values, so
  the expert meets a model mismatch it does not know. Each task names its parameters
  (``PLANT_PARAMETERS`` beside its config); factors lie in ``[0.1, 10]``.
- ``obs_noise``: ``None`` or a mapping ``{observation field: std}``: zero-mean Gaussian noise
  added to the named fields of the task's ``obs_layout`` at every observation, the standard
  deviation in the field's physical units (one number for the field, or one per column). The
  noise of an instant is drawn once (after a reset and after every env step, so that
  ``observe`` stays a pure read) from a generator spawned from each env's seeded generator:
  seeded-reproducible, independent of the env's own draws, and row ``i`` of a batch gets the
  noise of the single env seeded ``seed + i``. A std of 0 draws nothing: bit for bit nominal.
- ``message_loss``: ``None`` (the paper's network), a drop probability ``p`` or a mapping of
  Gilbert-Elliott burst parameters: messages lost on the task's network edges
  (:mod:`mrenvs.network.loss`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..core.config import MAX_MAGNITUDE, ConfigError, is_number, plain
from ..core.layout import Layout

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


def check_obs_noise(cfg: Any, name: str = "obs_noise") -> None:
    """Raise :class:`ConfigError` unless ``cfg.<name>`` is ``None`` or maps field names to a
    standard deviation (or a sequence of them, one per column) in ``[0, MAX_MAGNITUDE]``; the field
    names are checked against the task's layout when the task is built (:class:`ObservationNoise`)."""
    value = _mapping(cfg, name)
    if value is None:
        return
    for key, std in value.items():
        std = plain(std)
        values = list(std) if isinstance(std, (tuple, list)) else [std]
        if not values or not all(is_number(s) and 0.0 <= s <= MAX_MAGNITUDE for s in values):
            raise ConfigError(f"{name}[{key!r}] must be a standard deviation in [0, {MAX_MAGNITUDE:g}] "
                              f"(or a non-empty sequence of them), got {std!r}")


class ObservationNoise:
    """Gaussian observation noise by field (see the module docs) for ``(E, N, width)`` observations.

    Protocol: :meth:`reset` the rows of a reset (it draws their noise), :meth:`draw` after every
    env step, :meth:`apply` in ``observe``. Inactive (every std 0, or no ``obs_noise``): it draws
    nothing and :meth:`apply` returns the observation itself.
    """

    def __init__(self, spec: Mapping[str, Any] | None, layout: Layout, num_envs: int, n_agents: int,
                 name: str = "obs_noise") -> None:
        self.std = np.zeros(layout.width)
        for field, std in (spec or {}).items():
            if field not in layout:
                raise ConfigError(f"{name}: unknown observation field {field!r}; the fields are "
                                  f"{list(layout.names)}")
            cols = layout.slice(field)
            std = np.asarray(plain(std), dtype=float)
            if std.ndim and std.shape != (layout.width_of(field),):
                raise ConfigError(f"{name}[{field!r}]: one std for the field or {layout.width_of(field)} "
                                  f"(one per column), got {std.shape[0]}")
            self.std[cols] = std
        self.active = bool(np.any(self.std > 0))
        self.sample = np.zeros((num_envs, n_agents, layout.width)) if self.active else None
        self._rngs: list[np.random.Generator | None] = [None] * num_envs

    def reset(self, env_ids: np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        if not self.active:
            return
        ids = np.asarray(env_ids, dtype=np.int64).tolist()
        for k, e in enumerate(ids):
            self._rngs[e] = rngs[k].spawn(1)[0]
        self._draw(ids)

    def draw(self) -> None:
        """Fresh noise for the observation of the instant just reached (every env)."""
        if self.active:
            self._draw(range(len(self._rngs)))

    def _draw(self, env_ids: Any) -> None:
        shape = self.sample.shape[1:]
        for e in env_ids:
            rng = self._rngs[e]
            if rng is not None:
                self.sample[e] = rng.standard_normal(shape) * self.std

    def apply(self, obs: np.ndarray) -> np.ndarray:
        """``obs`` plus the instant's noise (a new array), or ``obs`` itself when inactive."""
        return obs + self.sample if self.active else obs
