"""What the dislodging task measures at every sample, by name: its per-env record.

The record (:data:`RECORD_LAYOUT`, ``Dislodging.geom``) is the observation (:data:`OBS_LAYOUT`, the table of
:mod:`mrenvs.tasks.dislodging`), then the quantities only the task reads. :func:`write_geometry` fills it from
the robot and enemy states (eqs. 5-7, 11, 14-15, 28 and the margins of the hard band, eqs. 12-13);
:func:`failure_code` reads the terminal failures of docs/tasks/dislodging.md, "Observation, action, reward"
from it. The task keeps the record as one row per quantity, contiguous over the envs (:func:`bind_rows`: the
layout over the transpose of a ``(width, E)`` buffer).

To observe one more value: add its field to :data:`OBS_LAYOUT`, its bounds to
:func:`observation_bounds` and its line to :func:`write_geometry`; the expert reads it as
``public.obs_layout.get(obs, name)``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..core.layout import Fields, Layout
from ..core.linalg import reduce_short_axis
from ..core.trig import cos_sin
from .dislodging_scenario import BAND, ppf_bounds

HALF_PI = 0.5 * np.pi
#: ``failure_reason`` of the episode summary by failure code (0: no failure, docs/tasks/dislodging.md,
#: "Observation, action, reward").
FAILURE_REASONS = (None, "funnel", "half_plane", "non_finite", "envelope")
#: the code of a step whose result would have left the robot's physical envelope
ENVELOPE_FAILURE = FAILURE_REASONS.index("envelope")
#: The observation, by name (the table of the task's docs).
OBS_LAYOUT = Layout(
    ("t", 1), ("e_v", 1), ("e_omega", 1), ("z", 2), ("sin_theta", 1), ("cos_theta", 1),
    ("v", 1), ("omega", 1), ("v_d", 1), ("omega_d", 1), ("funnel", 4), ("channel_torque", 2),
    ("sin_phi", 1), ("cos_phi", 1), ("sin_phi_d", 1), ("cos_phi_d", 1), ("enemy_offset", 2))
OBS_DIM = OBS_LAYOUT.width
#: The per-env record: the observation, then theta (eq. 28), the per-channel distances
#: ``band_gap = (h_v, h_omega)`` of ``z_i`` to the nearer bound of ``H_i`` and the smallest
#: distance of ``z`` to the funnel / the band (all negative outside).
RECORD_LAYOUT = Layout(*OBS_LAYOUT.fields, ("theta", 1), ("band_gap", 2), ("funnel_margin", 1),
                       ("band_margin", 1))
#: The hard band H in z coordinates (eqs. 12-13): lower and upper bounds per channel (v, omega).
BAND_LOW = np.array([BAND["E2v"] - BAND["Ebar_v"], BAND["E2w"] - BAND["Ebar_w"]])
BAND_HIGH = np.array([BAND["E1v"] - BAND["Ebar_v"], BAND["E1w"] - BAND["Ebar_w"]])


@dataclasses.dataclass
class FirstSample:
    """What a reset writes for ``n`` starts: the record ``(width, n)`` at t = 0, ``outside``
    ``(3, n)`` (``z_v``, ``z_omega``, ``z`` outside ``H_v``, ``H_omega``, ``H``), the failure
    ``code`` and ``failed`` ``(n,)``, and what the summary joins to the statistics
    (:data:`FIRST_LAYOUT`, ``(width, n)``)."""

    record: np.ndarray
    outside: np.ndarray
    code: np.ndarray
    failed: np.ndarray
    joined: np.ndarray

    def columns(self, ids: Any) -> FirstSample:
        return FirstSample(self.record[:, ids], self.outside[:, ids], self.code[ids], self.failed[ids],
                            self.joined[:, ids])


def bind_rows(layout: Layout, buffer: np.ndarray) -> Fields:
    """Named views of ``buffer`` ``(layout.width, n)``, one row per field (contiguous over the
    ``n`` envs), as ``(n, width)`` fields: ``layout`` bound over ``buffer.T``."""
    return layout.bind(buffer.T)


def observation_bounds(channel_bound: float) -> tuple[np.ndarray, np.ndarray]:
    """``(low, high)`` of the observation, by field (finite: observations are saturated)."""
    big, unit = 100.0, (-1.0, 1.0)
    return OBS_LAYOUT.bounds(
        t=(0.0, 1e5), e_v=(0.0, big), e_omega=(-np.pi, np.pi), z=((-big, -2 * np.pi), (big, 2 * np.pi)),
        sin_theta=unit, cos_theta=unit, v=(-big, big), omega=(-big, big), v_d=(-big, big),
        omega_d=(-big, big), funnel=(0.0, 10.0), channel_torque=(-channel_bound, channel_bound),
        sin_phi=unit, cos_phi=unit, sin_phi_d=unit, cos_phi_d=unit, enemy_offset=(-big, big))


def write_geometry(g: Fields, r: np.ndarray, d: np.ndarray, t: np.ndarray, enemy_vel: np.ndarray,
                   channels: np.ndarray, enemy_heading: tuple[Any, Any], ppf_rate: float) -> None:
    """The record ``g`` of robots ``r`` ``(E, 5)`` and enemies ``d`` ``(E, 3)`` at times ``t``:
    eqs. 5-7, 11, 14-15, 28 and the band margins; ``enemy_vel`` is ``(v_d, w_d)``, ``channels``
    the received torques and ``enemy_heading`` ``(cos phi_d, sin phi_d)``."""
    g.t = t
    offset = g.enemy_offset
    dx = np.subtract(d[:, 0], r[:, 0], out=offset[:, 0])
    dy = np.subtract(d[:, 1], r[:, 1], out=offset[:, 1])
    phi = r[:, 2]
    c, s = cos_sin(phi)
    g.cos_phi, g.sin_phi = c, s
    xt, yt = c * dx + s * dy, c * dy - s * dx                          # eq. 5
    e_v = np.hypot(dx, dy, out=g.e_v)                                    # eq. 6
    e_w = np.arctan2(yt, xt, out=g.e_omega)                              # eq. 7
    theta = np.subtract(e_w + phi, d[:, 2], out=g.theta)                # eq. 28
    g.cos_theta, g.sin_theta = cos_sin(theta)
    z = g.z
    np.subtract(e_v, BAND["Ebar_v"], out=z[:, 0])                        # eq. 11
    np.subtract(e_w, BAND["Ebar_w"], out=z[:, 1])
    B = ppf_bounds(t, ppf_rate, out=g.funnel)                             # eq. 14
    funnel = np.minimum(B[:, 0::2] - z, z + B[:, 1::2])                   # B_1i - z_i, z_i + B_2i
    np.minimum(funnel[:, 0], funnel[:, 1], out=g.funnel_margin)          # > 0 inside F (eq. 15)
    h = np.minimum(BAND_HIGH - z, z - BAND_LOW, out=g.band_gap)
    np.minimum(h[:, 0], h[:, 1], out=g.band_margin)                      # > 0 inside H
    # measured quantities observed as they are
    g.v, g.omega = r[:, 3], r[:, 4]
    g.v_d, g.omega_d = enemy_vel[:, 0], enemy_vel[:, 1]
    g.channel_torque = channels
    g.cos_phi_d, g.sin_phi_d = enemy_heading


def failure_code(r: np.ndarray, d: np.ndarray, g: Fields) -> np.ndarray:
    """Per env of the record ``g``, an index into :data:`FAILURE_REASONS` (docs/tasks/dislodging.md,
    "Observation, action, reward"): 0
    admissible, 1 outside the PPF funnel, 2 enemy behind (``|e_w| >= pi/2``), 3 non-finite
    robot ``r`` or enemy ``d`` state."""
    funnel = ~(g.funnel_margin > 0)
    plane = ~(np.abs(g.e_omega) < HALF_PI)
    code = np.where(funnel, 1, np.where(plane, 2, 0))
    if not (np.isfinite(r).all() and np.isfinite(d).all()):  # (the whole batch at once first)
        finite = (reduce_short_axis(np.logical_and, np.isfinite(r), -1)
                  & reduce_short_axis(np.logical_and, np.isfinite(d), -1))
        code[~finite] = 3
    return code
