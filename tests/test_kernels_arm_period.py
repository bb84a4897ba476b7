"""The compiled control period of the arm tasks (numba) against the NumPy reference.

With ``MRENVS_KERNELS=numba`` each RK4 stage of a control period is one compiled call
(:meth:`mrenvs.robots.arm.PlanarArm.integrate_held` for delayed_sync,
:mod:`mrenvs.tasks.manipulator_consensus_kernels` for manipulator consensus: plant, leader
differentiator and observer over the graph held in each env). They do the reference's
operations in its order, after NumPy's own ``tan``, so the results are compared exactly:
the integrator on random arms, then whole trajectories through ``gymnasium.make_vec`` and
the PettingZoo parallel API with random starts, autoresets (truncation and a masked reset
that puts the envs out of lock-step, so the graphs in force differ between envs), every
info and every episode summary. Skipped when numba is not installed.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import mrenvs
from mrenvs.core.integrator import integrate
from mrenvs.robots.arm import PlanarArm
from mrenvs.robots.kernels import ENV_VAR, numba_available

pytestmark = pytest.mark.skipif(not numba_available(),
                                reason="numba is not installed (pip install 'mrenvs[numba]'): the "
                                       "compiled arm period is not tested")

RNG = np.random.default_rng(11)


def _arm(n: int, gravity: bool, friction: bool, agents: int | None, backend: str) -> PlanarArm:
    rng = np.random.default_rng(10 * n + 2 * gravity + friction)
    lead = () if agents is None else (agents,)
    return PlanarArm(inertia=rng.uniform(0.7, 2.0, lead + (n,)),
                     coupling=np.triu(rng.uniform(0.1, 0.4, lead + (n, n)), 1),
                     link_lengths=rng.uniform(0.5, 1.0, n),
                     gravity=rng.uniform(0.2, 1.0, lead + (n,)) if gravity else None,
                     friction=rng.uniform(0.1, 0.3, lead + (n,)) if friction else None,
                     backend=backend)


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("gravity", [True, False])
@pytest.mark.parametrize("friction", [True, False])
@pytest.mark.parametrize("substeps", [1, 3])
def test_integrate_held_is_the_numpy_rk4_bit_for_bit(n, gravity, friction, substeps):
    plain, compiled = (_arm(n, gravity, friction, 3, b) for b in ("numpy", "numba"))
    for lead in [(1, 3), (5, 3), (70, 3)]:
        state = RNG.uniform(-np.pi, np.pi, lead + (2 * n,))
        tau = RNG.uniform(-5, 5, lead + (n,))
        reference = integrate(lambda t, x: {"s": plain.derivative(x["s"], tau)}, 0.0, {"s": state}, 0.01,
                              substeps)["s"]
        before = state.copy()
        np.testing.assert_array_equal(compiled.integrate_held(state, tau, 0.01, substeps), reference)
        np.testing.assert_array_equal(plain.integrate_held(state, tau, 0.01, substeps), reference)
        np.testing.assert_array_equal(state, before)  # the input is not written


def _flat(d: dict, prefix: str = ""):
    for key, value in d.items():
        if isinstance(value, dict):
            yield from _flat(value, f"{prefix}{key}/")
        else:
            yield prefix + key, value


def _assert_same(a, b, where: str) -> None:
    if isinstance(a, dict):
        fa, fb = dict(_flat(a)), dict(_flat(b))
        assert fa.keys() == fb.keys(), where
        for key in fa:
            _assert_same(fa[key], fb[key], f"{where}/{key}")
    elif isinstance(a, np.ndarray) and a.dtype != object:
        np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert repr(a) == repr(b), where  # summaries: lists, floats, None (NaN reprs alike)


def _vector_run(monkeypatch, backend: str, env_id: str, kwargs: dict, steps: int, num_envs: int = 6):
    monkeypatch.setenv(ENV_VAR, backend)
    env = gym.make_vec(env_id, num_envs=num_envs, **kwargs)
    task = env.unwrapped.sim.task
    assert getattr(task, "plant", getattr(task, "arm", None)).backend == backend
    rng = np.random.default_rng(5)
    record = [env.reset(seed=9)]
    for k in range(steps):
        action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        record.append(env.step(action))
        if k == 7:  # reset half the envs: from here on they are out of lock-step
            mask = np.arange(num_envs) % 2 == 0
            record.append(env.reset(options={"reset_mask": mask}))
    env.close()
    return record


CASES = [
    ("mrenvs/ManipulatorConsensus-v0", {"max_cycles": 12, "switching_period": 0.005}),
    ("mrenvs/ManipulatorConsensus-v0", {"max_cycles": 9, "observer": "exact", "disturbance": False,
                                        "substeps": 2, "action_repeat": 2}),
    ("mrenvs/ManipulatorConsensus-v0", {"max_cycles": 10, "quantizer": False, "gravity": False,
                                        "post_T": "hold", "action_repeat": 3, "switching_period": 0.004}),
    ("mrenvs/ManipulatorConsensus-v0", {"max_cycles": 11, "message_loss": 0.3,
                                        "message_channel": {"delay": 2}}),
    ("mrenvs/DelayedSync-v0", {"max_cycles": 12}),
    ("mrenvs/DelayedSync-v0", {"max_cycles": 10, "message_loss": 0.3}),
    ("mrenvs/DelayedSync-v0", {"max_cycles": 7, "substeps": 2, "action_repeat": 3}),
]


@pytest.mark.parametrize("env_id,kwargs", CASES)
def test_vector_trajectories_are_the_numpy_ones(monkeypatch, env_id, kwargs):
    """Observations, rewards, terminations, truncations and infos (episode summaries of the
    autoreset envs included) of ``make_vec`` with random starts, numba against NumPy."""
    plain = _vector_run(monkeypatch, "numpy", env_id, kwargs, 30)
    compiled = _vector_run(monkeypatch, "numba", env_id, kwargs, 30)
    assert len(plain) == len(compiled)
    for k, (a, b) in enumerate(zip(plain, compiled)):
        for part, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"record {k} part {part}")
    summaries = [x for rec in plain for x in rec if isinstance(x, dict)]
    assert any("episode_summary" in info for info in summaries), \
        "no episode ended: the autoreset path is not covered"


@pytest.mark.parametrize("task", ["manipulator_consensus", "delayed_sync"])
def test_parallel_env_trajectory_is_the_numpy_one(monkeypatch, task):
    """One env through the PettingZoo parallel API (the small-batch path of the reference)."""
    runs = []
    for backend in ("numpy", "numba"):
        monkeypatch.setenv(ENV_VAR, backend)
        env = mrenvs.parallel_env(task, max_cycles=15)
        rng = np.random.default_rng(2)
        record = [env.reset(seed=4)]
        for _ in range(40):
            if not env.agents:
                record.append(env.reset())
            actions = {a: rng.uniform(-1, 1, env.action_space(a).shape).astype(np.float32)
                       for a in env.agents}
            record.append(env.step(actions))
        runs.append(record)
    for k, (a, b) in enumerate(zip(*runs)):
        for part, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"record {k} part {part}")


def test_manipulator_consensus_period_with_envs_on_different_graphs(monkeypatch):
    """One control period from random states at random times (every env its own graph and
    ``r_bar``), the compiled stages against the reference RK4 of ``derivative``."""
    monkeypatch.setenv(ENV_VAR, "numba")
    env = gym.make_vec("mrenvs/ManipulatorConsensus-v0", num_envs=33, switching_period=0.5)
    task = env.unwrapped.sim.task
    env.reset(seed=1)
    rng = np.random.default_rng(3)
    for substeps in (1, 2):
        task.t = rng.choice([0.0, 0.2, 0.499, 0.5, 0.7, 1.3, 2.0, 7.1], task.num_envs)
        x = {key: rng.normal(0, 2, value.shape) for key, value in task.x.items()}
        # non-finite states: the reference's disagreements are NaN for the whole env
        x["x_hat"][1, 0, 1], x["z_a"][2, 0] = np.nan, np.inf
        x["q"][3, 2, 0], x["a_hat"][4, 3, 1] = np.nan, -np.inf
        task.command[:] = rng.uniform(-2000, 2000, task.command.shape)
        task.before_period()
        assert len(np.unique(task.held.graph)) > 1
        with np.errstate(all="ignore"):
            reference = integrate(task.derivative, task.t, x, task.dt, substeps)
            compiled = task.integrate_period(x, substeps, False)
        assert compiled.keys() == reference.keys()
        for key in reference:
            np.testing.assert_array_equal(compiled[key], reference[key], err_msg=key)
    env.close()


def _task(monkeypatch, backend: str, num_envs: int, **kwargs):
    monkeypatch.setenv(ENV_VAR, backend)
    env = gym.make_vec("mrenvs/ManipulatorConsensus-v0", num_envs=num_envs, **kwargs)
    env.reset(seed=1)
    return env, env.unwrapped.sim.task


@pytest.mark.parametrize("observer", ["prescribed_time", "exact"])
def test_manipulator_consensus_sample_with_non_finite_and_fast_states(monkeypatch, observer):
    """The sample instant (errors, funnel margins, blow-up flags and every reduction the
    statistics and the reward take), compiled against NumPy on states with NaN, inf and
    velocities beyond the blow-up speed, envs on different graphs and funnel pieces."""
    (env_a, plain), (env_b, compiled) = (_task(monkeypatch, b, 40, observer=observer, switching_period=0.5)
                                         for b in ("numpy", "numba"))
    assert (plain.compiled, compiled.compiled) == (False, True)
    rng = np.random.default_rng(8)
    t = rng.choice([0.0, 0.3, 0.5, 1.0, 1.7, 2.2, 5.0, 12.0], plain.num_envs)
    x = {key: rng.normal(0, 3, value.shape) for key, value in plain.x.items()}
    x["q"][1, 2, 0], x["dq"][2, 0, 1], x["q"][3, 1, 1] = np.nan, np.inf, -np.inf
    x["dq"][4, 3, 0] = 2e4  # beyond the blow-up speed
    x["q"][5] = 0.0  # on the funnel's edge or at zero error
    for task in (plain, compiled):
        task.t = t.copy()
        task.x = {key: value.copy() for key, value in x.items()}
    with np.errstate(all="ignore"):
        s_plain, s_compiled = plain._measure(None), compiled._measure(None)
    for name in ("e", "ev", "ex", "margin", "outside", "x_hat", "a_hat", "eta_l", "deta_u", "A", "b"):
        np.testing.assert_array_equal(getattr(s_compiled, name), getattr(s_plain, name), err_msg=name)
    r_plain, r_compiled = plain._reduced, compiled._reduced
    for name in ("funnel_violations", "min_funnel_margin", "observer_acc_error_sq", "blow_up", "e_sq",
                 "ev_sq", "ex_sq", "abs_e"):
        np.testing.assert_array_equal(getattr(r_compiled, name), getattr(r_plain, name), err_msg=name)
    assert r_plain.blow_up[[1, 2, 3, 4]].all() and not r_plain.blow_up[5]
    with np.errstate(all="ignore"):
        np.testing.assert_array_equal(r_compiled.outside_any, np.logical_or.reduce(s_plain.outside, -1))
        np.testing.assert_array_equal(r_compiled.ex_sq_sum, s_plain.ex[..., 0] ** 2 + s_plain.ex[..., 1] ** 2)
        np.testing.assert_array_equal(r_compiled.ev_sq_sum, s_plain.ev[..., 0] ** 2 + s_plain.ev[..., 1] ** 2)
    for name in plain.stats.names:
        np.testing.assert_array_equal(compiled.stats[name], plain.stats[name], err_msg=name)
    with np.errstate(all="ignore"):
        m_plain, m_compiled = plain.metrics(), compiled.metrics()
    assert list(m_compiled) == list(m_plain)
    for name in m_plain:
        np.testing.assert_array_equal(m_compiled[name], m_plain[name], err_msg=name)
    env_a.close()
    env_b.close()


def test_delayed_sync_measurement_and_signals_with_non_finite_and_singular_states(monkeypatch):
    """The measurement (Jacobian, end-effectors, errors, filter output) and the error signals
    of the statistics, compiled against NumPy, on random states with NaN, inf, a stretched
    (singular) arm and a joint speed beyond the limit; the failure statistics included."""
    tasks = []
    for backend in ("numpy", "numba"):
        monkeypatch.setenv(ENV_VAR, backend)
        env = gym.make_vec("mrenvs/DelayedSync-v0", num_envs=9)
        env.reset(seed=2)
        tasks.append((env, env.unwrapped.sim.task))
    (env_a, plain), (env_b, compiled) = tasks
    assert (plain.compiled, compiled.compiled) == (False, True)
    rng = np.random.default_rng(4)
    s = rng.normal(0, 2, plain.x["s"].shape)
    s[1, 0, 0], s[2, 1, 4], s[3, 2, 1] = np.nan, np.inf, -np.inf
    s[4, 0, :3] = 0.0  # stretched: sigma_min(J) = 0
    s[5, 1, 3] = 1e4  # beyond the joint-speed limit
    p, ef = rng.normal(size=plain.p.shape), rng.normal(size=plain.ef.shape)
    with np.errstate(all="ignore"):
        for task in (plain, compiled):
            task.x = {"s": s.copy()}
            task.p, task.ef = p.copy(), ef.copy()
            task.t = task.t + 0.37
            task._measure()
            task._receive()
            task._update_stats(None)
    for name in ("jac", "x_ee", "e", "rf", "xd", "nbr_e"):
        np.testing.assert_array_equal(getattr(compiled, name), getattr(plain, name), err_msg=name)
    for a, b in zip(compiled._signals(), plain._signals()):
        np.testing.assert_array_equal(a, b)
    for name in plain.stats.names:
        np.testing.assert_array_equal(compiled.stats[name], plain.stats[name], err_msg=name)
    assert plain.stats["failed"][[2, 4, 5]].all()  # inf speed, singular, too fast
    with np.errstate(all="ignore"):
        m_plain, m_compiled = plain.metrics(), compiled.metrics()
    for name in m_plain:
        np.testing.assert_array_equal(m_compiled[name], m_plain[name], err_msg=name)
    env_a.close()
    env_b.close()
