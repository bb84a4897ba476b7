"""delayed_sync's reward terms and the bound of one step's cost (docs/tasks/delayed_sync.md, "Reward")."""

from __future__ import annotations

import numpy as np

from .delayed_sync_model import SUBTASK_S

#: Reward normalizers (the expert's steady-state levels, docs/tasks/delayed_sync.md, "Metrics"):
#: tracking, delayed synchronization (m) and sub-task (rad) errors.
TRACKING_SCALE, SYNC_SCALE, SUBTASK_SCALE = 0.01, 0.005, 0.05


def period_cost(dt: float, track_sq: np.ndarray, sync_sq: np.ndarray, sub_sq: np.ndarray,
                effort_weight: float, tau_sq: np.ndarray) -> np.ndarray:
    """One control period's cost per arm: the squared errors over their scales plus the
    weighted squared torque, times the period."""
    return dt * (track_sq / TRACKING_SCALE**2 + sync_sq / SYNC_SCALE**2
                 + sub_sq / SUBTASK_SCALE**2 + effort_weight * tau_sq)


def step_cost_bound(step_dt: float, effort_weight: float, torque_limit: float, e_max: float,
                    q_max: float) -> float:
    """``W``, the largest cost of one env step anywhere in the observation's range
    (``|e_i|, |e_j^D| <= e_max``, ``|q| <= q_max``, so ``|s_i| <= sum|S| q_max``;
    ``|tau| <= torque_limit`` per joint), summed over the step's control periods::

        W = step_dt [ (e_max / 0.01)^2 + (2 e_max / 0.005)^2 + (sum|S| q_max / 0.05)^2
                      + effort_weight 3 torque_limit^2 ]

    Beyond that range (a joint wound past ``q_max``, a circle out of the arms' reach) the
    version-1 cost saturates at ``W``, as the observation does."""
    s_max = float(np.abs(SUBTASK_S).sum()) * q_max
    return step_dt * ((e_max / TRACKING_SCALE) ** 2 + (2 * e_max / SYNC_SCALE) ** 2
                      + (s_max / SUBTASK_SCALE) ** 2 + effort_weight * 3 * torque_limit ** 2)
