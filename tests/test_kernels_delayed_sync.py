"""delayed_sync's compiled period, observation and reward (numba) against the NumPy reference.

With ``MRENVS_KERNELS=numba`` and an ideal ring, the end of every control period is one
compiled call (:func:`mrenvs.tasks.delayed_sync_period.period`), the observation is formed
and saturated in one pass and the version-1 reward by one kernel. They do the reference's
operations in its order, with NumPy's own ``tan`` and the reference signal and delay laws
tabulated by NumPy, so everything is compared exactly: whole ``make_vec`` trajectories of
v1 (per-env delay scales, a masked reset, autoresets, every info and summary), one period
from states with NaN, inf, singular arms, joint speeds beyond the limit and frozen rows,
the fallback off the table, and the observation and reward kernels on special values.
Skipped when numba is not installed.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from mrenvs.core.failure_cost import capped_with_failure_cost
from mrenvs.network.delays import DelayError
from mrenvs.robots.kernels import ENV_VAR, numba_available

pytestmark = pytest.mark.skipif(not numba_available(),
                                reason="numba is not installed (pip install 'mrenvs[numba]'): the "
                                       "compiled delayed_sync period is not tested")

NUM_ENVS = 6


@pytest.fixture
def fused_calls(monkeypatch):
    """Counts of the compiled period's answers, ``{True: taken, False: declined}``."""
    from mrenvs.tasks import delayed_sync_period

    calls = {True: 0, False: 0}
    original = delayed_sync_period.period

    def counted(task):
        taken = original(task)
        calls[taken] += 1
        return taken

    monkeypatch.setattr(delayed_sync_period, "period", counted)
    return calls


def _same(a, b, where: str) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            _same(a[key], b[key], f"{where}/{key}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{k}]")
    elif isinstance(a, np.ndarray) and a.dtype != object:
        assert a.dtype == b.dtype, where
        np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert repr(a) == repr(b), where


def _run(monkeypatch, backend: str, kwargs: dict, steps: int) -> list:
    monkeypatch.setenv(ENV_VAR, backend)
    env = gym.make_vec("mrenvs/DelayedSync-v1", num_envs=NUM_ENVS, **kwargs)
    assert env.unwrapped.sim.task.compiled == (backend == "numba")
    rng = np.random.default_rng(8)
    record = [env.reset(seed=3)]
    for k in range(steps):
        record.append(env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)))
        if k == 5:  # out of lock-step from here on: the history's slots differ between envs
            record.append(env.reset(options={"reset_mask": np.arange(NUM_ENVS) % 3 == 0}))
    env.close()
    return record


@pytest.mark.parametrize("kwargs", [
    {"max_cycles": 11, "delay_scale": (1.0, 0.5, 2.0, 0.0, 1.5, 3.0)},
    {"max_cycles": 8, "action_repeat": 3, "substeps": 2, "n_agents": 4, "ring": "reverse"},
    {"max_cycles": 9, "filter_reading": "literal", "metric_window": 0.004, "torque_limit": 400.0},
    {"max_cycles": 10, "n_agents": 2, "estimate": "exact", "effort_weight": 0.5},
    {"max_cycles": 7, "n_agents": 7, "init_noise_deg": 0.0, "plant_scale": {"length": 1.1}},
    # a history ring of a few slots, wrapped around many times
    {"max_cycles": 24, "dt": 0.005, "delay_scale": (0.05, 0.02, 0.1, 0.05, 0.0, 0.08)},
])
def test_v1_trajectories_are_the_numpy_ones(monkeypatch, fused_calls, kwargs):
    """Observations, v1 rewards, terminations, truncations and infos (the summaries of the
    autoreset envs included), numba against NumPy; every period took the compiled path."""
    plain = _run(monkeypatch, "numpy", kwargs, 25)
    assert fused_calls == {True: 0, False: 0}
    compiled = _run(monkeypatch, "numba", kwargs, 25)
    assert fused_calls[True] == 25 * kwargs.get("action_repeat", 1) and fused_calls[False] == 0
    _same(plain, compiled, "record")
    assert any("episode_summary" in rec[-1] for rec in plain[1:] if isinstance(rec[-1], dict))


def _pair(monkeypatch, **kwargs):
    tasks = []
    for backend in ("numpy", "numba"):
        monkeypatch.setenv(ENV_VAR, backend)
        env = gym.make_vec("mrenvs/DelayedSync-v1", num_envs=9, **kwargs)
        env.reset(seed=2)
        tasks.append((env, env.unwrapped.sim.task))
    return tasks


STATE_NAMES = ("p", "ef", "jac", "x_ee", "e", "rf", "xd", "xd_dot", "xd_ddot", "nbr_e", "nbr_rf", "delay_now",
               "step_reward")


def _assert_tasks_equal(plain, compiled) -> None:
    for name in STATE_NAMES:
        np.testing.assert_array_equal(getattr(compiled, name), getattr(plain, name), err_msg=name)
    for name in plain.stats.names:
        np.testing.assert_array_equal(compiled.stats[name], plain.stats[name], err_msg=name)
    for name in ("data", "step"):
        np.testing.assert_array_equal(getattr(compiled.history, name), getattr(plain.history, name),
                                      err_msg=name)
    for name in ("points", "count", "ticks"):
        np.testing.assert_array_equal(getattr(compiled.trail, name), getattr(plain.trail, name), err_msg=name)
    for a, b in zip(compiled._signals(), plain._signals()):
        np.testing.assert_array_equal(a, b)
    with np.errstate(all="ignore"):
        m_plain, m_compiled = plain.metrics(), compiled.metrics()
        _same(m_plain, m_compiled, "metrics")
        np.testing.assert_array_equal(compiled.reward(), plain.reward())


def test_one_period_from_non_finite_singular_fast_and_frozen_states(monkeypatch, fused_calls):
    """One period's end from the same odd states on both paths: NaN, inf, a stretched
    (singular) arm, a joint beyond the speed limit, huge torques, two frozen rows, envs at
    different instants inside and before the metric window, on the trail's sampling tick."""
    (env_a, plain), (env_b, compiled) = _pair(monkeypatch, delay_scale=tuple(np.linspace(0.0, 2.0, 9)))
    rng = np.random.default_rng(4)
    s = rng.normal(0, 2, plain.x["s"].shape)
    s[1, 0, 0], s[2, 1, 4], s[3, 2, 1] = np.nan, np.inf, -np.inf
    s[4, 0, :3] = 0.0  # stretched: sigma_min(J) = 0
    s[5, 1, 3] = 1e4  # beyond the joint-speed limit
    p, ef, e_held = (rng.normal(size=plain.p.shape) for _ in range(3))
    u = rng.uniform(-25, 25, plain.u.shape)
    u[6, 0, 1] = 1e200  # its square overflows
    periods = np.array([1, 2, 40, 14_999, 15_001, 20_000, 24_000, 25_000, 7], dtype=np.int64)
    frozen = np.zeros(9, dtype=bool)
    frozen[[0, 7]] = True
    with np.errstate(all="ignore"):
        for task in (plain, compiled):
            task.x = {"s": s.copy()}
            task.p, task.ef, task.e_held, task.u = p.copy(), ef.copy(), e_held.copy(), u.copy()
            task.t = periods * task.dt
            task.trail.ticks[:] = task.trail.every - 1 - np.arange(9) % 2
            task.stats.freeze(frozen)
            task.after_period()
    assert fused_calls == {True: 1, False: 0}
    _assert_tasks_equal(plain, compiled)
    assert plain.stats["failed"][[2, 4, 5]].all() and not plain.stats["failed"][[0, 7]].any()
    env_a.close()
    env_b.close()


def test_an_instant_off_the_table_takes_the_numpy_period(monkeypatch, fused_calls):
    """Past the horizon's table (or off the grid of the periods) the compiled period declines
    before it changes anything, and the NumPy period gives the same result."""
    (env_a, plain), (env_b, compiled) = _pair(monkeypatch)
    for t in (compiled.horizon + 1.0, 0.0005, np.nan):
        with np.errstate(all="ignore"):
            for task in (plain, compiled):
                task.before_period()
                task.t = np.full(9, 0.25)
                task.t[3] = t
                if np.isnan(t):  # a delay read at no time: the reference names it
                    with pytest.raises(DelayError, match="non-finite delay"):
                        task.after_period()
                else:
                    task.after_period()
        if not np.isnan(t):
            _assert_tasks_equal(plain, compiled)
    assert fused_calls == {True: 0, False: 3}
    env_a.close()
    env_b.close()


def test_a_lossy_ring_takes_the_numpy_period(monkeypatch, fused_calls):
    plain = _run(monkeypatch, "numpy", {"max_cycles": 6, "message_loss": 0.4}, 8)
    compiled = _run(monkeypatch, "numba", {"max_cycles": 6, "message_loss": 0.4}, 8)
    _same(plain, compiled, "record")
    assert fused_calls[True] == 0 and fused_calls[False] == 8


SPECIAL = np.array([0.0, -0.0, 1.0, -3.5, 1e30, -1e30, np.inf, -np.inf, np.nan, 5e-324, 3.4e38, 1e39])


def test_the_saturated_observation_is_the_simulators(monkeypatch):
    """``DelayedSync.saturated_observation`` against ``finite_or_replaced`` then
    ``BatchedSim.observe``'s cast and clip, every special value in every field."""
    from mrenvs.core.validation import finite_or_replaced

    monkeypatch.setenv(ENV_VAR, "numba")
    env = gym.make_vec("mrenvs/DelayedSync-v1", num_envs=40)
    env.reset(seed=0)
    task, sim = env.unwrapped.sim.task, env.unwrapped.sim
    rng = np.random.default_rng(0)
    for name in ("x_ee", "e", "rf", "ef", "xd", "xd_dot", "xd_ddot"):
        setattr(task, name, rng.choice(SPECIAL, size=getattr(task, name).shape))
    task.x["s"][...] = rng.choice(SPECIAL, size=task.x["s"].shape)
    msg = rng.choice(SPECIAL, size=task.nbr_e.shape[:2] + (4,))
    task.nbr_e, task.nbr_rf = msg[..., :2], msg[..., 2:]
    low, high = sim._obs_bounds32
    with np.errstate(all="ignore"):
        task.observe()  # the buffer filled, then the reference of it
        reference = np.minimum(np.maximum(finite_or_replaced(task._obs.array.copy(), nan=0.0), low), high)
        got = task.saturated_observation(low, high)
        np.testing.assert_array_equal(got, reference)
        np.testing.assert_array_equal(sim.observe(), reference)
    assert got.dtype == np.float32 and np.isfinite(got).all() and (got == 0).any() and (got == high).any()
    assert task.saturated_observation(np.tile(low, (task.n_agents, 1)), high) is None
    env.close()


def test_the_v1_reward_is_capped_with_failure_cost():
    """:func:`reward_v1_kernel` against :func:`capped_with_failure_cost` on special rewards,
    failed and surviving envs, times before, at and past the horizon."""
    from mrenvs.tasks.delayed_sync_period import reward_v1_kernel

    rng = np.random.default_rng(1)
    reward = -np.abs(rng.choice(SPECIAL, size=(60, 3))) * rng.choice([1.0, -1.0], size=(60, 3))
    failed = rng.random(60) < 0.5
    t = rng.integers(0, 40, 60) * 0.01
    for bound in (0.3, 1e6):
        reference = capped_with_failure_cost(reward, failed, t, 0.01, 25, bound)
        out = np.empty_like(reward)
        reward_v1_kernel(reward, failed, t, 0.01, 25, bound, out)
        np.testing.assert_array_equal(out, reference)


@pytest.mark.parametrize("lead", [(), (3,), (4, 3), (4, 1), (1, 3)])
@pytest.mark.parametrize("friction", [True, False])
@pytest.mark.parametrize("substeps", [1, 2])
def test_three_link_rk4_with_parameters_shared_per_arm_and_per_row(lead, friction, substeps):
    """``integrate_held`` of three links without gravity (the vectorised stages, each row
    reading its parameters from a table of the arms) against the NumPy RK4, bit for bit,
    for parameters shared by every row, one per agent, one per env and agent, and ones
    that broadcast along an axis of the batch."""
    from mrenvs.core.integrator import integrate
    from mrenvs.robots.arm import PlanarArm

    rng = np.random.default_rng(len(lead) + 7 * friction)
    arms = [PlanarArm(inertia=rng.uniform(0.7, 2.0, lead + (3,)),
                      coupling=np.triu(rng.uniform(0.1, 0.4, lead + (3, 3)), 1),
                      link_lengths=rng.uniform(0.5, 1.0, 3),
                      friction=rng.uniform(0.1, 0.3, lead + (3,)) if friction else None, backend=backend)
            for backend in ("numpy", "numba")]
    for arm in arms:  # the same parameters (those drawn for the first)
        arm.a, arm.b, arm.fd = arms[0].a, arms[0].b, arms[0].fd
    plain, compiled = arms
    for batch in [(4, 3), (70, 4, 3)]:
        state = rng.uniform(-np.pi, np.pi, batch + (6,))
        tau = rng.uniform(-5, 5, batch + (3,))
        reference = integrate(lambda t, x: {"s": plain.derivative(x["s"], tau)}, 0.0, {"s": state}, 0.01,
                              substeps)["s"]
        np.testing.assert_array_equal(compiled.integrate_held(state, tau, 0.01, substeps), reference)
