"""manipulator_consensus: docs/tasks/manipulator_consensus.md, "What the expert achieves" reference behaviour,
guards, network layer, faces, bad input.

The 5 s reference batch (one ``BatchedSim``, four envs sharing the default config: PTH with
h = 3 in paper and hold mode, PTH with the printed h = 0.3, PD + computed torque) is run once
per module; the full 30 s runs are marked slow.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import mrenvs
from baselines import make_expert, make_expert_core
from baselines.reproduce import draw_paper_figures, run_expert
from mrenvs import ActionError, ConfigError
from mrenvs.core.sim import BatchedSim
from mrenvs.faces.infos import SUMMARY_KEY
from mrenvs.faces.parallel import public_info
from mrenvs.network.graphs import (
    GraphError,
    LeaderGraph,
    SwitchingGraph,
    check_spanning_tree,
    disagreement,
    reachable_from_leader,
)
from mrenvs.network.quantizers import HysteresisQuantizer, hysteresis_ladder
from mrenvs.robots import PlanarArm, two_link_arm
from mrenvs.tasks.manipulator_consensus import (
    GRAPH_A,
    GRAPH_B,
    NEIGHBOUR_SLOT,
    ManipulatorConsensus,
    ManipulatorConsensusConfig,
    funnel_bound,
    leader_state,
    time_scale_ratio,
)

NAME = "manipulator_consensus"
#: every face draws a random start by default; the tests here mean the paper's scenario
#: unless they name another, so they say so through these
PAPER = {"scenario": "paper"}


def paper_env(name, **config):
    return mrenvs.parallel_env(name, **{**PAPER, **config})


def _run(t_end: float, experts: list[tuple[slice, dict]], num_envs: int, **config):
    """Run ``num_envs`` envs of one config; ``experts``: (rows, expert options) pairs."""
    cfg = ManipulatorConsensusConfig.from_kwargs(episode_time=t_end, **{**PAPER, **config})
    sim = BatchedSim(ManipulatorConsensus, cfg, num_envs)
    public = public_info(sim.task)
    policies = [(rows, make_expert_core(public, num_envs=len(range(num_envs)[rows]), **opts))
                for rows, opts in experts]
    obs = sim.reset(seed=0)
    finite = True
    action = np.zeros((num_envs, sim.task.n_agents, 2))
    while True:
        for rows, policy in policies:
            action[rows] = policy.act(obs[rows])
        obs, _, term, trunc = sim.step(action)
        finite &= bool(np.isfinite(sim.task.x["q"]).all() and np.isfinite(sim.task.x["dq"]).all())
        if term.any() or trunc.all():
            break
    return sim, [sim.task.summary(i) for i in range(num_envs)], finite


@pytest.fixture(scope="module")
def batch5():
    """0: PTH h=3 paper, 1: PTH h=3 hold, 2: PTH printed h=0.3, 3: PD + CT; 5 s at 1 ms."""
    experts = [(slice(0, 3), {"h": [3.0, 3.0, 0.3], "post_T": ["paper", "hold", "paper"]}),
               (slice(3, 4), {"controller": "pd_ct"})]
    return _run(5.0, experts, 4)


# ---- docs/tasks/manipulator_consensus.md, "What the expert achieves" at the default discretisation
# -----------------------------------------
def test_error_at_prescribed_time(batch5):
    sim, s, finite = batch5
    assert finite and not any(x["blow_up"] for x in s)
    e_T = s[0]["error_at_T"]
    # docs/tasks/manipulator_consensus.md, "What the expert achieves" env-style: 4.7e-3 rad
    assert 1e-3 < e_T < 1e-2, e_T
    assert s[0]["r_max"] == 100.0 and s[0]["prescribed_time"] == 0.5
    assert s[0]["velocity_error_at_T"] < 1.0  # env-style 0.19 rad/s
    assert s[1]["error_at_T"] == pytest.approx(e_T)  # hold differs only after T


def test_errors_double_along_the_chain(batch5):
    """Table 2: the error roughly doubles from follower to follower (chain 0->1->2->3->4)."""
    table = np.abs(np.array(batch5[1][0]["tracking_error_at_T"]))  # [follower][joint]
    per_follower = table.max(axis=1)
    for errors in (per_follower, table[:, 1]):
        ratios = errors[1:] / errors[:-1]
        assert np.all((ratios > 1.5) & (ratios < 3.5)), ratios


def test_no_funnel_violation(batch5):
    s = batch5[1]
    for row in (0, 1, 3):
        assert s[row]["funnel_violations"] == 0, row
    # at t = 0 (docs/tasks/manipulator_consensus.md, "Departures from the paper")
    assert s[0]["min_funnel_margin"] == pytest.approx(0.29, abs=1e-9)
    # docs/tasks/manipulator_consensus.md, "What the expert achieves": 1.47e3 N m at t = 0
    assert s[0]["peak_torque"] == pytest.approx(1.47e3, rel=0.05)


def test_printed_h_is_a_guard(batch5):
    """The printed h = 0.3 misses the prescribed time by orders of magnitude
    (docs/tasks/manipulator_consensus.md, "Departures from the paper")."""
    s = batch5[1][2]
    assert s["error_at_T"] > 0.5
    assert s["funnel_violations"] > 0


def test_post_T_modes(batch5):
    """Paper mode (r = 0 after T) rebounds; hold mode (r = r_max) stays small
    (docs/tasks/manipulator_consensus.md, "Departures from the paper")."""
    paper, hold = batch5[1][0], batch5[1][1]
    assert hold["error_at_5s"] < 5e-3  # reference 7.3e-4
    assert paper["error_at_5s"] > 0.05  # reference 0.16
    assert paper["error_at_1s"] > 0.3  # the rebound peaks near 1 s (reference 0.98)
    assert hold["quantizer_switch_rate"] > 3 * paper["quantizer_switch_rate"]


def test_pd_computed_torque_short(batch5):
    s = batch5[1][3]
    assert s["rms_error_after_1s"] < 0.1  # over [1, 5] s here; [1, 30] s in the slow test
    assert s["error_at_5s"] < 0.1


def test_observer_layer(batch5):
    s = batch5[1][0]
    # docs/tasks/manipulator_consensus.md, "The paper's controller": 5e-6 rad
    assert s["observer_error_at_T"] < 1e-4
    assert s["observer_acc_rms"] < 0.2


def test_observer_exact_and_quantizer_off():
    for config in ({"observer": "exact"}, {"quantizer": False}):
        _, s, finite = _run(0.5, [(slice(0, 1), {})], 1, **config)
        assert finite and s[0]["funnel_violations"] == 0, config
        assert 1e-4 < s[0]["error_at_T"] < 1e-2, (config, s[0]["error_at_T"])
    assert s[0]["quantizer"] is False and s[0]["quantizer_switch_rate"] is None


@pytest.mark.slow
def test_full_30s_reference():
    """30 s: nothing non-finite, no funnel violation, the switches at 10 s and 20 s are
    harmless, PD + CT RMS over [1, 30] s below 0.1 rad (docs/tasks/manipulator_consensus.md, "What the expert
    achieves": 0.037)."""
    experts = [(slice(0, 2), {"post_T": ["paper", "hold"]}), (slice(2, 3), {"controller": "pd_ct"})]
    sim, s, finite = _run(30.0, experts, 3)
    assert finite
    for row in range(3):
        assert not s[row]["blow_up"]
        assert s[row]["graph_switches"] == 2
    assert s[0]["funnel_violations"] == 0 and s[1]["funnel_violations"] == 0
    assert 1e-3 < s[0]["error_at_T"] < 1e-2
    assert s[0]["rms_error_after_1s"] < 1.0  # reference 0.38
    assert s[1]["rms_error_after_1s"] < 5e-3  # reference 9.1e-4
    assert s[2]["rms_error_after_1s"] < 0.1


# ---- the time scale, the funnel, the leader ---------------------------------------------
def test_time_scale_ratio():
    t = np.array([0.0, 0.2, 0.47, 0.49, 0.4999, 0.5, 3.0])
    r = time_scale_ratio(t, 0.5, 3.0, 100.0)
    np.testing.assert_allclose(r[:3], [6.0, 10.0, 100.0])
    assert r[3] == r[4] == 100.0 and r[5] == r[6] == 0.0
    hold = time_scale_ratio(t, 0.5, 3.0, 100.0, hold=True)
    assert hold[5] == hold[6] == 100.0
    with np.errstate(all="raise"):  # h / (T - t) is never evaluated at or after T
        assert time_scale_ratio(np.array([0.5, 0.7]), 0.5, 3.0, np.inf).tolist() == [0.0, 0.0]


def test_funnel_is_c1_and_reaches_its_limit():
    eta0, etainf, ups, tf = 3.0, 1.5, 0.8, 1.5
    eta, deta = funnel_bound(np.array([0.0, tf - 1e-7, tf, 1.7951, 1.8, 50.0]), eta0, etainf, ups, tf)
    assert eta[0] == 3.0 and deta[0] == 0.0
    # docs/tasks/manipulator_consensus.md, "Departures from the paper"
    assert eta[2] == pytest.approx(1.8541, abs=1e-4)
    assert eta[1] == pytest.approx(eta[2], abs=1e-6) and deta[1] == pytest.approx(deta[2], abs=1e-5)
    assert eta[4] == eta[5] == 1.5 and deta[5] == 0.0
    assert eta[3] == pytest.approx(1.5, abs=1e-3)  # t_s = 1.7951 s
    t = np.linspace(0, 5, 2001)
    e, d = funnel_bound(t, eta0, etainf, ups, tf)
    assert np.all(np.diff(e) <= 1e-12)
    smooth = np.abs(t - 1.7951) > 0.01  # C^1 everywhere but the kink at t_s
    np.testing.assert_allclose(np.gradient(e, t)[smooth][1:-1], d[smooth][1:-1], atol=2e-2)


def test_leader_and_derivatives():
    x0, v0, a0 = leader_state(np.array([0.0]))
    np.testing.assert_allclose(x0, [[0, 2]])
    np.testing.assert_allclose(v0, [[0.5, 0]])
    np.testing.assert_allclose(a0, [[0, -0.5]])


# ---- network: graphs and quantizer ------------------------------------------------------
def test_paper_graphs():
    for g, eig in ((GRAPH_A, [1, 1, 1, 1]), (GRAPH_B, [1, 1, 1, 2])):
        assert g.has_spanning_tree()
        np.testing.assert_allclose(np.sort(np.linalg.eigvals(g.H).real), eig)
    assert sorted(GRAPH_B.edges()) == sorted([("0", "2"), ("0", "3"), ("2", "1"), ("1", "4"),
                                              ("3", "4")])
    net = SwitchingGraph([GRAPH_A, GRAPH_B], 10.0)
    t = np.array([0.0, 9.999, 10000 * 1e-3, 19.999, 20.0, 35.0])
    np.testing.assert_array_equal(net.index_at(t), [0, 0, 1, 1, 0, 1])
    a, b = net.at(t)
    assert a.shape == (6, 4, 4) and b.shape == (6, 4)


def test_graph_validation():
    no_tree = LeaderGraph(np.array([[0, 0, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0.0]]),
                          np.array([1.0, 0, 0, 0]))
    assert not no_tree.has_spanning_tree()
    np.testing.assert_array_equal(no_tree.reachable(), [True, True, False, False])
    with pytest.raises(GraphError, match=r"spanning tree.*\[3, 4\]"):
        check_spanning_tree(no_tree)
    with pytest.raises(GraphError, match="spanning tree"):
        SwitchingGraph([GRAPH_A, no_tree])
    for a, b, match in ((np.zeros((3, 4)), np.zeros(3), "square"),
                        (np.eye(4), np.ones(4), "self-loops"),
                        (-np.eye(4, k=-1), np.ones(4), ">= 0"),
                        (np.eye(4, k=-1), np.ones(3), "4 entries"),
                        (np.full((4, 4), np.nan), np.ones(4), "finite")):
        with pytest.raises(GraphError, match=match):
            LeaderGraph(a, b)
    # batched reachability and the neighbourhood error
    A = np.stack([GRAPH_A.adjacency, no_tree.adjacency])
    b = np.stack([GRAPH_A.pinning, no_tree.pinning])
    assert reachable_from_leader(A, b).all(axis=1).tolist() == [True, False]
    x = np.arange(16.0).reshape(2, 4, 2)
    x0 = np.ones((2, 2))
    np.testing.assert_allclose(disagreement(A, b, x, x0)[0], GRAPH_A.H @ x[0] - np.outer(b[0], x0[0]))


def test_env_rejects_graphs_without_spanning_tree():
    bad = (np.array([[0, 0, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0]]), [1, 0, 0, 0])
    with pytest.raises(ConfigError, match="no directed spanning tree rooted at the leader"):
        paper_env(NAME, graphs=[(GRAPH_A.adjacency, GRAPH_A.pinning), bad])
    with pytest.raises(ConfigError, match="graphs"):
        paper_env(NAME, graphs=[(np.zeros((3, 3)), np.ones(3))])  # 3 followers, paper q(0)
    with pytest.raises(ConfigError, match="graphs"):
        paper_env(NAME, graphs=5)
    with pytest.raises(ConfigError, match="graphs"):
        paper_env(NAME, graphs=[{"A": np.eye(4, k=-1)}])
    # a user sequence (fixed chain, dict form) and a 3-follower random scenario work
    env = paper_env(NAME, graphs=[{"A": np.eye(4, k=-1), "b": [1, 0, 0, 0]}])
    env.reset(seed=0)
    env3 = paper_env(NAME, scenario="random", graphs=[(np.eye(3, k=-1), [1, 0, 0])])
    obs, _ = env3.reset(seed=1)
    assert env3.possible_agents == ["arm_0", "arm_1", "arm_2"]
    assert obs["arm_0"].shape == (9 + 5 * 3 + 14,)


def _literal_quantizer(us, delta, eps):
    """The ladder algorithm of docs/tasks/manipulator_consensus.md, "State and dynamics", one channel, with
    explicit while loops."""
    lam = (1 - delta) / (1 + delta)

    def u_n(n):
        return eps * delta ** (1 - n)

    def level(m):
        n = (m + 1) // 2
        return 0.0 if m == 0 else (u_n(n) if m % 2 else u_n(n) * (1 + lam))

    def up(m):  # U_m
        n = (m + 1) // 2
        return u_n(n) if m % 2 else u_n(n) / (1 - lam)

    def down(m):  # D_m
        n = (m + 1) // 2
        return u_n(n) / (1 + lam) if m % 2 else u_n(n)

    m, s, out = 0, 0.0, []
    for u in us:
        if m > 0 and np.sign(u) != s:
            m = 0
        while abs(u) > up(m + 1):
            m += 1
        while m > 0 and abs(u) <= down(m):
            m -= 1
        s = np.sign(u) if m > 0 else 0.0
        out.append(s * level(m))
    return np.array(out)


def test_hysteresis_quantizer_matches_the_ladder():
    rng = np.random.default_rng(3)
    delta, eps = 0.8, 0.1
    walk = np.cumsum(rng.normal(scale=0.3, size=(400, 3)), axis=0)
    walk[:, 2] = 40 * np.sin(np.linspace(0, 12, 400))  # large swings through zero
    quant = HysteresisQuantizer((3,), delta, eps)
    got = np.stack([quant(u) for u in walk])
    for k in range(3):
        np.testing.assert_allclose(got[:, k], _literal_quantizer(walk[:, k], delta, eps))
    lam = (1 - delta) / (1 + delta)
    assert np.all(np.abs(got - walk) <= lam * np.abs(walk) + (1 - lam) * eps + 1e-12)  # eq. 5
    levels, _, _ = hysteresis_ladder(delta, eps)
    assert np.isin(np.abs(got), levels).all()
    assert quant.switches.sum() == (np.diff(got, axis=0, prepend=0.0) != 0).sum()
    # hysteresis: a reversal inside a band keeps the level; the dead zone gives 0
    q = HysteresisQuantizer((1,), delta, eps)
    u2 = eps / delta  # u_2 = 0.125
    for u, expected in ((0.135, u2), (0.12, u2), (0.11, eps * (1 + lam)), (0.112, eps * (1 + lam)),
                        (0.05, 0.0), (-0.05, 0.0), (-0.135, -u2)):
        assert q(np.array([u]))[0] == pytest.approx(expected), u
    with pytest.raises(ValueError, match="Delta"):
        HysteresisQuantizer((1,), 1.2, eps)


# ---- observations, decentralisation, faces ------------------------------------------------
def test_observation_is_local_under_the_current_graph():
    env = paper_env(NAME, switching_period=0.05)
    layout = env.public.obs_layout
    assert layout.names == ("q", "dq", "a_row", "b", "neighbours", "x0", "v0", "x_hat", "v_hat",
                            "a_hat", "t", "r_bar", "eta_l", "eta_u", "deta_l", "deta_u", "torque")
    obs, _ = env.reset(seed=0)
    zero = {a: np.zeros(2, np.float32) for a in env.agents}

    def check(obs, graph):
        for i, agent in enumerate(env.possible_agents):
            o = obs[agent]
            np.testing.assert_array_equal(layout.get(o, "a_row"), graph.adjacency[i])
            assert layout.get(o, "b") == graph.pinning[i]
            slots = layout.get(o, "neighbours").reshape(4, NEIGHBOUR_SLOT.width)
            for j, other in enumerate(env.possible_agents):
                sent = NEIGHBOUR_SLOT.bind(slots[j])
                if graph.adjacency[i, j] > 0:  # the neighbour's own (q_j, q_j')
                    np.testing.assert_array_equal(sent.q, layout.get(obs[other], "q"))
                    np.testing.assert_array_equal(sent.dq, layout.get(obs[other], "dq"))
                else:
                    assert not slots[j].any()
            pinned = graph.pinning[i] > 0
            assert layout.get(o, "x0").any() == pinned and layout.get(o, "v0").any() == pinned
            if pinned:
                x0, v0, _ = leader_state(np.array([layout.get(o, "t")], dtype=np.float64))
                np.testing.assert_array_equal(layout.get(o, "x0"), x0[0].astype(np.float32))
                np.testing.assert_array_equal(layout.get(o, "v0"), v0[0].astype(np.float32))

    check(obs, GRAPH_A)
    for _ in range(50):
        obs, *_ = env.step(zero)
    assert env.sim.task.t[0] == pytest.approx(0.05)
    check(obs, GRAPH_B)


def test_expert_is_decentralised():
    env = paper_env(NAME)
    obs, _ = env.reset(seed=0)
    pub = env.public
    stacked = np.stack([obs[a] for a in env.possible_agents])[None].astype(np.float64)
    for controller in ("pth", "pd_ct"):
        base = make_expert_core(pub, controller=controller).act(stacked)
        other = stacked.copy()
        other[0, 1:] += 0.3  # perturb everything the other agents observe
        moved = make_expert_core(pub, controller=controller).act(other)
        np.testing.assert_array_equal(base[0, 0], moved[0, 0])
        assert not np.allclose(base[0, 1:], moved[0, 1:])
        # a subset of agents (ego-style) gives the same actions for those agents
        sub = make_expert_core(pub, agent_ids=np.array([2, 3]), controller=controller)
        np.testing.assert_allclose(sub.act(stacked[:, 2:]), base[:, 2:])


def test_make_expert_on_parallel_and_team_faces():
    assert NAME in mrenvs.TASKS and "mrenvs/ManipulatorConsensus-v0" in gymnasium.registry
    env = paper_env(NAME, episode_time=0.5)
    policy = make_expert(env)
    obs, _ = env.reset(seed=0)
    policy.reset()
    while env.agents:
        obs, rew, term, trunc, infos = env.step(policy.act(obs))
    summary = infos["arm_0"][SUMMARY_KEY]
    assert 1e-3 < summary["error_at_T"] < 1e-2
    # flat per-step values: the metrics and the constraint cost, floats, at the top level
    assert set(infos["arm_0"]) >= {"tracking_error", "consensus_error", "funnel_margin", "cost"}
    assert all(isinstance(v, float) for k, v in infos["arm_0"].items() if k != SUMMARY_KEY)
    assert infos["arm_3"]["tracking_error"] == pytest.approx(
        max(abs(x) for x in summary["tracking_error_at_T"][3]), rel=1e-6)

    # the Gymnasium id defaults to a random start; the paper's is one keyword away
    team = gymnasium.make("mrenvs/ManipulatorConsensus-v0", scenario="paper", episode_time=0.2)
    policy = make_expert(team, controller="pd_ct")
    obs, info = team.reset(seed=0)
    n = team.unwrapped.sim.task.n_agents
    assert info["tracking_error"].shape == (n,) and info["cost"].shape == (n,)
    policy.reset()
    done = False
    while not done:
        obs, rew, term, trunc, info = team.step(policy.act(obs))
        done = term or trunc
    assert info[SUMMARY_KEY]["funnel_violations"] == 0 and np.isfinite(rew)


def test_action_repeat():
    """The core owns time: ``dt`` is the 1 ms control period, one env step holds the action over
    ``action_repeat`` periods, the horizon is ``episode_time / step_dt`` and ``t`` is
    ``periods * dt``, the old ``steps_done * control_dt`` float for float."""
    env = paper_env(NAME, action_repeat=10)
    assert env.public.dt == 1e-3 and env.public.step_dt == pytest.approx(0.01)
    assert env.max_cycles == 3000 and env.sim.task.config.max_cycles is None
    env.reset(seed=0)
    for _ in range(3):
        env.step({a: np.zeros(2, np.float32) for a in env.agents})
    task = env.sim.task
    assert env.sim.periods[0] == 30 and task.t[0] == 30 * 1e-3 and task.t[0] == pytest.approx(0.03)
    with pytest.raises(ValueError, match="unstable"):
        # the sampled PTH loop needs a 1 ms period (docs/tasks/manipulator_consensus.md, "Departures from the
        # paper")
        make_expert(env)
    assert paper_env(NAME, action_repeat=10, max_cycles=7).max_cycles == 7


def test_action_repeat_sums_the_periods():
    """An env step of k periods gives the reward and cost of k one-period steps (summed, and
    the cost as the fraction of periods outside the funnel), the same trajectory, statistics
    per control period and the same summary."""
    action = np.random.default_rng(0).uniform(-0.3, 0.3, (1, 4, 2))
    one = BatchedSim(ManipulatorConsensus, ManipulatorConsensusConfig(scenario="random"), 1)
    ten = BatchedSim(ManipulatorConsensus, ManipulatorConsensusConfig(scenario="random",
                                                                      action_repeat=10), 1)
    one.reset(seed=3)
    ten.reset(seed=3)
    reward, cost = np.zeros((1, 4)), np.zeros((1, 4))
    for _ in range(10):
        r, *_ = one.advance(action)
        reward += r
        cost += one.task.cost() / 10
    r10, *_ = ten.advance(action)
    np.testing.assert_allclose(r10, reward, rtol=1e-12)
    np.testing.assert_allclose(ten.task.cost(), cost, rtol=1e-12)
    np.testing.assert_array_equal(ten.task.x["q"], one.task.x["q"])
    assert ten.task.t[0] == one.task.t[0] == 10 * 1e-3
    assert ten.task.summary(0) == one.task.summary(0)
    assert ten.task.stats["periods"][0] == 10 and ten.task.stats["samples"][0] == 11  # and t = 0


def test_quantized_torque_is_applied_and_observed():
    env = paper_env(NAME)
    env.reset(seed=0)
    layout = env.public.obs_layout
    action = {a: np.array([0.0123, -0.4], np.float32) for a in env.agents}
    obs, *_ = env.step(action)
    u = np.array([0.0123, -0.4]) * 2000.0
    q = layout.get(obs["arm_0"], "torque")
    lam = 1 / 9
    assert np.all(np.abs(q - u) <= lam * np.abs(u) + (1 - lam) * 0.1 + 1e-3)
    assert not np.allclose(q, u)
    assert np.isin(np.abs(q).astype(np.float64).round(4),
                   hysteresis_ladder(0.8, 0.1)[0].round(4)).all()
    env = paper_env(NAME, quantizer=False)
    env.reset(seed=0)
    obs, *_ = env.step(action)
    np.testing.assert_allclose(layout.get(obs["arm_0"], "torque"), u, rtol=1e-6)


# ---- bad input ------------------------------------------------------------------------
def test_bad_input():
    env = paper_env(NAME, max_cycles=2)
    zero = {a: np.zeros(2, np.float32) for a in env.possible_agents}
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(zero)
    env.reset(seed=0)
    for bad in (np.nan, np.inf):
        with pytest.raises(ActionError, match="NaN or inf"):
            env.step({**zero, "arm_1": np.array([bad, 0.0], np.float32)})
    with pytest.raises(ActionError, match="shape"):
        env.step({**zero, "arm_0": np.zeros(3, np.float32)})
    with pytest.raises(KeyError, match="unknown agent 'arm_8'"):
        env.step({**zero, "arm_8": np.zeros(2, np.float32)})
    env.step(zero)
    env.step(zero)
    with pytest.raises(RuntimeError, match="after every agent is done"):
        env.step(zero)
    for key, value, match in (("observer", "magic", "observer"), ("quantizer", 1, "quantizer"),
                              ("quantizer_delta", 1.5, "quantizer_delta"), ("h", -3.0, "h"),
                              ("r_max", 0.0, "r_max"), ("post_T", "later", "post_T"),
                              ("scenario", "nope", "scenario"), ("action_repeat", 0, "action_repeat"),
                              ("upsilon", 2.0, "upsilon"), ("eta_linf", 4.0, "eta_linf"),
                              ("torque_limit", float("inf"), "torque_limit"),
                              ("switching_period", -1.0, "period"), ("funnel_penalty", -1.0, "penalty"),
                              ("no_such_key", 1, "unknown configuration key")):
        with pytest.raises(ConfigError, match=match):
            paper_env(NAME, **{key: value})
    with pytest.raises(ValueError, match="controller"):
        make_expert(paper_env(NAME), controller="lqr")
    with pytest.raises(ValueError, match="post_T"):
        make_expert(paper_env(NAME), post_T="sometimes")


# ---- pictures, arm fast paths -------------------------------------------------------------
def test_rgb_frame_and_paper_figures(tmp_path):
    env = paper_env(NAME, render_mode="rgb_array")
    env.reset(seed=0)
    env.step({a: np.zeros(2, np.float32) for a in env.agents})
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0
    paths = draw_paper_figures(NAME, tmp_path, episode_time=0.6)
    assert len(paths) == 3 and all(p.exists() and p.stat().st_size > 10_000 for p in paths)


def test_expert_run_records_what_the_figures_read():
    """The reproduction app's run: the recorder's arrays every step from t = 0, consistent with
    the summary (the tracking error at T, the funnel and the quantized torques)."""
    run = run_expert(NAME, {**PAPER, "episode_time": 0.5}, num_envs=1, record=True)
    trace, summary = run.trace, run.summaries[0]
    assert set(trace) == {"t", "q", "dq", "x0", "v0", "ex", "eta_l", "eta_u", "torque"}
    assert trace["t"].shape == (501, 1) and trace["q"].shape == (501, 1, 4, 2)
    np.testing.assert_array_equal(trace["t"][:, 0], np.arange(501) * 1e-3)
    at_T = trace["q"][-1, 0] - trace["x0"][-1, 0]
    np.testing.assert_array_equal(at_T, summary["tracking_error_at_T"])
    bound = np.maximum(trace["eta_l"], trace["eta_u"])[:, 0]
    assert np.all(np.abs(trace["ex"][:, 0]) < bound[:, None, None])
    assert np.abs(trace["torque"]).max() == summary["peak_torque"]


def test_arm_fast_paths_match_the_generic_model():
    rng = np.random.default_rng(0)
    b = np.zeros((3, 3))
    b[0, 1], b[0, 2], b[1, 2] = 0.4, 0.1, 0.12
    three = PlanarArm(np.array([1.0, 0.6, 0.3]), b, np.ones(3), gravity=np.array([1.0, 0.5, 0.2]),
                      friction=np.array([0.1, 0.2, 0.3]))
    for arm, n in ((two_link_arm(), 2), (three, 3)):
        q, dq, tau = rng.normal(size=(3, 5, 4, n))
        np.testing.assert_allclose(arm.coriolis_vector(q, dq),
                                   (arm.coriolis(q, dq) @ dq[..., None])[..., 0], atol=1e-12)
        np.testing.assert_allclose(arm.forward_dynamics(q, dq, tau),
                                   arm.derivative(np.concatenate([q, dq], -1), tau)[..., n:],
                                   atol=1e-10)
