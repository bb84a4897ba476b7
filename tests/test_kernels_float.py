"""The scalar helpers every compiled kernel shares (:mod:`mrenvs.core._numba_float`)
against the NumPy functions they stand for, on every pair of special and ordinary values.

The kernels claim NumPy's bits element by element; these helpers are where a NaN is kept
or skipped and where the half-angle identities round, so a difference here would show up
in every task's compiled step.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

pytest.importorskip("numba")

from mrenvs.core import _numba_float  # noqa: E402
from mrenvs.core.trig import cos_sin  # noqa: E402

VALUES = (np.nan, -np.inf, -1.5, -0.0, 0.0, 1e-300, 2.0, np.inf)


@pytest.mark.parametrize("name", ["maximum", "minimum", "fmax", "fmin"])
def test_extrema_treat_nan_as_numpy_does(name):
    helper, reference = getattr(_numba_float, name), getattr(np, name)
    for a, b in itertools.product(VALUES, VALUES):
        got, expected = helper(a, b), reference(a, b)
        # equal values, NaN where NumPy gives NaN (on a tie of zeros the sign may differ)
        assert (np.isnan(got) and np.isnan(expected)) or got == expected, (name, a, b, got, expected)


def test_cos_sin_half_is_the_identities_of_cos_sin():
    x = np.linspace(-3.0, 3.0, 241)
    cos, sin = cos_sin(x)
    pairs = np.array([_numba_float.cos_sin_half(t) for t in np.tan(0.5 * x)])
    np.testing.assert_array_equal(pairs[:, 0], cos)
    np.testing.assert_array_equal(pairs[:, 1], sin)
