"""Fixed-step RK4 over a dictionary of batched state arrays.

The state of a task is a ``dict[str, np.ndarray]`` whose arrays all lead with
``(num_envs, ...)``. The action is held constant over the control period
(zero-order hold); the period is split into ``substeps`` RK4 steps.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

State = dict[str, np.ndarray]
Derivative = Callable[[float | np.ndarray, State], State]


def _axpy(x: State, a: float, k: State) -> State:
    out = dict(x)  # keys f does not return stay as they are
    for name, slope in k.items():
        out[name] = x[name] + a * slope
    return out


def rk4_step(f: Derivative, t: np.ndarray, x: State, h: float, stage: int | None = None) -> State:
    """One classical RK4 step of size ``h`` for ``x' = f(t, x)``.

    Keys of ``x`` that ``f`` does not return are treated as constants over the step.
    With ``stage`` (an integer), ``f`` is called as ``f(t, x, stage=k)`` where ``k`` indexes
    the half-step grid of the control period: ``stage`` at ``t``, ``stage + 1`` at
    ``t + h/2``, ``stage + 2`` at ``t + h``. A task whose input is known in closed form on
    that grid (an exactly propagated exosystem) tabulates it once per period and reads it
    by ``k``.
    """
    if stage is None:
        k1 = f(t, x)
        k2 = f(t + 0.5 * h, _axpy(x, 0.5 * h, k1))
        k3 = f(t + 0.5 * h, _axpy(x, 0.5 * h, k2))
        k4 = f(t + h, _axpy(x, h, k3))
    else:
        k1 = f(t, x, stage=stage)
        k2 = f(t + 0.5 * h, _axpy(x, 0.5 * h, k1), stage=stage + 1)
        k3 = f(t + 0.5 * h, _axpy(x, 0.5 * h, k2), stage=stage + 1)
        k4 = f(t + h, _axpy(x, h, k3), stage=stage + 2)
    out = dict(x)
    for name in k1:
        # x + h/6 (k1 + 2 k2 + 2 k3 + k4), summed in that order, in one buffer (each step
        # below swaps only the operands of a commutative operation: the same floats)
        acc = 2.0 * k2[name]
        acc += k1[name]
        acc += 2.0 * k3[name]
        acc += k4[name]
        acc *= h / 6.0
        acc += x[name]
        out[name] = acc
    return out


def integrate(f: Derivative, t: np.ndarray, x: State, dt: float, substeps: int = 1,
              staged: bool = False) -> State:
    """Advance ``x`` by one control period ``dt`` with ``substeps`` RK4 steps.

    ``staged=True`` passes the half-step grid index to ``f`` (see :func:`rk4_step`): the
    ``2 * substeps + 1`` instants ``j h / 2`` of the period are ``stage = 0 ... 2 substeps``.
    """
    h = dt / substeps
    for j in range(substeps):
        x = rk4_step(f, t + j * h, x, h, stage=2 * j if staged else None)
    return x
