"""leader_following: sign conventions, the paper's results (docs/tasks/leader_following.md, "The paper's
controller" and "What the expert achieves"), the sampled-data network, the offsets, the faces and bad
input."""

from __future__ import annotations

import sys
import warnings

import gymnasium
import numpy as np
import pytest

import mrenvs
from baselines import make_expert, make_expert_core
from baselines.reproduce import run_expert as _run_expert
from mrenvs import ActionError, ConfigError, leader_following_v0
from mrenvs.core.sim import BatchedSim
from mrenvs.faces.infos import SUMMARY_KEY
from mrenvs.faces.parallel import public_info
from mrenvs.network.sampling import SamplingClock, ZeroOrderHold
from mrenvs.recording import vector_summaries
from mrenvs.tasks.leader_following import (
    OBS_LAYOUT,
    LeaderFollowing,
    LeaderFollowingConfig,
    default_offsets,
    formation_error,
    formation_slots,
    lpv_matrix,
    polytope,
    reference_wrap_angle,
    relative_pose,
    stage_cost,
    wrap_angle,
)


def _field(obs, name):
    """Field ``name`` of observations (any leading shape), by the task's layout."""
    return OBS_LAYOUT.get(np.asarray(obs), name)


#: every face draws a random start by default; the tests here mean the paper's scenario
#: unless they name another, so they say so through these
PAPER = {"scenario": "paper"}


def parallel_env(**config):
    return leader_following_v0.parallel_env(**{**PAPER, **config})


def run_expert(task, config=None, **kwargs):
    return _run_expert(task, {**PAPER, **(config or {})}, **kwargs)


def _summaries(num_envs=1, seed=0, **config):
    """The expert's episode summaries on ``config`` (the reproduction app's driver)."""
    return run_expert("leader_following", config, num_envs=num_envs, seed=seed).summaries


def _zero(env):
    return {a: np.zeros(2, np.float32) for a in env.agents}


def _run_parallel(env, policy, seed=0):
    """Run one episode; returns the last infos and the per-step observations of follower_0."""
    obs, infos = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset()
    observations = [obs[env.possible_agents[0]]]
    while env.agents:
        obs, rew, term, trunc, infos = env.step(policy.act(obs))
        observations.append(obs[env.possible_agents[0]])
    return infos, np.array(observations)


# ---- linear model and sign conventions (docs/tasks/leader_following.md, "The paper's controller")
# ------------------------------------
def test_closed_loop_eigenvalues_match_spec():
    """eig(A_s + B K) for s = 1, 2 (and the nominal A) as in the table of docs/tasks/leader_following.md, "The
    paper's controller"."""
    p = parallel_env().public.params
    A1, A2 = polytope(p.v_r, p.w_r, p.w_tilde)
    expected = {
        "A1": (A1, [-0.6804, -0.5657, -0.2187]),
        "nominal": (lpv_matrix(0.2, 0.2), [-0.6837, -0.5033, -0.2778]),
        "A2": (A2, [-0.6876, -0.3886 - 0.0815j, -0.3886 + 0.0815j]),
    }
    for name, (A, ref) in expected.items():
        eig = np.sort_complex(np.linalg.eigvals(A + p.B @ p.K))
        np.testing.assert_allclose(eig, np.sort_complex(np.array(ref, dtype=complex)), atol=1e-3,
                                   err_msg=name)
    assert np.linalg.eigvals(A1 + p.B @ p.K).real.max() == pytest.approx(-0.2187, abs=1e-3)
    assert np.linalg.eigvals(A2 + p.B @ p.K).real.max() == pytest.approx(-0.3886, abs=1e-3)
    # a flipped sign (U = -K X) is unstable: the guard of docs/tasks/leader_following.md, "The paper's
    # controller"
    assert np.linalg.eigvals(A1 - p.B @ p.K).real.max() > 0


def test_zoh_spectral_radius_matches_spec():
    """Spectral radius of Phi + Gamma K at h = 0.8 s: 0.8485 (A_1), 0.7863 (A_2)
    (docs/tasks/leader_following.md, "The paper's controller")."""
    from baselines.leader_following import zoh

    p = parallel_env().public.params
    for A, ref in zip(polytope(0.2, 0.2), (0.8485, 0.7863)):
        Phi, Gam = zoh(A, p.B, 0.8)
        assert np.abs(np.linalg.eigvals(Phi + Gam @ p.K)).max() == pytest.approx(ref, abs=1e-3)


def test_error_coordinates():
    """Eq. 2 / eq. 9: leader ahead-left is positive, angles wrapped, slots invert eq. 9."""
    leader = np.array([[1.0, 2.0, 0.3]])
    follower = np.array([[[0.0, 0.0, np.pi / 2]]])
    e = relative_pose(leader, follower)[0, 0]
    np.testing.assert_allclose(e, [2.0, -1.0, 0.3 - np.pi / 2], atol=1e-12)
    assert wrap_angle(np.array(np.pi)) == pytest.approx(np.pi)
    assert wrap_angle(np.array(-np.pi)) == pytest.approx(np.pi)
    assert wrap_angle(np.array(3 * np.pi / 2)) == pytest.approx(-np.pi / 2)
    offsets = np.array(default_offsets(4, 0.2, 0.2, False))
    lead = np.array([[0.4, -0.7, 2.0]])
    slots = formation_slots(lead, offsets)
    X = formation_error(relative_pose(lead, slots), offsets)
    np.testing.assert_allclose(X, 0.0, atol=1e-12)


def test_fast_paths_match_their_textbook_forms():
    """wrap_angle skips np.mod for angles already in (-pi, pi]; the derivative sums the stage
    cost of eq. 14 plane by plane: both agree with the plain forms."""
    rng = np.random.default_rng(0)
    a = np.concatenate([rng.uniform(-3 * np.pi, 3 * np.pi, 1000), [np.pi, -np.pi, 0.0, 2 * np.pi]])
    wrapped = wrap_angle(a)
    assert np.all((wrapped > -np.pi) & (wrapped <= np.pi))
    np.testing.assert_allclose(wrapped, reference_wrap_angle(a), rtol=0, atol=1e-12)
    outside = (a <= -np.pi) | (a > np.pi)
    np.testing.assert_array_equal(wrapped[outside], reference_wrap_angle(a[outside]))
    sim = BatchedSim(LeaderFollowing, LeaderFollowingConfig(n_agents=3, scenario="random"), 4)
    sim.reset(seed=1)
    task = sim.task
    task.apply_action(rng.uniform(-0.3, 0.3, (4, 3, 2)))
    cost = task.derivative(task.t, task.x)["cost"]
    X = formation_error(relative_pose(task.x["leader"], task.x["pose"]), task.offsets)
    np.testing.assert_allclose(cost, stage_cost(X, task.hold.value), rtol=1e-13)


def test_observation_and_state_are_written_by_name():
    """Every observation field holds what the docs say: X_i(t_k) and (v_r, w_r)(t_k) from the
    last sample, the held U, fresh and age; the global state's leader and follower columns."""
    sim = BatchedSim(LeaderFollowing, LeaderFollowingConfig(n_agents=3, sampling="random", scenario="paper",
                                                            leader="time_varying"), 2)
    sim.reset(seed=5)
    task = sim.task
    rng = np.random.default_rng(1)
    sampled = task.X.copy()
    w_k = np.broadcast_to(task.w_ref(task.t)[:, None], (2, 3)).copy()
    for _ in range(40):
        obs = sim.step(rng.uniform(-1, 1, (2, 3, 2)))[0]
        fresh = task.clock.fresh
        sampled[fresh] = task.X[fresh]
        w_k[fresh] = np.broadcast_to(task.w_ref(task.t)[:, None], (2, 3))[fresh]
        np.testing.assert_array_equal(_field(obs, "X"), sampled.astype(np.float32))
        np.testing.assert_array_equal(_field(obs, "v_r"), np.float32(0.2))
        np.testing.assert_array_equal(_field(obs, "w_r"), w_k.astype(np.float32))
        np.testing.assert_array_equal(_field(obs, "U"), task.hold.value.astype(np.float32))
        np.testing.assert_array_equal(_field(obs, "fresh"), fresh.astype(np.float32))
        np.testing.assert_array_equal(_field(obs, "age"), task.clock.age.astype(np.float32))
    from mrenvs.tasks.leader_following import FOLLOWER_STATE, LEADER_STATE

    state = task.global_state()
    lead = LEADER_STATE.bind(state[:, :LEADER_STATE.width])
    foll = FOLLOWER_STATE.bind(state[:, LEADER_STATE.width:].reshape(2, 3, FOLLOWER_STATE.width))
    np.testing.assert_array_equal(lead.position, task.x["leader"][:, :2])
    np.testing.assert_array_equal(lead.sin, np.sin(task.x["leader"][:, 2]))
    np.testing.assert_array_equal(lead.w_r, task.w_ref(task.t))
    np.testing.assert_array_equal(foll.cos, np.cos(task.x["pose"][..., 2]))
    np.testing.assert_array_equal(foll.U, task.hold.value)
    np.testing.assert_array_equal(foll.age, task.clock.age)
    assert np.all(state[:, LEADER_STATE.width:].reshape(2, 3, -1)[..., -1] >= 0)
    assert task.state_low.shape == state.shape[1:] and np.all(task.state_low <= task.state_high)


def test_episode_statistics_match_their_definitions():
    """The summary's statistics recomputed from a recorded trace of every step (3 followers,
    random sampling, 30 s: the 20 s steady-state window wraps around)."""
    run = run_expert("leader_following", {"n_agents": 3, "scenario": "random", "sampling": "random",
                                          "episode_time": 30.0}, seed=3, record=True)
    s, tr = run.summaries[0], {k: v[:, 0] for k, v in run.trace.items()}
    dt, t = 0.05, tr["t"]
    assert t.shape == (601,) and tr["X"].shape == (601, 3, 3) and tr["U"].shape == (601, 3, 2)
    norm = np.linalg.norm(tr["X"], axis=-1)                              # (T + 1, N)
    np.testing.assert_allclose(s["formation_error"], norm[-1], rtol=1e-15)
    np.testing.assert_allclose(s["formation_error_time_avg"], norm[1:].sum(0) * dt / 30.0, rtol=1e-12)
    np.testing.assert_allclose(s["steady_state_error"], norm[-400:].mean(0), rtol=1e-12)
    np.testing.assert_allclose(s["formation_error_at"]["10"], norm[200], rtol=1e-15)
    assert s["formation_error_at"]["100"] == [None] * 3
    for key, band in (("settling_time_0.01", 0.01), ("settling_time_2pct", 0.02 * norm[0])):
        for k in range(3):
            above = np.flatnonzero(norm[:, k] > np.broadcast_to(band, (3,))[k])
            expected = None if above.size and above[-1] == 600 else (t[above[-1]] if above.size else 0.0)
            assert s[key][k] == expected, (key, k)
    U = np.abs(tr["U"][1:])                                              # held over each step
    np.testing.assert_array_equal(s["max_abs_u"], U.max(0))
    np.testing.assert_allclose(s["control_effort"], (U**2).sum((0, 2)) * dt, rtol=1e-12)
    saturated = (U >= 0.3 * (1 - 1e-9)).any(-1)
    np.testing.assert_allclose(s["saturated_fraction"], saturated.sum(0) * dt / 30.0, rtol=1e-12)
    points = np.concatenate([tr["leader"][:, None, :2], tr["pose"][..., :2]], axis=1)
    d = np.linalg.norm(points[:, :, None] - points[:, None], axis=-1) + np.where(np.eye(4), np.inf, 0)
    assert s["min_distance"] == pytest.approx(d.min(), rel=1e-14)
    assert s["collisions"] == int(np.triu((d < 0.2).any(0), 1).sum())
    assert s["samples"] == tr["fresh"].sum(0).tolist()
    trapezoid = 0.5 * (norm[:-1] ** 2 + norm[1:] ** 2).sum(0) * dt            # J of eq. 14, roughly
    assert s["cost"] == pytest.approx(trapezoid + (U**2).sum((0, 2)) * dt, rel=1e-2)


def test_clock_window_mean_is_the_window_mean():
    """The clock-indexed ring holds the same window as WindowMean; only the sum order differs."""
    from mrenvs.core.stats import ClockWindowMean, EpisodeStats, WindowMean

    rng = np.random.default_rng(0)
    stats = EpisodeStats(3, 0.5, clock=ClockWindowMean(7, (2,)), count=WindowMean(7, (2,)),
                         rms=ClockWindowMean(7, (2,), square=True))
    for step in range(1, 20):
        v = rng.normal(size=(3, 2))
        stats.update(np.full(3, step * 0.5), clock=v, count=v, rms=v)
        np.testing.assert_allclose(stats["clock"], stats["count"], rtol=1e-12, atol=1e-15)
    stats.reset([1])
    assert np.isnan(stats["clock"][1]).all() and np.isfinite(stats["clock"][[0, 2]]).all()
    assert np.all(stats["rms"][[0, 2]] >= np.abs(stats["clock"][[0, 2]]))


# ---- the paper's scenario (docs/tasks/leader_following.md, "What the expert achieves")
# ---------------------------------------------------
def test_paper_periodic_sampling_reproduces_reference():
    """One follower, X(0) = (1, 1, 0), published K, +-0.3, periodic 0.8 s, through the
    parallel env and make_expert: ||X(10)|| within 20 % of 4.29e-2, ||X(50)|| < 1e-5."""
    env = parallel_env(episode_time=50.0)
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(_field(obs["follower_0"], "X"), [1.0, 1.0, 0.0], atol=1e-7)
    infos, observations = _run_parallel(env, make_expert(env))
    s = infos["follower_0"][SUMMARY_KEY]
    x10, x50 = s["formation_error_at"]["10"][0], s["formation_error_at"]["50"][0]
    assert abs(x10 - 4.29e-2) < 0.2 * 4.29e-2, x10
    assert x50 < 1e-5, x50
    assert s["time"] == pytest.approx(50.0)
    assert s["samples"] == [int(50 / 0.8) + 1]       # t = 0, 0.8, ..., 49.6
    assert max(s["max_abs_u"][0]) <= 0.3 + 1e-12
    assert s["max_abs_u"][0][0] == pytest.approx(0.3)  # v saturates at first (K X(0) = 0.50)
    assert 2.0 < s["saturated_fraction"][0] * 50.0 < 4.5  # spec: 3.2 s saturated
    assert s["cost"][0] == pytest.approx(4.12, rel=0.05)
    # the observation says when a sample arrived and how old the last one is
    fresh, age = _field(observations, "fresh"), _field(observations, "age")
    np.testing.assert_array_equal(np.flatnonzero(fresh), np.arange(0, len(fresh), 16))
    np.testing.assert_allclose(age[:17], np.r_[np.arange(16) * 0.05, 0.0], atol=1e-6)


def test_random_sampling_converges_for_ten_seeds():
    """Random intervals in (0, 0.8], seeds 0..9 (batched): ||X(50)|| < 1e-5 for each."""
    summaries = _summaries(num_envs=10, seed=0, sampling="random", episode_time=50.0)
    x50 = np.array([s["formation_error_at"]["50"][0] for s in summaries])
    assert np.all(x50 < 1e-5), x50
    for s in summaries:
        assert 0.05 - 1e-12 <= s["min_interval"][0] < s["max_interval"][0] <= 0.8 + 1e-12
        assert 0.3 < s["mean_interval"][0] < 0.55
    samples = [s["samples"][0] for s in summaries]
    assert len(set(samples)) > 1  # the seeds draw different sequences


def test_long_period_breaks_the_loop():
    """Periodic 2.4 s sampling (beyond the ZOH limit ~2.35 s): ||X(50)|| > 0.05 - the hold is real."""
    s = _summaries(h_max=2.4, episode_time=50.0)[0]
    assert s["formation_error_at"]["50"][0] > 0.05
    assert s["samples"] == [int(50 / 2.4) + 1]


def test_three_followers_with_and_without_feedforward():
    """docs/tasks/leader_following.md, "What the expert achieves": consistent offsets + feed-forward converge
    (||X_i(100)|| < 1e-3); the
    paper's law (no feed-forward) leaves the lateral followers at ~0.18."""
    ff = _summaries(n_agents=3, sampling="random", feedforward=True, episode_time=100.0)[0]
    assert max(ff["formation_error_at"]["100"]) < 1e-3, ff["formation_error_at"]
    assert ff["collisions"] == 0
    no_ff = _summaries(n_agents=3, sampling="random", feedforward=False, episode_time=100.0)[0]
    steady = np.array(no_ff["steady_state_error"])
    assert np.all((steady[:2] > 0.16) & (steady[:2] < 0.20)), steady   # spec: 0.181, 0.183
    assert steady[2] < 1e-3  # the third follower sits on the leader's circle (l_y = 0.1224..)


def test_time_varying_leader():
    """w_r(t) = 0.2 + 0.03 sin(0.1 t), random h: ||X(10)|| ~ 3.2e-2 (docs/tasks/leader_following.md, "What the
    expert achieves"); the error
    stays small but does not vanish: the held w_hat = w_r(t_k) lags the continuously
    varying w_r(t) (deviation (4) of the task docs; the reference's 6.6e-7 holds the leader too)."""
    s = _summaries(leader="time_varying", sampling="random", episode_time=50.0)[0]
    assert s["formation_error_at"]["10"][0] == pytest.approx(3.2e-2, rel=0.25)
    assert s["formation_error_at"]["50"][0] < 2e-3


def test_lmi_gain_option():
    """docs/tasks/leader_following.md, "The paper's controller", DT variant, paper scenario, periodic 0.8 s:
    ||X(50)|| < 1e-5 and the
    commands never exceed the input bounds (no clipping needed); solve time reported."""
    pytest.importorskip("cvxpy", reason="the LMI gain needs cvxpy (pip install 'mrenvs[lmi]')")
    env = parallel_env(episode_time=50.0)
    policy = make_expert(env, gain="lmi")
    obs, _ = env.reset(seed=0)
    policy.reset()
    raw_max = 0.0
    first_K = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cvxpy's "solution may be inaccurate" notes
        while env.agents:
            action = policy.act(obs)
            if first_K is None:
                first_K = policy.core.K[0, 0].copy()
            raw_max = max(raw_max, float(np.abs(policy.core.raw).max()))
            obs, _, _, _, infos = env.step(action)
    s = infos["follower_0"][SUMMARY_KEY]
    assert s["formation_error_at"]["50"][0] < 1e-5, s["formation_error_at"]
    assert raw_max <= 0.3 + 1e-6, raw_max
    assert max(s["max_abs_u"][0]) <= 0.3 + 1e-12
    stats = policy.core.stats
    assert stats["solves"] == s["samples"][0] and stats["fallbacks"] == 0
    assert 0.0 < policy.core.mean_solve_time < 1.0
    # the gain at t = 0 of docs/tasks/leader_following.md, "The paper's controller"'s table (DT, h = 0.8)
    np.testing.assert_allclose(first_K, [[0.1840, 0.0996, -0.0018], [-0.1287, 0.1933, 0.2387]],
                               atol=2e-3)


def test_lmi_falls_back_to_published_gain_on_solver_failure(monkeypatch):
    pytest.importorskip("cvxpy", reason="the LMI gain needs cvxpy (pip install 'mrenvs[lmi]')")
    from baselines.leader_following import LMIGain

    monkeypatch.setattr(LMIGain, "solve", lambda self, x: None)
    env = parallel_env(max_cycles=20)
    policy = make_expert(env, gain="lmi")
    obs, _ = env.reset(seed=0)
    policy.reset()
    act = policy.act(obs)["follower_0"]
    K = env.public.params.K
    X = _field(obs["follower_0"], "X")
    np.testing.assert_allclose(act, np.clip(K @ X, -0.3, 0.3) / 0.3, rtol=1e-6)
    assert policy.core.stats["fallbacks"] == 1


def test_lmi_without_cvxpy_gives_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "cvxpy", None)  # import cvxpy -> ImportError
    env = parallel_env()
    with pytest.raises(ImportError, match="pip install"):
        make_expert(env, gain="lmi")


# ---- the network: sampling instants and the hold ----------------------------------------
def test_command_is_held_between_samples():
    """Actions sent between samples are ignored; the held input is the one sent at t_k."""
    env = parallel_env(n_agents=3, sampling="random", max_cycles=200)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    held = {a: None for a in env.agents}
    for _ in range(199):
        actions = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents}
        sent = {a: np.clip(actions[a], -1, 1) * 0.3 for a in env.agents}
        fresh = {a: _field(obs[a], "fresh") == 1.0 for a in env.agents}
        for a in env.agents:
            if fresh[a]:
                held[a] = sent[a]
        obs, _, _, _, _ = env.step(actions)
        for a in env.possible_agents:
            np.testing.assert_allclose(_field(obs[a], "U"), held[a], atol=1e-6)
    # independent clocks: the followers do not sample at the same instants
    env.reset(seed=3)
    flags = []
    for _ in range(100):
        obs, *_ = env.step(_zero(env))
        flags.append([_field(obs[a], "fresh") for a in env.possible_agents])
    flags = np.array(flags)
    assert not np.array_equal(flags[:, 0], flags[:, 1])


def test_shared_clock_samples_all_followers_together():
    env = parallel_env(n_agents=3, sampling="random", shared_clock=True, max_cycles=100)
    env.reset(seed=1)
    for _ in range(99):
        obs, *_ = env.step(_zero(env))
        assert len({float(_field(obs[a], "fresh")) for a in env.agents}) == 1


def test_sampling_clock_unit():
    rngs = [np.random.default_rng(s) for s in (0, 1)]
    clock = SamplingClock(2, 3, dt=0.1, h_max=0.8, mode="random", chunk=4)
    clock.reset(np.arange(2), rngs)
    assert clock.fresh.all() and (clock.count == 1).all()
    intervals = []
    for _ in range(2000):
        fresh = clock.advance()
        intervals.append(clock.interval[fresh])
    values = np.concatenate(intervals)
    assert set(np.unique(values)) == set(range(1, 9))   # uniform on {1..8} steps (0.1 .. 0.8 s)
    assert abs(values.mean() - 4.5) < 0.3
    # periodic, and a partial reset keeps the other rows' flags
    clock = SamplingClock(2, 1, dt=0.1, h_max=0.3)
    clock.reset(np.arange(2), [np.random.default_rng(0)] * 2)
    pattern = [bool(clock.advance()[0, 0]) for _ in range(6)]
    assert pattern == [False, False, True, False, False, True]
    clock.advance(), clock.advance(), clock.advance()
    assert clock.fresh[1, 0]
    clock.reset(np.array([0]), [np.random.default_rng(1)])
    assert clock.fresh[0, 0] and clock.fresh[1, 0]
    with pytest.raises(ValueError, match="multiple"):
        SamplingClock(1, 1, dt=0.3, h_max=0.8)
    hold = ZeroOrderHold((1, 2, 2))
    hold.update(np.ones((1, 2, 2)), np.array([[True, False]]))
    np.testing.assert_array_equal(hold.value, [[[1, 1], [0, 0]]])


def test_seeded_sampling_is_reproducible_and_separate_from_poses():
    def samples(seed, scenario):
        env = parallel_env(sampling="random", scenario=scenario, max_cycles=300)
        env.reset(seed=seed)
        out = []
        while env.agents:
            obs, *_ = env.step(_zero(env))
            out.append(_field(obs["follower_0"], "fresh"))
        return np.array(out)

    np.testing.assert_array_equal(samples(4, "paper"), samples(4, "paper"))
    # the sampling stream is spawned from the env's generator, not shared with the poses
    np.testing.assert_array_equal(samples(4, "paper"), samples(4, "random"))
    assert not np.array_equal(samples(4, "paper"), samples(5, "paper"))


def test_reward_is_minus_the_stage_cost():
    """Reward = -int (X^T X + U^T U) dt over the step; the episode sum is -J."""
    env = parallel_env(offsets=[(0.0, 0.0, 0.0)], max_cycles=40)
    obs, _ = env.reset(seed=0)
    total = 0.0
    for _ in range(40):
        obs, rew, *_, infos = env.step({"follower_0": np.zeros(2, np.float32)})
        total += rew["follower_0"]
    s = infos["follower_0"][SUMMARY_KEY]
    assert total == pytest.approx(-s["cost"][0], rel=1e-9)
    # U = 0: leader and follower drive congruent unit-radius arcs, the world-frame offset
    # (1, 1) is constant, so ||X(t)||^2 = 2 and the first step costs exactly 2 dt
    sim = BatchedSim(LeaderFollowing, LeaderFollowingConfig(scenario="paper", dt=0.05, substeps=2), 1)
    sim.reset(seed=0)
    _, r, *_ = sim.step(np.zeros((1, 1, 2)))
    assert r[0, 0] == pytest.approx(-2 * 0.05, rel=1e-9)
    # U = (0.3, 0) held: the cost includes U^T U dt = 0.09 dt on top of the error term
    sim.reset(seed=0)
    _, r, *_ = sim.step(np.array([[[1.0, 0.0]]]))
    err = np.linalg.norm(sim.task.X[0, 0]) ** 2
    assert r[0, 0] == pytest.approx(-(0.09 * 0.05 + 0.05 * 0.5 * (2 + err)), rel=1e-3)


# ---- offsets (docs/tasks/leader_following.md, "Departures from the paper")
# ------------------------------------------------------------------
def test_inconsistent_offset_is_rejected_with_the_consistent_heading():
    with pytest.raises(ConfigError, match=r"consistent heading is l_theta = arcsin\(w_r l_x / v_r\) "
                                          r"= 0\.523599"):
        parallel_env(offsets=[(0.5, 0.0, 0.0)])
    env = parallel_env(offsets=[(0.5, 0.0, 0.0)], correct_offsets=True)
    np.testing.assert_allclose(env.public.params.offsets, [[0.5, 0.0, np.arcsin(0.5)]])
    with pytest.raises(ConfigError, match="time-varying"):
        parallel_env(offsets=[(0.5, 0.0, np.arcsin(0.5))], leader="time_varying")
    with pytest.raises(ConfigError, match="cannot be corrected"):
        parallel_env(offsets=[(0.5, 0.0, 0.0)], leader="time_varying", correct_offsets=True)
    with pytest.raises(ConfigError, match="no consistent heading"):
        parallel_env(offsets=[(2.0, 0.0, 0.0)])      # |w_r l_x / v_r| = 2 > 1
    with pytest.raises(ConfigError, match="one \\(l_x, l_y, l_theta\\) per follower"):
        parallel_env(n_agents=2, offsets=[(0.0, 0.5, 0.0)])
    # lateral offsets are consistent for any w_r(t); the documented rounded F3 passes the tolerance
    parallel_env(n_agents=2, offsets=[(0.0, 0.5, 0.0), (0.0, -0.5, 0.0)], leader="time_varying")
    parallel_env(offsets=[(0.4794, 0.1224, 0.5)])


def test_corrected_offset_converges():
    s = _summaries(offsets=[(0.5, 0.0, 0.0)], correct_offsets=True, episode_time=100.0)[0]
    assert s["formation_error_at"]["100"][0] < 1e-5


@pytest.mark.parametrize("leader", ["constant", "time_varying"])
def test_default_offsets_are_consistent(leader):
    for n in range(1, 8):
        env = parallel_env(n_agents=n, leader=leader)
        offsets = env.public.params.offsets
        assert offsets.shape == (n, 3)
        assert len({tuple(o) for o in offsets}) == n


# ---- configuration and bad input ----------------------------------------------------------
@pytest.mark.parametrize("key, value", [
    ("n_agents", 0), ("n_agents", 1.5), ("scenario", "moon"), ("sampling", "bursty"),
    ("h_max", 0.0), ("h_max", 0.77), ("h_max", float("nan")), ("leader", "zigzag"),
    ("v_r", 0.0), ("w_r", float("inf")), ("w_amplitude", -0.1), ("u_max", (0.3,)),
    ("u_max", (0.3, -1.0)), ("u_max", "big"), ("feedforward", "yes"), ("correct_offsets", 1),
    ("offsets", [(0.0, float("nan"), 0.0)]), ("offsets", [(0.0, 0.0)]), ("collision_distance", 0),
    ("dt", 0.0), ("substeps", 0), ("max_cycles", 0),
])
def test_invalid_config_values(key, value):
    with pytest.raises(ConfigError, match=key if key not in ("offsets",) else "offsets"):
        parallel_env(**{key: value})


def test_unknown_config_key_and_render_mode():
    with pytest.raises(ConfigError, match="unknown configuration key"):
        parallel_env(n_followers=3)
    with pytest.raises(ValueError, match="render_mode"):
        parallel_env(render_mode="holographic")


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_is_rejected(bad):
    env = parallel_env(n_agents=3)
    env.reset(seed=0)
    before = env.state().copy()
    actions = _zero(env)
    actions["follower_1"] = np.array([0.0, bad], np.float32)
    with pytest.raises(ActionError, match="NaN or inf"):
        env.step(actions)
    np.testing.assert_array_equal(env.state(), before)


def test_bad_actions_and_call_order():
    env = parallel_env(n_agents=3, max_cycles=2)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(_zero(env))
    env.reset(seed=0)
    actions = _zero(env)
    actions["follower_0"] = np.zeros(3, np.float32)
    with pytest.raises(ActionError, match="shape"):
        env.step(actions)
    actions = _zero(env)
    actions["leader"] = np.zeros(2, np.float32)
    with pytest.raises(KeyError, match="unknown agent 'leader'"):
        env.step(actions)
    actions = _zero(env)
    del actions["follower_2"]
    with pytest.raises(ActionError, match="missing action"):
        env.step(actions)
    env.step(_zero(env))
    env.step(_zero(env))
    assert env.agents == []
    with pytest.raises(RuntimeError, match="after every agent is done"):
        env.step(_zero(env))
    team = gymnasium.make("mrenvs/LeaderFollowing-v0").unwrapped
    with pytest.raises(RuntimeError, match="before reset"):
        team.step(team.action_space.sample())
    team.reset(seed=0)
    with pytest.raises(ActionError, match="NaN"):
        team.step(np.array([np.nan, 0.0], np.float32))


# ---- faces, expert through make_expert, pictures ---------------------------------------------
def test_gymnasium_faces_with_the_expert():
    # the Gymnasium ids default to random starts: the paper's X(0) = (1, 1, 0) is asked for
    team = gymnasium.make("mrenvs/LeaderFollowing-v0", scenario="paper", episode_time=50.0)
    policy = make_expert(team)
    obs, info = team.reset(seed=0)
    keys = set(info)
    assert {"formation_error", "position_error"} <= keys and SUMMARY_KEY not in keys
    assert info["formation_error"].shape == (1,)  # one follower: a value per agent
    done = False
    while not done:
        obs, _, term, trunc, info = team.step(policy.act(obs))
        done = term or trunc
        assert set(info) - {SUMMARY_KEY} == keys  # the same flat keys every step
    assert info[SUMMARY_KEY]["formation_error_at"]["50"][0] < 1e-5

    ego = gymnasium.make("mrenvs/LeaderFollowingEgo-v0", scenario="paper", sampling="random",
                         episode_time=100.0)
    assert ego.unwrapped.sim.task.n_agents == 3                  # the Ego id's default
    assert ego.observation_space.shape == (9,) and ego.action_space.shape == (2,)
    policy = make_expert(ego)
    obs, _ = ego.reset(seed=1)
    done = False
    while not done:
        obs, _, term, trunc, info = ego.step(policy.act(obs))
        done = term or trunc
    assert max(info[SUMMARY_KEY]["formation_error_at"]["100"]) < 1e-3

    venv = gymnasium.make_vec("mrenvs/LeaderFollowing-v0", num_envs=3, n_agents=2, scenario="paper",
                              sampling="random", max_cycles=400)
    policy = make_expert(venv)
    obs, _ = venv.reset(seed=0)
    for _ in range(399):
        obs, _, _, _, info = venv.step(policy.act(obs))
    err = info["formation_error"]
    assert err.shape == (3, 2) and info["_formation_error"].all() and np.all(err < 0.1)
    obs, _, _, trunc, info = venv.step(policy.act(obs))
    summaries = vector_summaries(info)
    assert trunc.all() and sorted(summaries) == [0, 1, 2]
    assert all(max(s["formation_error"]) < 0.1 for s in summaries.values())
    venv.close()
    # next-step autoreset: finished rows restart (X back to its initial value), others go on
    venv = gymnasium.make_vec("mrenvs/LeaderFollowing-v0", num_envs=2, scenario="paper",
                              sampling="random", max_cycles=30)
    policy = make_expert(venv)
    obs, _ = venv.reset(seed=0)
    finished, done = 0, np.zeros(2, dtype=bool)
    for _ in range(95):
        obs, _, term, trunc, info = venv.step(policy.act(obs, reset=done))
        if done.any():  # these rows were just reset
            np.testing.assert_allclose(_field(obs[done], "X"),
                                       np.tile([1.0, 1.0, 0.0], (int(done.sum()), 1)), atol=1e-6)
        done = term | trunc
        finished += int(done.sum())
    assert finished == 6
    venv.close()


def test_expert_reads_only_observations_and_public():
    """The batched expert built from ``public`` alone reproduces make_expert's actions."""
    env = parallel_env(n_agents=3, sampling="random")
    obs, _ = env.reset(seed=2)
    core = make_expert_core(env.public)
    batch = np.stack([obs[a] for a in env.agents])[None]
    via_face = make_expert(env).act(obs)
    np.testing.assert_allclose(core.act(batch)[0], np.stack([via_face[a] for a in env.agents]),
                               rtol=1e-6)
    p = env.public.params
    U = np.clip(_field(batch[0], "X") @ p.K.T, -0.3, 0.3)
    np.testing.assert_allclose(core.act(batch)[0], U / 0.3, rtol=1e-6)
    assert public_info(env.sim.task).obs_dim == 9
    assert env.public.obs_layout is OBS_LAYOUT


def test_rgb_frames_and_state():
    env = parallel_env(n_agents=3, render_mode="rgb_array", max_cycles=5)
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    env.step(_zero(env))
    assert env.render().shape == frame.shape
    assert env.state().shape == env.state_space.shape
    assert env.state_space.contains(env.state())


@pytest.mark.slow
def test_paper_figures(tmp_path):
    from baselines.reproduce import draw_paper_figures

    paths = draw_paper_figures("leader_following", tmp_path)
    assert len(paths) == 4
    for p in paths:
        assert p.exists() and p.stat().st_size > 10_000


def test_registered():
    assert "leader_following" in mrenvs.TASKS
    configs = mrenvs.task_entry("leader_following").test_configs
    assert {"scenario": "paper", "n_agents": 3, "sampling": "random"} in configs
