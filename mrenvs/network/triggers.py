"""Event-triggered transmission of commands over a network, batched over envs and channels.

:class:`RelativeThresholdTrigger` is the relative-plus-absolute threshold rule of the dislodging paper (eq.
36, with the measurement error reconstructed as ``Omega(t) - u(t)``: the printed ``Omega(t_k) - u(t)`` is
identically zero; docs/tasks/dislodging.md, "Departures from the paper")::

    Delta_i(t) = Omega_i(t) - u_i(t)                       (u_i: the value held since t_k)
    t_{k+1}   = inf { t > t_k : |Delta_i(t)| >= sigma_i |u_i(t)| + g_i }

checked once per sample in discrete time (docs/tasks/dislodging.md, "Departures from the paper"): at sample
``t_k`` the freshly computed command ``Omega_i(t_k)`` is transmitted (``u_i <- Omega_i(t_k)``) when the rule
fires or on the first sample after a reset; otherwise the held value stays. ``always=True`` is the
time-triggered baseline (transmit every sample).

:class:`ChangeDetector` counts transmissions on a link by observing the values that arrive: a
sample transmits on channel ``i`` when the value differs from the one held since the last
transmission (the first sample always counts).

Both keep, per env and channel, the transmission count and the max / min inter-event interval.
Arrays are ``(num_envs, channels)``; nothing loops over envs or channels. They are stored
channel by channel (``(channels, num_envs)``, one contiguous row per channel) and the public
attributes are transposed views: the per-sample updates then run along whole rows of the
batch instead of over the pairs of a ``(num_envs, 2)`` array, one short inner loop per env.
"""

from __future__ import annotations

import numpy as np


class _TransmissionLog:
    """Counts and inter-event intervals of ``(num_envs, channels)`` links."""

    def __init__(self, num_envs: int, channels: int) -> None:
        # held value, last transmission time, longest and shortest interval: one block of
        # rows (4 x channels, num_envs), so that a reset of some envs is one assignment
        self._start = np.repeat([0.0, np.nan, np.nan, np.nan], channels)[:, None]
        self._floats = np.repeat(self._start, num_envs, axis=1)
        self._held, self._last_time, self._max_interval, self._min_interval = (
            self._floats[k * channels:(k + 1) * channels] for k in range(4))
        self._count = np.zeros((channels, num_envs), dtype=np.int64)
        self._transmitted = np.zeros((channels, num_envs), dtype=bool)
        self.started = np.zeros(num_envs, dtype=bool)

    # the (num_envs, channels) views
    held = property(lambda self: self._held.T, doc="Value held since the last transmission.")
    last_time = property(lambda self: self._last_time.T, doc="Time of the last transmission (NaN: none).")
    max_interval = property(lambda self: self._max_interval.T, doc="Longest inter-event interval (or NaN).")
    min_interval = property(lambda self: self._min_interval.T, doc="Shortest inter-event interval (or NaN).")
    count = property(lambda self: self._count.T, doc="Transmissions since the reset.")
    transmitted = property(lambda self: self._transmitted.T, doc="Channels that sent at the last sample.")

    def reset(self, env_ids: np.ndarray | slice | None = None) -> None:
        """Forget the rows ``env_ids`` (all by default): the next sample transmits."""
        rows = slice(None) if env_ids is None else env_ids
        self._floats[:, rows] = self._start
        self._count[:, rows] = 0
        self.started[rows] = False
        self._transmitted[:, rows] = False

    def _record(self, fire: np.ndarray, value: np.ndarray, t: np.ndarray) -> None:
        """Log the transmissions ``fire`` of ``value`` at times ``t``, both ``(channels, E)``."""
        # in place: a reset of some rows writes into the same arrays
        t = np.asarray(t, dtype=float)
        interval = t - self._last_time
        has = fire & np.isfinite(interval)
        np.fmax(self._max_interval, interval, out=self._max_interval, where=has)
        np.fmin(self._min_interval, interval, out=self._min_interval, where=has)
        np.copyto(self._last_time, t, where=fire)
        np.copyto(self._held, value, where=fire)
        self._count += fire
        self.started[:] = True
        self._transmitted = fire


class RelativeThresholdTrigger(_TransmissionLog):
    """The event-triggered mechanism of eq. 36 (docs/tasks/dislodging.md, "The paper's controller"),
    batched.

    ``sigma`` and ``g`` are per channel (or per env and channel), ``0 < sigma < 1``,
    ``g > 0``. :meth:`step` returns the held (actuated) values ``(E, C)``.
    """

    def __init__(self, num_envs: int, sigma: np.ndarray | float, g: np.ndarray | float,
                 channels: int | None = None, always: bool = False) -> None:
        sigma = np.asarray(sigma, dtype=float)
        g = np.asarray(g, dtype=float)
        if channels is None:
            channels = int(np.broadcast(sigma, g).shape[-1]) if np.broadcast(sigma, g).ndim else 1
        if np.any(sigma < 0) or np.any(sigma >= 1) or np.any(g < 0):
            raise ValueError("need 0 <= sigma < 1 and g >= 0")
        super().__init__(num_envs, channels)
        self._sigma = np.ascontiguousarray(np.broadcast_to(sigma, (num_envs, channels)).T)
        self._g = np.ascontiguousarray(np.broadcast_to(g, (num_envs, channels)).T)
        self.always = bool(always)

    sigma = property(lambda self: self._sigma.T, doc="Relative threshold ``sigma_i`` per env and channel.")
    g = property(lambda self: self._g.T, doc="Absolute threshold ``g_i`` per env and channel.")

    def threshold(self) -> np.ndarray:
        """``sigma_i |u_i| + g_i`` with the currently held ``u_i``, ``(E, C)``."""
        return self._threshold().T

    def _threshold(self) -> np.ndarray:
        return self._sigma * np.abs(self._held) + self._g

    def fires(self, command: np.ndarray) -> np.ndarray:
        """Whether each channel transmits ``command`` ``(E, C)`` now (first sample: always)."""
        return self._fires(np.asarray(command, dtype=float).T).T

    def _fires(self, command: np.ndarray) -> np.ndarray:
        if self.always:
            return np.ones(command.shape, dtype=bool)
        return ~self.started | (np.abs(command - self._held) >= self._threshold())

    def step(self, command: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Apply the rule at sample times ``t`` (E,) to ``command`` (E, C); return held values."""
        command = np.ascontiguousarray(np.asarray(command, dtype=float).T)
        self._record(self._fires(command), command, t)
        return self.held.copy()


class ChangeDetector(_TransmissionLog):
    """Counts transmissions on a link: a channel transmits when its value changes."""

    def step(self, value: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Observe the arriving values ``(E, C)`` at times ``t``; return the transmit mask."""
        value = np.ascontiguousarray(np.asarray(value, dtype=float).T)
        fire = ~self.started | (value != self._held)
        self._record(fire, value, t)
        return fire.T
