"""The physical envelope of a task's state: a period whose result leaves it is not taken.

A task may declare ``state_envelope = {field: bound}``, the largest magnitude a physical
state of that field reaches. After each control period the simulator checks the fields it
names: in an env where one of them is non-finite or beyond its bound, the period's result
is dropped, the state stays at its last value inside the envelope, and the env's
``left_envelope`` flag is set for the task to end the episode as a failure. A blow-up
then ends the episode with bounded numbers (its rewards, observations and metrics are
those of the last state inside), instead of reporting, say, a speed of 10^17 m/s.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .integrator import State


def outside_envelope(x: State, envelope: Mapping[str, float], num_envs: int) -> np.ndarray:
    """``(E,)``: the envs where a field of ``envelope`` is non-finite or beyond its bound."""
    out = np.zeros(num_envs, dtype=bool)
    for name, bound in envelope.items():
        value = x[name]
        # the usual period (every value inside): two reductions, no temporaries (NaN
        # propagates through min and max, so it takes the path below)
        if value.size and -bound <= value.min() and value.max() <= bound:
            continue
        # NaN compares False, so "not within" catches it with the infinities
        inside = np.abs(value) <= bound
        if not inside.all():  # the common case needs no per-env reduction
            out |= ~inside.reshape(num_envs, -1).all(axis=1)
    return out


def keep_inside(previous: State, new: State, envelope: Mapping[str, float], num_envs: int) -> np.ndarray:
    """Restore, in ``new``, the envelope's fields of the envs that left it from ``previous``
    (every field the period changed, so the env's state stays one consistent instant);
    returns those envs ``(E,)``."""
    out = outside_envelope(new, envelope, num_envs)
    if out.any():
        for name, value in new.items():
            if value is not previous[name]:
                value[out] = previous[name][out]
    return out
