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


# ---- manipulator consensus: the held input (quantizer and its statistics' reductions) ----
def _held_input_reference(quant, command, applied, bound):
    """The NumPy form of ``ManipulatorConsensus.before_period``'s held-input values."""
    from mrenvs.core.linalg import reduce_short_axis

    torque = quant(command) if quant is not None else command
    at_bound = np.abs(command) >= bound * (1 - 1e-12)
    return (torque, torque != applied, reduce_short_axis(np.add, torque**2, -1),
            reduce_short_axis(np.maximum, np.abs(torque), (1, 2)),
            reduce_short_axis(np.maximum, np.abs(command), (1, 2)),
            reduce_short_axis(np.logical_or, at_bound, (1, 2)))


def _awkward_commands(rng, envs: int, n: int, ladder: np.ndarray, bound: float) -> np.ndarray:
    """Commands on and next to the ladder's thresholds and levels, zeros of both signs,
    the bound, NaN and inf, beside uniform ones."""
    special = np.concatenate([ladder, np.nextafter(ladder, 0), np.nextafter(ladder, np.inf),
                              [0.0, -0.0, bound, bound * (1 - 1e-12), 1e300, np.inf, np.nan, 5e-324]])
    u = rng.uniform(-1.2 * bound, 1.2 * bound, (envs, n, 2))
    pick = rng.random(u.shape) < 0.4
    u[pick] = rng.choice(special, pick.sum()) * rng.choice([-1.0, 1.0], pick.sum())
    return u


@pytest.mark.parametrize("delta, eps", [(0.8, 0.1), (0.3, 0.01), (0.97, 1.0)])
@pytest.mark.parametrize("envs", [1, 70])
def test_manipulator_consensus_held_input_is_the_numpy_one_bit_for_bit(delta, eps, envs):
    from mrenvs.network.quantizers import HysteresisQuantizer
    from mrenvs.tasks.manipulator_consensus_held import held_input

    class Task:  # what held_input reads of the task
        pass

    rng = np.random.default_rng(int(delta * 100) + envs)
    n, bound = 4, 20.0
    plain, compiled = (HysteresisQuantizer((envs, n, 2), delta, eps) for _ in range(2))
    ladder = np.concatenate([plain.levels, plain.up, plain.down])
    task = Task()
    task.act_high, task.quant = np.array([bound, bound]), compiled
    applied = np.zeros((envs, n, 2))
    for step in range(60):
        # slow drifts (the ladder's hysteresis) and jumps, with the awkward values among them
        task.command = (_awkward_commands(rng, envs, n, ladder, bound) if step % 3 else
                        np.clip(task.command + rng.normal(0, 0.5, task.command.shape), -bound, bound)
                        if step else rng.uniform(-bound, bound, (envs, n, 2)))
        task.command = np.where(np.isnan(task.command), 0.0, task.command) if step % 7 == 0 else task.command
        task.u = applied
        with np.errstate(all="ignore"):
            want = _held_input_reference(plain, task.command, applied, task.act_high)
            got = held_input(task)
        for g, w in zip(got, want):
            assert g.dtype == w.dtype and g.shape == w.shape
            np.testing.assert_array_equal(g, w)
            assert np.array_equal(np.signbit(g), np.signbit(w)) if g.dtype == float else True
        for name in ("m", "s", "output", "switches"):
            np.testing.assert_array_equal(getattr(compiled, name), getattr(plain, name))
        applied = want[0].copy()
        if step == 30:  # a reset of some rows, as an autoreset does
            rows = rng.random(envs) < 0.5
            plain.reset(rows)
            compiled.reset(rows)
    # without a quantizer: the command itself
    task.quant, task.u = None, applied
    want = _held_input_reference(None, task.command, applied, task.act_high)
    for g, w in zip(held_input(task), want):
        np.testing.assert_array_equal(g, w)


# ---- manipulator consensus: the PTH expert ----
@pytest.mark.parametrize("options", [{}, {"post_T": "hold"}, {"h": [2.0, 3.0, 4.0, 3.0] * 4,
                                                              "r_max": [50.0, 100.0] * 8}])
def test_manipulator_consensus_compiled_expert_equals_the_numpy_law(monkeypatch, options):
    """The compiled PTH law against :meth:`PrescribedTimeHInfExpert.torque` on an
    expert-driven episode with autoresets (the filter restarted on the reset rows), the
    filter states compared after every step; a NaN observation row gets a zero torque and
    keeps its filter, as in the NumPy form."""
    import copy

    from baselines import make_expert

    monkeypatch.setenv(ENV_VAR, "numba")
    envs = 16
    venv = gym.make_vec("mrenvs/ManipulatorConsensus-v0", num_envs=envs,
                        vectorization_mode="vector_entry_point", max_episode_steps=30)
    obs, _ = venv.reset(seed=2)
    policy = make_expert(venv, **options)
    core = policy.core
    assert core.backend == "numba"
    reset = np.zeros(envs, dtype=bool)
    for step in range(70):
        team = np.asarray(obs).reshape(envs, -1, core.layout.width)
        if step == 40:
            team = team.copy()
            team[3, 1, 0] = np.nan
        if reset.any():
            core.reset(np.flatnonzero(reset))
        plain = copy.deepcopy(core)
        with np.errstate(all="ignore"):
            want = plain.torque(team) / plain.scale
        got = core.act(team)
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12 * np.abs(want).max())
        np.testing.assert_allclose(core.beta_d, plain.beta_d, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(core.theta, plain.theta, rtol=1e-10, atol=1e-12)
        np.testing.assert_array_equal(core.fresh, plain.fresh)
        if step == 40:
            assert (got[3, 1] == 0).all()
        obs, _, term, trunc, _ = venv.step(got.reshape(envs, -1).astype(np.float32))
        reset = term | trunc


# ---- delayed_sync: the delayed messages ----
def _history(rng, envs: int, lockstep: bool):
    from mrenvs.network.delays import HistoryBuffer

    history = HistoryBuffer(envs, 3, 4, dt=0.01, max_delay=0.1)
    history.reset(np.arange(envs), rng.normal(size=(envs, 3, 4)))
    for _ in range(int(rng.integers(0, 25))):
        history.push(rng.normal(size=(envs, 3, 4)))
    if not lockstep:  # some rows restarted later: their histories are shorter
        rows = np.flatnonzero(rng.random(envs) < 0.5)
        history.reset(rows, rng.normal(size=(len(rows), 3, 4)))
        for _ in range(3):
            history.push(rng.normal(size=(envs, 3, 4)))
    return history


@pytest.mark.parametrize("lockstep", [True, False])
def test_delayed_sync_history_read_is_the_numpy_one_bit_for_bit(lockstep):
    from mrenvs.tasks.delayed_sync_kernels import read_history

    rng = np.random.default_rng(4 + lockstep)
    for envs in (1, 37):
        history = _history(rng, envs, lockstep)
        sources = np.array([2, 0, 1, 1])
        for delay in (rng.uniform(0, 0.1, (envs, 4)), np.full((envs, 4), 0.1), np.zeros((envs, 4)),
                      np.round(rng.uniform(0, 0.1, (envs, 4)), 2)):  # on the grid: weights 0
            np.testing.assert_array_equal(read_history(history, sources, delay), history.read(sources, delay))


@pytest.mark.parametrize("bad, message", [(-0.01, "negative or non-finite"),
                                          (np.nan, "negative or non-finite"),
                                          (0.5, "exceeds the history buffer")])
def test_delayed_sync_history_read_names_a_delay_out_of_range(bad, message):
    from mrenvs.network.delays import DelayError
    from mrenvs.tasks.delayed_sync_kernels import read_history

    history = _history(np.random.default_rng(0), 5, True)
    delay = np.full((5, 2), 0.05)
    delay[3, 1] = bad
    with pytest.raises(DelayError, match=message):
        read_history(history, np.array([0, 1]), delay)
