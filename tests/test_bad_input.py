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
