"""Cosine and sine of one angle array from one tangent.

NumPy evaluates float64 ``sin`` and ``cos`` with the C library one element at a time
(10-17 ns per element on the 2-core machine of docs/PERFORMANCE.md) but ``tan`` with
SIMD kernels where the CPU has them (about 2 ns). The half-angle identities

    cos x = (1 - t^2) / (1 + t^2),    sin x = 2 t / (1 + t^2),    t = tan(x / 2)

give both from one ``tan``; they agree with ``np.cos``/``np.sin`` to within an ulp of 1
(absolute 2.3e-16 over |x| <= 1e6, tests/test_kernels.py). ``t`` stays finite for every
finite float ``x`` (no float is an odd multiple of pi exactly), and a non-finite ``x``
gives NaN like ``np.cos``. Sums of angles then come from the addition theorems (a few
products instead of another transcendental call).

Its nine ufunc calls cost more than ``np.cos`` + ``np.sin`` below ~500 elements (4.5 vs
0.9 us for one value) and less above (7.5 vs 11 us for 1024 headings), so it is used
everywhere a batched step evaluates angles: a team of six unicycles, the joints of
several arms, and the one wheeled robot per env of dislodging (there a single env pays
~15 % of its step for it, a batch of 1024 gains ~6 %). Each task uses one or the other at
every batch size: a row of a batch stays bit-identical to the same env alone.
"""

from __future__ import annotations

import numpy as np


def cos_sin(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(cos x, sin x)`` elementwise, from ``t = tan(x/2)``."""
    t = np.tan(0.5 * x)
    t2 = t * t
    scale = 1.0 / (1.0 + t2)
    cos = (1.0 - t2) * scale
    t *= 2.0
    t *= scale
    return cos, t


__all__ = ["cos_sin"]
