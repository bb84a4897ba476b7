"""The compiled dislodging step (``MRENVS_KERNELS=numba``) against the NumPy reference.

:mod:`mrenvs.tasks._numba_dislodging` claims the same bits as the NumPy step: the same
floating-point operations in the same order, NumPy's own ``tan``/``arctan2``/``exp``
between or ahead of the kernels. Each test runs the two backends side by side on the same
seeds and actions, through the vector env a user makes (random starts, autoresets, the
flat vector infos with their episode summaries) and through the PettingZoo face, and
compares everything exactly: observations, rewards, terminations, truncations, every
info key and the raw state. Random actions end most episodes by a failure within a few
hundred steps, so the runs cover failures of every kind and many autoresets.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba")

import gymnasium  # noqa: E402

import mrenvs  # noqa: E402,F401
from mrenvs.robots.kernels import ENV_VAR  # noqa: E402


def _make(monkeypatch, backend: str, num_envs: int, **config):
    monkeypatch.setenv(ENV_VAR, backend)
    env = gymnasium.make_vec("mrenvs/Dislodging-v0", num_envs=num_envs,
                             vectorization_mode="vector_entry_point", **config)
    monkeypatch.delenv(ENV_VAR)
    return env


def _task(env):
    return env.unwrapped.sim.task if hasattr(env.unwrapped, "sim") else env.sim.task


def _assert_same(a, b, where: str) -> None:
    """Exact equality of nested infos (arrays bit for bit, NaN equal to NaN)."""
    if isinstance(a, (tuple, list)):
        assert type(a) is type(b) and len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"{where}[{k}]")
    elif isinstance(a, dict):
        assert list(a) == list(b), where  # the same keys in the same order
        for key in a:
            _assert_same(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, np.ndarray) and a.dtype != object:
        np.testing.assert_array_equal(a, b, err_msg=where, strict=True)
    elif isinstance(a, np.ndarray):
        assert a.shape == b.shape, where
        for k, (x, y) in enumerate(zip(a.tolist(), b.tolist())):
            _assert_same(x, y, f"{where}[{k}]")
    elif isinstance(a, float) and np.isnan(a):
        assert isinstance(b, float) and np.isnan(b), where
    else:
        assert a == b and type(a) is type(b), (where, a, b)


CONFIGS = [
    pytest.param({}, id="default"),
    pytest.param({"example": 2}, id="example2"),
    pytest.param({"case": ("I", "random", "III"), "grace_time": 0.0}, id="mixed-starts-no-grace"),
    pytest.param({"enemy": "weave", "torque_limit": None}, id="weave-unlimited"),
    pytest.param({"enemy": "agent", "substeps": 3}, id="agent-enemy"),
    pytest.param({"max_cycles": 40, "action_repeat": 2}, id="repeat-truncated"),
    pytest.param({"torque_limit": 500}, id="integer-torque-limit"),  # (a setting of its own kind)
    pytest.param({"comm_weight": 0.5, "effort_weight": 0.1}, id="comm-weight"),
    pytest.param({"comm_weight": 0.5, "reward_version": 1}, id="reward-v1"),
    pytest.param({"reward_version": 1, "torque_limit": None, "max_cycles": 150}, id="reward-v1-unlimited"),
    pytest.param({"message_loss": 0.3, "obs_noise": {"e_v": 0.01}}, id="lossy-channels"),
]


@pytest.mark.parametrize("config", CONFIGS)
def test_vector_env_numba_equals_numpy(monkeypatch, config):
    """Random starts, random actions, autoresets: every output of every step the same bits."""
    n, steps = 64, 300
    envs = [_make(monkeypatch, backend, n, **config) for backend in ("numpy", "numba")]
    assert [_task(e).backend for e in envs] == ["numpy", "numba"]
    assert _task(envs[1])._compiled
    rng = np.random.default_rng(3)
    outs = [e.reset(seed=11) for e in envs]
    _assert_same(outs[0], outs[1], "reset")
    ended = 0
    for step in range(steps):
        action = rng.uniform(-1, 1, envs[0].action_space.shape)
        outs = [e.step(action) for e in envs]
        for k, name in enumerate(("obs", "reward", "terminated", "truncated", "infos")):
            _assert_same(outs[0][k], outs[1][k], f"step {step} {name}")
        ended += int(np.sum(outs[0][2] | outs[0][3]))
    tasks = [_task(e) for e in envs]
    for name in ("robot", "enemy"):
        np.testing.assert_array_equal(tasks[0].x[name], tasks[1].x[name], strict=True)
    for name in tasks[0].stats.names:
        np.testing.assert_array_equal(tasks[0].stats[name], tasks[1].stats[name], strict=True)
    assert ended > n  # many episodes ended (and were summarised) on the way
    for e in envs:
        e.close()


def test_failure_reasons_are_covered(monkeypatch):
    """Failures of both reachable kinds (the funnel, and the envelope of a blow-up without a
    torque limit), summarised alike by the two backends. (The half plane lies outside the
    funnel, ``B_omega <= 1 < pi/2``, and a non-finite state leaves the envelope first.)"""
    envs = [_make(monkeypatch, backend, 128, torque_limit=None)
            for backend in ("numpy", "numba")]
    rng = np.random.default_rng(5)
    for e in envs:
        e.reset(seed=2)
    reasons: set = set()
    for step in range(100):
        action = rng.uniform(-1, 1, envs[0].action_space.shape)
        with np.errstate(over="ignore", invalid="ignore"):  # the blow-ups the envelope stops
            outs = [e.step(action) for e in envs]
        _assert_same(outs[0], outs[1], f"step {step}")
        summary = outs[0][4].get("episode_summary")
        if summary is not None:
            reasons |= {r for r in summary["failure_reason"].tolist() if r is not None}
    assert reasons == {"funnel", "envelope"}, reasons


def test_rows_do_not_depend_on_the_batch(monkeypatch):
    """A row of a compiled batch is the same env alone (the same seed, the same actions)."""
    batch = _make(monkeypatch, "numba", 5)
    single = _make(monkeypatch, "numba", 1)
    batch.reset(seed=[4, 9, 13, 21, 30])
    single.reset(seed=13)
    rng = np.random.default_rng(1)
    for _ in range(50):
        action = rng.uniform(-1, 1, batch.action_space.shape)
        obs_b = batch.step(action)[0]
        obs_s = single.step(action[2:3])[0]
        np.testing.assert_array_equal(obs_b[2:3], obs_s)


def test_disturbed_radius_stays_on_numpy(monkeypatch):
    """The disturbed wheel radius (per-env gains) is not compiled: the step says so."""
    env = _make(monkeypatch, "numba", 4, wheel_radius_disturbance=True)
    task = _task(env)
    assert task.backend == "numba" and not task._compiled
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape))


def test_copies_continue_bit_for_bit(monkeypatch):
    """A deep copy of a compiled env continues exactly like the original."""
    import copy

    env = _make(monkeypatch, "numba", 8)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(20):
        env.step(rng.uniform(-1, 1, env.action_space.shape))
    twin = copy.deepcopy(env)
    for _ in range(30):
        action = rng.uniform(-1, 1, env.action_space.shape)
        _assert_same(env.step(action)[:4], twin.step(action)[:4], "copy")


def test_parallel_env_numba_equals_numpy(monkeypatch):
    """The PettingZoo face (one env, the per-env summary dicts) gives the same bits too."""
    from mrenvs import dislodging_v0

    envs = []
    for backend in ("numpy", "numba"):
        monkeypatch.setenv(ENV_VAR, backend)
        envs.append(dislodging_v0.parallel_env(enemy="agent"))
    monkeypatch.delenv(ENV_VAR)
    rng = np.random.default_rng(8)
    summaries = 0
    for episode in range(3):
        outs = [e.reset(seed=episode) for e in envs]
        _assert_same(outs[0], outs[1], f"reset {episode}")
        for step in range(400):
            action = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in envs[0].agents}
            outs = [e.step(action) for e in envs]
            _assert_same(outs[0], outs[1], f"episode {episode} step {step}")
            if not envs[0].agents:
                summaries += "episode_summary" in outs[0][4]["pursuer_0"]
                break
    assert summaries == 3


def test_drawn_starts_are_the_references(monkeypatch):
    """The compiled random starts (the PCG64 bit generators' ctypes interface) are
    ``random_initial_states``' (each generator's ``random(5)``, mapped), written to the
    rows asked for, and leave every generator where the reference leaves it; other bit
    generators are left to the reference (nothing drawn)."""
    from mrenvs.tasks.dislodging_scenario import random_initial_states

    env = _make(monkeypatch, "numba", 64)
    task = _task(env)
    rows = np.arange(3, 64, 2)
    for round_ in range(3):  # the generators advance from draw to draw
        drawn = [np.random.default_rng(s) for s in range(len(rows))]
        plain = [np.random.default_rng(s) for s in range(len(rows))]
        for _ in range(round_):
            for g in drawn + plain:
                g.random(5)
        before = task.x["robot"].copy()
        assert task._compiled.drawn_starts(task, rows, drawn)
        expected = before.copy()
        expected[rows] = random_initial_states(plain, task._enemy_start)
        np.testing.assert_array_equal(task.x["robot"], expected, strict=True)
        assert [g.random() for g in drawn] == [g.random() for g in plain]
    others = [np.random.Generator(np.random.Philox(s)) for s in range(len(rows))]
    assert not task._compiled.drawn_starts(task, rows, others)
    assert [g.random() for g in others] == [np.random.Generator(np.random.Philox(s)).random()
                                           for s in range(len(rows))]


@pytest.mark.parametrize("config", [{}, {"enemy": "agent"}], ids=["pursuer", "two-agents"])
def test_saturated_observation_is_the_simulators(monkeypatch, config):
    """The observation the compiled step forms in one pass (``Task.saturated_observation``)
    is what ``BatchedSim.observe`` makes of the task's ``observe``, also where the record holds
    NaN, infinities and values beyond float32 or beyond the bounds."""
    env = _make(monkeypatch, "numba", 16, **config)
    env.reset(seed=1)
    sim, task = env.sim, _task(env)
    for _ in range(5):
        env.step(np.random.default_rng(0).uniform(-1, 1, env.action_space.shape))
    obs_rows = task._record[:task.obs_low.shape[-1]]
    obs_rows[0, :4] = [np.nan, np.inf, -np.inf, 1e300]
    obs_rows[1, :3] = [-1e300, 1e3, -1e3]
    obs_rows[2, 5] = np.float32(np.pi) + 1e-9
    low, high = sim._obs_bounds32
    fast = task.saturated_observation(low, high)
    assert fast.dtype == np.float32 and fast.flags.c_contiguous
    reference = np.minimum(np.maximum(task.observe().astype(np.float32), low), high)
    np.testing.assert_array_equal(fast, reference, strict=True)
    np.testing.assert_array_equal(sim.observe(), reference, strict=True)


def test_step_infos_are_not_overwritten(monkeypatch):
    """The per-step metrics reach the infos without a copy (``fresh_metrics``): the infos of
    one step keep their values after the next."""
    env = _make(monkeypatch, "numba", 8)
    env.reset(seed=0)
    rng = np.random.default_rng(2)
    first = env.step(rng.uniform(-1, 1, env.action_space.shape))[4]
    kept = {k: v.copy() for k, v in first.items() if isinstance(v, np.ndarray)}
    env.step(rng.uniform(-1, 1, env.action_space.shape))
    for key, value in kept.items():
        np.testing.assert_array_equal(first[key], value, err_msg=key)


def test_summary_blocks_merge_as_the_columns(monkeypatch):
    """The compiled summary's numeric blocks (``ColumnBlocks``) merge into the vector info
    exactly as the same columns as a plain table, also with a column added after them (the
    message channel's counts are)."""
    from mrenvs.core.columns import ColumnBlocks, add_summary_columns

    env = _make(monkeypatch, "numba", 64)
    env.reset(seed=4)
    rng = np.random.default_rng(4)
    task, checked = _task(env), 0
    for _ in range(120):
        env.step(rng.uniform(-1, 1, env.action_space.shape))
        ids = np.flatnonzero(task.failed)
        if not len(ids):
            continue
        table = task.summary_columns(ids)
        assert isinstance(table, ColumnBlocks)
        for extra in ({}, {"messages_lost": np.arange(len(ids))}):
            blocks = ColumnBlocks({**table, **extra}, table.blocks)
            _assert_same(add_summary_columns({}, "s", blocks, ids, 64),
                         add_summary_columns({}, "s", dict(blocks), ids, 64), "summary")
        checked += 1
    assert checked > 50


def test_drawn_starts_follow_the_generators(monkeypatch):
    """The compiled starts keep each env's bit-generator state address: a reset with a new
    seed (new generators) draws from those, and a copy draws from its own generators, never
    from the original's."""
    import copy

    envs = [_make(monkeypatch, backend, 16) for backend in ("numpy", "numba")]
    rng = np.random.default_rng(6)
    for seed in (1, 2):
        _assert_same(*(e.reset(seed=seed) for e in envs), f"reset {seed}")
        for step in range(60):
            action = rng.uniform(-1, 1, envs[0].action_space.shape)
            _assert_same(*(e.step(action) for e in envs), f"seed {seed} step {step}")
    original = envs[1]
    states = [g.bit_generator.state for g in original.sim.rngs]
    twin = copy.deepcopy(original)
    for _ in range(60):  # autoresets of the twin draw starts
        twin.step(rng.uniform(-1, 1, twin.action_space.shape))
    assert [g.bit_generator.state for g in original.sim.rngs] == states
    assert [g.bit_generator.state for g in twin.sim.rngs] != states


# ---- the expert: the paper's law compiled ----
@pytest.mark.parametrize("options", [{}, {"alpha_dot": "zero", "project_phi4": False, "adapt_substeps": 3},
                                     {"gains": 2, "event_triggered": False}])
def test_compiled_expert_law_equals_the_numpy_law(monkeypatch, options):
    """The compiled law (:mod:`baselines.dislodging_kernels`) against
    :meth:`DislodgingExpert.control` on an expert-driven episode with random starts and
    autoresets: ``Omega``, the adaptive estimates, the previous virtual controls and the
    barrier flags bit for bit after every sample, the actions too; a row of NaN and a row
    of infinities in the observation travel as in NumPy."""
    import copy

    from baselines import make_expert

    monkeypatch.setenv(ENV_VAR, "numba")
    envs = 24
    venv = gymnasium.make_vec("mrenvs/Dislodging-v1", num_envs=envs, vectorization_mode="vector_entry_point",
                              max_cycles=60)
    obs, _ = venv.reset(seed=5)
    policy = make_expert(venv, **options)
    core = policy.core if hasattr(policy, "core") else policy
    assert core.backend == "numba"
    for step in range(150):
        team = np.asarray(obs, dtype=np.float64).reshape(envs, -1, core.obs_layout.width)
        if step == 90:
            team = team.copy()
            team[4] = np.nan
            team[7] = np.inf
        plain = copy.deepcopy(core)
        plain.backend = "numpy"
        want = plain.act(team)
        got = core.act(team)
        np.testing.assert_array_equal(got, want, strict=True)
        np.testing.assert_array_equal(core.omega, plain.omega, strict=True)
        np.testing.assert_array_equal(core._Phi, plain._Phi, strict=True)
        np.testing.assert_array_equal(core._alpha_prev, plain._alpha_prev, strict=True)
        np.testing.assert_array_equal(core.barrier_clipped, plain.barrier_clipped, strict=True)
        # (a NaN row's command is NaN: the env is given zero there, to go on)
        obs, *_ = venv.step(np.nan_to_num(got, nan=0.0).reshape(venv.action_space.shape).astype(np.float32))
