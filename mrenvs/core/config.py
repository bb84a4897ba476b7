"""Task configuration: one frozen dataclass per task, validated on construction.

Validation makes garbage impossible rather than unlikely: a configuration is either refused
with a :class:`ConfigError` that names the key and the allowed range, or every observation,
reward and metric it produces is finite. So numeric keys take Python and NumPy numbers alike
(NumPy scalars are turned into Python numbers before :meth:`TaskConfig.validate`, also inside
tuples and lists) and refuse bools and strings; every range is physical, with an upper bound
(:data:`MAX_MAGNITUDE` unless a task says otherwise) so no product of keys overflows; and the
derived quantities are checked too: the number of env steps of an episode
(:data:`MAX_EPISODE_STEPS`), the RK4 steps per env step (:data:`MAX_RK4_STEPS_PER_STEP`), and
in the tasks their buffer sizes and stability limits.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

C = TypeVar("C", bound="TaskConfig")

#: the largest magnitude a physical key may take (gains, speeds, limits, weights): far above
#: any task's use, far below where products of a few keys overflow to inf
MAX_MAGNITUDE = 1e6
#: the shortest control period (s): shorter ones give episodes and history buffers of
#: billions of samples
MIN_DT = 1e-5
#: the longest control period (s)
MAX_DT = 10.0
#: the most agents a task may have (robots of one env)
MAX_AGENTS = 1000
#: the longest episode, in env steps
MAX_EPISODE_STEPS = 10**9
#: the most RK4 steps one env step may take (``action_repeat * substeps``): the work of one
#: env step, bounded so that no accepted setting takes minutes for a few dozen steps (every
#: task's defaults and paper settings use at most 10)
MAX_RK4_STEPS_PER_STEP = 50
#: the most robot-RK4 steps one env step may take (``n_agents * action_repeat * substeps``)
#: in the tasks whose team size is a key (:func:`check_step_work`)
MAX_ROBOT_RK4_STEPS_PER_STEP = 5000


#: checks of the keys every task shares that live beside what they configure (the channels'
#: settings, :mod:`mrenvs.core.channels`, which registers its check here on import)
SHARED_CHECKS: list[Callable[[Any], None]] = []


class ConfigError(ValueError):
    """An invalid configuration value or an unknown configuration key (the message names the
    key and the allowed range)."""


def plain(value: Any) -> Any:
    """NumPy scalars as Python numbers, inside tuples and lists too; anything else as is.

    ``np.int64(6)`` -> ``6``; ``np.float64(x)`` -> ``x``; a narrower float becomes the decimal
    it prints as (``np.float32(0.05)`` -> ``0.05``, not ``0.05000000074505806``): the number
    its writer meant, so that grid checks such as ``h_max`` being a multiple of ``dt`` hold.
    """
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value) if value.dtype.itemsize >= 8 else float(str(value))
    if isinstance(value, tuple):
        return tuple(plain(v) for v in value)
    if isinstance(value, list):
        return [plain(v) for v in value]
    return value


def is_number(value: Any) -> bool:
    """A finite real number: Python ``int``/``float`` (NumPy scalars after :func:`plain`), not a bool."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # an int beyond float range
        return False


def _interval(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    lo = "-inf" if low is None else f"{low:g}"
    hi = "inf" if high is None else f"{high:g}"
    return f"{'(' if low_open or low is None else '['}{lo}, {hi}{')' if high_open or high is None else ']'}"


def check_number(cfg: Any, name: str, low: float | None = None, high: float | None = MAX_MAGNITUDE,
                 *, low_open: bool = False, high_open: bool = False, optional: bool = False,
                 what: str = "a finite number") -> float | None:
    """Raise :class:`ConfigError` unless field ``name`` is a finite number in the interval
    ``low .. high`` (closed unless ``low_open``/``high_open``; ``None``: unbounded); with
    ``optional``, ``None`` passes too. Returns the value."""
    value = getattr(cfg, name)
    if optional and value is None:
        return None
    ok = is_number(value)
    if ok and low is not None:
        ok = value > low if low_open else value >= low
    if ok and high is not None:
        ok = value < high if high_open else value <= high
    if not ok:
        extra = " or None" if optional else ""
        raise ConfigError(f"{name} must be {what} in {_interval(low, high, low_open, high_open)}{extra}, "
                          f"got {value!r}")
    return value


def check_flag(cfg: Any, *names: str) -> None:
    """Raise :class:`ConfigError` unless every named field is ``True`` or ``False``."""
    for name in names:
        value = getattr(cfg, name)
        if not isinstance(value, bool):
            raise ConfigError(f"{name} must be True or False, got {value!r}")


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

    Sensing and the network are configured here too (:mod:`mrenvs.core.channels`; ``None``,
    every default, is the paper's sensing and network, bit for bit):

    - ``obs_channel``: ``None`` or a mapping ``{effect: setting}`` of what sensing does to the
      observation, by the task's observation fields: ``noise`` (Gaussian, ``{field: std}``),
      ``bias`` (``{field: offset}``), ``quantize`` (``{field: step}``), ``dropout`` (a reading
      lost with probability ``p``, the last one held), ``delay`` (env steps) and
      ``delay_jitter`` (a random delay of 0 to that many env steps, drawn at every step).
    - ``message_channel``: ``None`` or a mapping ``{effect: setting}`` of what the network does
      to the messages the task exchanges: ``loss`` (as ``message_loss``) and ``delay`` (slots);
      a receiver keeps the last message that arrived.
    """

    dt: float = 0.05
    action_repeat: int = 1
    substeps: int = 5
    episode_time: float | None = None
    max_cycles: int | None = None
    # beyond the paper (mrenvs.core.channels; the short keys are documented in
    # mrenvs.tasks.stress_keys): what sensing and the network do, off by default
    obs_noise: Any = None
    message_loss: Any = None
    obs_channel: Any = None
    message_channel: Any = None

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
        for field in dataclasses.fields(self):  # NumPy numbers are numbers (see the module docs)
            value = getattr(self, field.name)
            converted = plain(value)
            if converted is not value:
                object.__setattr__(self, field.name, converted)
        self.validate()

    def validate(self) -> None:
        check_number(self, "dt", MIN_DT, MAX_DT)
        check_int(self, "substeps", 1, MAX_RK4_STEPS_PER_STEP)
        check_int(self, "action_repeat", 1, MAX_RK4_STEPS_PER_STEP)
        if self.substeps * self.action_repeat > MAX_RK4_STEPS_PER_STEP:
            raise ConfigError(f"action_repeat * substeps (RK4 steps per env step) must be <= "
                              f"{MAX_RK4_STEPS_PER_STEP}, got {self.action_repeat} * {self.substeps} "
                              f"(the work of one env step is bounded; a longer env step needs a longer dt)")
        for check in SHARED_CHECKS:
            check(self)
        check_number(self, "episode_time", 0.0, MAX_EPISODE_STEPS * MAX_DT, low_open=True, optional=True)
        check_int(self, "max_cycles", 1, MAX_EPISODE_STEPS, optional=True)
        if self.max_cycles is None and self.episode_time is not None \
                and self.episode_time / self.step_dt > MAX_EPISODE_STEPS:
            raise ConfigError(f"episode_time / (dt * action_repeat) (env steps per episode) must be <= "
                              f"{MAX_EPISODE_STEPS}, got episode_time = {self.episode_time!r} s over "
                              f"steps of {self.step_dt!r} s")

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


def check_step_work(cfg: Any, n_agents: int, limit: int = MAX_ROBOT_RK4_STEPS_PER_STEP,
                    exponent: int = 1) -> None:
    """Raise :class:`ConfigError` when ``n_agents ** exponent * action_repeat * substeps`` (the
    work of one env step: robot-RK4 steps, or robot-pair-RK4 steps for ``exponent=2`` where each
    robot works on every other one's messages) exceeds ``limit``, naming the keys and the limit."""
    work = n_agents ** exponent * cfg.action_repeat * cfg.substeps
    if work > limit:
        team = "n_agents" if exponent == 1 else f"n_agents**{exponent}"
        raise ConfigError(f"{team} * action_repeat * substeps (the work of one env step) must be <= "
                          f"{limit}, got {n_agents}{'' if exponent == 1 else f'**{exponent}'} * "
                          f"{cfg.action_repeat} * {cfg.substeps} = {work}")


def check_positive(cfg: Any, *names: str, high: float = MAX_MAGNITUDE) -> None:
    """Raise :class:`ConfigError` unless every named field is a finite number in ``(0, high]``."""
    for name in names:
        check_number(cfg, name, 0.0, high, low_open=True)


def check_nonnegative(cfg: Any, *names: str, high: float = MAX_MAGNITUDE) -> None:
    """Raise :class:`ConfigError` unless every named field is a finite number in ``[0, high]``."""
    for name in names:
        check_number(cfg, name, 0.0, high)


def check_choice(cfg: Any, name: str, choices: tuple) -> None:
    """Raise :class:`ConfigError` unless the field's value is one of ``choices``."""
    value = getattr(cfg, name)
    if value not in choices:
        raise ConfigError(f"{name} must be one of {choices}, got {value!r}")


def check_int(cfg: Any, name: str, minimum: int, maximum: int | None = None, *,
              optional: bool = False) -> None:
    """Raise :class:`ConfigError` unless the field is an integer in ``[minimum, maximum]``
    (NumPy integers count, bools and floats do not; with ``optional``, ``None`` passes)."""
    value = getattr(cfg, name)
    if optional and value is None:
        return
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum \
            or (maximum is not None and value > maximum):
        allowed = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
        extra = " or None" if optional else ""
        raise ConfigError(f"{name} must be an integer {allowed}{extra}, got {value!r}")
