"""Sampling instants and zero-order hold on a base step grid, batched over envs and channels.

A sampled-data link (e.g. leader -> follower ``i``) delivers a measurement only at its
sampling instants ``t_k`` and the actuator holds the command computed there until
``t_{k+1}`` (zero-order hold). In a fixed-step simulator the instants are put on the
base step grid ``dt``: every interval is a whole number of steps,
``h_k = m_k dt`` with ``m_k in {1, ..., M}``, ``M = h_max / dt`` (``h_max`` must be a
multiple of ``dt``). Two interval laws:

* ``"periodic"``: ``h_k = h_max`` for every ``k``;
* ``"random"``:   ``h_k = dt * ceil(u / dt)`` with ``u ~ U(0, h_max]`` i.i.d., i.e. ``m_k``
  uniform on ``{1, ..., M}`` (the continuous law rounded up to the grid, never 0).

The first sample of every channel is at ``t = 0`` (on reset). :class:`SamplingClock`
keeps, per ``(env, channel)``, the steps since the last sample, the current interval and
the number of samples; ``fresh`` marks the channels that sampled at the current instant.
Random intervals come from per-env generators spawned from the generators handed to
:meth:`SamplingClock.reset` (so the sampling sequence is seeded separately from the
initial conditions drawn from the same generator). They are drawn in chunks of
``chunk`` intervals per channel and env; the step path only indexes the chunk
(vectorised), and an env's chunk is refilled from its generator when it runs out.

:class:`ZeroOrderHold` latches a batched value where a mask is set and holds it elsewhere.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

SAMPLING_MODES = ("periodic", "random")


def grid_steps(h: float, dt: float, what: str = "h_max") -> int:
    """``h / dt`` as an integer, or ``ValueError`` when ``h`` is not a multiple of ``dt``."""
    m = round(h / dt)
    if m < 1 or abs(m * dt - h) > 1e-9 * max(1.0, h):
        raise ValueError(f"{what} = {h!r} s must be a positive multiple of the step dt = {dt!r} s "
                         f"(sampling instants lie on the step grid)")
    return int(m)


def draw_interval_steps(rng: np.random.Generator, size: tuple[int, ...], max_steps: int) -> np.ndarray:
    """``m = ceil(u M)``, ``u ~ U(0, 1]``: intervals of ``m`` steps, uniform on ``{1..M}``."""
    u = 1.0 - rng.random(size)  # (0, 1]
    return np.clip(np.ceil(u * max_steps), 1, max_steps).astype(np.int64)


def _child(rng: np.random.Generator) -> np.random.Generator:
    """An independent generator derived from ``rng`` (``Generator.spawn`` where available)."""
    if hasattr(rng, "spawn"):
        return rng.spawn(1)[0]
    return np.random.default_rng(int(rng.integers(2**62)))  # pragma: no cover - numpy < 1.25


class SamplingClock:
    """Sampling instants of ``(num_envs, channels)`` sampled-data links on a step grid.

    ``mode`` is ``"periodic"`` or ``"random"`` (see the module docs), ``h_max`` the
    (maximum) interval in seconds, a multiple of ``dt``. ``shared=True`` gives all
    channels of an env the same sampling sequence (one common clock); otherwise each
    channel has its own.

    Protocol: :meth:`reset` (all channels sample at ``t = 0``), then after every step
    :meth:`advance`, which returns ``fresh`` (``(E, C)`` bool: a sample arrived now).
    """

    def __init__(self, num_envs: int, channels: int, dt: float, h_max: float,
                 mode: str = "periodic", shared: bool = False, chunk: int = 256) -> None:
        if mode not in SAMPLING_MODES:
            raise ValueError(f"sampling mode must be one of {SAMPLING_MODES}, got {mode!r}")
        if not isinstance(chunk, int) or chunk < 1:
            raise ValueError(f"chunk must be an integer >= 1, got {chunk!r}")
        self.dt = float(dt)
        self.h_max = float(h_max)
        self.max_steps = grid_steps(h_max, dt)
        self.mode = mode
        self.shared = bool(shared)
        self.chunk = chunk
        shape = (num_envs, channels)
        self.shape = shape
        #: steps since the last sample (0 at a sampling instant)
        self.since = np.zeros(shape, dtype=np.int64)
        #: length of the current interval, in steps
        self.interval = np.full(shape, self.max_steps, dtype=np.int64)
        #: number of samples taken since the reset (the one at t = 0 included)
        self.count = np.zeros(shape, dtype=np.int64)
        #: a sample arrived at the current instant
        self.fresh = np.zeros(shape, dtype=bool)
        #: statistics of the completed-or-current intervals (steps)
        self.min_interval = np.zeros(shape, dtype=np.int64)
        self.max_interval = np.zeros(shape, dtype=np.int64)
        self.sum_interval = np.zeros(shape, dtype=np.int64)
        self._rngs: list[np.random.Generator | None] = [None] * num_envs
        self._buf = np.full(shape + (chunk,), self.max_steps, dtype=np.int64)
        self._ptr = np.zeros(shape, dtype=np.int64)
        #: flat index of every channel's chunk in _buf
        self._chunk_starts = np.arange(num_envs * channels, dtype=np.int64).reshape(shape) * chunk

    # ------------------------------------------------------------------
    def reset(self, env_ids: np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        """First sample of the rows ``env_ids`` at ``t = 0``; ``rngs`` one per row."""
        env_ids = np.asarray(env_ids, dtype=np.int64)
        for k, e in enumerate(env_ids):
            # a child generator: the sampling sequence is independent of what else the
            # env draws from its own generator (initial poses), yet fixed by its seed
            self._rngs[e] = _child(rngs[k])
            self._fill(int(e))
        self.since[env_ids] = 0
        self.count[env_ids] = 0
        self.sum_interval[env_ids] = 0
        self.min_interval[env_ids] = np.iinfo(np.int64).max
        self.max_interval[env_ids] = 0
        mask = np.zeros(self.shape, dtype=bool)
        mask[env_ids] = True
        self._sample(mask)
        self.fresh[env_ids] = True  # the other rows keep their flags (partial resets)

    def advance(self) -> np.ndarray:
        """One base step elapsed: returns (and stores) the ``fresh`` mask ``(E, C)``."""
        self.since += 1
        mask = self.since >= self.interval
        self._sample(mask)
        self.fresh = mask
        return mask

    @property
    def age(self) -> np.ndarray:
        """Time since the last sample, seconds ``(E, C)``."""
        return self.since * self.dt

    def mean_interval(self) -> np.ndarray:
        """Mean drawn interval (s) per channel, over the intervals started so far."""
        return self.sum_interval * self.dt / np.maximum(self.count, 1)

    # ------------------------------------------------------------------
    def _sample(self, mask: np.ndarray) -> None:
        """Start a new interval on the channels in ``mask``, in place (masked ufunc calls)."""
        if not mask.any():
            return
        if self.mode == "periodic":
            np.copyto(self.interval, self.max_steps, where=mask)
        else:
            used_up = self._ptr >= self.chunk
            if used_up.any():  # rare: an env used up its chunk of pre-drawn intervals
                for e in np.flatnonzero(used_up.any(axis=1) & mask.any(axis=1)):
                    self._fill(int(e))
            # the next pre-drawn interval of every channel: _buf[e, c, min(_ptr, chunk - 1)]
            pos = np.minimum(self._ptr, self.chunk - 1)
            pos += self._chunk_starts
            np.copyto(self.interval, self._buf.reshape(-1)[pos], where=mask)
            self._ptr += mask
        np.copyto(self.since, 0, where=mask)
        self.count += mask
        np.add(self.sum_interval, self.interval, out=self.sum_interval, where=mask)
        np.minimum(self.min_interval, self.interval, out=self.min_interval, where=mask)
        np.maximum(self.max_interval, self.interval, out=self.max_interval, where=mask)

    def _fill(self, e: int) -> None:
        self._ptr[e] = 0
        rng = self._rngs[e]
        if self.mode == "periodic" or rng is None:
            self._buf[e] = self.max_steps
            return
        channels = 1 if self.shared else self.shape[1]
        draws = draw_interval_steps(rng, (channels, self.chunk), self.max_steps)
        self._buf[e] = np.broadcast_to(draws, self._buf[e].shape)


class ZeroOrderHold:
    """A batched held value: :meth:`update` latches ``new`` where ``mask`` is set."""

    def __init__(self, shape: tuple[int, ...], fill: float = 0.0) -> None:
        self.value = np.full(shape, fill, dtype=float)

    def reset(self, env_ids: np.ndarray, value: float | np.ndarray = 0.0) -> None:
        self.value[env_ids] = value

    def update(self, new: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """Latch ``new`` where ``mask`` (broadcast over trailing dims); return the held value."""
        m = np.asarray(mask, dtype=bool)
        m = m.reshape(m.shape + (1,) * (self.value.ndim - m.ndim))
        self.value = np.where(m, new, self.value)
        return self.value
