"""The failure cost of a reward that must not pay for failing (the tasks' ``reward_version=1``).

A task whose per-step reward is a sum of costs (``r_t <= 0``) and whose episode ends at a
failure pays a policy for failing early: the costs it would have collected over the rest
of the horizon are never charged. With a per-step bound ``W`` of the cost (``-W <= r_t <= 0``
on every step that does not fail), charging the failing step ``k`` of a horizon of ``H``
steps

    P_k = (H - k + 1) W

(the failing step and every step left) makes an episode that fails at step ``k`` score at
most ``sum_{t<k} r_t - (H - k + 1) W``, no more than any continuation of the same first
``k - 1`` steps that survives the horizon scores (``>= sum_{t<k} r_t - (H - k + 1) W``).
In particular failing at step 1 scores ``r_1 - H W <= -H W``, never above the return of
any policy that survives, zero action included. The bound holds for every configuration
because each task derives ``W`` from its configuration (and caps its per-step cost at
``W``, which changes no step inside the range the bound covers).
"""

from __future__ import annotations

import numpy as np


def steps_left(t: np.ndarray, step_dt: float, horizon_steps: int) -> np.ndarray:
    """``H - k + 1`` per env: the step that just ended (``k``, from the time ``t = k step_dt``
    the simulator set) and the steps left of the horizon ``H``; at least 1."""
    k = np.rint(np.asarray(t, dtype=float) / step_dt)
    return np.maximum(horizon_steps - k + 1.0, 1.0)


def failure_cost(failed: np.ndarray, t: np.ndarray, step_dt: float, horizon_steps: int,
                 step_bound: float) -> np.ndarray:
    """``P_k = (H - k + 1) W`` where ``failed`` (``(E,)``), else 0 (module docs)."""
    return np.where(failed, steps_left(t, step_dt, horizon_steps) * step_bound, 0.0)


def capped_with_failure_cost(reward: np.ndarray, failed: np.ndarray, t: np.ndarray, step_dt: float,
                             horizon_steps: int, step_bound: float) -> np.ndarray:
    """A version-1 reward: the step's reward ``(E, ...)`` with non-finite values and costs
    beyond ``W`` capped at ``-W`` (no step inside the bound's range changes), the failing
    step charged ``P_k`` (module docs)."""
    r = np.asarray(reward, dtype=float)
    r = np.maximum(np.nan_to_num(r, nan=-step_bound, neginf=-step_bound), -step_bound)
    cost = failure_cost(failed, t, step_dt, horizon_steps, step_bound)
    return r - cost.reshape(cost.shape + (1,) * (r.ndim - 1))


__all__ = ["capped_with_failure_cost", "failure_cost", "steps_left"]
