"""Nothing hangs, the step sizes that blow up are refused, the TorchRL env is strict, and
the faces' corner cases (a None in a vector summary, render or a bad seed before reset, a
dead agent's action, unknown reset options) behave as documented."""

from __future__ import annotations

import time

import gymnasium
import numpy as np
import pytest

import mrenvs
from mrenvs import ActionError, ConfigError
from mrenvs.faces.infos import SUMMARY_KEY, nan_as_none
from mrenvs.recording import vector_summaries

# ---- bounded sampling: settings whose random starts can never be drawn are refused at once ----

HANGS = [dict(n_agents=300), dict(start_half_width=0.3), dict(n_agents=1000),
         dict(n_agents=84, start_half_width=5.0)]


@pytest.mark.parametrize("kwargs", HANGS, ids=str)
def test_infeasible_random_starts_are_refused_within_a_second(kwargs):
    start = time.monotonic()
    with pytest.raises(ConfigError, match="15%") as err:
        gymnasium.make("mrenvs/TargetEnclosing-v0", **kwargs).reset(seed=0)
    assert time.monotonic() - start < 1.0
    assert "n_agents" in str(err.value) and "start_half_width" in str(err.value)


def test_the_densest_accepted_random_start_is_drawn_quickly():
    from mrenvs.tasks.target_enclosing import max_random_agents, random_poses

    n = max_random_agents(5.0)
    start = time.monotonic()
    env = mrenvs.parallel_env("target_enclosing", n_agents=n, scenario="random")
    env.reset(seed=0)
    assert time.monotonic() - start < 10.0  # 1.6 s at load 4.7 on 2 cores; the bound tells a draw from a hang
    poses = random_poses(np.random.default_rng(1), n, 5.0)
    gaps = np.hypot(*(poses[:, None, :2] - poses[None, :, :2]).transpose(2, 0, 1))
    assert gaps[~np.eye(n, dtype=bool)].min() >= 0.5 and np.hypot(*poses[:, :2].T).min() >= 0.5
    with pytest.raises(ValueError, match="draws"):  # a direct call past the limit stops, too
        random_poses(np.random.default_rng(0), 400, 1.0)


# ---- step sizes outside the stable range are refused, naming the key and the limit --------

GARBAGE = [("manipulator_consensus", dict(dt=0.05)), ("dislodging", dict(case="random", dt=10)),
           ("delayed_sync", dict(dt=0.5)), ("dislodging", dict(dt=0.5)),
           ("manipulator_consensus", dict(quantizer_eps=1e-6, torque_limit=0.1, dt=0.2)),
           ("target_enclosing", dict(dt=1.0)), ("delayed_sync", dict(dt=0.01))]


@pytest.mark.parametrize("task, kwargs", GARBAGE, ids=str)
def test_unstable_step_sizes_are_refused(task, kwargs):
    with pytest.raises(ConfigError, match=r"dt must be <= [0-9.]+ s"):
        mrenvs.parallel_env(task, **kwargs)


@pytest.mark.parametrize("task", ["target_enclosing", "manipulator_consensus", "delayed_sync", "dislodging"])
def test_the_longest_accepted_step_stays_finite_and_bounded(task):
    """At the largest accepted dt (one substep where the RK4 limit allows it), 50 random steps
    keep every reward, observation and info finite, and the rewards within 1e4."""
    module = mrenvs.task_module(task)
    import sys

    # the module that sets the limits: the config class's or a base class's (a versioned task's)
    limits = next(sys.modules[c.__module__] for c in module.Task.Config.__mro__
                  if hasattr(sys.modules[c.__module__], "MAX_DT_STABLE"))
    dt, h = limits.MAX_DT_STABLE, limits.MAX_RK4_STEP
    substeps = int(np.ceil(dt / h - 1e-9))
    with pytest.raises(ConfigError, match="dt"):
        mrenvs.parallel_env(task, dt=dt * 1.01, substeps=substeps)
    env = mrenvs.parallel_env(task, dt=dt, substeps=substeps, max_cycles=50)
    rng = np.random.default_rng(0)
    obs, infos = env.reset(seed=0)
    for _ in range(50):
        actions = {a: rng.uniform(-1, 1, env.action_space(a).shape) for a in env.agents}
        obs, rewards, _, _, infos = env.step(actions)
        values = [*rewards.values()]
        assert np.isfinite(values).all() and np.abs(values).max() < 1e4
        assert all(np.isfinite(o).all() for o in obs.values())
        for info in infos.values():
            assert all(np.isfinite(v) for v in info.values() if isinstance(v, float))
        if not env.agents:
            obs, infos = env.reset()


# ---- every accepted extreme stays finite and bounded, and takes seconds ----------------------

#: the tasks whose extremes run in the default test run (the others are marked slow)
FAST_EXTREMES = ("target_enclosing", "dislodging")


def _extremes_stay_bounded(task: str) -> None:
    """Every key of ``task`` alone at its largest and smallest accepted value, and four joint
    settings of two or three such extremes (the fuzz's ``--extremes 4``): 50 random steps keep
    every reward, observation, metric and summary number finite and within the documented bound
    (``BLOW_UP``, the task's page, "Envelope and limits"), and no probe runs past 30 s."""
    from config_fuzz import BLOW_UP, extreme_probe_cases, probe_config, with_time_limit

    cases = extreme_probe_cases(4, np.random.default_rng(0), tasks=(task,))
    assert len(cases) > 10
    bad = []
    for k, (name, changes) in enumerate(cases):
        outcome, detail = with_time_limit(30.0, lambda: probe_config(name, changes, steps=50, seed=k,
                                                                     bound=BLOW_UP))
        if outcome not in ("finite", "refused"):  # refused: a joint setting that clashes, by name
            bad.append((changes, outcome, detail[:200]))
    assert not bad, bad


@pytest.mark.parametrize("task", FAST_EXTREMES)
def test_every_accepted_extreme_stays_finite_and_bounded(task):
    _extremes_stay_bounded(task)


@pytest.mark.slow
@pytest.mark.parametrize("task", sorted(set(mrenvs.TASKS) - set(FAST_EXTREMES)))
def test_every_accepted_extreme_stays_finite_and_bounded_slow(task):
    _extremes_stay_bounded(task)


@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_the_work_of_one_env_step_is_bounded(task):
    from mrenvs.core.config import MAX_RK4_STEPS_PER_STEP

    with pytest.raises(ConfigError,
                       match=r"action_repeat \* substeps \(RK4 steps per env step\) must be <= 50"):
        mrenvs.parallel_env(task, action_repeat=MAX_RK4_STEPS_PER_STEP // 5 + 1, substeps=5)
    with pytest.raises(ConfigError, match=r"substeps must be an integer in \[1, 50\]"):
        mrenvs.parallel_env(task, substeps=51)
    mrenvs.parallel_env(task, action_repeat=2, substeps=MAX_RK4_STEPS_PER_STEP // 2).reset(seed=0)


@pytest.mark.parametrize("task", ["target_enclosing", "leader_following"])
def test_the_work_of_a_large_team_is_bounded(task):
    with pytest.raises(ConfigError, match=r"n_agents \* action_repeat \* substeps .* <= 5000"):
        mrenvs.parallel_env(task, scenario="paper" if task == "target_enclosing" else "random",
                            n_agents=500, action_repeat=11)


def test_a_thousand_followers_start_within_seconds():
    start = time.monotonic()
    mrenvs.parallel_env("leader_following", n_agents=1000, scenario="random").reset(seed=0)
    assert time.monotonic() - start < 10.0


GAINS = [("target_enclosing", "v_max", 100.0), ("target_enclosing", "omega_max", 100.0),
         ("target_enclosing", "effort_weight", 1000.0), ("target_enclosing", "spacing_weight", 1000.0),
         ("leader_following", "v_r", 100.0), ("manipulator_consensus", "torque_limit", 1e4),
         ("manipulator_consensus", "effort_weight", 1.0), ("dislodging", "torque_limit", 1e4),
         ("dislodging", "comm_weight", 100.0)]


@pytest.mark.parametrize("task, key, limit", GAINS, ids=str)
def test_gains_limits_and_weights_past_their_range_are_refused(task, key, limit):
    with pytest.raises(ConfigError, match=rf"{key} must be .*{limit:g}\]"):
        mrenvs.parallel_env(task, **{key: limit * 1.01})
    mrenvs.parallel_env(task, **{key: limit})


# ---- the TorchRL env is as strict as the other faces ----------------------------------------

def _torchrl_env():
    pytest.importorskip("torchrl")
    from mrenvs.integrations.torchrl import MultiRobotEnv

    return MultiRobotEnv("target_enclosing", num_envs=2, seed=0)


@pytest.mark.marl
def test_torchrl_refuses_broadcast_shapes_booleans_missing_keys_and_overflow():
    import torch
    from tensordict import TensorDict

    env = _torchrl_env()
    e, n, a = env.num_envs, env.n_agents, env._act_dim
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(TensorDict({("agents", "action"): torch.zeros(e, n, a)}, batch_size=[e]))
    env.reset()

    def step(value, key=("agents", "action")):
        env.step(TensorDict({} if value is None else {key: value}, batch_size=[e]))

    for bad, match in [(torch.zeros(e, 1, a), r"shape must be \(2, 6, 2\), got \(2, 1, 2\)"),
                       (torch.zeros(e, n, 1), r"got \(2, 6, 1\)"),
                       (torch.ones(e, n, a, dtype=torch.bool), "real number type, got torch.bool"),
                       (torch.full((e, n, a), 1e40, dtype=torch.float64), "float32's range"),
                       (torch.full((e, n, a), float("nan")), "NaN or inf"),
                       (None, r"is missing: the env's action keys are \[\('agents', 'action'\)\]")]:
        with pytest.raises(ActionError, match=match):
            step(bad)
    with pytest.raises(ActionError, match="robots"):
        step(torch.zeros(e, n, a), key=("robots", "action"))
    step(torch.zeros(e, n, a, dtype=torch.float64))  # an in-range float64 is fine


# ---- the faces ---------------------------------------------------------------------------

def test_vector_summaries_keep_none_as_none():
    mask = np.array([True, True, False])
    batched = {"m": np.array([0.5, np.nan, 0.0]), "_m": mask, "s": {"x": np.array([np.nan, 1.0, 0.0]),
                                                                "_x": mask}, "_s": mask}
    infos = {SUMMARY_KEY: batched, f"_{SUMMARY_KEY}": mask}
    got = vector_summaries(infos)  # as SyncVectorEnv's merge gives it: the None became NaN
    assert got == {0: {"m": 0.5, "s": {"x": None}}, 1: {"m": None, "s": {"x": 1.0}}}
    kept = nan_as_none(dict(batched))
    assert kept["m"].dtype == object and kept["m"].tolist() == [0.5, None, None]


def test_the_native_vector_env_keeps_a_none_beside_a_number():
    """dislodging's convergence times are None for an episode that never converged."""
    venv = gymnasium.make_vec("mrenvs/Dislodging-v0", num_envs=6, max_cycles=30,
                              vectorization_mode="vector_entry_point")
    venv.reset(seed=3)
    rng = np.random.default_rng(0)
    seen_none = False
    for _ in range(70):
        *_, info = venv.step(rng.uniform(-1, 1, venv.action_space.shape).astype(np.float32))
        if SUMMARY_KEY in info:
            for key, value in info[SUMMARY_KEY].items():
                if isinstance(value, np.ndarray) and value.dtype.kind == "f":
                    assert not np.isnan(value[info[SUMMARY_KEY][f"_{key}"]]).any(), key
            for summary in vector_summaries(info).values():
                seen_none |= any(v is None for v in summary.values())
    assert seen_none


@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_render_and_seeds_and_options_before_and_at_reset(task):
    env = mrenvs.parallel_env(task, render_mode="rgb_array")
    with pytest.raises(RuntimeError, match=r"render\(\) called before reset\(\)"):
        env.render()
    with pytest.raises(TypeError, match="seed must be None or a non-negative integer"):
        env.reset(seed=np.array(3))
    env.reset(seed=np.int32(3))
    with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['bogus'\]; accepted options: none"):
        env.reset(seed=1, options={"bogus": 1})
    env.reset(seed=1, options={"options": 1})  # PettingZoo's API tests' probe: accepted, ignored
    aec = mrenvs.aec_env(task)
    with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['bogus'\]"):
        aec.reset(seed=1, options={"bogus": 1})


@pytest.mark.parametrize("gym_id", ["mrenvs/TargetEnclosing-v0", "mrenvs/ManipulatorConsensus-v0",
                                    "mrenvs/DelayedSync-v0"])
def test_gymnasium_faces_refuse_unknown_options_and_render_before_reset(gym_id):
    env = gymnasium.make(gym_id, render_mode="rgb_array").unwrapped
    with pytest.raises(RuntimeError, match="before reset"):
        env.render()
    with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['bogus'\]; accepted options: none"):
        env.reset(options={"bogus": 1})
    env.reset(seed=np.uint16(2), options={})
    venv = gymnasium.make_vec(gym_id, num_envs=2, vectorization_mode="vector_entry_point",
                              render_mode="rgb_array")
    with pytest.raises(RuntimeError, match="before reset"):
        venv.render()
    with pytest.raises(ValueError, match="unknown reset option"):
        venv.reset(options={"bogus": 1})
    with pytest.raises(TypeError, match="seed"):
        venv.reset(seed=np.array(3))
    venv.reset(seed=[np.int64(1), None])


def test_aec_dead_agent_step_is_a_clear_error():
    env = mrenvs.aec_env("target_enclosing", max_cycles=1)
    env.reset(seed=0)
    for agent in env.agent_iter():
        _, _, term, trunc, _ = env.last()
        if term or trunc:
            with pytest.raises(ActionError, match="only valid action is None"):
                env.step(np.zeros(env.action_space(agent).shape))
            env.step(None)
        else:
            env.step(np.zeros(env.action_space(agent).shape))


@pytest.mark.parametrize("gym_id", ["mrenvs/TargetEnclosingResidual-v0",
                                    "mrenvs/TargetEnclosingEgoResidual-v0"])
def test_residual_faces_refuse_unknown_options(gym_id):
    env = gymnasium.make(gym_id).unwrapped
    with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['bogus'\]; accepted options: none"):
        env.reset(seed=0, options={"bogus": 1})
    env.reset(seed=0, options={})
