"""The task layer reproduces the golden trajectories recorded before its redesign.

Discrete values compare exactly: done flags, integer arrays, the summaries' keys, counts,
flags, strings and ``None``. Float values compare to :data:`RTOL`, relative to the
magnitude of their key (the largest ``|value|`` of that recorded array; each summary
number to itself), and float32 observations besides to one float32 unit in the last
place of each value (a float64 difference of ``1e-15`` can round a float32 either way).

Why a tolerance, and why this one: the recording is bit for bit on the CPU it was made on,
but NumPy dispatches its elementwise loops (``sin``, ``exp``, reductions) by CPU feature
(AVX-512, AVX2/FMA3, baseline SSE), and their last bits differ. Measured over the 600
steps of every case (5 tasks) on an AVX-512 machine against the recording: the largest
difference is ``1.2e-15`` of a key's magnitude for the arrays and ``3.7e-13`` relative for
a summary number (plain dispatch); ``0`` with ``NPY_DISABLE_CPU_FEATURES="AVX512_ICL
AVX512_SPR X86_V4"``; OpenBLAS's core type changes nothing (no step calls BLAS on these
sizes); ``0`` with AVX2/FMA3 disabled as well (:data:`MEASURED`). ``RTOL = 1e-9`` leaves three
orders of magnitude over the largest of these and stays six below the smallest change a
real regression makes (a moved equation moves these values by ``1e-6`` or more).
"""

from __future__ import annotations

import json
import math

import golden  # tests/ is on sys.path (rootdir conftest)
import numpy as np
import pytest

import mrenvs

#: relative tolerance of float values (module docs: measured divergence and why)
RTOL = 1e-9
#: largest differences measured against the recording (arrays: of a key's magnitude;
#: summaries: relative), by kernel setting
MEASURED = {
    "plain (AVX-512 dispatch)": (1.2e-15, 3.7e-13),
    "NPY_DISABLE_CPU_FEATURES=AVX512_ICL AVX512_SPR X86_V4": (0.0, 0.0),
    "OPENBLAS_CORETYPE unset or Sandybridge": (1.2e-15, 3.7e-13),
    "NPY_DISABLE_CPU_FEATURES=X86_V3 X86_V4 AVX512_ICL AVX512_SPR (no AVX2/FMA3)": (0.0, 0.0),
}


def _close(a: np.ndarray, b: np.ndarray, rtol: float = RTOL) -> bool:
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if a.dtype == bool or a.dtype.kind in "iub":
        return np.array_equal(a, b)
    if not np.array_equal(np.isnan(a), np.isnan(b)) or not np.array_equal(np.isinf(a), np.isinf(b)):
        return False
    finite = np.isfinite(b)
    if not np.array_equal(a[~finite], b[~finite], equal_nan=True):
        return False
    x, y = a[finite].astype(float), b[finite].astype(float)
    if not y.size:
        return True
    tol = rtol * np.abs(y).max()
    if a.dtype == np.float32:
        tol = tol + np.spacing(np.abs(y).astype(np.float32)).astype(float)
    return bool((np.abs(x - y) <= tol).all())


def _same_json(a, b, rtol: float = RTOL) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same_json(a[k], b[k], rtol) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same_json(x, y, rtol) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return a == b or math.isclose(a, b, rel_tol=rtol, abs_tol=1e-300)
    return type(a) is type(b) and a == b  # counts, flags, strings, None: exactly


@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_golden_trajectories(task: str) -> None:
    expected = golden.load(task)
    got = golden.record_task(task)
    assert sorted(got) == sorted(expected), "the recorded keys changed"
    for key, want in expected.items():
        if key.endswith("/summaries"):
            assert _same_json(json.loads(str(got[key])), json.loads(str(want))), key
        else:
            assert _close(got[key], want), f"{task}: {key} differs from the golden recording"


def test_the_comparison_is_exact_on_discrete_values_and_tight_on_floats():
    a = np.array([1.0, -2.0, 0.0])
    assert _close(a + 1e-12, a) and not _close(a + 1e-6, a)
    assert not _close(np.array([1, 2]), np.array([1, 3])) and not _close(a > 0, a >= 0)
    assert _same_json({"n": 3, "t": 1.0}, {"n": 3, "t": 1.0 + 1e-13})
    assert not _same_json({"n": 3}, {"n": 4}) and not _same_json({"f": True}, {"f": 1})
    assert not _same_json({"t": None}, {"t": 0.0}) and not _same_json([1.0], [1.0 + 1e-6])
