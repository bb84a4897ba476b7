"""Event-triggered transmission of commands over a network, batched over envs and channels.

:class:`RelativeThresholdTrigger` is the relative-plus-absolute threshold rule of the
dislodging paper (eq. 36, with the measurement error reconstructed as spec R3)::

    Delta_i(t) = Omega_i(t) - u_i(t)                       (u_i: the value held since t_k)
    t_{k+1}   = inf { t > t_k : |Delta_i(t)| >= sigma_i |u_i(t)| + g_i }

checked once per sample in discrete time (spec §9.8): at sample ``t_k`` the freshly computed
command ``Omega_i(t_k)`` is transmitted (``u_i <- Omega_i(t_k)``) when the rule fires or on the
first sample after a reset; otherwise the held value stays. ``always=True`` is the
time-triggered baseline (transmit every sample).

:class:`ChangeDetector` counts transmissions on a link by observing the values that arrive: a
sample transmits on channel ``i`` when the value differs from the one held since the last
transmission (the first sample always counts).

Both keep, per env and channel, the transmission count and the max / min inter-event interval.
Arrays are ``(num_envs, channels)``; nothing loops over envs or channels.
"""

from __future__ import annotations

import numpy as np


class _TransmissionLog:
    """Counts and inter-event intervals of ``(num_envs, channels)`` links."""

    def __init__(self, num_envs: int, channels: int) -> None:
        shape = (num_envs, channels)
        # held value, last transmission time, longest and shortest interval: one block, so that
        # a reset of some rows is one assignment
        self._start = np.array([0.0, np.nan, np.nan, np.nan])[:, None, None]
        self._floats = np.repeat(np.broadcast_to(self._start, (4, 1, channels)), num_envs, axis=1)
        self.held, self.last_time, self.max_interval, self.min_interval = self._floats
        self.count = np.zeros(shape, dtype=np.int64)
        self.started = np.zeros(num_envs, dtype=bool)
        self.transmitted = np.zeros(shape, dtype=bool)

    def reset(self, env_ids: np.ndarray | slice | None = None) -> None:
        """Forget the rows ``env_ids`` (all by default): the next sample transmits."""
        rows = slice(None) if env_ids is None else env_ids
        self._floats[:, rows] = self._start
        self.count[rows] = 0
        self.started[rows] = False
        self.transmitted[rows] = False

    def _record(self, fire: np.ndarray, value: np.ndarray, t: np.ndarray) -> np.ndarray:
        # in place: a reset of some rows writes into the same arrays
        t_col = np.asarray(t, dtype=float).reshape(-1, 1)
        interval = t_col - self.last_time
        has = fire & np.isfinite(interval)
        np.fmax(self.max_interval, interval, out=self.max_interval, where=has)
        np.fmin(self.min_interval, interval, out=self.min_interval, where=has)
        np.copyto(self.last_time, t_col, where=fire)
        np.copyto(self.held, value, where=fire)
        self.count += fire
        self.started[:] = True
        self.transmitted = fire
        return self.held


class RelativeThresholdTrigger(_TransmissionLog):
    """The event-triggered mechanism of eq. 36 (spec §5.4, R3), batched.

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
        self.sigma = np.broadcast_to(sigma, (num_envs, channels)).copy()
        self.g = np.broadcast_to(g, (num_envs, channels)).copy()
        self.always = bool(always)

    def threshold(self) -> np.ndarray:
        """``sigma_i |u_i| + g_i`` with the currently held ``u_i``."""
        return self.sigma * np.abs(self.held) + self.g

    def fires(self, command: np.ndarray) -> np.ndarray:
        """Whether each channel transmits ``command`` now (first sample: always)."""
        command = np.asarray(command, dtype=float)
        if self.always:
            return np.ones(command.shape, dtype=bool)
        first = ~self.started[:, None]
        return first | (np.abs(command - self.held) >= self.threshold())

    def step(self, command: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Apply the rule at sample times ``t`` (E,) to ``command`` (E, C); return held values."""
        command = np.asarray(command, dtype=float)
        return self._record(self.fires(command), command, t).copy()


class ChangeDetector(_TransmissionLog):
    """Counts transmissions on a link: a channel transmits when its value changes."""

    def step(self, value: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Observe the arriving values ``(E, C)`` at times ``t``; return the transmit mask."""
        value = np.asarray(value, dtype=float)
        fire = ~self.started[:, None] | (value != self.held)
        self._record(fire, value, t)
        return fire
