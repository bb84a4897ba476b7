"""Native vector envs against Gymnasium's own SyncVectorEnv of the same single envs.

For every Gymnasium id, ``gymnasium.make_vec`` (native, ``vector_entry_point``) and
``gymnasium.make_vec(..., vectorization_mode="sync")`` (Gymnasium's reference
implementation over copies of the single env) must agree, row for row, on spaces,
observations, rewards, terminations, truncations and next-step autoreset, from the
same seeds and actions. Together with the SB3 vec env they are the batched faces.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import mrenvs

GYM_IDS = [g for n in mrenvs.TASKS for g in mrenvs.task_entry(n).gym_ids]


@pytest.mark.parametrize("gym_id", GYM_IDS)
def test_native_vector_env_matches_sync_vector_env(gym_id):
    kwargs = {"max_cycles": 6}
    native = gymnasium.make_vec(gym_id, num_envs=3, vectorization_mode="vector_entry_point", **kwargs)
    sync = gymnasium.make_vec(gym_id, num_envs=3, vectorization_mode="sync", **kwargs)
    assert native.single_observation_space == sync.single_observation_space
    assert native.single_action_space == sync.single_action_space
    assert native.metadata["autoreset_mode"] == sync.metadata["autoreset_mode"]
    o1, _ = native.reset(seed=11)
    o2, _ = sync.reset(seed=11)
    np.testing.assert_allclose(o1, o2, rtol=0, atol=1e-6)
    rng = np.random.default_rng(0)
    for _ in range(14):  # crosses two episode ends and their autoresets
        a = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
        r1 = native.step(a)
        r2 = sync.step(a)
        np.testing.assert_allclose(r1[0], r2[0], rtol=1e-6, atol=1e-6)   # observations
        np.testing.assert_allclose(r1[1], r2[1], rtol=1e-6, atol=1e-9)   # rewards
        np.testing.assert_array_equal(r1[2], r2[2])                      # terminations
        np.testing.assert_array_equal(r1[3], r2[3])                      # truncations
        assert native.observation_space.contains(r1[0])
    native.close()
    sync.close()


@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_sb3_vec_env_rows_are_single_envs(task):
    pytest.importorskip("stable_baselines3")
    gym_id, face = next((g, f) for g, f in mrenvs.task_entry(task).gym_ids.items()
                        if (f if isinstance(f, str) else f[0]) == "team")
    # the Gymnasium id's defaults (a random start), given to the SB3 face explicitly
    defaults = {} if isinstance(face, str) else face[1]
    venv = mrenvs.make_vec(task, num_envs=2, mode="team", max_cycles=5, **defaults)
    venv.seed(4)
    obs = venv.reset()
    for e in range(2):
        env = gymnasium.make(gym_id, max_cycles=5).unwrapped
        single, _ = env.reset(seed=4 + e)
        np.testing.assert_array_equal(obs[e], single)


@pytest.mark.parametrize("gym_id", GYM_IDS)
def test_batch_rows_are_bit_identical_to_single_envs(gym_id):
    """No kernel may round differently for different batch sizes: a native batch of 3 gives
    exactly the floats of 3 single envs (``sync``), observations and rewards, through
    autoresets; manipulator_consensus switches its graph every 3 ms here, so both of its
    graphs (one with a two-neighbour row) are in force."""
    kwargs = {"max_cycles": 12}
    if gym_id.startswith("mrenvs/ManipulatorConsensus"):
        kwargs["switching_period"] = 0.003
    native = gymnasium.make_vec(gym_id, num_envs=3, vectorization_mode="vector_entry_point", **kwargs)
    sync = gymnasium.make_vec(gym_id, num_envs=3, vectorization_mode="sync", **kwargs)
    o1, _ = native.reset(seed=5)
    o2, _ = sync.reset(seed=5)
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(1)
    for _ in range(30):
        a = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
        r1, r2 = native.step(a), sync.step(a)
        np.testing.assert_array_equal(r1[0], r2[0])
        np.testing.assert_array_equal(r1[1], r2[1])
    native.close()
    sync.close()
