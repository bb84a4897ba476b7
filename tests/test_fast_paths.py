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
