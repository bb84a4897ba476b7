"""Cyclic-pursuit geometry of target enclosing (docs/tasks/target_enclosing.md, "Observation, action, reward"
and "The paper's controller", paper eqs. 3-10).

The robots are ordered counter-clockwise by their polar angle about the target; robot
``i``'s neighbours are the two ahead (``i+``, ``i++``) and the two behind (``i-``,
``i--``) in that order. :func:`separation_angles` gives the order and the four CCW
separation angles every robot observes; :func:`enclosing_geometry` adds what the task's
reward, observation, metrics and episode statistics read (distances, errors, headings).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..core.geometry import pairwise_squared_distance_planes
from ..core.linalg import reduce_short_axis
from ..core.trig import cos_sin

TWO_PI = 2.0 * np.pi


def _wrap_sum(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.mod(a + b, 2 pi)`` for ``a, b`` in ``[0, 2 pi]``, bit for bit (the subtraction is
    exact there, Sterbenz), without the division ``np.mod`` performs."""
    s = a + b
    return np.where(s >= TWO_PI, s - TWO_PI, s)


@dataclasses.dataclass(eq=False)
class SeparationAngles:
    """The cyclic-pursuit order and the CCW separation angles, in robot order ``(E, N)``."""

    phi_pp: np.ndarray     #: phi_(i++)i, to the next-but-one robot
    phi_p: np.ndarray      #: phi_(i+)i, to the next robot
    phi_m: np.ndarray      #: phi_i(i-), from the previous robot
    phi_mm: np.ndarray     #: phi_i(i--), from the previous-but-one robot
    angle: np.ndarray      #: polar angle of each robot about the target, [0, 2 pi)
    dist: np.ndarray       #: distance of each robot to the target ||p_i - p_0||
    successor: np.ndarray  #: index of robot i+ (the next robot counter-clockwise)
    order: np.ndarray      #: robot indices sorted counter-clockwise


def separation_angles(positions: np.ndarray, target: np.ndarray,
                      prev_angle: np.ndarray | None = None) -> SeparationAngles:
    """Cyclic-pursuit order and the four separation angles of every robot (docs/tasks/target_enclosing.md,
    "Observation, action, reward" and "The paper's controller").

    ``positions`` ``(E, N, 2)``. Robots are sorted counter-clockwise by polar angle
    about the target (ties: nearer first); the gaps ``g`` between consecutive robots
    sum to exactly ``2 pi``, and ``phi_(i+)i = g_i``, ``phi_(i++)i = g_i + g_(i+)``,
    ``phi_i(i-) = g_(i-)``, ``phi_i(i--) = g_(i-) + g_(i--)`` (mod ``2 pi``).
    ``prev_angle`` is the polar angle kept for a robot sitting on the target.
    """
    rel = positions - target
    rx, ry = rel[..., 0], rel[..., 1]
    dist = np.sqrt(rx * rx + ry * ry)
    angle = np.arctan2(ry, rx)
    angle = np.where(angle < 0.0, angle + TWO_PI, angle)  # = np.mod(angle, 2 pi), bit for bit
    if prev_angle is not None:
        # the polar angle is undefined on the target itself (Assumption 2): keep the last one
        angle = np.where(dist < 1e-9, prev_angle, angle)
    e, n = positions.shape[:2]
    # counter-clockwise order: by angle, ties by distance, then by index. A stable argsort
    # of the angle is that order unless two angles are equal; lexsort only then.
    order = np.argsort(angle, axis=-1, kind="stable")
    sorted_angle = np.take_along_axis(angle, order, axis=-1)
    if n > 1 and (sorted_angle[:, 1:] == sorted_angle[:, :-1]).any():
        order = np.lexsort((dist, angle), axis=-1)
        sorted_angle = np.take_along_axis(angle, order, axis=-1)
    # gaps to the next robot counter-clockwise, in sorted order, padded with the wrap-around
    # ones so that every robot's two gaps behind and one gap ahead are plain slices
    gaps = np.empty((e, n + 3))
    gaps[:, 2:n + 1] = sorted_angle[:, 1:] - sorted_angle[:, :-1]
    gaps[:, n + 1] = sorted_angle[:, 0] + TWO_PI - sorted_angle[:, -1]
    gaps[:, :2] = gaps[:, n:n + 2]       # wrap: the two gaps before the first robot's
    gaps[:, n + 2] = gaps[:, 2]          # and the one after the last robot's
    g, g_next, g_prev, g_prev2 = gaps[:, 2:n + 2], gaps[:, 3:n + 3], gaps[:, 1:n + 1], gaps[:, :n]
    in_sorted_order = np.stack([_wrap_sum(g, g_next), g, g_prev, _wrap_sum(g_prev, g_prev2),
                                np.roll(order, -1, axis=-1)], axis=-1)
    # back to robot order with one scatter: robot order[j] takes sorted slot j
    in_robot_order = np.empty_like(in_sorted_order)
    in_robot_order[np.arange(e)[:, None], order] = in_sorted_order
    phi_pp, phi_p, phi_m, phi_mm, successor = (in_robot_order[..., k] for k in range(5))  # as stacked
    return SeparationAngles(phi_pp=phi_pp, phi_p=phi_p, phi_m=phi_m, phi_mm=phi_mm, angle=angle,
                            dist=dist, successor=successor.astype(order.dtype), order=order)


@dataclasses.dataclass(eq=False)
class EnclosingGeometry(SeparationAngles):
    """:class:`SeparationAngles` and the distances, errors and headings of one instant."""

    pair_squared: np.ndarray   #: squared distances of every pair of robots, ``(N, N, E)``
    nearest: np.ndarray        #: distance to the nearest other robot ``(E, N)``
    next_distance: np.ndarray  #: ||p_i - p_(i+)|| (Fig. 3 of the paper)
    radius_error: np.ndarray   #: | ||p_i - p_0|| - r |
    spacing_error: np.ndarray  #: |phi_(i+)i - 2 pi / N|
    cos: np.ndarray            #: cos(theta_i)
    sin: np.ndarray            #: sin(theta_i)


def enclosing_geometry(pose: np.ndarray, target: np.ndarray, radius: float,
                       prev_angle: np.ndarray | None = None) -> EnclosingGeometry:
    """Everything the task reads about the robots' poses ``(E, N, 3)`` at one instant."""
    sep = separation_angles(pose[..., :2], target, prev_angle)
    pair_squared = pairwise_squared_distance_planes(pose[..., :2])  # (N, N, E)
    e, n = pose.shape[:2]
    cos, sin = cos_sin(pose[..., 2])
    return EnclosingGeometry(
        **vars(sep),  # the separation angles' fields, as they are
        pair_squared=pair_squared,
        # sqrt is monotone and correctly rounded: sqrt(min) = min(sqrt), bit for bit
        nearest=np.sqrt(reduce_short_axis(np.minimum, pair_squared, 1)).T,
        next_distance=np.sqrt(pair_squared[np.arange(n), sep.successor, np.arange(e)[:, None]]),
        radius_error=np.abs(sep.dist - radius),
        spacing_error=np.abs(sep.phi_p - TWO_PI / n),
        cos=cos, sin=sin,
    )
