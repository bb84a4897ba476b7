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
    from mrenvs.faces.infos import nan_as_none

    columns = {"a": np.array([1.0, np.nan]), "b": np.array([2.0, 3.0]), "limit": float("nan"),
               "dt": 0.01, "n": np.array([1, 2]), "mixed": np.array([0.5, None], dtype=object)}
    got = add_summary_columns({}, "s", columns, [3, 1], 5)["s"]
    assert got["mixed"].dtype == object and got["mixed"][3] == 0.5 and got["mixed"][1] is None
    assert got["a"].dtype == object and got["a"][1] is None and got["a"][3] == 1.0
    assert got["limit"].dtype == object and all(v is None for v in got["limit"])
    assert got["b"].dtype == np.float64 and got["b"][1] == 3.0
    after = nan_as_none(dict(got))
    assert all(after[k] is got[k] for k in got)


def _random_arm(rng, n, agents, gravity):
    """One arm per agent (``agents`` rows of parameters), or one shared by all (``None``)."""
    from mrenvs.robots.arm import PlanarArm

    lead = () if agents is None else (agents,)
    a = rng.uniform(1.0, 2.0, lead + (n,))
    b = rng.uniform(-0.3, 0.3, lead + (n, n))
    return PlanarArm(inertia=a, coupling=b, link_lengths=np.ones(lead + (n,)),
                     gravity=rng.uniform(0.1, 1.0, lead + (n,)) if gravity else None,
                     friction=rng.uniform(0.0, 0.5, lead + (n,)))


@pytest.mark.parametrize("agents", [3, None])
@pytest.mark.parametrize("gravity", [False, True])
@pytest.mark.parametrize("n", [2, 3, 4])
def test_arm_parameter_planes_equal_the_reference_for_every_batch_shape(n, gravity, agents):
    """The arm dynamics on parameter planes (kept per batch shape) equal the LAPACK
    reference on every batch shape, in any order of shapes (the kept planes never go stale),
    and a row equals the same state alone."""
    from mrenvs.robots.arm import reference_forward_dynamics

    rng = np.random.default_rng(n)
    arm = _random_arm(rng, n, agents, gravity)
    for envs in (5, 1, 7, 5, 2, 9, 3, 5):
        q, dq, tau = (rng.uniform(-2, 2, (envs, 3, n)) for _ in range(3))
        got = arm.forward_dynamics(q, dq, tau)
        np.testing.assert_allclose(got, reference_forward_dynamics(arm, q, dq, tau), rtol=1e-9, atol=1e-9)
        np.testing.assert_array_equal(got[1:2] if envs > 1 else got, arm.forward_dynamics(
            q[1:2] if envs > 1 else q, dq[1:2] if envs > 1 else dq, tau[1:2] if envs > 1 else tau))
    if agents is None:  # one arm, no batch: the shape of its state
        single = arm.forward_dynamics(q[0, 0], dq[0, 0], tau[0, 0])
        assert single.shape == (n,)
        np.testing.assert_array_equal(single, arm.forward_dynamics(q, dq, tau)[0, 0])


def test_arm_parameter_planes_follow_replaced_parameters():
    """Parameters replaced on the model (a new array) are read, not the kept planes."""
    from mrenvs.robots.arm import reference_forward_dynamics

    rng = np.random.default_rng(0)
    arm = _random_arm(rng, 3, 2, False)
    q, dq, tau = (rng.uniform(-2, 2, (4, 2, 3)) for _ in range(3))
    arm.forward_dynamics(q, dq, tau)
    arm.fd = arm.fd * 2.0
    np.testing.assert_allclose(arm.forward_dynamics(q, dq, tau), reference_forward_dynamics(arm, q, dq, tau),
                               rtol=1e-9, atol=1e-9)


def _plane_dynamics(arm, q, dq, tau):
    """The plane path of :meth:`PlanarArm.forward_dynamics`, whatever the batch size."""
    if arm.n == 2:
        return arm._forward_dynamics_two_link(q, dq, tau)
    return arm._forward_dynamics_planes(q, dq, tau)


@pytest.mark.parametrize("agents", [4, None])
@pytest.mark.parametrize("gravity", [False, True])
@pytest.mark.parametrize("n", [2, 3, 4])
def test_arm_small_batch_on_floats_equals_the_plane_path_bit_for_bit(n, gravity, agents):
    """A batch of a few arms runs arm by arm on Python floats: bit for bit the plane path
    (and so the LAPACK reference to rounding), non-finite states included, on every small
    batch shape and broadcast input."""
    from mrenvs.robots.arm import SCALAR_ROWS, reference_forward_dynamics

    rng = np.random.default_rng(10 * n + gravity)
    arm = _random_arm(rng, n, agents, gravity)
    for envs in (1, 2, 4, 1):
        q, dq, tau = (rng.uniform(-3, 3, (envs, 4, n)) for _ in range(3))
        assert envs * 4 <= SCALAR_ROWS
        want = _plane_dynamics(arm, q, dq, tau)
        got = arm.forward_dynamics(q, dq, tau)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_allclose(got, reference_forward_dynamics(arm, q, dq, tau), rtol=1e-9, atol=1e-9)
        out = np.full_like(want, np.nan)
        assert arm.forward_dynamics(q, dq, tau, out=out) is out
        np.testing.assert_array_equal(out, want)
        # a torque broadcast over the batch, and non-finite states
        shared = tau[:1, :1]
        np.testing.assert_array_equal(arm.forward_dynamics(q, dq, shared),
                                      _plane_dynamics(arm, q, dq, shared))
        q[0, 0, 0], dq[0, 1, n - 1], tau[0, 2, 0] = np.nan, np.inf, -np.inf
        with np.errstate(all="ignore"):
            np.testing.assert_array_equal(arm.forward_dynamics(q, dq, tau), _plane_dynamics(arm, q, dq, tau))


def test_arm_small_batch_of_a_degenerate_arm_takes_the_plane_path():
    """A zero pivot (an arm without inertia) raises nothing on floats: the batch takes the
    plane path, with IEEE's inf and NaN."""
    from mrenvs.robots.arm import PlanarArm

    for n in (2, 3):
        arm = PlanarArm(inertia=np.zeros(n), coupling=np.zeros((n, n)), link_lengths=np.ones(n))
        q, dq, tau = (np.random.default_rng(n).uniform(-1, 1, (1, 2, n)) for _ in range(3))
        with np.errstate(all="ignore"):
            got, want = arm.forward_dynamics(q, dq, tau), _plane_dynamics(arm, q, dq, tau)
        assert not np.isfinite(got).any()
        np.testing.assert_array_equal(got, want)


def test_manipulator_consensus_signals_equal_their_stacked_form():
    """The leader state and the disturbance (eqs. 54-55) written into one buffer equal the
    ``np.stack`` of their columns, for a batch and for one time."""
    from mrenvs.core.trig import cos_sin
    from mrenvs.tasks.manipulator_consensus_paper import disturbance, leader_state

    for t in (np.linspace(0.0, 40.0, 7), np.array([0.25]), np.asarray(3.0)):
        c, s = cos_sin(0.5 * np.asarray(t, dtype=float))
        want = (np.stack([s, 2.0 * c], -1), np.stack([0.5 * c, -s], -1), np.stack([-0.25 * s, -0.5 * c], -1))
        for got, ref in zip(leader_state(t), want):
            np.testing.assert_array_equal(got, ref)
        np.testing.assert_array_equal(disturbance(t), np.stack([1.0 + 0.5 * s, 0.5 + 0.5 * c], -1))


@pytest.mark.parametrize("envs", [1, 3, 64])
def test_indexed_disagreement_in_one_product_equals_the_column_form(envs):
    """The indexed graph operator (its factors side by side in one product) equals the
    per-graph column form bit for bit, per env and graph, and the plain equation to
    rounding."""
    from mrenvs.network.graphs import DisagreementOperator, SwitchingGraph, reference_disagreement
    from mrenvs.tasks.manipulator_consensus_paper import GRAPH_A, GRAPH_B

    net = SwitchingGraph([GRAPH_A, GRAPH_B])
    rng = np.random.default_rng(envs)
    x, x0 = rng.normal(size=(envs, 4, 2)), rng.normal(size=(envs, 2))
    for index in (np.zeros(envs, dtype=int), np.ones(envs, dtype=int), np.arange(envs) % 2):
        got = DisagreementOperator.indexed(net, index)(x, x0)
        for e in range(envs):
            k = index[e]
            column_form = DisagreementOperator(net.A[k], net.b[k])(x[e:e + 1], x0[e:e + 1])[0]
            np.testing.assert_array_equal(got[e], column_form)
        np.testing.assert_allclose(got, reference_disagreement(net.A[index], net.b[index], x, x0), atol=1e-12)
        # several signals under one operator: each the result it has alone
        op = DisagreementOperator.indexed(net, index)
        y, y0 = rng.normal(size=(envs, 4, 2)), rng.normal(size=(envs, 2))
        alone = (op(x, x0), op(y, y0), op(y, x0[:1]))
        for one, want in zip(op.apply_each((x, x0), (y, y0), (y, x0[:1])), alone):
            np.testing.assert_array_equal(one, want)
    # a leader signal shared by the batch is broadcast
    np.testing.assert_array_equal(DisagreementOperator.indexed(net, np.zeros(envs, dtype=int))(x, x0[:1]),
                                  DisagreementOperator.indexed(net, np.zeros(envs, dtype=int))(
                                      x, np.repeat(x0[:1], envs, 0)))


def test_log_buckets_on_a_few_values_are_the_binary_search():
    """A few values (a single env's channels) take the binary search the buckets equal."""
    from mrenvs.network.quantizers import DIRECT_SEARCH, HysteresisQuantizer, LogBuckets

    table = HysteresisQuantizer((1,), 0.8, 0.1).up
    search = LogBuckets(table)
    rng = np.random.default_rng(0)
    for size in (1, 8, DIRECT_SEARCH, DIRECT_SEARCH + 1, 4096):
        x = np.exp(rng.uniform(-6, 12, size))
        x[0] = table[size % len(table)]
        np.testing.assert_array_equal(search(x), np.searchsorted(table, x, side="left"))


@pytest.mark.parametrize("lead", [(600,), (200, 3), (1024,)])
@pytest.mark.parametrize("k, m", [(1, 1), (2, 2), (2, 3), (3, 2), (6, 6)])
def test_small_matvec_batch_innermost_equals_the_term_by_term_form(lead, k, m):
    """A large batch (batch innermost) gives the bits of the term-by-term form, row for row
    the bits of that row alone, and the plain matmul to rounding; non-finite values travel
    as there."""
    from mrenvs.core.linalg import BATCH_INNERMOST_ROWS, reference_small_matvec, small_matvec

    rng = np.random.default_rng(k * 10 + m)
    n = 6
    v = rng.normal(size=lead + (n, k))
    v.flat[::97] = np.nan
    v.flat[5::131] = np.inf
    maps = rng.normal(size=(n, k, m))
    assert v.size // k >= BATCH_INNERMOST_ROWS
    got = small_matvec(v, maps)
    terms = v[..., 0, None] * maps[:, 0]
    for i in range(1, k):
        terms = terms + v[..., i, None] * maps[:, i]
    np.testing.assert_array_equal(got, terms)
    row = (0,) * len(lead)
    np.testing.assert_array_equal(got[row], small_matvec(v[row][None], maps)[0])
    finite = np.isfinite(v).all(axis=(-2, -1))
    np.testing.assert_allclose(got[finite], reference_small_matvec(v, maps)[finite], rtol=1e-12, atol=1e-12)
    assert got.shape == lead + (n, m) and got.flags.c_contiguous


def test_the_throughput_benchmark_times_the_user_path(capsys, monkeypatch):
    """``benchmarks.throughput --start both``: a row per start for each task, the random one
    built as ``gymnasium.make_vec`` builds it (default random starts), with the expert's share;
    a reference that is not installed is reported as skipped."""
    from benchmarks import throughput

    monkeypatch.delenv("MRENVS_KERNELS", raising=False)
    random_env = throughput._make_vec("dislodging", 2, "random")
    assert random_env.sim.task.config.case == "random"
    assert throughput._make_vec("dislodging", 2, "paper").sim.task.config.case == "I"
    result = throughput.main(["--sizes", "3", "--seconds", "0.005", "--rounds", "1", "--tasks", "dislodging",
                              "--no-memory", "--no-floor"])
    out = capsys.readouterr().out
    for start in ("paper", "random"):
        row = result["dislodging", start, 3]
        assert row["env"] > 0 and row["expert"] > 0 and row["expert_ratio"] > 0
    assert "dislodging (random)" in out and "arm kernel backend: numpy" in out
    for name in ("mpe2", "vmas", "jaxmarl"):
        assert any(k[0] == name for k in result) or f"{name}: not installed, skipped" in out


def test_the_throughput_benchmark_runs_the_numba_kernels_when_asked(capsys, monkeypatch):
    from benchmarks import throughput
    from mrenvs.robots.kernels import numba_available

    if not numba_available():
        pytest.skip("numba is not installed (pip install 'mrenvs[numba]')")
    monkeypatch.setenv("MRENVS_KERNELS", "numpy")  # restored afterwards; --kernels overrides it
    throughput.main(["--sizes", "2", "--seconds", "0.005", "--rounds", "1", "--tasks", "delayed_sync",
                     "--start", "random", "--no-memory", "--no-floor", "--kernels", "numba"])
    assert "arm kernel backend: numba" in capsys.readouterr().out
    assert throughput._make_vec("delayed_sync", 2, "random").sim.task.arm.backend == "numba"


@pytest.mark.parametrize("lead", [(), (4,), (64, 3)])
@pytest.mark.parametrize("n", [2, 3, 4])
def test_arm_regressor_equals_the_plain_form_bit_for_bit(n, lead):
    """The column-by-column regressor gives the plain form's bits (NaN and inf included) and
    stays linear in the parameters: ``Y @ parameters() = inverse_dynamics``."""
    from mrenvs.robots.arm import reference_regressor

    rng = np.random.default_rng(n)
    arm = _random_arm(rng, n, None, True)
    q, dq, ddq = (rng.uniform(-3, 3, lead + (n,)) for _ in range(3))
    if lead:
        q.flat[::7] = np.nan
        dq.flat[3::11] = np.inf
    got, want = arm.regressor(q, dq, ddq), reference_regressor(arm, q, dq, ddq)
    assert got.shape == want.shape and got.dtype == want.dtype
    np.testing.assert_array_equal(got, want)
    assert np.array_equal(np.signbit(got), np.signbit(want))
    q, dq, ddq = (np.nan_to_num(v, nan=0.5, posinf=1.5) for v in (q, dq, ddq))
    np.testing.assert_allclose(arm.regressor(q, dq, ddq) @ arm.parameters(), arm.inverse_dynamics(q, dq, ddq),
                               rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("n", [2, 3, 4])
@pytest.mark.parametrize("lead", [(), (5, 3)])
def test_arm_regressor_planes_are_the_regressor_entry_by_entry(n, lead):
    """``regressor_planes``: every entry the regressor's bits, contiguous; an entry left out
    (None) is zero in the regressor for finite inputs."""
    rng = np.random.default_rng(10 + n)
    arm = _random_arm(rng, n, None, True)
    q, dq, ddq = (rng.uniform(-3, 3, lead + (n,)) for _ in range(3))
    full = arm.regressor(q, dq, ddq)
    planes = arm.regressor_planes(q, dq, ddq)
    assert len(planes) == n and all(len(row) == full.shape[-1] for row in planes)
    left_out = 0
    for j, row in enumerate(planes):
        for c, entry in enumerate(row):
            if entry is None:
                left_out += 1
                assert not full[..., j, c].any()
            else:
                assert entry.shape == lead and entry.flags.c_contiguous
                np.testing.assert_array_equal(entry, full[..., j, c])
    assert left_out >= n * (n - 1)  # S's upper triangle and the identity's off-diagonal at least


def test_delayed_sync_expert_small_products_agree_with_matmul(monkeypatch):
    """The expert's entry-by-entry matrix products equal ``matmul`` to rounding, on the
    products themselves; its torques on planes (``torques``) equal the plain form
    (``reference_torques``) to rounding on a batch of observations met in an episode, with
    each option; a row of the batch equals the same observation alone, bit for bit."""
    import gymnasium

    import baselines.delayed_sync as expert_module
    from baselines import make_expert

    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(50, 3, 2, 3)), rng.normal(size=(50, 3, 3, 2))
    np.testing.assert_allclose(expert_module._mm(a, b), a @ b, rtol=1e-13, atol=1e-13)
    w = rng.normal(size=(50, 3, 2))
    np.testing.assert_allclose(expert_module._mv(b, w), (b @ w[..., None])[..., 0], rtol=1e-13, atol=1e-13)
    venv = gymnasium.make_vec("mrenvs/DelayedSync-v1", num_envs=16, vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=1)
    policy = make_expert(venv)
    for _ in range(5):
        obs, *_ = venv.step(policy.act(obs))
    core = policy.core  # the batched expert: (E, n, obs) -> (E, n, 3)
    team_obs = np.asarray(obs, dtype=np.float64).reshape(16, -1, core.obs_layout.width)
    fast = core.torques(team_obs)
    # one observation against the batch's per-env settings: row 3 is that row of the batch
    np.testing.assert_array_equal(fast[3], core.torques(team_obs[3:4])[3])
    # the planes form against the plain one (matrices formed), itself with its products by matmul
    stacked = core.reference_torques(team_obs)
    np.testing.assert_allclose(fast, stacked, rtol=1e-10, atol=1e-12 * np.abs(stacked).max())
    monkeypatch.setattr(expert_module, "_mm", expert_module._mm_reference)
    monkeypatch.setattr(expert_module, "_mv", expert_module._mv_reference)
    plain = core.reference_torques(team_obs)
    np.testing.assert_allclose(fast, plain, rtol=1e-10, atol=1e-12 * np.abs(plain).max())
    for options in ({"subtask": False}, {"synchronization": False}, {"filter_reading": "literal"}):
        other = type(core)(policy.face.public, num_envs=16, **options)
        want = other.reference_torques(team_obs)
        np.testing.assert_allclose(other.torques(team_obs), want, rtol=1e-10, atol=1e-12 * np.abs(want).max())


# ---- the kernel backend switch (mrenvs.robots.kernels) ----
def test_kernel_backend_defaults_to_numpy_and_names_bad_choices(monkeypatch):
    from mrenvs.robots import kernels
    from mrenvs.robots.arm import two_link_arm

    monkeypatch.delenv(kernels.ENV_VAR, raising=False)
    assert kernels.kernel_backend() == "numpy" and two_link_arm().backend == "numpy"
    monkeypatch.setenv(kernels.ENV_VAR, "cuda")
    with pytest.raises(ValueError, match="MRENVS_KERNELS='cuda'.*one of"):
        kernels.kernel_backend()
    with pytest.raises(ValueError, match="backend='fortran'"):
        kernels.kernel_backend("fortran")
    monkeypatch.setattr(kernels, "numba_available", lambda: False)
    monkeypatch.setenv(kernels.ENV_VAR, "numba")
    with pytest.raises(ImportError, match=r"needs numba: pip install 'mrenvs\[numba\]'"):
        two_link_arm()


def test_importing_and_stepping_numpy_arms_never_imports_numba():
    """numba (and its compile time) is paid only by a numba arm: a fresh interpreter that builds
    and steps an arm task on the default backend has not imported it."""
    import os
    import subprocess
    import sys

    code = ("import sys, gymnasium, numpy as np, mrenvs\n"
            "env = gymnasium.make_vec('mrenvs/DelayedSync-v1', num_envs=2,\n"
            "                         vectorization_mode='vector_entry_point')\n"
            "env.reset(seed=0); env.step(np.zeros(env.action_space.shape, np.float32))\n"
            "assert env.unwrapped.sim.task.arm.backend == 'numpy'\n"
            "print('numba' in sys.modules)\n")
    env = {k: v for k, v in os.environ.items() if k != "MRENVS_KERNELS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "False"


def test_numba_backend_is_picked_by_the_environment_variable(monkeypatch):
    from mrenvs.robots import kernels
    from mrenvs.robots.arm import two_link_arm

    if not kernels.numba_available():
        pytest.skip("numba is not installed (pip install 'mrenvs[numba]')")
    monkeypatch.setenv(kernels.ENV_VAR, "NumBa")
    arm = two_link_arm()
    assert arm.backend == "numba"
    q, dq, tau = np.full((4, 2), 0.3), np.full((4, 2), -0.2), np.ones((4, 2))
    monkeypatch.delenv(kernels.ENV_VAR)
    plain = two_link_arm()
    assert plain.backend == "numpy"
    np.testing.assert_array_equal(arm.forward_dynamics(q, dq, tau), plain.forward_dynamics(q, dq, tau))


@pytest.mark.parametrize("per_robot_gains", [False, True])
def test_target_enclosing_expert_planes_equal_the_reference_advance(per_robot_gains):
    """The expert's observer update on planes (:meth:`_advance`) equals its plain form
    (:meth:`reference_advance`, batched matrix products) to rounding, with rows just reset
    (NaN observations: their states stay) and with gains that differ between robots."""
    import copy

    import gymnasium

    from baselines import make_expert

    venv = gymnasium.make_vec("mrenvs/TargetEnclosing-v0", num_envs=33,
                              vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=2)
    policy = make_expert(venv)
    for _ in range(4):
        obs, *_ = venv.step(policy.act(obs))
    core = policy.core
    if per_robot_gains:  # an array plane for every entry (and no entry zero for every robot)
        rng = np.random.default_rng(3)
        n = core.S.shape[0]
        core.S = core.S + rng.uniform(0.1, 0.2, core.S.shape)
        core.S_T = np.ascontiguousarray(np.swapaxes(core.S, 1, 2))
        core.K = core.K + rng.uniform(0.1, 0.2, (n, 2, 2))
        core.K_T = np.ascontiguousarray(np.swapaxes(core.K, 1, 2))
        core.Pinv_c = core.Pinv_c + rng.uniform(0.1, 0.2, core.Pinv_c.shape)
        core.__dict__.pop("_planes", None)
    team = np.asarray(obs, dtype=np.float64).reshape(33, -1, core.obs_layout.width)
    team[[4, 20]] = np.nan  # rows reset since the last call
    applied = core.obs_layout.get(team, "u_applied")
    fast, plain = copy.deepcopy(core), copy.deepcopy(core)
    for _ in range(3):
        fast._advance(team, applied)
        plain.reference_advance(team, applied)
    for name in ("e_hat", "z_hat", "u_hat"):
        got, want = getattr(fast, name), getattr(plain, name)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
        np.testing.assert_array_equal(got[[4, 20]], getattr(core, name)[[4, 20]])
    # a row of the batch is the same observation alone, bit for bit
    single = copy.deepcopy(core)
    for name in ("e_hat", "z_hat", "u_hat"):
        setattr(single, name, getattr(core, name)[7:8].copy())
    single.__dict__.pop("_planes", None)
    single._advance(team[7:8], applied[7:8])
    once = copy.deepcopy(core)
    once._advance(team, applied)
    for name in ("e_hat", "z_hat", "u_hat"):
        np.testing.assert_array_equal(getattr(single, name)[0], getattr(once, name)[7])


def _rel_to_scale(x, y):
    """Largest ``|x - y|`` of each env's row relative to the row's largest ``|y|`` (at least 1);
    the non-finite entries must match."""
    x, y = np.asarray(x, float).reshape(len(x), -1), np.asarray(y, float).reshape(len(y), -1)
    np.testing.assert_array_equal(np.isfinite(x), np.isfinite(y))
    x, y = np.where(np.isfinite(y), x, 0.0), np.where(np.isfinite(y), y, 0.0)
    scale = np.maximum(np.abs(y).max(axis=1, keepdims=True), 1.0)
    return float((np.abs(x - y) / scale).max(initial=0.0))


@pytest.mark.parametrize("kw", [{"case": "random", "example": 1}, {"case": "random", "example": 2},
                                {"case": "I"}, {"case": "random", "example": 2, "torque_limit": None}])
def test_dislodging_expert_law_on_planes_agrees_with_the_reference(kw):
    """The expert's law on planes (``control``) against the plain ``(E, 2)`` form
    (``reference_control``), over 120 samples of 48 random-start envs under the expert (resets
    and barrier clips included). From the same state, each sample's ``Omega``, ``Phi_hat`` and
    ``alpha^-`` agree to 1e-14 of their scale (each env's largest value, at least 1; cubes are
    products there, ``pow`` here: ~1 ulp) and the barrier clips are the same. Run side by side
    for the whole rollout, the two experts transmit at the same samples and their actions stay
    within 1e-12 (measured: 8e-15 and 1e-15)."""
    import gymnasium

    import mrenvs  # noqa: F401  (registers the ids)
    from baselines import make_expert
    from baselines.dislodging import DislodgingExpert

    e = 48
    venv = gymnasium.make_vec("mrenvs/Dislodging-v0", num_envs=e, vectorization_mode="vector_entry_point",
                              **kw)
    obs, _ = venv.reset(seed=5)
    fast = make_expert(venv).core
    twin = DislodgingExpert(fast.public, num_envs=e)          # the reference, run alongside
    twin.control = twin.reference_control
    probe = DislodgingExpert(fast.public, num_envs=e)         # the reference from fast's state
    step_worst = loop_worst = 0.0
    for _ in range(120):
        o = np.asarray(obs, np.float64).reshape(e, 1, -1)
        probe.Phi, probe.alpha_prev = fast.Phi.copy(), fast.alpha_prev.copy()
        t = o[:, 0, 0]
        first = t <= 0.5 * fast.dt
        probe.Phi[first], probe.alpha_prev[first] = 0.0, np.nan
        with np.errstate(over="ignore", invalid="ignore"):
            expected = probe.reference_control(o[:, 0])
        action = fast.act(o)
        step_worst = max(step_worst, _rel_to_scale(fast.omega, expected), _rel_to_scale(fast.Phi, probe.Phi),
                         _rel_to_scale(fast.alpha_prev, probe.alpha_prev))
        np.testing.assert_array_equal(fast.barrier_clipped, probe.barrier_clipped)
        loop_worst = max(loop_worst, _rel_to_scale(action, twin.act(o)))
        np.testing.assert_array_equal(fast.trigger.count, twin.trigger.count)
        obs, *_ = venv.step(action.reshape(e, -1).astype(np.float32))
    assert step_worst <= 1e-14, step_worst
    assert loop_worst <= 1e-12, loop_worst


# ---- the autoreset of the finished rows and the summary merge (dislodging at 1024 envs) ------

def _dislodging_row_state(task, i):
    """Everything a reset writes for env ``i``: the states, the record, the first sample, the
    failure flags and the statistics."""
    return {"robot": task.x["robot"][i].copy(), "enemy": task.x["enemy"][i].copy(),
            "record": task._record[:, i].copy(), "first": task._first[:, i].copy(),
            "outside": task._outside[:, i].copy(), "code": int(task.failure_code[i]),
            "failed": bool(task.failed[i]),
            **{f"stat_{k}": np.asarray(task.stats[k][i]).copy() for k in task.stats.names}}


def test_dislodging_reset_of_mixed_starts_equals_each_env_alone():
    """The reset writes the fixed start only to the rows that do not draw one: on a batch
    cycling drawn and fixed starts, a full reset and then a reset of some rows (the autoreset's
    path) leave every row, bit for bit, as the same env alone (its own case, seed ``s + i``)."""
    from mrenvs.core.sim import BatchedSim
    from mrenvs.tasks.dislodging import Dislodging

    cases = ("random", "I", "random", "II")
    cfg = Dislodging.Config.from_kwargs(case=cases)
    batch = BatchedSim(Dislodging, cfg, num_envs=8)
    batch.reset(seed=11)
    rows = np.array([0, 1, 5, 6])
    batch.step(np.full((8, 1, 2), 0.3))
    batch.reset(seed=[40 + int(i) for i in rows], env_ids=rows)
    for i in range(8):
        alone = BatchedSim(Dislodging, Dislodging.Config.from_kwargs(case=cases[i % 4]), num_envs=1)
        alone.reset(seed=40 + i if i in rows else 11 + i)
        if i not in rows:
            alone.step(np.full((1, 1, 2), 0.3))
        want, got = _dislodging_row_state(alone.task, 0), _dislodging_row_state(batch.task, i)
        for key in want:
            np.testing.assert_array_equal(got[key], want[key], err_msg=f"env {i}: {key}")


def test_summary_merge_of_sequence_objects_equals_add_info():
    """An object column holding a namedtuple, a list and None, a string column with None and an
    undefined float: each env's value is kept whole (a sequence is not broadcast over the
    rows), as Gymnasium's merge of the per-env dicts keeps it."""
    import collections

    import gymnasium

    from mrenvs.core.columns import add_summary_columns, summaries_from_columns
    from mrenvs.faces.infos import nan_as_none

    pair = collections.namedtuple("pair", "a b")
    objects = np.empty(3, dtype=object)
    objects[:] = [pair(1, 2), [3, 4], None]
    columns = {"x": np.array([1.0, np.nan, 2.0]), "o": objects,
               "s": np.array(["funnel", None, "envelope"], dtype=object), "dt": 0.01}

    class Merger(gymnasium.vector.VectorEnv):
        num_envs = 6

    want: dict = {}
    for i, summary in zip([4, 0, 2], summaries_from_columns(columns, 3)):
        want = Merger()._add_info(want, {"s": summary}, i)
    nan_as_none(want["s"])  # the merge's contract: _add_info's, every None kept as None
    got = add_summary_columns({}, "s", columns, [4, 0, 2], 6)
    assert list(got) == list(want) and list(got["s"]) == list(want["s"])
    for key, value in want["s"].items():
        assert got["s"][key].dtype == value.dtype, key
        assert got["s"][key].tolist() == value.tolist(), key
    assert got["s"]["o"][4] == pair(1, 2) and got["s"]["o"][0] == [3, 4]  # not broadcast


def test_fields_refuse_what_is_not_a_field_and_write_into_the_buffer():
    """``Fields`` attribute writes go into the buffer; ``layout``, ``array`` and unknown names
    are refused with the fields named."""
    from mrenvs.core.layout import Layout

    fields = Layout(("a", 1), ("b", 2)).zeros(3)
    fields.a = 2.0
    fields.b = np.arange(6.0).reshape(3, 2)
    np.testing.assert_array_equal(fields.array, [[2, 0, 1], [2, 2, 3], [2, 4, 5]])
    for name in ("layout", "array", "c"):
        with pytest.raises(AttributeError, match="fields are"):
            setattr(fields, name, 1.0)
