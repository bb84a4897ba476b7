"""target_enclosing: the paper's result (docs/tasks/target_enclosing.md, "What the expert achieves"), its
guard, the faces, the geometry, the exosystem tabulation, the episode statistics and the reproduction app."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import mrenvs
from baselines import make_expert
from baselines.reproduce import draw_paper_figures, run_expert
from mrenvs import ConfigError, target_enclosing_v0
from mrenvs.core.sim import BatchedSim
from mrenvs.recording import rollout, vector_summaries
from mrenvs.target_enclosing_v0 import Task
from mrenvs.tasks.target_enclosing import TWO_PI, separation_angles
from mrenvs.tasks.target_enclosing_geometry import _wrap_sum

#: every face draws a random start by default; the tests here mean the paper's scenario
#: unless they name another, so they say so through these
PAPER = {"scenario": "paper"}


def parallel_env(**config):
    return target_enclosing_v0.parallel_env(**{**PAPER, **config})


@pytest.fixture(scope="module")
def paper_run():
    """The expert on the paper scenario, 150 s, every instant recorded (env 0 of a batch of 1)."""
    run = run_expert("target_enclosing", {"scenario": "paper"}, record=True)
    return run.summaries[0], {name: values[:, 0] for name, values in run.trace.items()}


def test_paper_reproduction(paper_run):
    """docs/tasks/target_enclosing.md, "What the expert achieves": robots 1-5 within [0.015, 0.035] m, robot 6
    within [0.25, 0.40] m at 150 s;
    every separation angle within 1.5 deg of 60 deg, within 1 deg for t >= 145 s; no switch."""
    s, trace = paper_run
    assert s["time"] == pytest.approx(150.0)
    radius = np.array(s["radius_error"])
    assert np.all((radius[:5] >= 0.015) & (radius[:5] <= 0.035)), radius
    assert 0.25 <= radius[5] <= 0.40, radius
    sep = np.rad2deg(trace["separation_angle"])
    assert np.all(np.abs(sep[-1] - 60.0) < 1.5)
    assert np.all(np.abs(sep[trace["t"] >= 145.0] - 60.0) < 1.0)
    assert s["neighbour_switches"] == 0
    assert s["min_distance"] == pytest.approx(np.sqrt(2), abs=1e-9)  # robots 1-2 at t = 0
    # the invariant sum_i phi_(i+)i = 2 pi at every step (docs/tasks/target_enclosing.md, "Departures from the
    # paper")
    np.testing.assert_allclose(trace["separation_angle"].sum(axis=1), TWO_PI, atol=1e-12)
    # the expert is never clipped on the paper scenario
    assert s["peak_v"] < 6.0 and s["peak_omega"] < 10.0


def test_episode_statistics_match_the_recorded_signals(paper_run):
    """The summary's statistics (one EpisodeStats) equal plain recomputations over the trace."""
    s, trace = paper_run
    t, u, pose, dist = trace["t"], trace["u"], trace["pose"], trace["distance"]
    dt = t[1] - t[0]
    # rectangle rule: the command of step k is held over the step ending at t[k]
    assert s["control_effort"] == pytest.approx((u[1:] ** 2).sum() * dt, rel=1e-12)
    assert s["peak_v"] == np.abs(u[:, :, 0]).max() and s["peak_omega"] == np.abs(u[:, :, 1]).max()
    pair = np.linalg.norm(pose[:, :, None, :2] - pose[:, None, :, :2], axis=-1)
    pair[:, np.arange(6), np.arange(6)] = np.inf
    assert s["min_distance"] == pytest.approx(pair.min(), rel=1e-12)
    assert s["close_pairs"] == int(np.triu((pair < 0.2).any(axis=0), 1).sum())
    assert s["min_separation_angle_deg"] == pytest.approx(np.rad2deg(trace["separation_angle"].min()))

    def settling(error: np.ndarray, threshold: float) -> float | None:
        above = np.flatnonzero(error >= threshold)
        if above.size and above[-1] == len(error) - 1:
            return None  # still above at the end
        return float(t[above[-1]]) if above.size else 0.0

    radius_error = np.abs(dist - 2.0)
    assert s["settle_radius_5pct"] == [settling(radius_error[:, i], 0.1) for i in range(6)]
    assert s["settle_radius_1pct"] == [settling(radius_error[:, i], 0.02) for i in range(6)]
    spacing = np.abs(trace["separation_angle"] - TWO_PI / 6).max(axis=1)
    assert s["settle_spacing_1deg"] == settling(spacing, np.deg2rad(1.0))
    assert s["settle_spacing_1deg"] is not None and 135.0 < s["settle_spacing_1deg"] < 145.0


def test_reproduction_app_draws_the_paper_figures(tmp_path):
    """``baselines.reproduce`` draws Figs. 2-7 (a 10 s run here; the paper's is 150 s)."""
    paths = draw_paper_figures("target_enclosing", tmp_path, episode_time=10.0)
    assert [p.name for p in paths] == ["target_enclosing_signals.png", "target_enclosing_positions.png"]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


def test_printed_sign_of_eq20_fails():
    """Guard against the typo of eq. 20 (docs/tasks/target_enclosing.md, "Departures from the paper"): the
    printed sign must visibly fail."""
    env = parallel_env(scenario="paper")
    ep = rollout(env, make_expert(env, eq20_sign="printed"), seed=0, record_states=False)
    assert ep.summary["radius_error_max"] > 0.5


def test_uncompensated_law_keeps_spacing_error():
    """Eq. 49 without disturbance compensation leaves a spacing error of several degrees."""
    env = parallel_env(scenario="paper")
    ep = rollout(env, make_expert(env, compensate=False), seed=0, record_states=False)
    assert ep.summary["spacing_error_deg_max"] > 3.0


def test_separation_angles_match_body_frame_formula():
    """The gap formulation equals each robot's own body-frame computation (docs/tasks/target_enclosing.md,
    "Observation, action, reward" and "The paper's controller")."""
    rng = np.random.default_rng(3)
    pos = rng.uniform(-5, 5, size=(4, 7, 2))
    theta = rng.uniform(-np.pi, np.pi, size=(4, 7))
    geo = separation_angles(pos, np.zeros(2))
    successor = geo.successor
    for e in range(4):
        for i in range(7):
            c, s = np.cos(theta[e, i]), np.sin(theta[e, i])
            rot = np.array([[c, s], [-s, c]])
            p0 = rot @ (0 - pos[e, i])

            def phi(j):
                a, b = -p0, rot @ (pos[e, j] - pos[e, i]) - p0
                return np.mod(np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b), TWO_PI)

            succ = successor[e, i]
            succ2 = successor[e, succ]
            pred = int(np.flatnonzero(successor[e] == i)[0])
            pred2 = int(np.flatnonzero(successor[e] == pred)[0])
            assert geo.phi_p[e, i] == pytest.approx(phi(succ), abs=1e-12)
            assert geo.phi_pp[e, i] == pytest.approx(phi(succ2), abs=1e-12)
            assert geo.phi_m[e, i] == pytest.approx(np.mod(-phi(pred), TWO_PI), abs=1e-12)
            assert geo.phi_mm[e, i] == pytest.approx(np.mod(-phi(pred2), TWO_PI), abs=1e-12)
    np.testing.assert_allclose(geo.phi_p.sum(axis=1), TWO_PI)
    # the order is counter-clockwise by polar angle about the target
    sorted_angle = np.take_along_axis(geo.angle, geo.order, axis=-1)
    assert np.all(np.diff(sorted_angle, axis=-1) >= 0)
    # the division-free wrap of a sum of two gaps is np.mod, bit for bit
    a, b = rng.uniform(0, TWO_PI, size=(2, 10_000))
    np.testing.assert_array_equal(_wrap_sum(a, b), np.mod(a + b, TWO_PI))


def test_observation_fields_by_name():
    """The observation is written through ``obs_layout``: each named field is its quantity."""
    env = parallel_env(scenario="random", n_agents=5)
    obs, _ = env.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(3):
        obs, *_ = env.step({a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents})
    task, layout = env.sim.task, env.public.obs_layout
    assert layout is task.obs_layout and layout.width == 8 == env.observation_space("robot_0").shape[0]
    assert layout.names == ("e", "phi_pp", "phi_p", "phi_m", "phi_mm", "u_applied")
    o = np.stack([obs[a] for a in env.possible_agents]).astype(np.float64)
    pose, geo = task.x["pose"][0], task.geo
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    d = -pose[:, :2]  # target at the origin
    e = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1] - 2.0], axis=-1)  # eq. 10
    np.testing.assert_allclose(layout.get(o, "e"), e, rtol=1e-6, atol=1e-6)
    for name in ("phi_pp", "phi_p", "phi_m", "phi_mm"):
        np.testing.assert_array_equal(layout.get(o, name), getattr(geo, name)[0].astype(np.float32))
    np.testing.assert_array_equal(layout.get(o, "u_applied"), task.u[0].astype(np.float32))
    low = layout.get(env.observation_space("robot_0").low, "phi_p")
    assert low == 0.0 and layout.get(env.observation_space("robot_0").high, "phi_p") == np.float32(TWO_PI)


def test_stage_inputs_are_the_exact_exosystem_outputs():
    """The tabulated inputs of RK4 stage k are ``u + (b, c)^T expm(S_i k h / 2) z(t)`` (eqs. 1-2),
    and ``z`` after the period is ``expm(S_i dt) z(t)``: the textbook form of the one product."""
    from scipy.linalg import expm

    cfg = Task.Config.from_kwargs(scenario="random", substeps=3)
    sim = BatchedSim(Task, cfg, num_envs=2)
    sim.reset(seed=1)
    task = sim.task
    task.x["z"][:] = np.random.default_rng(2).normal(size=task.x["z"].shape)
    task.apply_action(np.full((2, 6, 2), 0.5))
    z0 = task.x["z"].copy()
    task.before_period()
    h = cfg.dt / cfg.substeps
    S, bc = task.params.S, np.stack([task.params.b, task.params.c], axis=1)
    for k in range(2 * cfg.substeps + 1):
        z_k = np.einsum("nij,enj->eni", np.stack([expm(s * k * h / 2) for s in S]), z0)
        np.testing.assert_allclose(task._stage_inputs[:, :, k], 0.5 + z_k @ bc, rtol=1e-12, atol=1e-12)
    task.after_period()
    z_dt = np.einsum("nij,enj->eni", np.stack([expm(s * cfg.dt) for s in S]), z0)
    np.testing.assert_allclose(task.x["z"], z_dt, rtol=1e-12, atol=1e-12)


def test_action_repeat_is_the_same_rk4_grid():
    """Two 0.025 s control periods per step (``action_repeat=2``, 1 RK4 step each) follow
    one 0.05 s period of 2 RK4 steps: the same grid, the exosystem exact over each period."""
    out = []
    for kwargs in ({"dt": 0.05, "substeps": 2}, {"dt": 0.025, "substeps": 1, "action_repeat": 2}):
        sim = BatchedSim(Task, Task.Config.from_kwargs(scenario="random", **kwargs), num_envs=2)
        sim.reset(seed=3)
        rng = np.random.default_rng(0)
        rewards = [sim.step(rng.uniform(-1, 1, (2, 6, 2)))[1] for _ in range(40)]
        out.append((sim.task.x["pose"].copy(), sim.task.x["z"].copy(), np.array(rewards),
                    sim.task.summary(1)))
    (pose_a, z_a, rew_a, sum_a), (pose_b, z_b, rew_b, sum_b) = out
    np.testing.assert_allclose(pose_b, pose_a, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(z_b, z_a, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(rew_b, rew_a, rtol=1e-8)
    assert sum_b["time"] == pytest.approx(2.0) and sum_b["control_effort"] == pytest.approx(
        sum_a["control_effort"], rel=1e-12)


def test_seeding():
    a, b = parallel_env(scenario="random"), parallel_env(scenario="random")
    obs_a, _ = a.reset(seed=7)
    obs_b, _ = b.reset(seed=7)
    assert all(np.array_equal(obs_a[k], obs_b[k]) for k in obs_a)
    rng = np.random.default_rng(0)
    for _ in range(20):
        act = {k: rng.uniform(-1, 1, 2).astype(np.float32) for k in a.agents}
        a.step(act)
        b.step(act)
    np.testing.assert_array_equal(a.state(), b.state())
    a.reset(seed=8)
    b.reset(seed=7)
    assert not np.array_equal(a.state(), b.state())
    # the paper scenario is deterministic whatever the seed
    p = parallel_env(scenario="paper")
    p.reset(seed=1)
    s1 = p.state()
    p.reset(seed=2)
    np.testing.assert_array_equal(s1, p.state())


def test_random_scenario_respects_assumption_2():
    env = parallel_env(scenario="random", n_agents=9)
    for seed in range(10):
        env.reset(seed=seed)
        pos = env.sim.task.x["pose"][0, :, :2]
        d = np.linalg.norm(pos[:, None] - pos[None], axis=-1) + np.eye(9) * 1e9
        assert d.min() >= 0.5 and np.linalg.norm(pos, axis=1).min() >= 0.5
        assert np.abs(pos).max() <= 5.0


def test_faces_agree_with_parallel_env():
    """The expert through the team, ego and vector faces drives the same trajectories."""
    steps = 200
    par = parallel_env(scenario="paper", max_cycles=steps)
    ep = rollout(par, make_expert(par), seed=0)
    final = ep.states["pose"][-1]

    for gym_id in ("mrenvs/TargetEnclosing-v0", "mrenvs/TargetEnclosingEgo-v0"):
        env = gymnasium.make(gym_id, scenario="paper", max_cycles=steps)  # the ids default to random
        expert = make_expert(env)
        obs, _ = env.reset(seed=0)
        done = False
        while not done:
            obs, _, term, trunc, _ = env.step(expert.act(obs))
            done = term or trunc
        np.testing.assert_allclose(env.unwrapped.sim.task.x["pose"][0], final, atol=1e-12)

    venv = gymnasium.make_vec("mrenvs/TargetEnclosing-v0", num_envs=3, scenario="paper", max_cycles=steps)
    expert = make_expert(venv)
    obs, _ = venv.reset(seed=0)
    for _ in range(steps):
        obs, *_ = venv.step(expert.act(obs))
    # after the last step the envs have finished, next-step autoreset has not happened yet
    for e in range(3):
        np.testing.assert_allclose(venv.sim.task.x["pose"][e], final, atol=1e-12)


def test_vector_rows_match_single_envs():
    """Row i of a batch reset with seed s is the single env reset with seed s + i."""
    venv = gymnasium.make_vec("mrenvs/TargetEnclosing-v0", num_envs=4, scenario="random")
    venv.reset(seed=10)
    rng = np.random.default_rng(5)
    actions = rng.uniform(-1, 1, size=(30,) + venv.action_space.shape).astype(np.float32)
    for a in actions:
        venv.step(a)
    for i in range(4):
        env = gymnasium.make("mrenvs/TargetEnclosing-v0", scenario="random").unwrapped
        env.reset(seed=10 + i)
        for a in actions:
            env.step(a[i])
        np.testing.assert_array_equal(env.sim.task.x["pose"][0], venv.sim.task.x["pose"][i])


def test_vector_autoreset_next_step():
    venv = gymnasium.make_vec("mrenvs/TargetEnclosing-v0", num_envs=2, scenario="paper", max_cycles=3)
    obs0, _ = venv.reset(seed=0)
    for _ in range(2):
        _, _, _, _, info = venv.step(venv.action_space.sample())
        assert "episode_summary" not in info  # the summary comes at the end only
    _, _, term, trunc, info = venv.step(venv.action_space.sample())
    assert trunc.all() and info["_episode_summary"].all()
    assert info["episode_summary"]["time"] == pytest.approx([0.15, 0.15])
    assert vector_summaries(info)[0]["time"] == pytest.approx(0.15)
    obs, rew, term, trunc, _ = venv.step(venv.action_space.sample())
    np.testing.assert_array_equal(obs, obs0)  # paper scenario: reset obs is the initial obs
    assert not trunc.any() and np.all(rew == 0)


@pytest.mark.parametrize("kwargs, key", [
    ({"n_agents": 1}, "n_agents"), ({"radius": 0.0}, "radius"), ({"radius": -2.0}, "radius"),
    ({"scenario": "moon"}, "scenario"), ({"dt": 0.0}, "dt"), ({"z0_reading": "x"}, "z0_reading"),
    ({"disturbance": "yes"}, "disturbance"), ({"k_v": float("inf")}, "k_v"),
])
def test_invalid_config(kwargs, key):
    with pytest.raises(ConfigError, match=key):
        parallel_env(**kwargs)


def test_expert_rejects_bad_options():
    env = parallel_env()
    with pytest.raises(ValueError, match="eq20_sign"):
        make_expert(env, eq20_sign="maybe")
    with pytest.raises(TypeError):
        make_expert(object())


def test_episode_time_and_max_cycles():
    assert parallel_env().max_cycles == 3000  # 150 s at dt = 0.05
    assert parallel_env(episode_time=10.0, dt=0.1).max_cycles == 100
    assert parallel_env(episode_time=10.0, max_cycles=7).max_cycles == 7


def test_rgb_frames_and_pictures(tmp_path):
    from mrenvs.plotting import write_animation

    env = parallel_env(render_mode="rgb_array", max_cycles=10)
    ep = rollout(env, make_expert(env), seed=0, frame_every=2)
    assert len(ep.frames) == 6
    frame = ep.frames[-1]
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 5  # something is drawn
    path = write_animation(ep.frames, tmp_path / "ep.gif")
    assert path.stat().st_size > 1000
    assert "target_enclosing" in mrenvs.TASKS


def test_default_substeps_are_accurate():
    """One RK4 step per 0.05 s period (the default) stays within 1e-4 m of 10 sub-steps."""
    poses = []
    for substeps in (None, 10):
        env = parallel_env(max_cycles=600, **({} if substeps is None else {"substeps": substeps}))
        poses.append(rollout(env, make_expert(env), seed=0).states["pose"][..., :2])
    assert np.abs(poses[0] - poses[1]).max() < 1e-4
