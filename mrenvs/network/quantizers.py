"""Input quantizers on actuator channels, batched and stateful.

:class:`HysteresisQuantizer` is the hysteresis (Schmitt-ladder) quantizer of eqs. 5-6 of
the manipulator-consensus paper (spec ``manipulator_consensus.md`` §12). Parameters
``0 < Delta < 1`` and the dead zone ``eps > 0``; ``lambda = (1 - Delta)/(1 + Delta)``,
``u_n = eps Delta^(1 - n)`` (``n = 1, 2, ...``); output set
``{0, +-u_n, +-u_n (1 + lambda)}``. Eq. 6 switches on the sign of ``u'``::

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
(two ``searchsorted`` calls). The ladder is "unbounded": it is tabulated up to the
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
        m = np.maximum(m, np.searchsorted(self.up, mag, side="left"))
        m = np.minimum(m, np.searchsorted(self.down, mag, side="left"))
        s = np.where(m > 0, sgn, 0.0)
        q = s * self.levels[m]
        self.switches += q != self.output
        self.m, self.s, self.output = m, s, q
        return q


__all__ = ["HysteresisQuantizer", "hysteresis_ladder"]
