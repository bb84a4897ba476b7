"""The bound of one step's cost of manipulator_consensus's version-1 reward
(docs/tasks/manipulator_consensus.md, "Reward")."""

from __future__ import annotations

from typing import Any

import numpy as np

#: saturation bounds of observations and states
STATE_BOUNDS = ANGLE_BOUND, VELOCITY_BOUND, ESTIMATE_BOUND, TIME_BOUND = 1e3, 1e4, 1e4, 1e6
#: a blow-up ends the episode (docs/tasks/manipulator_consensus.md, "Metrics")
BLOW_UP_VELOCITY = 1e4


def step_cost_bound(config: Any, step_dt: float, graph_degree: float) -> float:
    """``W``, the largest cost of one env step before a blow-up, summed over its control
    periods. Per joint channel ``|e_v| = |q' - v_0| <= 2e4`` (a blow-up is ``|q'| > 1e4``)
    and, for angles in the observation's range (``|q| <= 1e3`` rad),
    ``|e_x| <= 2e3 d`` with ``d = max_i (sum_j a_ij + b_i)`` over the graphs (eq. 13);
    ``|Q(u)| <= 10 torque_limit`` per channel (the quantizer's top level; ``torque_limit``
    without it)::

        W = step_dt [ 2 (2e3 d)^2 + velocity_weight 2 (2e4)^2
                      + effort_weight 2 U^2 + funnel_penalty ]

    Beyond that range (an angle wound past ``1e3`` rad) the version-1 cost saturates at
    ``W``, as the observation does."""
    ex_max, ev_max = 2.0 * ANGLE_BOUND * graph_degree, 2.0 * BLOW_UP_VELOCITY
    u_max = 10.0 * config.torque_limit if config.quantizer else config.torque_limit
    rate = (2 * ex_max**2 + config.velocity_weight * 2 * ev_max**2
            + config.effort_weight * 2 * u_max**2 + config.funnel_penalty)
    return float(step_dt * rate)


def graph_degree(adjacency: np.ndarray, leader_weights: np.ndarray) -> float:
    """``d = max_i (sum_j a_ij + b_i)`` over the graphs (eq. 13)."""
    return float((adjacency.sum(axis=2) + leader_weights).max())
