"""The task layer reproduces the golden trajectories recorded before its redesign.

Bit for bit by default. Where a change only reordered a floating-point sum, a task may
be listed in :data:`RELATIVE_TOLERANCE` with the reason; then float64 values agree to
that relative tolerance and float32 observations to the float32 rounding of such a
difference (a 1e-12 relative change can move a float32 by one unit in the last place).
"""

from __future__ import annotations

import json
import math

import golden  # tests/ is on sys.path (rootdir conftest)
import numpy as np
import pytest

import mrenvs

#: task -> (relative tolerance, why the floats may move). Empty: every task is bit for bit.
RELATIVE_TOLERANCE: dict[str, tuple[float, str]] = {}


def _close(a: np.ndarray, b: np.ndarray, rtol: float) -> bool:
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if rtol == 0.0 or a.dtype == bool or a.dtype.kind in "iub":
        return np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
    if a.dtype == np.float32:  # one float32 ulp covers the rounding of a 1e-12 change
        return np.allclose(a, b, rtol=2 * float(np.finfo(np.float32).eps), atol=1e-30, equal_nan=True)
    return np.allclose(a, b, rtol=rtol, atol=1e-300, equal_nan=True)


def _same_json(a, b, rtol: float) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same_json(a[k], b[k], rtol) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same_json(x, y, rtol) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, (int, float)) and not isinstance(b, bool):
        return a == b or math.isclose(a, b, rel_tol=rtol, abs_tol=1e-300)
    return a == b


@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_golden_trajectories(task: str) -> None:
    expected = golden.load(task)
    got = golden.record_task(task)
    rtol = RELATIVE_TOLERANCE.get(task, (0.0, ""))[0]
    assert sorted(got) == sorted(expected), "the recorded keys changed"
    for key, want in expected.items():
        if key.endswith("/summaries"):
            assert _same_json(json.loads(str(got[key])), json.loads(str(want)), rtol), key
        else:
            assert _close(got[key], want, rtol), f"{task}: {key} differs from the golden recording"
