"""The dislodging task (issue 4): plant, trigger, expert reference values (docs/tasks/dislodging.md, "What the
expert achieves"), faces.

The six paper runs and the 20 random initial conditions are single batched simulations
(``case`` may be a tuple cycled over the envs of a batch).
"""

from __future__ import annotations

import math
import warnings

import gymnasium
import numpy as np
import pytest
from vector_infos import assert_same_infos

import mrenvs
from baselines import EXPERTS, make_expert
from baselines.dislodging import (
    DislodgingExpert,
    EventTriggerWrapper,
    TimeTriggeredExpert,
    sig,
    transformation,
)
from baselines.reproduce import draw_paper_figures
from baselines.reproduce.dislodging import run_expert as _run_expert
from mrenvs.core.config import ConfigError
from mrenvs.core.sim import BatchedSim
from mrenvs.core.validation import ActionError
from mrenvs.faces.infos import SUMMARY_KEY
from mrenvs.faces.parallel import public_info
from mrenvs.network.triggers import ChangeDetector, RelativeThresholdTrigger
from mrenvs.recording import vector_summaries
from mrenvs.robots import DynamicUnicycle
from mrenvs.robots.dynamic_unicycle import WheelRadiusDisturbance
from mrenvs.tasks.dislodging import ENEMY, OBS_LAYOUT, PURSUER, RECORD_LAYOUT, Dislodging, DislodgingConfig
from mrenvs.tasks.dislodging_scenario import BAND, paper_enemy, ppf_bounds

#: every face draws a random start by default; the tests here mean the paper's case I (Example 1)
#: unless they name another, so they say so through these
PAPER = {"case": "I"}


def paper_env(name, **config):
    return mrenvs.parallel_env(name, **{**PAPER, **config})


def run_expert(config=None, **kwargs):
    return _run_expert({**PAPER, **(config or {})}, **kwargs)


# ---- plant ---------------------------------------------------------------------------------


def test_derived_numbers_spec_1_3():
    m = DynamicUnicycle()
    assert m.m_e == pytest.approx(32.0)
    assert m.inertia == pytest.approx(19.455)
    assert m.m1 == pytest.approx(0.37455, abs=1e-5)
    assert m.m2 == pytest.approx(-0.01455, abs=1e-5)
    assert m.c == pytest.approx(0.135)
    assert m.m_v == pytest.approx(1 / 4.8)
    assert m.m_omega == pytest.approx(1 / 3.891)
    phi_v, phi_w = m.true_parameters()
    np.testing.assert_allclose(phi_v, [1.35, 66.6667, 0, 4.8], atol=1e-4)
    np.testing.assert_allclose(phi_w, [1.8, 0, 50, 3.891], atol=1e-4)
    mi = DynamicUnicycle(include_Iw=True)
    assert mi.m_v == pytest.approx(0.205479, abs=1e-6)
    assert mi.m_omega == pytest.approx(0.253743, abs=1e-6)


def test_reduced_dynamics_eq3():
    m = DynamicUnicycle()
    rng = np.random.default_rng(0)
    state = rng.normal(size=(4, 3, 5))
    u = rng.normal(scale=50, size=(4, 3, 2))
    d = m.derivative(state, u)
    phi, v, w = state[..., 2], state[..., 3], state[..., 4]
    np.testing.assert_allclose(d[..., 0] * np.sin(phi) - d[..., 1] * np.cos(phi), 0, atol=1e-12)
    beta_v = 1.35 * w**2 - 66.66666667 * v
    beta_w = -1.8 * v * w - 50 * w
    np.testing.assert_allclose(d[..., 3], (beta_v + u[..., 0] + u[..., 1]) / 4.8, rtol=1e-8)
    np.testing.assert_allclose(d[..., 4], (beta_w + u[..., 0] - u[..., 1]) / 3.891, rtol=1e-8)
    # physical reading: m_v = 1/(m_e r), m_omega = b/(I r); nominal radius override is a no-op
    np.testing.assert_allclose(m.derivative(state, u, radius=np.full((4, 3), 0.15)), d)
    assert m.m_v == pytest.approx(1 / (32 * 0.15))
    # holding 2 m/s needs about 133 N·m of u_v (docs/tasks/dislodging.md, "The paper's cases")
    hold = m.derivative(np.array([0, 0, 0, 2.0, 0]), np.array([66.6667, 66.6667]))
    assert abs(hold[3]) < 1e-3
    np.testing.assert_allclose(m.saturate(np.array([2000.0, -3000.0])), [1000, -1000])
    assert DynamicUnicycle(torque_limit=None).saturate(np.array([5e4]))[0] == 5e4
    with pytest.raises(ValueError, match="torque_limit"):
        DynamicUnicycle(torque_limit=0.0)


def test_wheel_radius_disturbance_spec_1_4():
    dist = WheelRadiusDisturbance(num_envs=2, horizon=1.0, r_hold=0.1)
    dist.reset(np.arange(2), [np.random.default_rng(3), np.random.default_rng(4)])
    t = np.array([0.0, 0.0])
    r0 = dist.value(t)
    assert np.all((r0 >= 0.12) & (r0 <= 0.18)) and r0[0] != r0[1]
    np.testing.assert_array_equal(dist.value(t + 0.09), r0)         # held within r_hold
    assert np.all(dist.value(t + 0.1) != r0)                          # redrawn after it
    again = WheelRadiusDisturbance(2, 1.0, 0.1)
    again.reset(np.arange(2), [np.random.default_rng(3), np.random.default_rng(4)])
    np.testing.assert_array_equal(again.table, dist.table)            # seeded
    m = DynamicUnicycle()
    co = m.coefficients(np.array([0.12, 0.15, 0.18]))
    np.testing.assert_allclose(co["c"] / np.array([0.12, 0.15, 0.18]) ** 2, 0.135 / 0.0225)


# ---- network ------------------------------------------------------------------------------


def test_relative_threshold_trigger_eq36():
    trig = RelativeThresholdTrigger(2, sigma=[0.1, 0.0], g=[1.0, 0.5])
    held = trig.step(np.array([[10.0, 1.0], [0.0, 0.0]]), np.zeros(2))
    assert trig.transmitted.all() and trig.count.tolist() == [[1, 1], [1, 1]]
    np.testing.assert_array_equal(held, [[10, 1], [0, 0]])
    # threshold sigma |u_held| + g = 2.0 (ch 0, env 0); 1.9 below, 2.0 fires
    trig.step(np.array([[11.9, 1.4], [0.9, 0.49]]), np.full(2, 0.01))
    assert not trig.transmitted.any()
    held = trig.step(np.array([[12.0, 1.5], [1.0, 0.2]]), np.full(2, 0.03))
    assert trig.transmitted.tolist() == [[True, True], [True, False]]
    np.testing.assert_array_equal(held, [[12, 1.5], [1.0, 0.0]])
    assert trig.max_interval[0, 0] == pytest.approx(0.03)
    trig.reset(np.array([1]))
    trig.step(np.array([[12.0, 1.5], [1.0, 0.0]]), np.full(2, 0.04))
    assert trig.transmitted.tolist() == [[False, False], [True, True]]
    # the log is updated in place; a returned held value is the caller's own copy
    np.testing.assert_array_equal(held, [[12, 1.5], [1.0, 0.0]])
    assert trig.last_time[1].tolist() == [0.04, 0.04] and np.isnan(trig.max_interval[1]).all()
    assert trig.max_interval[0, 0] == pytest.approx(0.03)
    trig.reset(np.array([0]))
    assert np.isnan(trig.last_time[0]).all() and np.isnan(trig.min_interval[0]).all()
    assert trig.held[0].tolist() == [0.0, 0.0] and trig.count[0].tolist() == [0, 0]
    tt = RelativeThresholdTrigger(1, 0.5, 1.0, channels=2, always=True)
    for k in range(5):
        tt.step(np.ones((1, 2)), np.full(1, 0.01 * k))
    assert tt.count.tolist() == [[5, 5]]
    with pytest.raises(ValueError):
        RelativeThresholdTrigger(1, sigma=1.0, g=0.1, channels=1)
    det = ChangeDetector(1, 2)
    det.step(np.array([[1.0, 2.0]]), np.zeros(1))
    det.step(np.array([[1.0, 3.0]]), np.full(1, 0.01))
    assert det.count.tolist() == [[1, 2]]


def test_triggers_match_a_plain_per_channel_loop():
    """The batched logs (channel-major rows, transposed views) against the rule written out
    env by env and channel by channel, over random commands with resets in between."""
    rng = np.random.default_rng(4)
    E, C = 5, 2
    sigma, g = np.array([0.05, 0.2]), np.array([0.1, 0.3])
    trig, det = RelativeThresholdTrigger(E, sigma, g), ChangeDetector(E, C)
    ref = {name: {"held": np.zeros((E, C)), "last": np.full((E, C), np.nan),
                  "count": np.zeros((E, C), int), "max": np.full((E, C), np.nan),
                  "min": np.full((E, C), np.nan), "started": np.zeros(E, bool)}
           for name in ("trigger", "detector")}
    for k in range(60):
        t = np.full(E, 0.01 * k)
        command = np.round(rng.normal(size=(E, C)), 1)  # repeated values: the detector holds some
        if k % 17 == 16:
            trig.reset(np.array([1, 3]))
            det.reset(np.array([1, 3]))
            for r in ref.values():
                r["held"][[1, 3]], r["count"][[1, 3]], r["started"][[1, 3]] = 0.0, 0, False
                r["last"][[1, 3]] = r["max"][[1, 3]] = r["min"][[1, 3]] = np.nan
        held, fired = trig.step(command, t), det.step(command, t)
        for name, r in ref.items():
            for e in range(E):
                for c in range(C):
                    u = r["held"][e, c]
                    fire = (not r["started"][e]) or (
                        abs(command[e, c] - u) >= sigma[c] * abs(u) + g[c] if name == "trigger"
                        else command[e, c] != u)
                    if fire:
                        gap = t[e] - r["last"][e, c]
                        if np.isfinite(gap):
                            r["max"][e, c] = np.fmax(r["max"][e, c], gap)
                            r["min"][e, c] = np.fmin(r["min"][e, c], gap)
                        r["last"][e, c], r["held"][e, c] = t[e], command[e, c]
                        r["count"][e, c] += 1
            r["started"][:] = True
        np.testing.assert_array_equal(held, ref["trigger"]["held"])
        np.testing.assert_array_equal(fired, det.transmitted)
        for log, r in ((trig, ref["trigger"]), (det, ref["detector"])):
            np.testing.assert_array_equal(log.held, r["held"])
            np.testing.assert_array_equal(log.count, r["count"])
            np.testing.assert_array_equal(log.last_time, r["last"])
            np.testing.assert_array_equal(log.max_interval, r["max"])
            np.testing.assert_array_equal(log.min_interval, r["min"])
    assert 0 < det.count.sum() < 60 * E * C and 0 < trig.count.sum() < det.count.sum()


# ---- expert helpers ------------------------------------------------------------------------


def test_signed_power_and_transformation():
    s = np.array([-8.0, -1e-3, 0.0, 2.0])
    out = sig(s, 47 / 101)
    assert np.isfinite(out).all()
    np.testing.assert_allclose(out, np.sign(s) * np.abs(s) ** (47 / 101))
    # no overflow (docs/tasks/dislodging.md, "Departures from the paper")
    l, rho = transformation(np.array([0.0, 1e4]), chi=4.0, Q=20.0)
    np.testing.assert_allclose(l, [1.0, 20.0])
    np.testing.assert_allclose(rho, [4 * (1 - 1 / 20), 0.0], atol=1e-12)
    B = ppf_bounds(np.array([0.0, 1e3]), 0.25)
    np.testing.assert_allclose(B, [[1, 1, 1, 1], [0.2, 0.05, 0.1, 0.05]])
    # Ex. 2 junction: C^1 at 5 pi with the reconstructed heading
    a = paper_enemy(2, np.array([5 * np.pi - 1e-9, 5 * np.pi]))
    np.testing.assert_allclose([a[0][0], a[1][0], a[2][0]], [a[0][1], a[1][1], a[2][1]], atol=1e-6)
    np.testing.assert_allclose([a[0][1], a[1][1], a[2][1]], [0, 24, np.pi], atol=1e-9)


# ---- reference values (docs/tasks/dislodging.md, "What the expert achieves")
# ---------------------------------------------------------

#: docs/tasks/dislodging.md, "What the expert achieves" table: Tc_v, Tc_w per case (reference
#: simulation)
REFERENCE_TC = {1: [(0.18, 0.63), (0.09, 0.69), (0.10, 0.23)],
                2: [(1.07, 0.92), (1.07, 0.84), (1.07, 0.16)]}


@pytest.mark.parametrize("example", [1, 2])
def test_paper_cases_reference_values(example):
    sums = run_expert({"example": example, "case": ("I", "II", "III")}, num_envs=3).summaries
    band = (-0.05, 0.2, -0.05, 0.1)
    for k, s in enumerate(sums):
        case = ("I", "II", "III")[k]
        assert not s["failure"], (example, case, s["failure_reason"])
        assert s["steps_outside_funnel"] == 0                       # never left the PPF funnel
        assert s["safety_cost"] == 0                                # none after the grace period
        assert s["transmissions_tt"] == (6000 if example == 1 else 5000)
        z_v, z_w = s["final_e_v"] - 1.0, s["final_e_omega"]
        assert band[0] < z_v < band[1] and band[2] < z_w < band[3]  # ends inside the hard band
        assert s["convergence_time"] is not None and s["convergence_time"] < 1.5
        tc_v, tc_w = REFERENCE_TC[example][k]
        assert s["convergence_time_v"] == pytest.approx(tc_v, abs=0.06)
        assert s["convergence_time_omega"] == pytest.approx(tc_w, abs=0.06)
        assert s["steps_outside_band"] > 0                          # every paper IC starts outside H
        assert s["max_interval_v"] is not None and s["min_interval_v"] == pytest.approx(0.01)
        # the env's count equals the expert's up to samples at the wheel limit, where the
        # clipped value sent may stay equal (or both channels change) on one expert transmission
        n_exp = s["expert_transmissions"]
        at_limit = round(s["fraction_at_limit"] * s["transmissions_tt"])
        assert at_limit <= 20
        assert abs(s["transmissions_v"] - n_exp[0]) <= at_limit
        assert abs(s["transmissions_w"] - n_exp[1]) <= at_limit
    saving_i = sums[0]["saving"]
    if example == 1:
        assert 0.70 <= saving_i <= 0.88, saving_i                   # paper 78.408 %
        for s in sums:                                               # steady distance, not z -> 0
            assert s["final_e_v"] == pytest.approx(1.107, abs=0.01)
            assert s["mean_e_v"] == pytest.approx(1.107, abs=0.01)
            assert s["final_e_v"] - 1.0 > 0.08
    else:
        assert 0.60 <= saving_i <= 0.80, saving_i                   # paper 63.020 %
        for s in sums:
            assert s["final_e_v"] == pytest.approx(1.13, abs=0.015)


@pytest.mark.slow  # ~11 s; the paper cases' reference values run at the default substeps in the default run
def test_default_substeps_are_accurate():
    """The default 2 RK4 sub-steps per 10 ms sample against 10 x 1 ms, open loop:
    the same held torques (the expert's, recorded at 10 sub-steps) over a whole episode."""
    assert DislodgingConfig().substeps == 2
    cfg = {"example": 2, "case": "III"}
    fine = BatchedSim(Dislodging, DislodgingConfig(**cfg, substeps=10), 1)
    coarse = BatchedSim(Dislodging, DislodgingConfig(**cfg), 1)
    obs = fine.reset(seed=0)
    coarse.reset(seed=0)
    expert = DislodgingExpert(public_info(fine.task))
    worst = np.zeros(5)
    for _ in range(fine.max_cycles):
        a = expert.act(obs)
        obs, *_ = fine.step(a)
        coarse.step(a)
        worst = np.maximum(worst, np.abs(fine.task.x["robot"][0] - coarse.task.x["robot"][0]))
    assert worst[0] < 1e-4 and worst[1] < 1e-4      # position (m)
    assert worst[3] < 5e-5 and worst[4] < 2e-5      # v (m/s), omega (rad/s)


def test_random_initial_conditions_no_failure():
    cfg = DislodgingConfig(case="random")
    sim = BatchedSim(Dislodging, cfg, num_envs=20)
    obs = sim.reset(seed=123)
    # docs/tasks/dislodging.md, "Gymnasium defaults" draws lie inside F(0) and the forward half-plane
    assert np.all(np.abs(OBS_LAYOUT.get(obs[:, 0], "z")) < 1)
    assert np.all(np.abs(OBS_LAYOUT.get(obs[:, 0], "e_omega")) < np.pi / 2)
    res = run_expert({"case": "random"}, num_envs=20, seed=123)
    for s in res.summaries:
        assert not s["failure"] and s["steps_outside_funnel"] == 0 and s["safety_cost"] == 0
        assert s["convergence_time"] is not None and s["convergence_time"] < 1.5
        assert 0.70 <= s["saving"] <= 0.90


def test_time_triggered_transmits_every_step():
    # a box wide enough for the raw commands: the env receives every held value as sent
    s = run_expert({"episode_time": 3.0, "channel_bound": 1e6}, event_triggered=False).summaries[0]
    assert s["transmissions_tt"] == 300
    assert s["transmissions_v"] == s["transmissions_w"] == 300
    assert s["expert_transmissions"] == [300, 300]
    assert s["saving"] == 0.0 and s["max_interval_v"] == pytest.approx(0.01)
    # default box (2 U_max): the expert still transmits every sample; the env may see a repeated
    # wheel-clipped value only on samples at the torque limit
    s = run_expert({"episode_time": 3.0}, event_triggered=False).summaries[0]
    assert s["expert_transmissions"] == [300, 300]
    at_limit = round(s["fraction_at_limit"] * 300)
    assert 300 - at_limit <= s["transmissions_v"] <= 300 and 300 - at_limit <= s["transmissions_w"]
    env = paper_env("dislodging", max_cycles=50)
    assert isinstance(TimeTriggeredExpert(env.public), DislodgingExpert)
    assert TimeTriggeredExpert(env.public).trigger.always


@pytest.mark.parametrize("example,case,alpha_w,torque", [
    (1, "I", -30.8, 1.9e4), (1, "II", 43.7, 6.0e4), (2, "I", -55.2, 1.5e5)])
def test_first_sample_matches_spec_9_1(example, case, alpha_w, torque):
    """docs/tasks/dislodging.md, "Departures from the paper": first virtual control alpha_w(0) and
    first-sample wheel torque (no limit)."""
    sim = BatchedSim(Dislodging, DislodgingConfig(example=example, case=case, torque_limit=None), 1)
    obs = sim.reset(seed=0)
    expert = DislodgingExpert(public_info(sim.task))
    sim.step(expert.act(obs))
    assert expert.alpha_prev[0, 1] == pytest.approx(alpha_w, abs=0.05)
    assert np.abs(sim.task.u).max() == pytest.approx(torque, rel=0.03)


def test_no_torque_limit_paper_gains_diverge():
    """The per-wheel limit (docs/tasks/dislodging.md, "Departures from the paper") is what keeps the paper's
    gains finite."""
    for example in (1, 2):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            free = run_expert({"example": example, "torque_limit": None, "max_cycles": 100})
        s = free.summaries[0]
        assert s["failure"] and s["failure_time"] <= 0.05, s
        assert s["max_abs_torque"] > 1e4
        limited = run_expert({"example": example, "max_cycles": 100}).summaries[0]
        assert not limited["failure"] and limited["max_abs_torque"] <= 1000.0


# ---- other enemies, disturbance, two players ----------------------------------------------


@pytest.mark.parametrize("enemy", ["line", "fast_circle", "weave"])
def test_off_paper_enemies_short(enemy):
    s = run_expert({"enemy": enemy, "episode_time": 8.0}).summaries[0]
    assert not s["failure"] and s["safety_cost"] == 0 and s["convergence_time"] is not None


def test_wheel_radius_disturbance_runs():
    cfg = {"example": 2, "wheel_radius_disturbance": True, "r_hold": 0.01, "episode_time": 5.0}
    s = run_expert(cfg).summaries[0]
    assert not s["failure"] and s["r_hold"] == 0.01
    env = paper_env("dislodging", **cfg)
    obs, _ = env.reset(seed=0)
    radii = set()
    for _ in range(5):
        _, _, _, _, infos = env.step({PURSUER: np.zeros(2, np.float32)})
        radii.add(infos[PURSUER]["wheel_radius"])
    assert len(radii) == 5 and all(0.12 <= r <= 0.18 for r in radii)


def test_adversarial_enemy_two_player():
    env = paper_env("dislodging", enemy="agent", max_cycles=300)
    assert env.possible_agents == [PURSUER, ENEMY]
    pol = make_expert(env)
    obs, _ = env.reset(seed=0)
    pol.reset()
    while env.agents:
        act = pol.act(obs)
        act[ENEMY] = np.array([1.0, 1.0], np.float32)   # full speed, hardest turn
        obs, rew, term, trunc, infos = env.step(act)
        assert rew[ENEMY] == pytest.approx(-rew[PURSUER])
        assert "cost" in infos[ENEMY]
    layout = env.public.obs_layout
    assert layout.get(obs[PURSUER], "v_d") == pytest.approx(5.0)
    assert layout.get(obs[PURSUER], "omega_d") == pytest.approx(0.5)
    ep = infos[PURSUER][SUMMARY_KEY]
    assert infos[ENEMY][SUMMARY_KEY] == ep  # one summary, on every agent
    assert set(ep) >= {"failure", "safety_cost", "transmissions_v", "transmissions_w",
                       "transmissions_tt", "saving", "convergence_time"}


# ---- faces, expert, wrapper -----------------------------------------------------------------


def test_gym_id_and_make_expert():
    assert EXPERTS["dislodging"] is DislodgingExpert
    # the id defaults to random starts; case I is the paper's (Table 2)
    env = gymnasium.make("mrenvs/Dislodging-v0", case="I", max_cycles=200)
    assert env.observation_space.shape == (23,) and env.action_space.shape == (2,)
    pol = make_expert(env)
    obs, info = env.reset(seed=0)
    pol.reset()
    total_cost = 0.0
    for _ in range(200):
        obs, r, term, trunc, info = env.step(pol.act(obs))
        total_cost += float(info["cost"].sum())
        if term or trunc:
            break
    assert trunc and not term and info[SUMMARY_KEY]["failure"] is False
    assert set(info) >= {"e_v", "e_omega", "z_v", "z_omega", "funnel_margin", "band_margin",
                         "transmit_v", "transmit_omega", "u1", "u2", "cost"}
    assert info["e_v"].shape == (1,) and info["cost"].shape == (1,)  # one value per agent
    assert total_cost == 0.0                                   # grace period (2 s) not over
    venv = gymnasium.make_vec("mrenvs/Dislodging-v0", num_envs=2, case="I", max_cycles=20)
    vpol = make_expert(venv)
    obs, _ = venv.reset(seed=0)
    vpol.reset()
    ended = {}
    for _ in range(25):                                         # crosses an autoreset
        obs, r, term, trunc, info = venv.step(vpol.act(obs))
        assert info["e_v"].shape == (2, 1) and info["_e_v"].all()
        ended.update(vector_summaries(info))
    assert np.isfinite(obs).all()
    assert sorted(ended) == [0, 1] and not any(s["failure"] for s in ended.values())


def test_event_trigger_wrapper_equal_communication():
    cfg = {"episode_time": 10.0}
    base = run_expert(cfg).summaries[0]
    sim = BatchedSim(Dislodging, DislodgingConfig.from_kwargs(**PAPER, **cfg), num_envs=1)
    public = public_info(sim.task)
    wrapped = EventTriggerWrapper(TimeTriggeredExpert(public), public)
    obs = sim.reset(seed=0)
    done = False
    while not done:
        obs, _, term, trunc = sim.step(wrapped.act(obs))
        done = bool(term.any() or trunc.any())
    s = sim.task.summary(0)
    assert not s["failure"]
    assert s["saving"] == pytest.approx(base["saving"], abs=0.03)
    np.testing.assert_array_equal(wrapped.trigger.count[0], [s["transmissions_v"], s["transmissions_w"]])
    # a constant command transmits once per channel
    const = EventTriggerWrapper(lambda o: np.full(o.shape[:2] + (2,), 0.05), public)
    obs = sim.reset(seed=0)
    for _ in range(20):
        obs, *_ = sim.step(const.act(obs))
    assert const.trigger.count.tolist() == [[1, 1]]


def test_render_and_paper_figures(tmp_path):
    env = paper_env("dislodging", render_mode="rgb_array", max_cycles=5)
    env.reset(seed=0)
    env.step({PURSUER: np.zeros(2, np.float32)})
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape[2] == 3 and frame.std() > 0
    paths = draw_paper_figures("dislodging", tmp_path / "figures", episode_time=4.0)
    assert len(paths) == 4 and all(p.suffix == ".png" and p.stat().st_size > 10_000 for p in paths)


# ---- named record, textbook references of the fast paths --------------------------------


def test_observation_and_record_are_published_by_name():
    env = paper_env("dislodging", max_cycles=5)
    layout = env.public.obs_layout
    assert layout is OBS_LAYOUT and layout.width == env.observation_space(PURSUER).shape[0] == 23
    assert set(layout.names) >= {"t", "e_v", "e_omega", "z", "sin_theta", "cos_theta", "v", "omega",
                                 "v_d", "omega_d", "funnel", "channel_torque", "enemy_offset"}
    # the record is the observation followed by what only the task reads
    assert RECORD_LAYOUT.fields[:len(OBS_LAYOUT)] == OBS_LAYOUT.fields
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step({PURSUER: np.full(2, 0.3, np.float32)})
    task = env.sim.task
    for name in OBS_LAYOUT.names:
        np.testing.assert_array_equal(layout.get(obs[PURSUER], name),
                                      task.geom[name][0].astype(np.float32), err_msg=name)
    low, high = layout.get(task.obs_low, "channel_torque"), layout.get(task.obs_high, "channel_torque")
    assert low.tolist() == [-2000.0, -2000.0] and high.tolist() == [2000.0, 2000.0]


def _textbook_record(robot: np.ndarray, enemy: np.ndarray, t: np.ndarray, rate: float) -> dict:
    """Eqs. 5-7, 11, 14-15, 28 and the band margins of eqs. 12-13, written as in the paper."""
    x, y, phi = robot[:, 0], robot[:, 1], robot[:, 2]
    x_d, y_d, phi_d = enemy[:, 0], enemy[:, 1], enemy[:, 2]
    x_t = np.cos(phi) * (x_d - x) + np.sin(phi) * (y_d - y)           # eq. 5
    y_t = -np.sin(phi) * (x_d - x) + np.cos(phi) * (y_d - y)
    e_v = np.sqrt((x - x_d) ** 2 + (y - y_d) ** 2)                     # eq. 6
    e_w = np.arctan2(y_t, x_t)                                         # eq. 7
    theta = e_w + phi - phi_d                                          # eq. 28
    z_v, z_w = e_v - BAND["Ebar_v"], e_w - BAND["Ebar_w"]              # eq. 11
    B = np.array([1.0, 1.0, 1.0, 1.0]) - np.array([0.2, 0.05, 0.1, 0.05])
    B = B[None] * np.exp(-rate * t)[:, None] + np.array([0.2, 0.05, 0.1, 0.05])  # eq. 14
    funnel = np.minimum.reduce([B[:, 0] - z_v, z_v + B[:, 1], B[:, 2] - z_w, z_w + B[:, 3]])  # eq. 15
    h_v = np.minimum(BAND["E1v"] - BAND["Ebar_v"] - z_v, z_v - (BAND["E2v"] - BAND["Ebar_v"]))
    h_w = np.minimum(BAND["E1w"] - BAND["Ebar_w"] - z_w, z_w - (BAND["E2w"] - BAND["Ebar_w"]))
    return {"e_v": e_v, "e_omega": e_w, "z": np.stack([z_v, z_w], -1), "theta": theta,
            "sin_theta": np.sin(theta), "cos_theta": np.cos(theta), "sin_phi": np.sin(phi),
            "cos_phi": np.cos(phi), "enemy_offset": np.stack([x_d - x, y_d - y], -1), "funnel": B,
            "funnel_margin": funnel, "band_gap": np.stack([h_v, h_w], -1),
            "band_margin": np.minimum(h_v, h_w)}


@pytest.mark.parametrize("config", [{"example": 2, "case": "random"}, {"enemy": "weave"}])
def test_record_matches_the_textbook_geometry(config):
    """The record (one row per quantity, ``cos_sin`` from one tangent, in-place writes) equals
    the plain formulas of the paper to rounding, at every step of a batch."""
    sim = BatchedSim(Dislodging, DislodgingConfig(**config), num_envs=5)
    obs = sim.reset(seed=3)
    expert = DislodgingExpert(public_info(sim.task), num_envs=5)
    task = sim.task
    for _ in range(60):
        ref = _textbook_record(task.x["robot"], task.x["enemy"], task.t, task.ppf_rate)
        for name, want in ref.items():
            np.testing.assert_allclose(task.geom[name], want, rtol=1e-12, atol=1e-12, err_msg=name)
        obs, *_ = sim.step(expert.act(obs))


def test_summary_statistics_match_a_plain_recount():
    """The episode statistics (one EpisodeStats fed every step, the first sample kept by the
    reset) equal a recount over the recorded samples of each episode."""
    cfg = DislodgingConfig(case="random", grace_time=0.5)
    sim = BatchedSim(Dislodging, cfg, num_envs=4)
    obs = sim.reset(seed=11)
    task = sim.task
    expert = DislodgingExpert(public_info(task), num_envs=4)
    rng = np.random.default_rng(0)
    samples = []

    def keep() -> None:
        g = task.geom
        samples.append({"t": task.t.copy(), "e_v": g.e_v.copy(), "e_w": g.e_omega.copy(),
                        "z": g.z.copy(), "out": task.outside.T.copy(), "u": task.u.copy(),
                        "out_funnel": ~(g.funnel_margin > 0)})
    keep()
    ends = [None] * 4
    for k in range(150):
        act = expert.act(obs)
        act[3] = rng.uniform(-1, 1, (1, 2))  # env 3 under random torques: it fails and is frozen
        obs, _, term, _ = sim.step(act)
        keep()
        for e in np.flatnonzero(term.any(1)):
            ends[e] = ends[e] or k + 2  # the samples of its episode: up to its failure
    assert task.failed[3] and not task.failed[:3].any()
    for e, s in enumerate(task.summaries(np.arange(4))):
        rec = samples[:ends[e]]
        t = np.array([r["t"][e] for r in rec])
        e_v, e_w = np.array([r["e_v"][e] for r in rec]), np.array([r["e_w"][e] for r in rec])
        out = np.array([r["out"][e] for r in rec])
        z = np.array([r["z"][e] for r in rec])
        u = np.array([r["u"][e] for r in rec[1:]])
        after = t >= cfg.grace_time - 1e-9
        assert s["min_e_v"] == round(e_v.min(), 9) and s["max_e_v"] == round(e_v.max(), 9)
        assert s["max_abs_e_omega"] == round(np.abs(e_w).max(), 9)
        assert s["steps_outside_band"] == out.any(1).sum()
        assert s["steps_outside_funnel"] == sum(r["out_funnel"][e] for r in rec)
        assert s["safety_cost"] == (out.any(1) & after).sum()
        assert s["transmissions_tt"] == len(u)
        for k, name in enumerate(("v", "omega")):
            outside = np.flatnonzero(out[:, k])
            expected = (0.0 if not len(outside) else None if outside[-1] == len(t) - 1
                        else round(t[outside[-1]] + cfg.dt, 9))
            assert s[f"convergence_time_{name}"] == expected
            if after.any():
                assert s[f"rms_z_{name}"] == pytest.approx(math.sqrt((z[after, k] ** 2).mean()), rel=1e-12)
                assert s[f"max_abs_z_{name}"] == np.abs(z[after, k]).max()
            else:  # failed inside the grace period: no statistics after it
                assert s[f"rms_z_{name}"] is None and s[f"max_abs_z_{name}"] is None
        assert s["mean_e_v"] == (pytest.approx(e_v[after].mean(), rel=1e-12) if after.any() else None)
        assert s["effort"] == pytest.approx(((u**2).sum(1) * cfg.dt).sum(), rel=1e-12)
        assert s["max_abs_torque"] == np.abs(u).max()
        assert s["fraction_at_limit"] == pytest.approx((np.abs(u) >= 1000.0 * (1 - 1e-12)).any(1).mean())
        assert s["failure"] == (e == 3) and s["failure_time"] == (round(t[-1], 9) if e == 3 else None)


# ---- bad input ----------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [
    {"torque_limit": 0.0}, {"torque_limit": -5.0}, {"torque_limit": math.inf},
    {"torque_limit": math.nan}, {"case": "IV"}, {"case": ("I", "V")}, {"case": 1}, {"example": 3},
    {"example": True}, {"enemy": "shark"}, {"r_hold": 0.0}, {"dt": -0.01}, {"substeps": 0},
    {"wheel_radius_disturbance": 1}, {"grace_time": -1.0}, {"enemy_v_min": 6.0},
    {"no_such_key": 1},
])
def test_invalid_config_rejected(bad):
    with pytest.raises(ConfigError):
        paper_env("dislodging", **bad)
    with pytest.raises(ConfigError):
        gymnasium.make("mrenvs/Dislodging-v0", **bad)


def test_torque_limit_and_case_messages():
    with pytest.raises(ConfigError, match="torque_limit must be a finite number > 0"):
        DislodgingConfig(torque_limit=0)
    with pytest.raises(ConfigError, match=r"case must be one of \('I', 'II', 'III', 'random'\)"):
        DislodgingConfig(case="IV")


def test_bad_actions_and_call_order():
    env = paper_env("dislodging", max_cycles=3)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step({PURSUER: np.zeros(2)})
    env.reset(seed=0)
    for bad in (np.array([np.nan, 0.0]), np.array([np.inf, 0.0]), np.zeros(3), np.zeros((2, 1)),
                None, np.array(["a", "b"])):
        with pytest.raises(ActionError):
            env.step({PURSUER: bad})
    with pytest.raises(KeyError, match="unknown agent"):
        env.step({PURSUER: np.zeros(2), "ghost": np.zeros(2)})
    with pytest.raises(KeyError):
        env.action_space("ghost")
    for _ in range(3):
        env.step({PURSUER: np.zeros(2)})
    with pytest.raises(RuntimeError, match="after every agent is done"):
        env.step({PURSUER: np.zeros(2)})
    genv = gymnasium.make("mrenvs/Dislodging-v0", max_cycles=2).unwrapped
    with pytest.raises(RuntimeError):
        genv.step(np.zeros(2, np.float32))
    genv.reset(seed=0)
    with pytest.raises(ActionError):
        genv.step(np.array([np.nan, 0], np.float32))
    genv.step(np.zeros(2, np.float32))
    genv.step(np.zeros(2, np.float32))
    with pytest.raises(RuntimeError, match="after the episode ended"):
        genv.step(np.zeros(2, np.float32))
    with pytest.raises(ValueError):
        DislodgingExpert(env.public, alpha_dot="exact_please")


def test_funnel_exit_is_terminal_failure():
    """No torque: the enemy drives away, z_v leaves F(t): failure, episode over."""
    env = paper_env("dislodging")
    env.reset(seed=0)
    steps = 0
    while env.agents:
        _, rew, term, trunc, infos = env.step({PURSUER: np.zeros(2, np.float32)})
        steps += 1
    ep = infos[PURSUER][SUMMARY_KEY]
    assert term[PURSUER] and not trunc[PURSUER]
    assert ep["failure"] and ep["failure_reason"] == "funnel" and steps < 600
    assert rew[PURSUER] < -50                                  # failure penalty


def test_failed_env_statistics_frozen_until_reset():
    """A batch steps on past one env's failure: that env's episode statistics stay as they
    were at the failure, the other envs' keep accumulating."""
    sim = BatchedSim(Dislodging, DislodgingConfig(**PAPER), num_envs=3)
    sim.reset(seed=0)
    push = np.zeros((3, 1, 2))
    push[0] = -1.0  # full reverse torque: env 0 leaves its funnel quickly
    while not sim.task.terminated_env()[0]:
        sim.step(push)
    at_failure = sim.task.summary(0)
    others = sim.task.summaries(np.array([1, 2]))
    for _ in range(5):
        sim.step(push)
    live = {"time", "final_e_v", "final_e_omega"}  # the plant itself runs on until the reset
    after = sim.task.summary(0)
    assert {k: v for k, v in after.items() if k not in live} == \
        {k: v for k, v in at_failure.items() if k not in live}
    assert all(a["time"] > b["time"] and a["transmissions_tt"] == b["transmissions_tt"] + 5
               for a, b in zip(sim.task.summaries(np.array([1, 2])), others))


@pytest.mark.parametrize("config", [{"case": "I"}, {"example": 2, "case": "random"},
                                    {"case": ("I", "random", "III"), "wheel_radius_disturbance": True}])
def test_reset_rows_observe_eqs_5_7_and_funnel_at_t0(config):
    """Every reset, of the whole batch or of the few envs a vector env restarts after their
    failure, starts from the geometry of eqs. 5-7, 28 at the new state and the funnel
    bounds B(0) of eq. 14, with nothing received yet (the first-sample record a reset writes
    is not a stale or cached copy of another env's)."""
    venv = gymnasium.make_vec("mrenvs/Dislodging-v0", num_envs=6, vectorization_mode="vector_entry_point",
                              **config)
    task = venv.sim.task
    obs, _ = venv.reset(seed=2)
    rng = np.random.default_rng(3)
    restarted = np.ones(6, dtype=bool)
    checked = 0
    for _ in range(80):
        for e in np.flatnonzero(restarted):
            r, d = task.x["robot"][e], task.x["enemy"][e]
            dx, dy = d[0] - r[0], d[1] - r[1]
            e_w = math.atan2(-math.sin(r[2]) * dx + math.cos(r[2]) * dy,
                             math.cos(r[2]) * dx + math.sin(r[2]) * dy)
            theta = e_w + r[2] - d[2]
            expected = {"t": 0.0, "e_v": math.hypot(dx, dy), "e_omega": e_w,
                        "z": [math.hypot(dx, dy) - 1.0, e_w], "sin_theta": math.sin(theta),
                        "cos_theta": math.cos(theta), "v": r[3], "omega": r[4], "funnel": [1.0] * 4,
                        "channel_torque": [0.0, 0.0], "enemy_offset": [dx, dy]}
            for name, v in expected.items():
                assert OBS_LAYOUT.get(obs[e], name) == pytest.approx(v, abs=2e-6), (e, name)
            summary = task.summary(int(e))
            assert summary["time"] == 0.0 and summary["transmissions_tt"] == 0
            checked += 1
        obs, _, term, trunc, _ = venv.step(rng.uniform(-1, 1, venv.action_space.shape).astype(np.float32))
        restarted = venv._autoreset.copy()  # ended now: restarted by the next step
        if restarted.any():
            obs, *_ = venv.step(rng.uniform(-1, 1, venv.action_space.shape).astype(np.float32))
    assert checked > 12  # the whole batch once, then the restarts of failed envs
    venv.close()


def test_staggered_autoresets_match_single_envs_bit_for_bit():
    """Under random torques the envs of a batch fail at different steps; the native vector
    env restarts those rows and observes the batch once. Row for row it gives exactly the
    floats of single envs stepped with the same actions (Gymnasium's sync vector env), and
    the same infos: flat metric arrays with their masks, the finished rows' summaries."""
    # (one case: a tuple of cases is cycled over the envs of one batch, which sync's
    # single-env batches cannot mirror)
    kwargs = {"case": "random", "wheel_radius_disturbance": True}
    native = gymnasium.make_vec("mrenvs/Dislodging-v0", num_envs=4, vectorization_mode="vector_entry_point",
                                **kwargs)
    sync = gymnasium.make_vec("mrenvs/Dislodging-v0", num_envs=4, vectorization_mode="sync", **kwargs)
    o1, _ = native.reset(seed=7)
    o2, _ = sync.reset(seed=7)
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(5)
    ends = set()
    for k in range(120):
        a = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
        r1, r2 = native.step(a), sync.step(a)
        for x, y in zip(r1[:4], r2[:4]):
            np.testing.assert_array_equal(x, y)
        assert_same_infos(r1[4], r2[4])  # the summaries of the failed rows included
        ends.update((int(e), k) for e in np.flatnonzero(r1[2] | r1[3]))
    # several failures, not all at the same step
    assert len(ends) >= 6 and len({k for _, k in ends}) >= 4
    native.close()
    sync.close()


# ---- slow: the longer reference checks ------------------------------------------------------


@pytest.mark.slow
def test_off_paper_full_runs_slow():
    for enemy in ("fast_circle", "weave"):
        s = run_expert({"enemy": enemy}).summaries[0]
        assert not s["failure"] and s["safety_cost"] == 0 and s["convergence_time"] is not None
    line = run_expert({"enemy": "line"}).summaries[0]
    assert not line["failure"] and line["saving"] > 0.8


@pytest.mark.slow
def test_disturbed_radius_full_runs_slow():
    for r_hold in (0.01, 1.0):
        s = run_expert({"example": 2, "wheel_radius_disturbance": True, "r_hold": r_hold})
        s = s.summaries[0]
        assert not s["failure"] and s["steps_outside_funnel"] == 0 and s["safety_cost"] == 0
        if r_hold == 0.01:
            # docs/tasks/dislodging.md, "Departures from the paper": ~0.7 %
            assert s["saving"] < 0.1


@pytest.mark.slow
def test_expert_variants_slow():
    for opts in ({"alpha_dot": "zero"}, {"project_phi4": False}):
        for ex in (1, 2):
            s = run_expert({"example": ex, "case": ("I", "II", "III")}, num_envs=3, **opts)
            assert not any(x["failure"] for x in s.summaries), (opts, ex)
    sums = run_expert({"example": 2, "case": "random"}, num_envs=20, seed=7).summaries
    assert not any(x["failure"] for x in sums)


def test_a_step_past_the_physical_envelope_ends_the_episode_with_bounded_numbers():
    """Without a torque limit the channels span +-1e7 N m, and a random action throws the
    robot past any physical state within one step. That step is not taken: the episode fails
    with reason "envelope", the state stays the last one inside, every error, margin and
    observation stays finite and small, and what scales with the commanded torque stays
    within its stated bound (|u| <= U_c, effort <= 2 U_c^2 t)."""
    import mrenvs
    from mrenvs.tasks.dislodging import ROBOT_ENVELOPE, UNLIMITED_CHANNEL_BOUND

    env = mrenvs.parallel_env("dislodging", torque_limit=None)
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)  # no overflow anywhere on the way
            obs, rew, term, trunc, infos = env.step(
                {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents})
        info = infos["pursuer_0"]
        summary = info["episode_summary"]
        assert term["pursuer_0"] and summary["failure"] and summary["failure_reason"] == "envelope"
        assert np.abs(env.sim.task.x["robot"]).max() <= ROBOT_ENVELOPE
        assert np.isfinite(obs["pursuer_0"]).all() and np.isfinite(rew["pursuer_0"])
        for key in ("e_v", "e_omega", "z_v", "z_omega", "funnel_margin", "band_margin"):
            assert abs(info[key]) < 10, (key, info[key])
        for key in ("min_e_v", "max_e_v", "max_abs_e_omega", "final_e_v", "final_e_omega"):
            assert abs(summary[key]) < 10, (key, summary[key])
        assert max(abs(info["u1"]), abs(info["u2"]), summary["max_abs_torque"]) <= UNLIMITED_CHANNEL_BOUND
        assert summary["effort"] <= 2 * UNLIMITED_CHANNEL_BOUND**2 * summary["time"]


def test_the_envelope_check_restores_exactly_the_rows_that_left():
    """mrenvs.core.envelope: a row with a NaN, an infinity or a value past the bound gets the
    previous state of every changed field back; the other rows and an unchanged field are left
    as they are."""
    from mrenvs.core.envelope import keep_inside

    previous = {"robot": np.arange(12.0).reshape(4, 3), "enemy": np.zeros((4, 2))}
    new = {"robot": previous["robot"] + 0.5, "enemy": previous["enemy"]}
    new["robot"][1, 0], new["robot"][2, 2], new["robot"][3, 1] = np.nan, -np.inf, 11.0
    before = new["robot"].copy()
    out = keep_inside(previous, new, {"robot": 10.0}, 4)
    np.testing.assert_array_equal(out, [False, True, True, True])
    np.testing.assert_array_equal(new["robot"][0], before[0])
    np.testing.assert_array_equal(new["robot"][1:], previous["robot"][1:])
    assert new["enemy"] is previous["enemy"]


@pytest.mark.parametrize("bad", [None, np.nan, np.inf, -np.inf, 10.0 + 1e-12, -10.0 - 1e-12, 10.0, -10.0])
@pytest.mark.parametrize("order", ["C", "F"])
def test_the_envelope_check_is_the_per_value_rule(bad, order):
    """mrenvs.core.envelope.outside_envelope (a whole-batch test first, the per-env reduction
    only when it fails) flags exactly the envs with a value that is non-finite or past the bound,
    ``~(|value| <= bound)``, whatever the layout; a value at the bound is inside."""
    from mrenvs.core.envelope import outside_envelope

    rng = np.random.default_rng(0)
    for row, col in [(0, 0), (3, 4), (6, 2)]:
        value = np.asarray(rng.uniform(-9.9, 9.9, (7, 5)), order=order)
        if bad is not None:
            value[row, col] = bad
        expected = ~(np.abs(value) <= 10.0).all(axis=1)
        got = outside_envelope({"robot": value}, {"robot": 10.0}, 7)
        np.testing.assert_array_equal(got, expected)
        assert got.any() == (bad is not None and not abs(bad) <= 10.0)
