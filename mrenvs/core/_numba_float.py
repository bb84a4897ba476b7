"""Scalar helpers shared by the compiled kernels (numba): NumPy's rules for one float.

The kernels of :mod:`mrenvs.robots.kernels` compute element by element what a NumPy form
computes over arrays, and must round and treat NaN exactly as that form does. These are the
pieces that several of them need: the maxima and minima of ``np.maximum``/``np.minimum``
(a NaN wins) and of ``np.fmax``/``np.fmin`` (a NaN is skipped), and the cosine and sine
from the tangent of the half angle (:func:`mrenvs.core.trig.cos_sin`'s identities). On a
tie the maxima and minima return their first argument, so ``-0.0`` and ``0.0`` may come
out with the other sign than NumPy's; every other value is NumPy's. The
maxima and minima are written as selects, not branches: the comparisons they make are
data-dependent and no better than a coin toss for a branch predictor.

Importing this module imports numba; only the numba kernel modules import it.
"""

from __future__ import annotations

import numba


@numba.njit(cache=True, inline="always", error_model="numpy")
def maximum(a: float, b: float) -> float:
    """``np.maximum`` of two floats: a NaN wins (the first, if both are)."""
    r = a if a >= b else b
    r = b if b != b else r
    return a if a != a else r


@numba.njit(cache=True, inline="always", error_model="numpy")
def minimum(a: float, b: float) -> float:
    """``np.minimum`` of two floats: a NaN wins (the first, if both are)."""
    r = a if a <= b else b
    r = b if b != b else r
    return a if a != a else r


@numba.njit(cache=True, inline="always", error_model="numpy")
def fmax(a: float, b: float) -> float:
    """``np.fmax`` of two floats: a NaN is skipped (NaN only if both are)."""
    r = a if a >= b else b
    r = a if b != b else r
    return b if a != a else r


@numba.njit(cache=True, inline="always", error_model="numpy")
def fmin(a: float, b: float) -> float:
    """``np.fmin`` of two floats: a NaN is skipped (NaN only if both are)."""
    r = a if a <= b else b
    r = a if b != b else r
    return b if a != a else r


@numba.njit(cache=True, inline="always", error_model="numpy")
def cos_sin_half(t: float) -> tuple[float, float]:
    """``(cos x, sin x)`` from ``t = tan(x / 2)``, the operations of
    :func:`mrenvs.core.trig.cos_sin` in its order."""
    t2 = t * t
    scale = 1.0 / (1.0 + t2)
    return (1.0 - t2) * scale, (t * 2.0) * scale
