"""Bad input gets a clear exception naming the problem, for every task and face."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import mrenvs
from mrenvs import ActionError, ConfigError


def _env(name):
    env = mrenvs.parallel_env(name)
    env.reset(seed=0)
    return env


def _zero_actions(env):
    return {a: np.zeros(env.action_space(a).shape, np.float32) for a in env.agents}


@pytest.mark.parametrize("name", mrenvs.TASKS)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action(name, bad):
    env = _env(name)
    actions = _zero_actions(env)
    agent = env.agents[0]
    actions[agent] = actions[agent].copy()
    actions[agent][0] = bad
    before = env.state().copy()
    with pytest.raises(ActionError, match="NaN or inf"):
        env.step(actions)
    np.testing.assert_array_equal(env.state(), before)  # nothing was integrated


@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_wrong_shape(name):
    env = _env(name)
    actions = _zero_actions(env)
    agent = env.agents[0]
    actions[agent] = np.zeros(actions[agent].shape[0] + 1, np.float32)
    with pytest.raises(ActionError, match="shape"):
        env.step(actions)


@pytest.mark.parametrize("name", mrenvs.TASKS)
@pytest.mark.parametrize("value", ["fast", None, True])
def test_wrong_dtype(name, value):
    env = _env(name)
    actions = _zero_actions(env)
    agent = env.agents[0]
    actions[agent] = np.full(actions[agent].shape, value, dtype=object if value is None else None)
    with pytest.raises(ActionError, match="dtype"):
        env.step(actions)


@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_unknown_and_missing_agent(name):
    env = _env(name)
    actions = _zero_actions(env)
    actions["nobody"] = actions[env.agents[0]]
    with pytest.raises(KeyError, match="unknown agent 'nobody'"):
        env.step(actions)
    actions = _zero_actions(env)
    del actions[env.agents[-1]]
    with pytest.raises(ActionError, match="missing action"):
        env.step(actions)
    with pytest.raises(KeyError, match="unknown agent"):
        env.action_space("nobody")


@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_step_before_reset_and_after_done(name):
    env = mrenvs.parallel_env(name, max_cycles=2)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step({})
    env.reset(seed=0)
    env.step(_zero_actions(env))
    env.step(_zero_actions(env))
    assert env.agents == []
    with pytest.raises(RuntimeError, match="after every agent is done"):
        env.step({})


@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_config_errors(name):
    with pytest.raises(ConfigError, match="unknown configuration key"):
        mrenvs.parallel_env(name, no_such_key=1)
    for key, value in (("dt", 0.0), ("dt", -1.0), ("dt", float("nan")), ("substeps", 0),
                       ("max_cycles", 0), ("episode_time", -5.0)):
        with pytest.raises(ConfigError, match=key):
            mrenvs.parallel_env(name, **{key: value})
    with pytest.raises(ValueError, match="render_mode"):
        mrenvs.parallel_env(name, render_mode="holographic")
    with pytest.raises(ValueError, match="unknown task"):
        mrenvs.parallel_env("no_such_task")


@pytest.mark.parametrize(
    "gym_id", [g for n in mrenvs.TASKS for g in mrenvs.task_entry(n).gym_ids]
)
def test_gymnasium_faces_reject_bad_actions(gym_id):
    env = gymnasium.make(gym_id).unwrapped
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(env.action_space.sample())
    env.reset(seed=0)
    bad = np.zeros(env.action_space.shape, np.float32)
    bad[0] = np.nan
    with pytest.raises(ActionError, match="NaN"):
        env.step(bad)
    with pytest.raises(ActionError, match="shape"):
        env.step(np.zeros(env.action_space.shape[0] + 1, np.float32))


def _aec_cycle(env, rng):
    """One action per live agent, in turn; returns the observations seen."""
    seen = []
    for _ in range(len(env.agents)):
        agent = env.agent_selection
        seen.append(env.observe(agent).copy())
        env.step(rng.uniform(-1, 1, env.action_space(agent).shape).astype(np.float32))
    return seen


@pytest.mark.parametrize("name", mrenvs.TASKS)
@pytest.mark.parametrize("bad", [np.nan, np.inf, "shape", None])
@pytest.mark.parametrize("face", ["env", "raw_env"])
def test_aec_refuses_a_bad_action_at_its_step_and_stays_usable(name, bad, face):
    make = getattr(mrenvs.task_module(name), face)  # the ordered AEC env and the unwrapped one
    env, reference = make(), make()
    env.reset(seed=0)
    reference.reset(seed=0)
    rng, ref_rng = np.random.default_rng(1), np.random.default_rng(1)
    first = env.agent_selection
    good = rng.uniform(-1, 1, env.action_space(first).shape).astype(np.float32)
    env.step(good)
    reference.step(ref_rng.uniform(-1, 1, env.action_space(first).shape).astype(np.float32))
    sender = env.agent_selection  # the second agent sends the bad action
    shape = env.action_space(sender).shape
    if bad == "shape":
        action = np.zeros(shape[0] + 1, np.float32)
    elif bad is None:
        action = None
    else:
        action = np.zeros(shape, np.float32)
        action[0] = bad
    with pytest.raises(ActionError, match=f"agent '{sender}'"):
        env.step(action)
    assert env.agent_selection == sender  # refused at the step that received it, not kept
    # a good action then works, and the env goes on exactly as one that never saw the bad one
    for _ in range(3):
        np.testing.assert_array_equal(np.concatenate(_aec_cycle(env, rng)),
                                      np.concatenate(_aec_cycle(reference, ref_rng)))


BAD_SEEDS = [1.5, "1", -1, True, np.float64(2.0), [1.0], object()]


def _seeded_faces(name):
    gym_id = next(iter(mrenvs.task_entry(name).gym_ids))
    yield "parallel", mrenvs.parallel_env(name).reset
    yield "aec", mrenvs.aec_env(name).reset
    yield "gym", gymnasium.make(gym_id).reset
    yield "vector", gymnasium.make_vec(gym_id, num_envs=2, vectorization_mode="vector_entry_point").reset


@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_seeds_are_none_or_non_negative_integers(name):
    for face, reset in _seeded_faces(name):
        for seed in BAD_SEEDS:
            with pytest.raises(TypeError, match="seed") as info:
                reset(seed=seed)
            assert "not iterable" not in str(info.value), (face, seed)
        reset(seed=None)
        reset(seed=np.int64(3))
    a, b = mrenvs.parallel_env(name), mrenvs.parallel_env(name)
    obs_a, _ = a.reset(seed=np.int64(7))
    obs_b, _ = b.reset(seed=7)
    for agent in obs_a:
        np.testing.assert_array_equal(obs_a[agent], obs_b[agent])
    with pytest.raises(ValueError, match="seed"):  # earlier versions raised ValueError for these
        a.reset(seed=-3)
    venv = gymnasium.make_vec(next(iter(mrenvs.task_entry(name).gym_ids)), num_envs=2,
                              vectorization_mode="vector_entry_point")
    venv.reset(seed=[1, np.int64(2)])
    with pytest.raises(TypeError, match=r"seed\[1\]"):
        venv.reset(seed=[1, 2.5])


@pytest.mark.parametrize("name", mrenvs.TASKS)
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_the_batched_core_refuses_a_non_finite_action(name, bad):
    """The faces check their actions; the batched core (the benchmark's and TorchRL's path) does
    too, naming the (env, agent) rows: the clip would turn inf into a bound and NaN into the state."""
    from mrenvs.core.sim import BatchedSim

    cls = mrenvs.task_module(name).Task
    sim = BatchedSim(cls, cls.Config.from_kwargs(), num_envs=3)
    sim.reset(seed=0)
    n_agents, act_dim = sim.task.n_agents, sim.task.act_high.shape[0]
    action = np.zeros((3, n_agents, act_dim))
    action[2, n_agents - 1, 0] = bad
    before = sim.task.x.copy()
    with pytest.raises(ActionError, match=rf"NaN or inf at \(env, agent\) \[\(2, {n_agents - 1}\)\]"):
        sim.step(action)
    np.testing.assert_array_equal(sim.task.x, before)  # nothing was integrated
    sim.step(np.zeros_like(action))  # and it still steps


def test_the_benchmark_names_a_policy_that_acts_nan():
    """A diverged learned policy (NaN weights) ends its evaluation with an error naming it, not
    with episodes whose NaN metrics look like results."""
    from agents.evaluation.benchmark import evaluate

    class Diverged:
        name = "diverged"

        def __init__(self, public, num_envs):
            self.shape = (num_envs, len(public.agents), public.act_high.shape[0])

        def act(self, obs):
            return np.full(self.shape, np.nan)

    with pytest.raises(ActionError, match=r"policy 'diverged' on target_enclosing at t = 0 s: .*NaN or inf"):
        evaluate("target_enclosing", Diverged, [0, 1])
