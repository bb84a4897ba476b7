"""The official PettingZoo and Gymnasium checkers over every registered task.

Each task declares the configurations to check in ``mrenvs.task_entry(name).test_configs`` and its
Gymnasium ids in ``.gym_ids``; adding a task to ``mrenvs.TASKS`` covers it.
Warnings raised by the checkers are failures.
"""

from __future__ import annotations

import functools
import warnings

import gymnasium
import pytest
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    state_test,
)
from pettingzoo.utils.conversions import parallel_to_aec

import mrenvs

CASES = [
    (name, cfg)
    for name in mrenvs.TASKS
    for cfg in mrenvs.task_entry(name).test_configs
]
GYM_IDS = [gid for name in mrenvs.TASKS for gid in mrenvs.task_entry(name).gym_ids]


def _id(case):
    name, cfg = case
    return name + "-" + "-".join(f"{k}={v}" for k, v in cfg.items())


@pytest.fixture(autouse=True)
def warnings_are_errors():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # PettingZoo's checkers reset with an arbitrary option; the PettingZoo faces warn about it
        warnings.filterwarnings("ignore", message="unknown reset option", category=UserWarning)
        yield


@pytest.mark.parametrize("case", CASES, ids=_id)
def test_parallel_api(case):
    name, cfg = case
    parallel_api_test(mrenvs.parallel_env(name, **cfg), num_cycles=200)


@pytest.mark.parametrize("case", CASES, ids=_id)
def test_parallel_seed(case):
    name, cfg = case
    parallel_seed_test(functools.partial(mrenvs.parallel_env, name, **cfg), num_cycles=50)


@pytest.mark.parametrize("case", CASES, ids=_id)
def test_aec_api(case):
    name, cfg = case
    api_test(mrenvs.aec_env(name, **cfg), num_cycles=50)
    api_test(parallel_to_aec(mrenvs.parallel_env(name, **cfg)), num_cycles=50)


@pytest.mark.parametrize("case", CASES, ids=_id)
def test_state(case):
    name, cfg = case
    state_test(mrenvs.aec_env(name, **cfg), mrenvs.parallel_env(name, **cfg))


class _Bound:
    """A module-like view with ``parallel_env``/``env`` bound to one configuration."""

    def __init__(self, name, cfg):
        mod = mrenvs.task_module(name)
        self.parallel_env = functools.partial(mod.parallel_env, **cfg)
        self.env = functools.partial(mod.env, **cfg)


@pytest.mark.parametrize("case", CASES, ids=_id)
def test_max_cycles(case):
    max_cycles_test(_Bound(*case))


@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_render(name):
    render_test(functools.partial(mrenvs.task_module(name).env))


@pytest.mark.parametrize("gym_id", GYM_IDS)
def test_gymnasium_check_env(gym_id):
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(gym_id)
    check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize("gym_id", GYM_IDS)
def test_sb3_check_env(gym_id):
    sb3_env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3_env_checker.check_env(gymnasium.make(gym_id).unwrapped, warn=True)


@pytest.mark.parametrize("gym_id", [g for g in GYM_IDS if gymnasium.spec(g).vector_entry_point])
def test_make_vec_is_native(gym_id):
    from mrenvs.core.gym_env import TeamVectorEnv

    venv = gymnasium.make_vec(gym_id, num_envs=3)
    assert isinstance(venv, TeamVectorEnv)
    obs, _ = venv.reset(seed=1)
    assert obs.shape == (3,) + venv.single_observation_space.shape
    obs, rew, term, trunc, info = venv.step(venv.action_space.sample())
    assert rew.shape == (3,) and venv.observation_space.contains(obs)
    venv.close()
