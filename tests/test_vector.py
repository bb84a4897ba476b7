"""Native vector envs against Gymnasium's own SyncVectorEnv of the same single envs.

For every Gymnasium id, ``gymnasium.make_vec`` (native, ``vector_entry_point``) and
``gymnasium.make_vec(..., vectorization_mode="sync")`` (Gymnasium's reference
implementation over copies of the single env) must agree, row for row, on spaces,
observations, rewards, terminations, truncations and next-step autoreset, from the
same seeds and actions, in each of Gymnasium's autoreset modes and through partial resets
(``reset_mask``). Together with the SB3 vec env they are the batched faces.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from vector_infos import assert_same_infos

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


def _face(gym_id):
    face = next(mrenvs.task_entry(n).gym_ids[gym_id] for n in mrenvs.TASKS
                if gym_id in mrenvs.task_entry(n).gym_ids)
    return (face if isinstance(face, str) else face[0]).partition(":")[0]


#: the ids whose native vector env restarts rows outside a step (every face but the residual)
PARTIAL_IDS = [g for g in GYM_IDS if "residual" not in _face(g)]


def _pair(gym_id, mode, num_envs=3, **kwargs):
    native = gymnasium.make_vec(gym_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                                autoreset_mode=mode, **kwargs)
    sync = gymnasium.make_vec(gym_id, num_envs=num_envs, vectorization_mode="sync",
                              vector_kwargs={"autoreset_mode": mode}, **kwargs)
    return native, sync


def _same_step(r1, r2):
    np.testing.assert_array_equal(r1[0], r2[0])   # observations
    np.testing.assert_array_equal(r1[1], r2[1])   # rewards
    np.testing.assert_array_equal(r1[2], r2[2])   # terminations
    np.testing.assert_array_equal(r1[3], r2[3])   # truncations
    assert_same_infos(r1[4], r2[4])               # infos, final_obs / final_info included


@pytest.mark.parametrize("mode", list(AutoresetMode), ids=lambda m: m.value)
@pytest.mark.parametrize("gym_id", PARTIAL_IDS)
def test_autoreset_modes_match_sync_vector_env(gym_id, mode):
    """Transition for transition, infos included, in each autoreset mode: staggered episode
    ends (the horizons of 5 steps, and dislodging's early failures under random actions);
    with autoreset disabled the finished rows are restarted by ``reset_mask``, as a client of
    that mode does."""
    native, sync = _pair(gym_id, mode, max_cycles=5)
    assert native.metadata["autoreset_mode"] == sync.metadata["autoreset_mode"] == mode
    o1, i1 = native.reset(seed=7)
    o2, i2 = sync.reset(seed=7)
    np.testing.assert_array_equal(o1, o2)
    assert_same_infos(i1, i2)
    rng = np.random.default_rng(2)
    ends = 0
    for step in range(17):
        a = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
        r1, r2 = native.step(a), sync.step(a)
        _same_step(r1, r2)
        done = r1[2] | r1[3]
        ends += int(done.sum())
        if mode == AutoresetMode.SAME_STEP and done.any():
            assert r1[4]["_final_obs"].tolist() == done.tolist()
        if mode == AutoresetMode.DISABLED and done.any():
            with pytest.raises(RuntimeError, match="reset_mask"):
                native.step(a)
            seed = None if step % 2 else 100 + step  # seeded and unseeded partial resets
            o1, i1 = native.reset(seed=seed, options={"reset_mask": done.copy()})
            o2, i2 = sync.reset(seed=seed, options={"reset_mask": done.copy()})
            np.testing.assert_array_equal(o1, o2)
            assert_same_infos(i1, i2)
    assert ends >= 6
    native.close()
    sync.close()


@pytest.mark.parametrize("gym_id", PARTIAL_IDS)
def test_reset_mask_restarts_only_the_masked_envs(gym_id):
    """``reset(options={"reset_mask": mask})`` mid-episode, next-step mode: the masked rows
    start again (from the seed's rows, or their own generators), the others keep their episode
    and observation, the infos hold the masked rows only, as ``SyncVectorEnv``'s."""
    native, sync = _pair(gym_id, AutoresetMode.NEXT_STEP, num_envs=4, max_cycles=9)
    native.reset(seed=1)
    sync.reset(seed=1)
    rng = np.random.default_rng(3)
    plan = [([True, False, True, False], 50), ([False, True, False, False], None), ([True] * 4, None)]
    for mask, seed in plan:
        for _ in range(3):
            a = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
            _same_step(native.step(a), sync.step(a))
        mask = np.array(mask)
        o1, i1 = native.reset(seed=seed, options={"reset_mask": mask})
        o2, i2 = sync.reset(seed=seed, options={"reset_mask": mask.copy()})
        np.testing.assert_array_equal(o1, o2)
        assert_same_infos(i1, i2)
    for _ in range(12):  # on through the episode ends of the rows reset at different steps
        a = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
        _same_step(native.step(a), sync.step(a))


def test_bad_autoreset_modes_and_masks_are_refused():
    gym_id = "mrenvs/TargetEnclosing-v0"
    with pytest.raises(ValueError, match="autoreset_mode must be"):
        gymnasium.make_vec(gym_id, num_envs=2, autoreset_mode="sometimes")
    for mode in ("SameStep", "disabled"):  # the residual faces restart rows inside a step only
        with pytest.raises(ValueError, match="NEXT_STEP only"):
            gymnasium.make_vec("mrenvs/TargetEnclosingResidual-v0", num_envs=2, autoreset_mode=mode)
    venv = gymnasium.make_vec(gym_id, num_envs=2, autoreset_mode="same_step", max_cycles=3)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    venv.reset(seed=0)
    for bad, err in [([True, False], TypeError), (np.array([1, 0]), TypeError),
                     (np.array([True]), ValueError), (np.array([False, False]), ValueError)]:
        with pytest.raises(err, match="reset_mask"):
            venv.reset(options={"reset_mask": bad})
    residual = gymnasium.make_vec("mrenvs/TargetEnclosingResidual-v0", num_envs=2)
    residual.reset(seed=0)
    with pytest.raises(ValueError, match="reset_mask"):
        residual.reset(options={"reset_mask": np.array([True, False])})
