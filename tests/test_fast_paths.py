"""Each fast path of the user path (``gymnasium.make_vec`` with random starts and autoresets)
against the plain reference it stands beside."""

from __future__ import annotations

import numpy as np
import pytest

from mrenvs.tasks.dislodging_scenario import (
    ENEMY_START,
    random_initial_states,
    random_initial_states_reference,
)


@pytest.mark.parametrize("n", [1, 3, 40])
@pytest.mark.parametrize("example", [1, 2])
def test_dislodging_random_starts_equal_the_per_env_reference(n, example):
    """Batched start draws are seed for seed, bit for bit, the per-env ``uniform`` draws, and
    leave every generator at the same point of its stream."""
    seeds = np.random.default_rng(n).integers(0, 2**31, n)
    fast_rngs = [np.random.default_rng(int(s)) for s in seeds]
    ref_rngs = [np.random.default_rng(int(s)) for s in seeds]
    enemy = np.array(ENEMY_START[example])
    fast = random_initial_states(fast_rngs, enemy)
    ref = random_initial_states_reference(ref_rngs, enemy)
    assert fast.shape == (n, 5)
    np.testing.assert_array_equal(fast, ref)
    np.testing.assert_array_equal([r.random() for r in fast_rngs], [r.random() for r in ref_rngs])


def test_merged_summary_columns_need_no_nan_pass():
    """The vector faces skip ``nan_as_none`` after ``add_summary_columns``: the merge already
    keeps every ``None`` (a float column's NaN, an undefined setting) as ``None``."""
    from mrenvs.core.columns import add_summary_columns
    from mrenvs.core.infos import nan_as_none

    columns = {"a": np.array([1.0, np.nan]), "b": np.array([2.0, 3.0]), "limit": float("nan"),
               "dt": 0.01, "n": np.array([1, 2])}
    got = add_summary_columns({}, "s", columns, [3, 1], 5)["s"]
    assert got["a"].dtype == object and got["a"][1] is None and got["a"][3] == 1.0
    assert got["limit"].dtype == object and all(v is None for v in got["limit"])
    assert got["b"].dtype == np.float64 and got["b"][1] == 3.0
    after = nan_as_none(dict(got))
    assert all(after[k] is got[k] for k in got)
