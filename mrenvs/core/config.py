"""Task configuration: one frozen dataclass per task, validated on construction."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, TypeVar

C = TypeVar("C", bound="TaskConfig")


class ConfigError(ValueError):
    """An invalid configuration value or an unknown configuration key."""


@dataclasses.dataclass(frozen=True)
class TaskConfig:
    """Fields every task has. Subclasses add their own and extend :meth:`validate`.

    Time is configured here, for every task alike (the simulator owns it):

    - ``dt``: the control period, the inner controller's sampling period;
    - ``action_repeat``: control periods per env step (the policy's action is held over
      them; one env step lasts ``dt * action_repeat``, the task's ``step_dt``);
    - ``substeps``: RK4 steps per control period;
    - ``episode_time``: the episode length in seconds (``None``: the task's default);
    - ``max_cycles``: PettingZoo's episode length in env steps, which overrides
      ``episode_time``.
    """

    dt: float = 0.05
    action_repeat: int = 1
    substeps: int = 5
    episode_time: float | None = None
    max_cycles: int | None = None

    @classmethod
    def from_kwargs(cls: type[C], **kwargs: Any) -> C:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(kwargs) - names)
        if unknown:
            raise ConfigError(
                f"{cls.__qualname__}: unknown configuration key(s) {unknown}; "
                f"valid keys are {sorted(names)}"
            )
        return cls(**kwargs)

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        _positive(self, "dt")
        check_int(self, "substeps", 1)
        check_int(self, "action_repeat", 1)
        if self.episode_time is not None:
            _positive(self, "episode_time")
        if self.max_cycles is not None and (
            not isinstance(self.max_cycles, int) or isinstance(self.max_cycles, bool)
            or self.max_cycles < 1
        ):
            raise ConfigError(f"max_cycles must be an integer >= 1, got {self.max_cycles!r}")

    def replace(self: C, **changes: Any) -> C:
        return dataclasses.replace(self, **changes)

    @property
    def step_dt(self) -> float:
        """The length of one env step, ``dt * action_repeat`` (seconds)."""
        return self.dt * self.action_repeat

    def horizon_steps(self, default_episode_time: float) -> int:
        """The episode length in env steps: ``max_cycles``, else ``episode_time`` (or the
        task's default) over :attr:`step_dt`, rounded, at least 1."""
        if self.max_cycles is not None:
            return int(self.max_cycles)
        return max(1, int(round((self.episode_time or default_episode_time) / self.step_dt)))


def _positive(cfg: Any, name: str) -> None:
    value = getattr(cfg, name)
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) \
            or value <= 0:
        raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")


def check_positive(cfg: Any, *names: str) -> None:
    """Raise :class:`ConfigError` unless every named field is a finite number > 0."""
    for name in names:
        _positive(cfg, name)


def check_choice(cfg: Any, name: str, choices: tuple) -> None:
    """Raise :class:`ConfigError` unless the field's value is one of ``choices``."""
    value = getattr(cfg, name)
    if value not in choices:
        raise ConfigError(f"{name} must be one of {choices}, got {value!r}")


def check_int(cfg: Any, name: str, minimum: int) -> None:
    """Raise :class:`ConfigError` unless the field is an integer >= ``minimum``."""
    value = getattr(cfg, name)
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        raise ConfigError(f"{name} must be an integer >= {minimum}, got {value!r}")
