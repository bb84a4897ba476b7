"""delayed_sync: network, filter, expert and the reference simulation's numbers (docs/tasks/delayed_sync.md,
"What the expert achieves" and "Departures from the paper").

The 25 s reproduction runs the variants (synchronization on/off, sub-task off, delay
scale x4) as four envs of one batched simulator (one fixture, about 25 000 steps).
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import mrenvs
from baselines import make_expert, make_expert_core
from baselines.reproduce.delayed_sync import draw_paper_figures, run_variants
from mrenvs import delayed_sync_v0
from mrenvs.core.config import ConfigError
from mrenvs.core.sim import BatchedSim
from mrenvs.core.validation import ActionError
from mrenvs.faces.infos import SUMMARY_KEY
from mrenvs.faces.parallel import public_info
from mrenvs.network.delays import DelayError, HistoryBuffer, SinusoidalDelays, check_delay_samples
from mrenvs.tasks import delayed_sync_signals as signals
from mrenvs.tasks.delayed_sync import (
    M3_PARAMETERS,
    OBS_LAYOUT,
    REGRESSOR_COLUMNS,
    TABLE_I,
    TABLE_I_ROW,
    DelayedSync,
    DelayedSyncConfig,
    filter_matrices,
    make_arm,
    zoh,
)

#: every face draws a random start by default; the tests here mean the paper's start (init_noise_deg=0)
#: unless they name another, so they say so through these
PAPER = {"init_noise_deg": 0.0}


def parallel_env(**config):
    return delayed_sync_v0.parallel_env(**{**PAPER, **config})


#: Table I split into the eq. M3 parameters (N, 9) and the link lengths (N, 3)
TABLE_I_COLUMNS = (TABLE_I_ROW.get(TABLE_I, "parameters"), TABLE_I_ROW.get(TABLE_I, "link_lengths"))


# ---- network ---------------------------------------------------------------------------
def test_history_buffer_interpolates_with_constant_prehistory():
    dt = 0.001
    buf = HistoryBuffer(2, 3, 1, dt, max_delay=0.3)
    buf.reset(np.arange(2), np.full((2, 3, 1), 7.0))  # m(0) = 7 for every source
    signal = lambda k: 7.0 + 2.0 * k * dt  # noqa: E731  linear in time: interpolation is exact
    for k in range(1, 501):
        buf.push(np.full((2, 3, 1), signal(k)))
    delay = np.array([[0.1234, 0.0, 0.0004], [0.29, 0.6e-3, 0.2]])
    out = buf.read(np.array([2, 0, 1]), delay)[..., 0]
    np.testing.assert_allclose(out, 7.0 + 2.0 * (0.5 - delay), atol=1e-12)
    # before t = 0 the constant pre-history m(0) is returned
    buf.reset(np.array([1]), np.full((1, 3, 1), -1.0))  # env 1 restarts, env 0 goes on
    out = buf.read(np.array([0, 1, 2]), np.array([[0.01, 0.02, 0.03], [0.01, 0.2, 0.0]]))[..., 0]
    np.testing.assert_allclose(out[1], -1.0)
    with pytest.raises(DelayError, match="negative"):
        buf.read(np.array([0, 1, 2]), np.array([[-0.01, 0.0, 0.0], [0.0, 0.0, 0.0]]))
    with pytest.raises(DelayError, match="exceeds"):
        buf.read(np.array([0, 1, 2]), np.array([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]]))


def test_history_buffer_pushes_message_parts_in_place():
    """Parts along the last axis are the concatenated message, in lock-step and after one
    env restarted (its slot then differs from the others'); a wrong size is refused before
    anything is written."""
    rng = np.random.default_rng(3)
    whole, parts = (HistoryBuffer(3, 2, 4, 0.001, max_delay=0.01) for _ in range(2))
    for buf in (whole, parts):
        buf.reset(np.arange(3), np.zeros((3, 2, 4)))
    for k in range(25):
        if k == 6:
            for buf in (whole, parts):
                buf.reset(np.array([1]), np.ones((1, 2, 4)))
        e, r = rng.normal(size=(3, 2, 2)), rng.normal(size=(3, 2, 2))
        whole.push(np.concatenate([e, r], axis=-1))
        parts.push((e, r))
    np.testing.assert_array_equal(parts.data, whole.data)
    with pytest.raises(DelayError, match="size 2"):
        parts.push((e,))
    np.testing.assert_array_equal(parts.step, whole.step)


def test_history_buffer_read_matches_plain_interpolation():
    """The flat-index read is per-edge linear interpolation with constant pre-history, also
    for envs that restarted (their ring position differs) and delays across the whole ring."""
    rng = np.random.default_rng(5)
    buf = HistoryBuffer(4, 3, 2, 0.001, max_delay=0.02)
    buf.reset(np.arange(4), rng.normal(size=(4, 3, 2)))
    sources = np.array([1, 2, 0, 0])
    for k in range(60):
        if k == 40:
            buf.reset(np.array([2]), rng.normal(size=(1, 3, 2)))
        buf.push(rng.normal(size=(4, 3, 2)))
        delay = rng.uniform(0.0, 0.02, size=(4, 4))
        np.testing.assert_allclose(buf.read(sources, delay), buf.reference_read(sources, delay),
                                   rtol=1e-12, atol=1e-12)


def test_error_signal_kernels_match_their_plain_forms():
    rng = np.random.default_rng(11)
    x = rng.normal(size=(7, 5, 2))
    np.testing.assert_allclose(signals.ee_pair_sq(x), signals.reference_ee_pair_sq(x), rtol=1e-13)
    np.testing.assert_allclose(signals.planar_norm_sq(x), (x**2).sum(-1), rtol=1e-13)
    q = rng.normal(size=(7, 5, 3))
    np.testing.assert_allclose(signals.subtask_error(q), signals.reference_subtask_error(q),
                               rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(signals.joint_speed_sq(q), signals.reference_joint_speed_sq(q),
                               rtol=1e-13)
    jac = make_arm(*TABLE_I_COLUMNS).jacobian(rng.normal(size=(7, 3, 3)))
    np.testing.assert_allclose(signals.sigma_min(jac), signals.reference_sigma_min(jac),
                               rtol=1e-8, atol=1e-12)
    straight = make_arm(*TABLE_I_COLUMNS).jacobian(np.zeros((1, 3, 3)))
    np.testing.assert_allclose(signals.sigma_min(straight), 0.0, atol=1e-7)  # rank 1


def test_delay_laws_are_validated():
    laws = SinusoidalDelays([0.1, 0.12, 0.15], [0.06, 0.05, 0.14], [1.0, 0.5, 0.3])
    np.testing.assert_allclose(laws.max_rate, [0.06, 0.025, 0.042])
    np.testing.assert_allclose(laws.minimum, [0.04, 0.07, 0.01])
    assert laws.max_delay == pytest.approx(0.29)
    np.testing.assert_allclose(laws(np.array([np.pi / 2]))[0, 0], 0.16)
    with pytest.raises(DelayError, match=r"negative delay on edge\(s\) \[1\]"):
        SinusoidalDelays([0.1, 0.05], [0.06, 0.1], [1.0, 1.0])
    with pytest.raises(DelayError, match=r"rate too large.*\|dT/dt\| < 1"):
        SinusoidalDelays([2.0], [1.0], [1.0])  # rate reaches exactly 1
    with pytest.raises(DelayError, match="rate too large"):
        check_delay_samples(np.array([0.0, 0.0011]), dt=0.001)
    with pytest.raises(DelayError, match="negative"):
        check_delay_samples(np.array([0.1, -0.001]), dt=0.001)
    check_delay_samples(np.array([0.1, 0.1009]), dt=0.001)
    # through the environment's configuration (DelayError is a ConfigError)
    assert issubclass(DelayError, ConfigError)
    # d_12 = 0.96 < 1: accepted (docs/tasks/delayed_sync.md, "Departures from the paper" stress test)
    parallel_env(delay_scale=16.0)
    with pytest.raises(ConfigError, match="rate too large"):
        parallel_env(delay_scale=17.0)  # d_12 = 1.02
    with pytest.raises(ConfigError, match="negative delay"):
        parallel_env(delays=((0.1, 0.06, 1.0), (0.02, 0.05, 0.5), (0.15, 0.14, 0.3)))
    with pytest.raises(ConfigError, match="rate too large"):
        parallel_env(delays=((0.1, 0.06, 1.0), (2.0, 1.0, 1.0), (0.15, 0.14, 0.3)))
    with pytest.raises(ConfigError, match="delay_scale"):
        parallel_env(delay_scale=-1.0)
    with pytest.raises(ConfigError, match="num_envs"):
        BatchedSim(DelayedSync, DelayedSyncConfig(init_noise_deg=0.0, delay_scale=(1.0, 4.0)), num_envs=3)


# ---- model, filter, regressor ------------------------------------------------------------
def test_filter_discretization_matches_spec():
    af, bf, c = filter_matrices(0.5, 2.0, 50.0, 15.0)
    assert c == 1.5 and bf[0] == pytest.approx(25.25)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(af).real), [-49.97, -16.53], atol=5e-3)
    ad, bd = zoh(af, bf, 0.001)
    np.testing.assert_allclose(ad, [[0.98363489, -0.00096734], [0.00096734, 0.95122894]], atol=1e-8)
    np.testing.assert_allclose(bd, [0.02504356, -0.00145077], atol=1e-8)
    ad, bd = zoh(af, bf, 0.01)
    np.testing.assert_allclose(ad, [[0.84785567, -0.00720475], [0.00720475, 0.60649664]], atol=1e-8)
    np.testing.assert_allclose(bd, [0.23282571, -0.01078698], atol=1e-8)
    _, bf_lit, c_lit = filter_matrices(0.5, 2.0, 50.0, 15.0, "literal")
    # docs/tasks/delayed_sync.md, "Departures from the paper"
    assert c_lit == 2.5 and bf_lit[0] == pytest.approx(41.75)


def test_regressor_is_eq_m3():
    """Y(q, v, a) theta = M a + C(q, v) v + F_d v (eq. M3) with the M1 mapping, and the
    (M1) entries for robot 1 (docs/tasks/delayed_sync.md)."""
    arm = make_arm(*TABLE_I_COLUMNS)
    rng = np.random.default_rng(3)
    q, v, a = rng.normal(size=(3, 5, 3, 3))
    y = arm.regressor(q, v, a)[..., REGRESSOR_COLUMNS]
    np.testing.assert_allclose((y @ TABLE_I_COLUMNS[0][..., None])[..., 0], arm.inverse_dynamics(q, v, a),
                               atol=1e-12)
    robot_1 = M3_PARAMETERS.bind(TABLE_I_COLUMNS[0][0])
    th1, th2, th3 = robot_1.theta
    r1, r2, r3 = robot_1.rho
    qq = q[0, 0]
    c2, c3, c23 = np.cos(qq[1]), np.cos(qq[2]), np.cos(qq[1] + qq[2])
    m = arm.mass_matrix(qq)[0]
    assert m[0, 0] == pytest.approx(th1 + th2 + th3 + 2 * r1 * c2 + 2 * r2 * c23 + 2 * r3 * c3)
    assert m[0, 2] == pytest.approx(th3 + r2 * c23 + r3 * c3)
    assert m[1, 1] == pytest.approx(th2 + th3 + 2 * r3 * c3)


def test_spec_initial_state_and_parameters():
    env = parallel_env()
    obs, infos = env.reset(seed=0)
    p = env.public.params
    np.testing.assert_allclose(p.theta_hat[0], [0.38016, 0.096, 0.0864, 1.01472, 0.31072, 0.036,
                                                4.24, 1.92, 0.88], rtol=1e-12)
    np.testing.assert_allclose(p.theta_hat[1, 0], 0.224)
    np.testing.assert_allclose(p.theta_hat[2, 6], 4.08)
    layout = env.public.obs_layout
    assert layout == OBS_LAYOUT and layout.width == 21

    def ix(a, name):
        return layout.get(obs[a], name)

    x0 = np.stack([ix(a, "x") for a in env.agents])
    np.testing.assert_allclose(x0, [[0.4562, 0.8467], [0.9500, 1.0552], [0.5105, 1.0880]], atol=1e-4)
    e0 = np.linalg.norm(np.stack([ix(a, "e") for a in env.agents]), axis=1)
    np.testing.assert_allclose(e0, [0.2495, 0.2943, 0.2670], atol=1e-4)
    s0 = [infos[a]["subtask_error"] for a in env.agents]
    np.testing.assert_allclose(s0, [-0.349, 0.175, 0.436], atol=1e-3)
    for a in env.agents:  # r_f(0) = 0, e_f(0) = 0, pre-history (e_j(0), 0)
        np.testing.assert_allclose(ix(a, "r_f"), 0.0, atol=1e-6)
        np.testing.assert_allclose(ix(a, "e_f"), 0.0)
    np.testing.assert_allclose(ix("arm_0", "neighbour_e"), ix("arm_1", "e"))
    np.testing.assert_allclose(ix("arm_2", "neighbour_e"), ix("arm_0", "e"))
    assert list(p.in_neighbour) == [1, 2, 0]
    assert list(parallel_env(ring="reverse").public.params.in_neighbour) == [2, 0, 1]


# ---- the paper's claims, 25 s, one batch ------------------------------------------------
@pytest.fixture(scope="module")
def paper_runs():
    variants = [{"synchronization": True}, {"synchronization": False},
                {"synchronization": True, "subtask": False},
                {"synchronization": True, "delay_scale": 4.0}]
    return run_variants(variants, episode_time=25.0, record_every=50).summaries


def test_sync_on_reference_numbers(paper_runs):
    """docs/tasks/delayed_sync.md, "What the expert achieves", synchronization on: UUB band, delayed sync
    error, meet before track."""
    on = paper_runs[0]
    assert not on["failed"]
    for rms in on["rms_tracking_error_per_arm"]:
        assert 0.008 <= rms <= 0.016
    for rms in on["rms_sync_error_per_edge"]:
        assert rms < 0.006
    assert on["t_meet"] is not None and on["t_track"] is not None
    assert on["t_meet"] < on["t_track"] and on["meet_before_track"]
    assert on["t_meet"] == pytest.approx(0.86, abs=0.05)
    assert on["t_track"] == pytest.approx(1.28, abs=0.05)
    np.testing.assert_allclose(on["rms_tracking_error_per_arm"], [0.0125, 0.0130, 0.0104], rtol=0.1)
    np.testing.assert_allclose(on["rms_sync_error_per_edge"], [0.0022, 0.0044, 0.0022], rtol=0.1)
    np.testing.assert_allclose(np.max(on["max_torque"], axis=1), [10.8, 9.4, 6.1], rtol=0.1)
    assert np.max(on["max_torque"]) < 25.0  # never saturates the action bound
    assert on["max_joint_speed"] <= 1.5 and on["min_sigma_j"] >= 0.18


def test_sync_off_loses_meet_before_track(paper_runs):
    on, off = paper_runs[0], paper_runs[1]
    assert not off["failed"]
    assert all(o > s for o, s in zip(off["rms_sync_error_per_edge"], on["rms_sync_error_per_edge"]))
    assert not off["meet_before_track"]
    np.testing.assert_allclose(off["rms_sync_error_per_edge"], [0.0086, 0.0111, 0.0055], rtol=0.1)


def test_subtask_on_and_off(paper_runs):
    on, off = paper_runs[0], paper_runs[2]
    assert on["rms_subtask_error"] < 0.1
    assert min(off["rms_subtask_error_per_arm"]) > 0.3
    np.testing.assert_allclose(off["rms_subtask_error_per_arm"], [0.58, 0.61, 0.77], rtol=0.1)


def test_delay_scale_4_stays_bounded(paper_runs):
    big = paper_runs[3]
    assert not big["failed"]
    assert big["max_tracking_error"] < 0.05 and big["max_sync_error"] < 0.05
    assert big["max_joint_speed"] < 5.0
    # docs/tasks/delayed_sync.md, "Departures from the paper"
    assert big["rms_tracking_error"] == pytest.approx(0.010, rel=0.15)
    assert big["rms_sync_error"] == pytest.approx(0.0075, rel=0.15)
    # docs/tasks/delayed_sync.md, "Departures from the paper": lost at c = 4
    assert not big["meet_before_track"]


# ---- shorter checks -----------------------------------------------------------------------
def test_five_arm_ring_transient():
    """docs/tasks/delayed_sync.md, "Departures from the paper": five arms in a ring meet (1.08 s) before they
    track (1.74 s)."""
    s = run_variants([{}], episode_time=2.5, n_agents=5).summaries[0]
    assert not s["failed"]
    assert s["t_meet"] == pytest.approx(1.08, abs=0.06)
    assert s["t_track"] == pytest.approx(1.74, abs=0.06)
    assert s["meet_before_track"]


def test_literal_filter_ablation_and_action_repeat():
    """docs/tasks/delayed_sync.md, "Departures from the paper": the literal filter (with its consistent
    controller) meets at about 1.27 s;
    docs/tasks/delayed_sync.md, "Departures from the paper": a 10 ms control period (action_repeat=10) gives
    the same transient."""
    lit = run_variants([{}], episode_time=2.0, filter_reading="literal").summaries[0]
    assert lit["t_meet"] == pytest.approx(1.27, abs=0.06) and not lit["failed"]
    rep = run_variants([{}], episode_time=2.0, action_repeat=10, record_every=1)
    s = rep.summaries[0]
    task = rep.sim.task
    assert task.dt == 0.001 and task.step_dt == pytest.approx(0.01) and rep.sim.max_cycles == 200
    # the core's clock: t = (control periods) * dt at every recorded env step, as before
    t = rep.trace["t"][:, 0]
    np.testing.assert_array_equal(t, np.arange(len(t)) * 10 * 0.001)
    assert rep.trace["tracking"].shape == (len(t), 1, 3) and rep.trace["q"].shape == (len(t), 1, 3, 3)
    assert s["t_meet"] == pytest.approx(0.86, abs=0.03) and s["t_track"] == pytest.approx(1.28, abs=0.03)


def test_no_velocity_in_observations():
    env = parallel_env(privileged_info=True)  # the true velocities, for this check only
    obs, infos = env.reset(seed=0)
    expert = make_expert(env)
    task = env.sim.task
    rows, vel = [], []
    for _ in range(1000):  # the transient: the arms move fast
        obs, _, _, _, infos = env.step(expert.act(obs))
        rows.append(np.stack([obs[a] for a in env.agents]))
        vel.append(np.stack([np.concatenate([infos[a]["privileged"]["dq"],
                                             infos[a]["privileged"]["dx"]]) for a in env.agents]))
    rows, vel = np.array(rows, dtype=float), np.array(vel)
    assert np.abs(vel).max() > 0.3
    for k in range(3):  # no observation entry tracks a joint or EE velocity
        for j in range(rows.shape[2]):
            for m in range(vel.shape[2]):
                assert np.abs(rows[:, k, j] - vel[:, k, m]).max() > 0.05, (k, j, m)
    # the observation is a function of positions, filter and history only
    before = task.observe().copy()
    task.dq[...] = np.random.default_rng(0).normal(size=task.dq.shape) * 5
    np.testing.assert_array_equal(task.observe(), before)
    assert set(infos["arm_0"]["privileged"]) >= {"dq", "dx", "neighbour_e", "neighbour_r_f",
                                                  "delay", "theta"}


def test_expert_reads_only_observations_and_public():
    """make_expert over the faces; the expert built from ``public`` alone gives the same."""
    env = parallel_env()
    obs, _ = env.reset(seed=0)
    pol = make_expert(env)
    core = make_expert_core(env.public)
    for _ in range(5):
        act = pol.act(obs)
        batch = np.stack([obs[a] for a in env.agents])[None]
        np.testing.assert_allclose(np.stack([act[a] for a in env.agents]), core.act(batch)[0],
                                   rtol=1e-6, atol=1e-7)
        obs, *_ = env.step(act)
    # the id draws a noisy start by default; init_noise_deg=0 is the paper's q(0)
    genv = gymnasium.make("mrenvs/DelayedSync-v0", init_noise_deg=0.0, max_cycles=300)
    gobs, _ = genv.reset(seed=0)
    gpol = make_expert(genv, synchronization=False)
    for _ in range(300):
        gobs, rew, term, trunc, info = genv.step(gpol.act(gobs))
        if term or trunc:
            break
    assert trunc and not term and SUMMARY_KEY in info
    assert info["tracking_error"].shape == (3,) and "privileged" not in info
    genv.close()
    with pytest.raises(ValueError, match="synchronization"):
        make_expert(env, synchronization=[True, False])


def test_metrics_and_summary_in_infos():
    env = parallel_env(max_cycles=5)
    obs, infos = env.reset(seed=0)
    keys = {"tracking_error", "sync_error", "ee_distance", "max_pair_distance", "subtask_error",
            "torque_norm", "delay"}
    # flat floats with the same keys every step; privileged state only when asked for
    assert set(infos["arm_0"]) == keys and all(isinstance(v, float) for v in infos["arm_0"].values())
    pol = make_expert(env)
    while env.agents:
        obs, rew, term, trunc, infos = env.step(pol.act(obs))
        assert set(infos["arm_0"]) - {SUMMARY_KEY} == keys
    ep = infos["arm_1"][SUMMARY_KEY]
    for k in ("rms_tracking_error", "rms_sync_error", "rms_subtask_error", "t_meet", "t_track",
              "meet_before_track", "max_torque", "rms_torque", "torque_energy", "failed",
              "rms_ee_distance_per_pair", "rms_sync_error_per_edge"):
        assert k in ep
    assert ep["edges"] == ["arm_1->arm_0", "arm_2->arm_1", "arm_0->arm_2"]
    assert infos["arm_0"]["delay"] == pytest.approx(0.1 + 0.06 * np.sin(0.005))


def test_bad_input_raises():
    env = parallel_env()
    with pytest.raises(RuntimeError, match="before reset"):
        env.step({a: np.zeros(3) for a in env.possible_agents})
    env.reset(seed=0)
    good = {a: np.zeros(3, np.float32) for a in env.agents}
    with pytest.raises(ActionError, match="NaN"):
        env.step(good | {"arm_0": np.array([np.nan, 0, 0])})
    with pytest.raises(ActionError, match="NaN or inf"):
        env.step(good | {"arm_1": np.array([0, np.inf, 0])})
    with pytest.raises(ActionError, match="shape"):
        env.step(good | {"arm_2": np.zeros(4)})
    with pytest.raises(KeyError, match="unknown agent"):
        env.step(good | {"arm_8": np.zeros(3)})
    with pytest.raises(KeyError, match="unknown agent"):
        env.action_space("arm_-1")
    short = parallel_env(max_cycles=2)
    short.reset(seed=0)
    short.step(good)
    short.step(good)
    with pytest.raises(RuntimeError, match="after every agent is done"):
        short.step(good)
    bad_configs = [{"n_agents": 1}, {"ring": "undirected"}, {"filter_reading": "printed"},
                   {"estimate": "worse"}, {"torque_limit": 0.0}, {"action_repeat": 0},
                   {"dt": -0.001}, {"dt": 0.0}, {"control_dt": 0.001}, {"no_such_key": 1},
                   {"estimate_error": (0.1, 0.2)}, {"init_noise_deg": -1.0},
                   {"delays": ((0.1, 0.06),) * 3}, {"center": (0.6,)}, {"n_agents": 2.5}]
    for cfg in bad_configs:
        with pytest.raises(ConfigError):
            parallel_env(**cfg)
    with pytest.raises(ValueError, match="filter_reading"):
        make_expert_core(public_info(BatchedSim(DelayedSync, DelayedSyncConfig(**PAPER)).task),
                         filter_reading="printed")


def test_failure_terminates_and_is_flagged():
    env = parallel_env()
    obs, _ = env.reset(seed=0)
    env.sim.task.dq[0, 1] = 60.0  # a joint speed above the 50 rad/s limit
    obs, rew, term, trunc, infos = env.step({a: np.zeros(3) for a in env.agents})
    assert all(term.values()) and not env.agents
    assert infos["arm_0"][SUMMARY_KEY]["failed"] and infos["arm_0"][SUMMARY_KEY]["failure"] == "joint speed"


def test_failure_causes_are_named():
    """The first cause names the failure: a non-finite state and a stretched arm
    (sigma_min(J) = 0 at q_2 = q_3 = 0)."""
    for cause, q in (("non-finite state", None), ("singularity", (0.3, 0.0, 0.0))):
        env = parallel_env()
        env.reset(seed=0)
        task = env.sim.task
        if q is None:
            task.dq[0, 2] = np.nan
        else:
            task.q[0, 0] = q
        _, _, term, _, infos = env.step({a: np.zeros(3) for a in env.agents})
        assert all(term.values())
        assert infos["arm_0"][SUMMARY_KEY]["failed"] and infos["arm_0"][SUMMARY_KEY]["failure"] == cause


def test_more_arms_and_random_initial_state():
    for n in (2, 7):
        assert not run_variants([{}], episode_time=1.0, n_agents=n).summaries[0]["failed"]
    env = parallel_env(init_noise_deg=15.0)
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=3)
    c, _ = env.reset(seed=4)
    np.testing.assert_array_equal(a["arm_0"], b["arm_0"])
    assert not np.allclose(a["arm_0"][:3], c["arm_0"][:3])


def test_frames_and_paper_figures(tmp_path):
    env = parallel_env(render_mode="rgb_array", max_cycles=30)
    obs, _ = env.reset(seed=0)
    pol = make_expert(env)
    for _ in range(30):
        obs, *_ = env.step(pol.act(obs))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0
    paths = draw_paper_figures(tmp_path, episode_time=1.0)
    assert len(paths) == 3 and all(p.exists() and p.stat().st_size > 10_000 for p in paths)


def test_registered():
    assert "delayed_sync" in mrenvs.TASKS
    assert "mrenvs/DelayedSync-v0" in gymnasium.registry


# ---- longer checks (pytest -m slow) -----------------------------------------------------------
@pytest.mark.slow
def test_robustness_variants_25s():
    """docs/tasks/delayed_sync.md, "What the expert achieves" over-estimated model ``(1 + eps) theta``;
    docs/tasks/delayed_sync.md, "Departures from the paper" literal filter within
    10 % of the default in steady state; docs/tasks/delayed_sync.md, "Departures from the paper" stress test
    (delay x8, x16) bounded."""
    over = run_variants([{}], estimate="over").summaries[0]
    for rms in over["rms_tracking_error_per_arm"]:
        assert 0.0085 * 0.9 <= rms <= 0.0104 * 1.1
    for rms in over["rms_sync_error_per_edge"]:
        assert 0.0017 * 0.9 <= rms <= 0.0033 * 1.1
    lit = run_variants([{}], filter_reading="literal").summaries[0]
    assert lit["rms_tracking_error"] == pytest.approx(0.0130, rel=0.1)  # worst arm
    np.testing.assert_allclose(lit["rms_tracking_error_per_arm"], [0.0125, 0.0130, 0.0104], rtol=0.15)
    stress = run_variants([{"delay_scale": 8.0}, {"delay_scale": 16.0}]).summaries
    for s in stress:
        assert not s["failed"]
        assert s["rms_tracking_error"] <= 0.012 * 1.1 and s["rms_sync_error"] <= 0.012 * 1.1


@pytest.mark.slow
def test_five_arm_ring_25s():
    """docs/tasks/delayed_sync.md, "Departures from the paper": stable, tracking RMS <= 0.013 m, delayed sync
    RMS <= 0.0046 m, RMS s_4 ~ 0.097."""
    s = run_variants([{}], n_agents=5).summaries[0]
    assert not s["failed"] and s["meet_before_track"]
    assert s["rms_tracking_error"] <= 0.013 * 1.1
    assert s["rms_sync_error"] <= 0.0046 * 1.1
    assert s["rms_subtask_error_per_arm"][3] == pytest.approx(0.097, rel=0.15)


def test_environment_delivers_delayed_messages():
    """Zero delay: the neighbour's current message (pushed before it is read); a constant
    delay of 7 ms: exactly the message of 7 steps earlier (docs/tasks/delayed_sync.md, "Departures from the
    paper")."""
    for delay, lag in ((0.0, 0), (0.007, 7)):
        env = parallel_env(delays=((delay, 0.0, 0.0),) * 3, privileged_info=True)
        obs, infos = env.reset(seed=0)
        pol = make_expert(env)
        layout = env.public.obs_layout
        sent, got = [], []
        for _ in range(40):
            obs, _, _, _, infos = env.step(pol.act(obs))
            priv = infos["arm_0"]["privileged"]
            sent.append(np.concatenate([priv["neighbour_e"], priv["neighbour_r_f"]]))
            got.append(np.concatenate([layout.get(obs["arm_0"], "neighbour_e"),
                                       layout.get(obs["arm_0"], "neighbour_r_f")]))
        sent, got = np.array(sent), np.array(got)
        np.testing.assert_allclose(got[lag:], sent[: len(sent) - lag], atol=1e-6)
