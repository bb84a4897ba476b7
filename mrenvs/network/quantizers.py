"""Input quantizers on actuator channels, batched and stateful.

:class:`HysteresisQuantizer` is the hysteresis (Schmitt-ladder) quantizer of eqs. 5-6 of the
manipulator-consensus paper (docs/tasks/manipulator_consensus.md, "State and dynamics"). Parameters
``0 < Delta < 1`` and the dead zone ``eps > 0``; ``lambda = (1 - Delta)/(1 + Delta)``,
``u_n = eps Delta^(1 - n)`` (``n = 1, 2, ...``); output set ``{0, +-u_n, +-u_n (1 + lambda)}``. Eq. 6 switches
on the sign of ``u'``::

    Q = u_n sgn(u)           if u_n/(1+lam) < |u| <= u_n, u' < 0  or  u_n < |u| <= u_n/(1-lam), u' > 0
    Q = u_n(1+lam) sgn(u)    if u_n < |u| <= u_n/(1-lam), u' < 0  or  u_n/(1-lam) < |u| <= u_(n+1), u' > 0
    Q = 0                    if |u| < eps/(1+lam), u' < 0         or  |u| <= eps, u' > 0
    Q = Q(t-)                if u' = 0                            (lam = lambda)

On sampled ``u`` (no ``u'`` needed) it is a ladder of levels ``L_0 = 0``,
``L_(2n-1) = u_n``, ``L_(2n) = u_n (1 + lambda)`` with up-thresholds
``U_(2n-1) = u_n``, ``U_(2n) = u_n/(1 - lambda)`` and down-thresholds
``D_(2n-1) = u_n/(1 + lambda)``, ``D_(2n) = u_n``. State per channel: a level index
``m`` and a sign ``s``, both 0 at reset. Each sample::

    if m > 0 and sgn(u) != s:  m = 0          (a sign change passes the dead zone)
    while |u| > U_(m+1):  m += 1
    while m > 0 and |u| <= D_m:  m -= 1
    s = sgn(u) if m > 0 else 0;   Q = s L_m

Both thresholds increase with ``m``, so the two loops are, vectorised,
``m = max(m, #{k: U_k < |u|})`` then ``m = min(m, #{k: D_k < |u|})``
(two sorted-table searches, :class:`LogBuckets`). The ladder is "unbounded": it is tabulated up to the
first level above ``max_abs`` and saturates there. Property (5):
``|Q(u) - u| <= lambda |u| + (1 - lambda) eps``.
"""

from __future__ import annotations

import math

import numpy as np


def hysteresis_ladder(delta: float, eps: float, max_abs: float = 1e9
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Levels ``L (K+1,)`` (``L[0] = 0``), up-thresholds ``U (K,)`` (``U[k-1] = U_k``) and
    down-thresholds ``D (K,)`` of the ladder, tabulated until ``L_K >= max_abs``."""
    if not 0.0 < delta < 1.0:
        raise ValueError(f"quantizer Delta must lie in (0, 1), got {delta!r}")
    if not (math.isfinite(eps) and eps > 0):
        raise ValueError(f"quantizer dead zone eps must be a finite number > 0, got {eps!r}")
    lam = (1.0 - delta) / (1.0 + delta)
    n_max = max(1, math.ceil(math.log(max(max_abs, eps) / eps) / math.log(1.0 / delta)) + 1)
    u_n = eps * delta ** (1.0 - np.arange(1, n_max + 1))
    levels = np.zeros(2 * n_max + 1)
    levels[1::2] = u_n
    levels[2::2] = u_n * (1.0 + lam)
    up = np.empty(2 * n_max)
    up[0::2] = u_n
    up[1::2] = u_n / (1.0 - lam)
    down = np.empty(2 * n_max)
    down[0::2] = u_n / (1.0 + lam)
    down[1::2] = u_n
    return levels, up, down


#: Up to this many values :class:`LogBuckets` runs the binary search it replaces (which it
#: equals exactly): a few values cost less there than the bucketing's ten NumPy calls.
DIRECT_SEARCH = 64


class LogBuckets:
    """``np.searchsorted(table, x, side="left")`` (the number of thresholds ``< x``) for a
    sorted table of positive, roughly log-spaced thresholds, by bucketing ``log x``.

    A binary search walks the table for every element; a ladder's thresholds are geometric,
    so ``b(x) = floor(R (log x - log t_0))`` (clipped to the table's range) puts at most
    one threshold in each bucket once ``R`` is fine enough, and the count is
    ``base[b] + (x > inside[b])``: two gathers and a comparison. It is exact, not an
    approximation, because ``b`` is a monotone function of ``x`` applied alike to the
    thresholds and to ``x``: a threshold in a lower bucket is below ``x``, one in a higher
    bucket above it, and the one threshold sharing ``x``'s bucket is compared directly.
    NaN inputs take the binary search (they count as above every threshold).
    """

    def __init__(self, table: np.ndarray, max_buckets: int = 1 << 16) -> None:
        table = np.asarray(table, dtype=float)
        if table.ndim != 1 or table.size == 0 or not np.all(table > 0) or \
                not np.all(np.isfinite(table)) or np.any(np.diff(table) < 0):
            raise ValueError("LogBuckets needs a non-empty sorted table of finite thresholds > 0")
        self.table = table
        logs = np.log(table)
        self._origin = float(logs[0])
        span = float(logs[-1] - logs[0])
        gaps = np.diff(logs)
        resolution = 1.0 / max(float(gaps[gaps > 0].min()) if np.any(gaps > 0) else 1.0, 1e-12)
        while True:
            self._resolution = resolution
            raw = self._raw_bucket(table)
            if np.all(np.diff(raw) > 0) or span * resolution > max_buckets:
                break
            resolution *= 2.0
        if not np.all(np.diff(raw) > 0):
            raise ValueError("LogBuckets: thresholds too close to separate into buckets "
                             f"(coinciding values or more than {max_buckets} buckets)")
        # bucket index: raw in [lo - 1, hi + 1] -> [0, hi - lo + 2]; the end buckets hold
        # everything below the first and above the last threshold
        self._lo, self._hi = int(raw[0]) - 1, int(raw[-1]) + 1
        nb = self._hi - self._lo + 1
        index = raw.astype(np.int64) - self._lo
        self._base = np.searchsorted(index, np.arange(nb), side="left").astype(np.int64)
        self._inside = np.full(nb, np.inf)
        self._inside[index] = table

    def _raw_bucket(self, x: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.log(x)
        z -= self._origin
        z *= self._resolution
        return np.floor(z, out=z)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Number of thresholds strictly below each ``x >= 0`` (same shape, int64)."""
        x = np.asarray(x, dtype=float)
        if x.size <= DIRECT_SEARCH:  # a single env: one call instead of ten
            return np.searchsorted(self.table, x, side="left")
        raw = self._raw_bucket(x)
        if np.isnan(raw).any():  # NaN (or a negative x): the reference search
            return np.searchsorted(self.table, x, side="left")
        np.clip(raw, self._lo, self._hi, out=raw)
        raw -= self._lo
        b = raw.astype(np.int64)
        count = self._base.take(b)
        count += x > self._inside.take(b)
        return count


class HysteresisQuantizer:
    """Batched hysteresis quantizer (eq. 6) over channels of shape ``shape``.

    ``q = quantizer(u)`` quantizes one sample ``u`` (``shape``) and advances the
    per-channel state; ``reset(rows)`` clears the rows of the leading axis
    (all by default). ``switches`` counts output changes per channel since the last
    reset.
    """

    def __init__(self, shape: tuple[int, ...], delta: float = 0.8, eps: float = 0.1,
                 max_abs: float = 1e9) -> None:
        self.shape = tuple(shape)
        self.delta = float(delta)
        self.eps = float(eps)
        self.lam = (1.0 - self.delta) / (1.0 + self.delta)
        self.levels, self.up, self.down = hysteresis_ladder(self.delta, self.eps, max_abs)
        self._count_up, self._count_down = LogBuckets(self.up), LogBuckets(self.down)
        self.m = np.zeros(self.shape, dtype=np.int64)
        self.s = np.zeros(self.shape)
        self.output = np.zeros(self.shape)
        self.switches = np.zeros(self.shape, dtype=np.int64)

    def reset(self, rows: np.ndarray | slice | None = None) -> None:
        rows = slice(None) if rows is None else rows
        self.m[rows] = 0
        self.s[rows] = 0.0
        self.output[rows] = 0.0
        self.switches[rows] = 0

    def __call__(self, u: np.ndarray) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        if u.shape != self.shape:
            raise ValueError(f"quantizer input must have shape {self.shape}, got {u.shape}")
        mag = np.abs(u)
        sgn = np.sign(u)
        m = np.where((self.m > 0) & (sgn != self.s), 0, self.m)
        m = np.maximum(m, self._count_up(mag))
        m = np.minimum(m, self._count_down(mag))
        s = np.where(m > 0, sgn, 0.0)
        q = s * self.levels[m]
        self.switches += q != self.output
        self.m, self.s, self.output = m, s, q
        return q


__all__ = ["HysteresisQuantizer", "LogBuckets", "hysteresis_ladder"]
