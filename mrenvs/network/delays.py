"""Time-varying communication delays on directed edges, with history buffers, batched.

A directed edge ``j -> i`` carries agent ``j``'s broadcast message ``m_j(t)``; the receiver ``i`` sees
``m_j(t - T_ij(t))``, the sender's message as it was ``T_ij(t)`` seconds ago. Lyapunov-Krasovskii analyses of
such links (e.g. the delayed-sync paper, docs/tasks/delayed_sync.md, "State and dynamics") need
``T_ij(t) >= 0`` and ``T_ij'(t) <= d_ij < 1``: with a rate of 1 or more the receiver would see time stand
still or run backwards.

Pieces:

* :class:`SinusoidalDelays` - ``T_e(t) = c (T0_e + A_e sin(w_e t + phi_e))`` for ``K``
  edges, with a delay scale ``c`` per env (``(E,)`` or a scalar). Construction
  validates ``min T >= 0`` and ``max |T'| = c |A_e w_e| < 1`` and raises
  :class:`DelayError` otherwise.
* :func:`check_delay_samples` - the same two conditions for a sampled delay sequence
  (any delay law given on a uniform time grid).
* :class:`HistoryBuffer` - per env and per source, a ring buffer of the messages pushed at the uniform
  instants ``t_k = k dt`` (``k = 0, 1, ...``, counted per env so envs may be reset independently).
  :meth:`HistoryBuffer.read` evaluates ``m_j(t_k - T)`` by linear interpolation between the two neighbouring
  samples (docs/tasks/delayed_sync.md, "Departures from the paper")::

      tau = k - T / dt,  a = floor(tau),  w = tau - a,
      m = (1 - w) m_j(t_a) + w m_j(t_(a+1))

  with the constant pre-history ``m_j(t) = m_j(0)`` for ``t <= 0``. The sender pushes
  its message for ``t_k`` before anyone reads, so ``0 <= T < dt`` (even ``T = 0``) needs
  no extrapolation. The buffer holds ``ceil(T_max / dt) + 2`` samples; a delay beyond
  ``T_max`` or a negative delay raises :class:`DelayError`.
  :meth:`HistoryBuffer.reference_read` is the same read written plainly, edge by edge
  with ``np.interp`` (the tests compare the two).

Everything is vectorised over ``(num_envs, edges)``; nothing loops over envs or edges.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..core.config import ConfigError


class DelayError(ConfigError):
    """A delay law that violates ``T >= 0`` or ``|T'| < 1``, or exceeds a buffer."""


class SinusoidalDelays:
    """``T_e(t) = c (T0_e + A_e sin(w_e t + phi_e))`` for ``K`` directed edges.

    ``offset``, ``amplitude``, ``frequency`` (rad/s) and ``phase`` are ``(K,)``;
    ``scale`` is a scalar or one value per env ``(E,)``. Calling the object with the
    per-env times ``t`` ``(E,)`` returns the delays ``(E, K)`` in seconds.

    Raises :class:`DelayError` unless every delay is ``>= 0`` at all times and its rate
    ``max_t |T_e'(t)| = c |A_e w_e|`` is ``< 1``.
    """

    def __init__(self, offset: np.ndarray, amplitude: np.ndarray, frequency: np.ndarray,
                 phase: np.ndarray | None = None, scale: float | np.ndarray = 1.0) -> None:
        self.offset = np.atleast_1d(np.asarray(offset, dtype=float))
        k = self.offset.shape[0]
        self.amplitude = np.broadcast_to(np.asarray(amplitude, dtype=float), (k,)).copy()
        self.frequency = np.broadcast_to(np.asarray(frequency, dtype=float), (k,)).copy()
        self.phase = np.zeros(k) if phase is None else \
            np.broadcast_to(np.asarray(phase, dtype=float), (k,)).copy()
        self.scale = np.asarray(scale, dtype=float)
        arrays = (self.offset, self.amplitude, self.frequency, self.phase, self.scale)
        if not all(np.isfinite(a).all() for a in arrays):
            raise DelayError("delay parameters must be finite numbers")
        if (self.scale < 0).any():
            raise DelayError(f"delay scale must be >= 0, got {self.scale.tolist()}")
        c = self.scale.reshape(-1, 1)
        self.minimum = (c * (self.offset - np.abs(self.amplitude))).min(axis=0)  # (K,)
        self.maximum = (c * (self.offset + np.abs(self.amplitude))).max(axis=0)  # (K,)
        self.max_rate = (c * np.abs(self.amplitude * self.frequency)).max(axis=0)  # (K,)
        bad = np.flatnonzero(self.minimum < 0)
        if bad.size:
            raise DelayError(
                f"negative delay on edge(s) {bad.tolist()}: min_t T(t) = "
                f"{self.minimum[bad].tolist()} s (need T(t) >= 0; offset >= |amplitude|)")
        bad = np.flatnonzero(self.max_rate >= 1.0)
        if bad.size:
            raise DelayError(
                f"delay rate too large on edge(s) {bad.tolist()}: max_t |dT/dt| = "
                f"{self.max_rate[bad].tolist()} (need |dT/dt| < 1, i.e. scale * |amplitude * "
                f"frequency| < 1)")

    @property
    def num_edges(self) -> int:
        return int(self.offset.shape[0])

    @property
    def max_delay(self) -> float:
        """The largest delay any edge reaches (s)."""
        return float(self.maximum.max(initial=0.0))

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """Delays ``(E, K)`` at the per-env times ``t`` ``(E,)``."""
        t = np.asarray(t, dtype=float)
        c = self.scale.reshape(-1, 1) if self.scale.ndim else self.scale
        return c * (self.offset + self.amplitude * np.sin(self.frequency * t[:, None] + self.phase))

    def rate(self, t: np.ndarray) -> np.ndarray:
        """``T'(t)`` ``(E, K)``."""
        t = np.asarray(t, dtype=float)
        c = self.scale.reshape(-1, 1) if self.scale.ndim else self.scale
        return c * self.amplitude * self.frequency * np.cos(self.frequency * t[:, None] + self.phase)


def check_delay_samples(delays: np.ndarray, dt: float) -> None:
    """Validate a sampled delay law ``delays[..., k] = T(k dt)``.

    Raises :class:`DelayError` if any sample is negative or non-finite, or if a
    finite-difference rate ``|T(t_(k+1)) - T(t_k)| / dt`` reaches 1.
    """
    delays = np.asarray(delays, dtype=float)
    if not np.isfinite(delays).all():
        raise DelayError("delays must be finite")
    if (delays < 0).any():
        raise DelayError(f"negative delay: min T = {delays.min()!r} s (need T >= 0)")
    if delays.shape[-1] > 1:
        rate = np.abs(np.diff(delays, axis=-1)).max() / dt
        if rate >= 1.0:
            raise DelayError(f"delay rate too large: max |dT/dt| = {rate!r} (need < 1)")


class HistoryBuffer:
    """Message histories of ``n_sources`` senders per env, read back at ``t - T``.

    ``values`` pushed at step ``k`` belong to ``t_k = k dt``. Shape conventions:
    :meth:`push` takes ``(E, n_sources, dim)``; :meth:`read` takes the source index of
    each edge ``(K,)`` and the edge delays ``(E, K)`` and returns ``(E, K, dim)``.
    """

    def __init__(self, num_envs: int, n_sources: int, dim: int, dt: float, max_delay: float) -> None:
        if not dt > 0:
            raise DelayError(f"dt must be > 0, got {dt!r}")
        if not (math.isfinite(max_delay) and max_delay >= 0):
            raise DelayError(f"max_delay must be a finite number >= 0, got {max_delay!r}")
        self.dt = float(dt)
        self.max_delay = float(max_delay)
        self.capacity = int(math.ceil(max_delay / dt - 1e-9)) + 2
        # time-major ring (slot, env, source, dim): envs stepped in lock-step write and read
        # one contiguous block per instant instead of one cache line per env
        self.data = np.zeros((self.capacity, num_envs, n_sources, dim))
        self.step = np.zeros(num_envs, dtype=np.int64)
        self._envs = np.arange(num_envs)
        self._rows = self.data.reshape(-1, dim)  # flat (slot, env, source) -> message

    def reset(self, env_ids: np.ndarray, initial: np.ndarray) -> None:
        """Start the rows ``env_ids`` at ``t = 0`` with the constant pre-history ``initial``
        ``(len(env_ids), n_sources, dim)``."""
        self.step[env_ids] = 0
        self.data[:, env_ids] = np.asarray(initial)[None]

    def push(self, values: np.ndarray | Sequence[np.ndarray]) -> None:
        """Append the messages of the next instant ``t_(k+1)`` for every env: one
        ``(E, n_sources, dim)`` array, or parts that concatenate to it along the last axis
        (written into the slot in place)."""
        parts = [values] if isinstance(values, np.ndarray) else list(values)
        size = sum(part.shape[-1] for part in parts)
        if size != self.data.shape[-1]:
            raise DelayError(f"pushed messages of size {size}, the buffer holds {self.data.shape[-1]}")
        self.step += 1
        slot = self.step % self.capacity
        lockstep = np.all(slot == slot[0])
        start = 0
        for part in parts:
            stop = start + part.shape[-1]
            if lockstep:
                self.data[slot[0], ..., start:stop] = part
            else:
                self.data[slot, self._envs, ..., start:stop] = part
            start = stop

    def read(self, sources: np.ndarray, delay: np.ndarray) -> np.ndarray:
        """``m_source(t_k - T)`` for every edge: linear interpolation, constant pre-history."""
        lag = delay / self.dt
        if not (lag >= 0).all():
            raise DelayError(f"negative or non-finite delay {np.min(delay)!r} s read from history")
        if (lag > self.capacity - 2 + 1e-9).any():
            raise DelayError(f"delay {np.max(delay)!r} s exceeds the history buffer "
                             f"({self.max_delay!r} s)")
        tau = self.step[:, None] - lag
        a = np.floor(tau)
        w = tau - a
        before = a < 0
        a = np.where(before, 0, a).astype(np.int64)
        w = np.where(before, 0.0, w)
        b = np.minimum(a + 1, self.step[:, None])
        cap, (_, num_envs, n_sources, _) = self.capacity, self.data.shape
        # flat row of (slot, env, source)
        offset = self._envs[:, None] * n_sources + sources
        lo = self._rows.take((a % cap) * (num_envs * n_sources) + offset, axis=0)
        hi = self._rows.take((b % cap) * (num_envs * n_sources) + offset, axis=0)
        return lo + w[..., None] * (hi - lo)

    def reference_read(self, sources: np.ndarray, delay: np.ndarray) -> np.ndarray:
        """:meth:`read` written plainly: per env and edge, ``np.interp`` of the stored samples
        ``m_j(t_a)`` at ``t_k - T`` (it holds the first sample before it: the pre-history)."""
        num_envs, n_edges = delay.shape
        dim = self.data.shape[-1]
        out = np.empty((num_envs, n_edges, dim))
        for env in range(num_envs):
            k = int(self.step[env])
            kept = np.arange(max(0, k - self.capacity + 1), k + 1)  # samples still in the ring
            for edge, source in enumerate(sources):
                samples = self.data[kept % self.capacity, env, source]  # (len(kept), dim)
                at = (k * self.dt - delay[env, edge]) / self.dt
                out[env, edge] = [np.interp(at, kept, samples[:, d]) for d in range(dim)]
        return out
