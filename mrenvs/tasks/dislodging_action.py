"""The pursuer's action of the dislodging task from channel torques (the inverse of the env's mapping).

The env maps the normalised action onto the channel torques ``(u_v, u_w)`` of the box
``[-U_c, U_c]^2`` and the actuator applies the wheel torques of eq. 61 (reconstructed),
each clipped to the torque limit (:mod:`mrenvs.tasks.dislodging`, "Observation, action,
reward"). :func:`channel_action` is what a controller sends for the torques it wants.
"""

from __future__ import annotations

import numpy as np

from ..core.linalg import reduce_short_axis


def channel_action(channels: np.ndarray, scale: float, torque_limit: float | None) -> np.ndarray:
    """Channel torques ``(E, 2)`` -> the normalised pursuer action, ``(u_v, u_w) / scale``.

    A command outside the action box (``|u| > scale``) would be clipped channel-wise by the
    env; it is sent instead as its wheel-clipped equivalent ``(u1c + u2c, u1c - u2c)``
    (eq. 61, docs/tasks/dislodging.md, "Departures from the paper"), which the actuator applies exactly as it
    would the raw command.
    In-box rows are sent unchanged (the actuator clips the wheels itself).
    """
    u_v, u_w = channels[:, 0], channels[:, 1]
    outside = reduce_short_axis(np.logical_or, np.abs(channels) > scale, -1)
    if torque_limit is not None and outside.any():
        w1, w2 = 0.5 * (u_v + u_w), 0.5 * (u_v - u_w)
        u1, u2 = np.clip(w1, -torque_limit, torque_limit), np.clip(w2, -torque_limit, torque_limit)
        sat = outside & ((u1 != w1) | (u2 != w2))
        u_v, u_w = np.where(sat, u1 + u2, u_v), np.where(sat, u1 - u2, u_w)
    return np.stack([u_v, u_w], axis=-1) / scale


__all__ = ["channel_action"]
