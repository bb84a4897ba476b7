"""The compiled pieces of the arm tasks' env step and expert (numba) against their NumPy forms.

* delayed_sync's expert under ``MRENVS_KERNELS=numba`` (:mod:`baselines.delayed_sync_kernels`)
  against its plain form (``reference_torques``, the matrices formed) and its planes form
  (``torques``): equal to rounding (libm's cosines), on observations met in episodes, with
  each option, per-env options, float32 and float64 observations, and a row of the batch
  equal to the same observation alone, bit for bit.

Skipped when numba is not installed.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from mrenvs.robots.kernels import ENV_VAR, numba_available

pytestmark = pytest.mark.skipif(not numba_available(),
                                reason="numba is not installed (pip install 'mrenvs[numba]'): the "
                                       "compiled arm step is not tested")


def _episode_observations(num_envs: int, steps: int, seed: int) -> tuple[np.ndarray, object]:
    """Observations ``(steps, E, N, width)`` float32 of an expert-driven vector episode."""
    from baselines import make_expert

    venv = gym.make_vec("mrenvs/DelayedSync-v1", num_envs=num_envs, vectorization_mode="vector_entry_point",
                        init_noise_deg=20.0)
    obs, _ = venv.reset(seed=seed)
    policy = make_expert(venv)
    seen = []
    for _ in range(steps):
        obs, *_ = venv.step(policy.act(obs))
        seen.append(np.asarray(obs).reshape(num_envs, -1, policy.core.obs_layout.width))
    return np.stack(seen), policy


@pytest.mark.parametrize("options", [{}, {"subtask": False}, {"synchronization": False},
                                     {"filter_reading": "literal"}, {"robust": False},
                                     {"subtask": [True, False] * 4, "synchronization": [False, True] * 4}])
def test_delayed_sync_compiled_expert_equals_the_numpy_forms(monkeypatch, options):
    from baselines.delayed_sync import DelayedSyncExpert

    monkeypatch.setenv(ENV_VAR, "numba")
    observations, policy = _episode_observations(8, 40, seed=3)
    public = policy.face.public
    compiled = DelayedSyncExpert(public, num_envs=8, **options)
    monkeypatch.setenv(ENV_VAR, "numpy")
    plain = DelayedSyncExpert(public, num_envs=8, **options)
    assert (compiled.backend, plain.backend) == ("numba", "numpy")
    for obs in observations[::7]:
        got = compiled.act(obs)
        assert got.shape == obs.shape[:2] + (3,) and got.dtype == np.float64
        reference = plain.reference_torques(obs) / plain.scale
        np.testing.assert_allclose(got, reference, rtol=1e-10, atol=1e-12 * np.abs(reference).max())
        np.testing.assert_allclose(got, plain.act(obs), rtol=1e-10, atol=1e-12 * np.abs(reference).max())
        np.testing.assert_array_equal(got, compiled.act(obs.astype(np.float64)))  # the same values
        # a row never depends on the batch (one observation against the per-env options)
        np.testing.assert_array_equal(compiled.act(obs[5:6])[5], got[5])


def test_delayed_sync_compiled_expert_keeps_non_finite_inputs_non_finite(monkeypatch):
    from baselines.delayed_sync import DelayedSyncExpert

    monkeypatch.setenv(ENV_VAR, "numba")
    observations, policy = _episode_observations(4, 3, seed=0)
    compiled = DelayedSyncExpert(policy.face.public, num_envs=4)
    obs = observations[-1].copy()
    obs[1, 0, 0] = np.nan  # a NaN joint angle: that arm's torques are NaN, the others finite
    got = compiled.act(obs)
    assert np.isnan(got[1, 0]).all() and np.isfinite(np.delete(got.reshape(-1, 3), 3, axis=0)).all()
