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


def _seeded(make, **cfg):
    """``make(**cfg)`` with its reset and its action spaces seeded: PettingZoo's max-cycles test
    resets unseeded, samples random actions and requires every episode to last ``max_cycles``
    steps, while a failure-terminated task (dislodging's random starts) may end earlier on about
    one draw in a hundred."""
    def build(**kwargs):
        env = make(**cfg, **kwargs)
        env.reset = functools.partial(env.reset, seed=0)
        for k, agent in enumerate(env.possible_agents):
            env.action_space(agent).seed(k)
        return env
    return build


class _Bound:
    """A module-like view with ``parallel_env``/``env`` bound to one configuration (seeded)."""

    def __init__(self, name, cfg):
        mod = mrenvs.task_module(name)
        self.parallel_env = _seeded(mod.parallel_env, **cfg)
        self.env = _seeded(mod.env, **cfg)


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
    from mrenvs.faces.gym_env import TeamVectorEnv

    venv = gymnasium.make_vec(gym_id, num_envs=3)
    assert isinstance(venv, TeamVectorEnv)
    obs, _ = venv.reset(seed=1)
    assert obs.shape == (3,) + venv.single_observation_space.shape
    obs, rew, term, trunc, info = venv.step(venv.action_space.sample())
    assert rew.shape == (3,) and venv.observation_space.contains(obs)
    venv.close()


#: run in a fresh interpreter where matplotlib cannot be imported (the core install, without
#: the ``render`` extra): a meta-path finder refuses it before any other finder is asked
_CORE_INSTALL = '''
import sys
class _NoMatplotlib:
    def find_spec(self, name, path=None, target=None):
        if name == "matplotlib" or name.startswith("matplotlib."):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None
sys.meta_path.insert(0, _NoMatplotlib())
'''


def _run_on_the_core_install(body: str) -> str:
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", _CORE_INSTALL + body], capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout


def test_checkers_pass_on_the_core_install_without_matplotlib():
    """Without matplotlib the faces declare no render modes, so Gymnasium's default
    ``check_env`` (render check included) passes on every id; asking for a render mode (as
    PettingZoo's ``render_test`` does, "human" first) fails at construction, naming the extra."""
    out = _run_on_the_core_install('''
import warnings
import gymnasium
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import render_test
import mrenvs
ids = [g for n in mrenvs.TASKS for g in mrenvs.task_entry(n).gym_ids]
for gym_id in ids:
    env = gymnasium.make(gym_id)
    assert env.metadata["render_modes"] == [], env.metadata
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    assert gymnasium.make_vec(gym_id, num_envs=2).metadata["render_modes"] == []
for name in mrenvs.TASKS:
    assert mrenvs.parallel_env(name).metadata["render_modes"] == []
    try:  # PettingZoo's render_test always asks for "human" first: told what to install
        render_test(lambda render_mode=None, name=name: mrenvs.aec_env(name, render_mode=render_mode))
    except ImportError as err:
        assert 'pip install "mrenvs[render]"' in str(err), err
    else:
        raise AssertionError("render_test rendered without matplotlib")
faces = [lambda: mrenvs.parallel_env("dislodging", render_mode="rgb_array"),
         lambda: gymnasium.make("mrenvs/Dislodging-v0", render_mode="rgb_array"),
         lambda: gymnasium.make_vec("mrenvs/Dislodging-v0", num_envs=2, render_mode="rgb_array"),
         lambda: mrenvs.aec_env("target_enclosing", render_mode="human")]
for make in faces:
    try:
        make()
    except ImportError as err:
        assert 'pip install "mrenvs[render]"' in str(err), err
    else:
        raise AssertionError("a render mode without matplotlib was accepted")
assert "matplotlib" not in sys.modules
print(len(ids), "ids")
''')
    assert out.split() == [str(len(GYM_IDS)), "ids"]


@pytest.mark.parametrize("gym_id", GYM_IDS)
def test_check_env_renders_with_the_render_extra(gym_id):
    pytest.importorskip("matplotlib")
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(gym_id)
    assert env.metadata["render_modes"] == ["human", "rgb_array"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)  # renders every declared mode, through env.spec.make
    frame = gymnasium.make(gym_id, render_mode="rgb_array")
    frame.reset(seed=0)
    assert frame.render().ndim == 3
