"""Episode statistics, declared by name: the one bookkeeping every task uses.

A task declares what it wants to know about an episode, once::

    self.stats = EpisodeStats(num_envs, dt=self.step_dt,
        min_distance=Minimum(),                      # per env
        control_effort=Integral((n,)),               # per agent: sum of value * dt
        settle_radius_5pct=SettlingTime(0.05 * r, (n,)),
        collisions=Ever((n, n)),
    )

then feeds it every step, by name, with full ``(num_envs, *shape)`` arrays::

    self.stats.update(self.t, min_distance=nearest, control_effort=u_sq, ...)

and reads values (``self.stats["min_distance"]``, ``(num_envs, *shape)``) or whole
summaries (:meth:`EpisodeStats.summaries`) by the same names. ``reset(env_ids)``
restarts rows; ``freeze(mask)`` stops the rows of envs that failed (their statistics
keep the values they had when the episode ended) until those rows are reset.

Every statistic updates in place with NumPy's ``where=`` masks, so the bookkeeping of a
batch costs a handful of ufunc calls per step and no copies. Statistics whose ``value``
is NaN for "never" (first times, settling times) report ``None`` in summaries.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

Shape = tuple[int, ...]


class Statistic:
    """One running statistic over an episode, ``(num_envs, *shape)``.

    Subclasses define :meth:`start` (the value at reset), :meth:`update` and, when the
    reported value is not the state itself, :meth:`value`.
    """

    #: NaN in :meth:`value` means "never" and is reported as None in summaries
    nan_is_none: bool = False
    dtype: Any = np.float64

    def __init__(self, shape: Shape | int = ()) -> None:
        self.shape: Shape = (shape,) if isinstance(shape, int) else tuple(shape)

    def allocate(self, num_envs: int, dt: float) -> None:
        self.dt = dt
        self.state = np.empty((num_envs, *self.shape), dtype=self.dtype)
        self.state[...] = self.start()

    def start(self) -> Any:
        return 0

    def reset(self, rows: Any) -> None:
        self.state[rows] = self.start()

    def update(self, value: np.ndarray, t: np.ndarray, where: np.ndarray) -> None:
        raise NotImplementedError

    def value(self) -> np.ndarray:
        return self.state

    def _where(self, where: np.ndarray | None) -> np.ndarray | bool:
        """The per-env mask broadcast over the statistic's own axes (``True``: every env,
        NumPy's unmasked loops)."""
        if where is None:
            return True
        return where.reshape(where.shape + (1,) * len(self.shape))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(shape={self.shape})"


class Minimum(Statistic):
    """Smallest value so far (``+inf`` before the first update)."""

    def start(self) -> float:
        return math.inf

    def update(self, value, t, where):
        np.minimum(self.state, value, out=self.state, where=self._where(where))


class Maximum(Statistic):
    """Largest value so far (``-inf`` before the first update, unless ``initial``)."""

    def __init__(self, shape: Shape | int = (), initial: float = -math.inf) -> None:
        super().__init__(shape)
        self.initial = initial

    def start(self) -> float:
        return self.initial

    def update(self, value, t, where):
        np.maximum(self.state, value, out=self.state, where=self._where(where))


class NanMinimum(Minimum):
    """:class:`Minimum` that skips NaN values (``np.fmin``): the sample at which a state
    turned non-finite leaves the smallest finite value so far."""

    def update(self, value, t, where):
        np.fmin(self.state, value, out=self.state, where=self._where(where))


class NanMaximum(Maximum):
    """:class:`Maximum` that skips NaN values (``np.fmax``)."""

    def update(self, value, t, where):
        np.fmax(self.state, value, out=self.state, where=self._where(where))


class Integral(Statistic):
    """Rectangle-rule integral ``sum(value * dt)`` over the updates (value held over ``dt``)."""

    def update(self, value, t, where):
        np.add(self.state, value * self.dt, out=self.state, where=self._where(where))


class Sum(Statistic):
    """Sum of the values; with booleans, the number of updates at which they held."""

    def __init__(self, shape: Shape | int = (), dtype: Any = np.float64) -> None:
        super().__init__(shape)
        self.dtype = dtype

    def update(self, value, t, where):
        np.add(self.state, value, out=self.state, where=self._where(where), casting="unsafe")


class Count(Sum):
    """Number of updates at which a condition held (an integer)."""

    def __init__(self, shape: Shape | int = ()) -> None:
        super().__init__(shape, dtype=np.int64)


class Ever(Statistic):
    """Whether a condition held at any update."""

    dtype = np.bool_

    def start(self) -> bool:
        return False

    def update(self, value, t, where):
        np.logical_or(self.state, value, out=self.state, where=self._where(where))


class Last(Statistic):
    """The value at the last update (e.g. the error at the end of the episode)."""

    def __init__(self, shape: Shape | int = (), initial: float = math.nan) -> None:
        super().__init__(shape)
        self.initial = initial

    def start(self) -> float:
        return self.initial

    def update(self, value, t, where):
        np.copyto(self.state, value, where=self._where(where))


class FirstTime(Statistic):
    """First time at which a condition held (NaN, reported None, if it never did)."""

    nan_is_none = True

    def start(self) -> float:
        return math.nan

    def update(self, value, t, where):
        first = np.logical_and(value, np.isnan(self.state))
        first &= self._where(where)
        np.copyto(self.state, _times(t, self.shape), where=first)


class SettlingTime(Statistic):
    """First time after which a signal stays below ``threshold``.

    Tracks the last time the signal was at or above the threshold: the settling time is
    that instant (0 if it never was) and NaN ("not settled", reported None) while the
    signal is still above it.
    """

    nan_is_none = True

    def __init__(self, threshold: float, shape: Shape | int = (), strict: bool = False) -> None:
        super().__init__(shape)
        self.threshold = threshold
        self.strict = strict  # above means > threshold instead of >=

    def allocate(self, num_envs: int, dt: float) -> None:
        super().allocate(num_envs, dt)
        self.above_now = np.zeros((num_envs, *self.shape), dtype=bool)

    def reset(self, rows: Any) -> None:
        super().reset(rows)
        self.above_now[rows] = False

    def update(self, value, t, where):
        above = value > self.threshold if self.strict else value >= self.threshold
        w = self._where(where)
        np.copyto(self.state, _times(t, self.shape), where=above & w)
        np.copyto(self.above_now, above, where=w)

    def value(self) -> np.ndarray:
        return np.where(self.above_now, np.nan, self.state)


class ValueAt(Statistic):
    """The value at given report times (``(num_envs, *shape, len(times))``, NaN until reached).

    An update at time ``t`` records the value for every report time within half a step
    (``|t - T_k| < dt / 2``).
    """

    def __init__(self, times: Sequence[float], shape: Shape | int = ()) -> None:
        super().__init__(shape)
        self.times = np.asarray(times, dtype=float)
        self.shape = (*self.shape, len(self.times))

    def start(self) -> float:
        return math.nan

    def update(self, value, t, where):
        t = np.asarray(t)
        half = 0.5 * self.dt
        low, high = t.min() - self.dt, t.max() + self.dt  # a margin of a whole step
        for k, report in enumerate(self.times):
            if not low < report < high:  # the usual step: no env is near a report time
                continue
            hit = np.abs(t - report) < half
            if where is not None:
                hit &= where
            hit = hit.reshape(hit.shape + (1,) * (len(self.shape) - 1))
            np.copyto(self.state[..., k], value, where=hit)


class WindowMean(Statistic):
    """Mean of the last ``steps`` updates (fewer at the start of an episode).

    ``square=True`` averages squares and reports the root: the RMS over the window.
    """

    def __init__(self, steps: int, shape: Shape | int = (), square: bool = False) -> None:
        super().__init__(shape)
        if not isinstance(steps, (int, np.integer)) or steps < 1:
            raise ValueError(f"WindowMean: steps must be an integer >= 1, got {steps!r}")
        self.steps = int(steps)
        self.square = square

    def allocate(self, num_envs: int, dt: float) -> None:
        self.dt = dt
        self.ring = np.zeros((num_envs, self.steps, *self.shape))
        self.count = np.zeros(num_envs, dtype=np.int64)
        self.state = self.ring  # what a copy must carry along

    def reset(self, rows: Any) -> None:
        self.ring[rows] = 0.0
        self.count[rows] = 0

    def update(self, value, t, where):
        env = np.arange(len(self.count)) if where is None else np.flatnonzero(where)
        if env.size == 0:
            return
        v = np.asarray(value)[env]
        self.ring[env, self.count[env] % self.steps] = v * v if self.square else v
        self.count[env] += 1

    def value(self) -> np.ndarray:
        filled = np.minimum(self.count, self.steps)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = self.ring.sum(axis=1) / filled.reshape(-1, *(1,) * len(self.shape))
        return np.sqrt(mean) if self.square else mean


class ClockWindowMean(WindowMean):
    """:class:`WindowMean` over a ring indexed by the clock rather than by the update count.

    The update at time ``t`` fills slot ``round(t / dt) mod steps`` (once per step from
    ``t = dt`` on: the same window of values as :class:`WindowMean`, one slot further on),
    and :meth:`value` sums each element's ``steps`` slots as one contiguous row (NumPy's
    pairwise summation) instead of slot after slot.
    """

    def allocate(self, num_envs: int, dt: float) -> None:
        super().allocate(num_envs, dt)
        self._all_envs = np.arange(num_envs)

    def update(self, value, t, where):
        slot = np.round(np.asarray(t) / self.dt).astype(np.int64)
        slot %= self.steps
        v = np.asarray(value)
        if where is None or where.all():  # the usual step: every env, no gathers
            self.ring[self._all_envs, slot] = v * v if self.square else v
            self.count += 1
            return
        env = np.flatnonzero(where)
        v = v[env]
        self.ring[env, slot[env]] = v * v if self.square else v
        self.count[env] += 1

    def value(self) -> np.ndarray:
        filled = np.minimum(self.count, self.steps)
        rows = np.ascontiguousarray(np.moveaxis(self.ring, 1, -1))  # (E, *shape, steps)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = rows.sum(axis=-1) / filled.reshape(-1, *(1,) * len(self.shape))
        return np.sqrt(mean) if self.square else mean


def _times(t: np.ndarray, shape: Shape) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    return t.reshape(t.shape + (1,) * len(shape))


class EpisodeStats:
    """Named episode statistics of a batch of envs (see the module docs)."""

    def __init__(self, num_envs: int, dt: float, **stats: Statistic) -> None:
        for name, stat in stats.items():
            if not isinstance(stat, Statistic):
                raise TypeError(f"EpisodeStats: {name!r} is not a Statistic: {stat!r}")
            stat.allocate(num_envs, dt)
        self.num_envs = num_envs
        self.dt = dt
        self.stats: dict[str, Statistic] = stats
        self.active = np.ones(num_envs, dtype=bool)  # rows not frozen

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.stats)

    def reset(self, env_ids: Any) -> None:
        """Restart the rows ``env_ids`` (indices or a mask) and unfreeze them."""
        for stat in self.stats.values():
            stat.reset(env_ids)
        self.active[env_ids] = True

    def freeze(self, mask: np.ndarray) -> None:
        """Stop updating the envs in ``mask`` (failed episodes) until they are reset."""
        self.active &= ~np.asarray(mask, dtype=bool)

    def update(self, t: np.ndarray, rows: np.ndarray | None = None, **values: Any) -> None:
        """Feed the statistics named in ``values`` (full ``(num_envs, *shape)`` arrays).

        ``rows`` (a boolean mask over envs, or env indices) restricts the update further,
        e.g. to the envs just reset; frozen envs are never updated.
        """
        if rows is None:
            # every env active: the statistics take NumPy's unmasked loops (same values)
            where = None if self.active.all() else self.active
        else:
            rows = np.asarray(rows)
            if rows.dtype != np.bool_:
                mask = np.zeros(self.num_envs, dtype=bool)
                mask[rows] = True
                rows = mask
            where = self.active & rows
        for name, value in values.items():
            try:
                stat = self.stats[name]
            except KeyError:
                raise KeyError(f"no statistic {name!r}; declared: {list(self.stats)}") from None
            stat.update(value, t, where)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.stats[name].value()

    def summaries(self, env_ids: Sequence[int] | np.ndarray,
                  names: Sequence[str] | None = None) -> list[dict[str, Any]]:
        """One dict per env of ``env_ids``: every statistic (or those in ``names``) by name,
        as Python numbers and lists; NaN "never" values as None."""
        env_ids = np.asarray(env_ids, dtype=np.int64)
        rows: list[dict[str, Any]] = [{} for _ in range(len(env_ids))]
        for name in (self.stats if names is None else names):
            stat = self.stats[name]
            values = stat.value()[env_ids].tolist()
            if stat.nan_is_none:
                values = [_nan_to_none(v) for v in values]
            for row, v in zip(rows, values):
                row[name] = v
        return rows

    def summary(self, env_id: int, names: Sequence[str] | None = None) -> dict[str, Any]:
        """:meth:`summaries` of one env."""
        return self.summaries([env_id], names)[0]


def _nan_to_none(value: Any) -> Any:
    if isinstance(value, list):
        return [_nan_to_none(v) for v in value]
    return None if isinstance(value, float) and math.isnan(value) else value


def nan_to_none(value: Any) -> Any:
    """Python numbers and (nested) lists with NaN replaced by None, for summaries."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    return _nan_to_none(value)
