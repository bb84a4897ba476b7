"""Parsing of the effects' settings: per-field numbers, probabilities, step counts."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ...core.config import MAX_MAGNITUDE, ConfigError, is_number, plain

#: the longest observation or message delay, in env steps or slots (a ring of that many
#: observations per env is kept)
MAX_DELAY_STEPS = 1000


def per_field(value: Any, name: str, what: str, low: float = 0.0, low_open: bool = False) -> dict[str, Any]:
    """``{field: number or sequence of numbers}`` with every number in ``[low, MAX_MAGNITUDE]``
    (``(low, ...]`` with ``low_open``); the fields are checked against the task's layout later."""
    value = plain(value)
    if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
        raise ConfigError(f"{name} must be None or a mapping from observation fields to {what}s, "
                          f"got {value!r}")
    for key, v in value.items():
        v = plain(v)
        values = list(v) if isinstance(v, (tuple, list)) else [v]
        ok = bool(values) and all(is_number(s) and (s > low if low_open else s >= low)
                                  and abs(s) <= MAX_MAGNITUDE for s in values)
        if not ok:
            interval = f"{'(' if low_open else '['}{low:g}, {MAX_MAGNITUDE:g}]"
            raise ConfigError(f"{name}[{key!r}] must be a {what} in {interval} (or a non-empty sequence "
                              f"of them), got {v!r}")
    return dict(value)


def probability(value: Any, name: str) -> float | None:
    """A probability in ``[0, 1]``; ``None`` for 0 (the effect is off)."""
    value = plain(value)
    if not is_number(value) or not 0.0 <= value <= 1.0:
        raise ConfigError(f"{name} must be a probability in [0, 1], got {value!r}")
    return None if value == 0 else float(value)


def steps(value: Any, name: str, what: str = "env steps") -> int | None:
    """A whole number of steps in ``[0, MAX_DELAY_STEPS]``; ``None`` for 0 (the effect is off)."""
    value = plain(value)
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value <= MAX_DELAY_STEPS:
        raise ConfigError(f"{name} must be a whole number of {what} in [0, {MAX_DELAY_STEPS}], got {value!r}")
    return None if value == 0 else value
