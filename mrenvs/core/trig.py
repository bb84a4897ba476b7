"""Cosine and sine of one angle array from one tangent.

NumPy evaluates float64 ``sin`` and ``cos`` with the C library one element at a time,
but ``tan`` with SIMD kernels where the CPU has them. The half-angle identities

    cos x = (1 - t^2) / (1 + t^2),    sin x = 2 t / (1 + t^2),    t = tan(x / 2)

give both from one vectorised ``tan`` and a few products, one pass over the batch for the
pair; they agree with ``np.cos``/``np.sin`` (:func:`reference_cos_sin`) to within an ulp of
1 (absolute 3e-16 over ``|x| <= 1e6``, tests/test_kernels.py). ``t`` stays finite for every
finite float ``x`` (no float is an odd multiple of pi exactly), and a non-finite ``x``
gives NaN like ``np.cos``. Sums of angles then come from the addition theorems (a few
products instead of another transcendental call).

Its fixed cost (nine ufunc calls) is larger than ``np.cos`` + ``np.sin`` for a handful of
values and pays off on a batch, so it is used everywhere a batched step evaluates angles:
a team of unicycles, the joints of several arms, the wheeled robot of every env. The two
forms round differently, so each task uses one of them at every batch size: a row of a
batch then stays bit-identical to the same env alone.
"""

from __future__ import annotations

import numpy as np


def cos_sin(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(cos x, sin x)`` elementwise, from ``t = tan(x/2)`` (the half-angle identities)."""
    t = np.tan(0.5 * x)
    t2 = t * t
    scale = 1.0 / (1.0 + t2)
    cos = (1.0 - t2) * scale
    t *= 2.0  # in place: sin = 2 t / (1 + t^2) without another temporary
    t *= scale
    return cos, t


def reference_cos_sin(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The plain form of :func:`cos_sin`: ``(np.cos(x), np.sin(x))``."""
    return np.cos(x), np.sin(x)


__all__ = ["cos_sin", "reference_cos_sin"]
