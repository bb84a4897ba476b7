"""Copies of envs are exact and independent: ``copy.deepcopy``, ``pickle`` and ``cloudpickle`` of
every face of every task, before reset, mid-episode and after an episode ended, give a twin that
continues bit for bit as the original does under the same actions, and stepping the twin leaves
the original alone (issue 18, point 1; the mechanism is :mod:`mrenvs.core.copies`)."""

from __future__ import annotations

import copy
import pickle
import subprocess
import sys
from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np
import pytest

import mrenvs
from mrenvs.core.copies import dumps, exact_copy, loads
from mrenvs.core.layout import Layout

HORIZON = 6  # env steps per episode: every run below crosses episode ends and restarts

try:
    import cloudpickle
except ImportError:  # pragma: no cover - cloudpickle comes with gymnasium
    cloudpickle = None

COPIES: dict[str, Callable[[Any], Any]] = {
    "deepcopy": copy.deepcopy,
    "pickle": lambda env: pickle.loads(pickle.dumps(env)),
    "cloudpickle": lambda env: cloudpickle.loads(cloudpickle.dumps(env)),
}


def _flat(*parts: Any) -> np.ndarray:
    return np.concatenate([np.ravel(np.asarray(p, dtype=np.float64)) for p in parts])


# ---- one driver per face: make, start, step with actions from a generator ---------------
class Parallel:
    def make(self, name):
        return mrenvs.parallel_env(name, max_cycles=HORIZON)

    def step(self, env, rng):
        if not env.agents:
            obs, _ = env.reset()
            return _flat(*obs.values())
        actions = {a: rng.uniform(-1, 1, env.action_space(a).shape).astype(np.float32) for a in env.agents}
        obs, rew, *_ = env.step(actions)
        return _flat(*obs.values(), list(rew.values()), env.sim.task.t)


class AEC:
    def make(self, name):
        return mrenvs.aec_env(name, max_cycles=HORIZON)

    def step(self, env, rng):
        if not env.agents:
            env.reset()
            return _flat(env.observe(env.agent_selection))
        agent = env.agent_selection
        obs, rew, term, trunc, _ = env.last()
        shape = env.action_space(agent).shape
        action = None if term or trunc else rng.uniform(-1, 1, shape).astype(np.float32)
        env.step(action)
        return _flat(obs, rew)


class Single:
    def __init__(self, gym_id):
        self.gym_id = gym_id

    def make(self, name):
        return gymnasium.make(self.gym_id, max_cycles=HORIZON)

    def step(self, env, rng):
        if getattr(env, "_copies_done", True):
            env._copies_done = False
            obs, _ = env.reset()
            return _flat(obs)
        obs, rew, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        env._copies_done = term or trunc
        return _flat(obs, rew)


class Vector:
    def __init__(self, gym_id):
        self.gym_id = gym_id

    def make(self, name):
        return gymnasium.make_vec(self.gym_id, num_envs=2, vectorization_mode="vector_entry_point",
                                  max_cycles=HORIZON)

    def step(self, env, rng):
        obs, rew, term, trunc, _ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        return _flat(obs, rew, term, trunc)


class SB3:
    def make(self, name):
        return mrenvs.make_vec(name, 2, mode="shared", max_cycles=HORIZON)

    def step(self, env, rng):
        obs, rew, done, infos = env.step(rng.uniform(-1, 1, (env.num_envs, *env.action_space.shape)))
        return _flat(obs, rew, done)


def _faces(name):
    faces = {"parallel": Parallel(), "aec": AEC(), "sb3": SB3()}
    for gym_id in mrenvs.task_entry(name).gym_ids:
        faces[f"gym:{gym_id}"] = Single(gym_id)
        faces[f"vec:{gym_id}"] = Vector(gym_id)
    return faces


def _start(face, env):
    if isinstance(face, (Vector, SB3)):
        if isinstance(face, SB3):
            env.seed(7)
            env.reset()
        else:
            env.reset(seed=7)
    elif isinstance(face, Single):
        env.reset(seed=7)
        env._copies_done = False
    else:
        env.reset(seed=7)


def _run(face, env, seed, steps):
    rng = np.random.default_rng(seed)
    return [face.step(env, rng) for _ in range(steps)]


def _same(a, b):
    return len(a) == len(b) and all(np.array_equal(x, y, equal_nan=True) for x, y in zip(a, b))


CASES = [(name, face) for name in mrenvs.TASKS for face in _faces(name)]


@pytest.mark.parametrize("how", list(COPIES))
@pytest.mark.parametrize(("name", "face_name"), CASES)
def test_copies_continue_exactly_and_independently(name, face_name, how):
    if how == "cloudpickle" and cloudpickle is None:
        pytest.skip("cloudpickle is not installed")
    face = _faces(name)[face_name]
    make_copy = COPIES[how]
    env = face.make(name)
    # before reset: a copy starts exactly as the original does
    twin = make_copy(env)
    assert type(twin) is type(env)
    _start(face, env)
    _start(face, twin)
    assert _same(_run(face, env, 1, 3), _run(face, twin, 1, 3))
    # mid-episode (3 steps in) and after an end (HORIZON more steps: at least one ended)
    for point in ("mid-episode", "after an end"):
        first, reference = make_copy(env), make_copy(env)
        stepped_first = _run(face, first, 2, 2 * HORIZON + 3)  # the twin runs first ...
        original = _run(face, env, 2, 2 * HORIZON + 3)         # ... and leaves the original alone
        assert _same(stepped_first, original), f"{point}: the copy diverged from the original"
        assert _same(_run(face, reference, 2, 2 * HORIZON + 3), original), point
        if point == "mid-episode":
            _run(face, env, 3, HORIZON)


@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_copies_keep_long_histories_in_step(name):
    """History rings and statistics that share memory keep doing so over many steps: a
    delayed_sync twin diverged after ~100 steps and a dislodging twin's summary counters froze
    when a copy separated views from their buffers."""
    env = mrenvs.parallel_env(name, max_cycles=200)
    env.reset(seed=1)
    _run(Parallel(), env, 0, 7)
    twin = copy.deepcopy(env)
    original = _run(Parallel(), env, 5, 160)
    assert _same(_run(Parallel(), twin, 5, 160), original)
    assert env.sim.task.summary(0) == twin.sim.task.summary(0)


@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_pickles_load_in_a_fresh_process(name):
    env = mrenvs.parallel_env(name, max_cycles=HORIZON)
    env.reset(seed=3)
    _run(Parallel(), env, 0, 2)
    blob = pickle.dumps(env)
    expected = _run(Parallel(), env, 4, 4)
    code = ("import pickle, sys, numpy as np; sys.path.insert(0, 'tests'); "
            "from test_copies import Parallel, _run; "
            "env = pickle.loads(sys.stdin.buffer.read()); "
            "sys.stdout.buffer.write(pickle.dumps(_run(Parallel(), env, 4, 4)))")
    out = subprocess.run([sys.executable, "-c", code], input=blob, capture_output=True, check=True)
    assert _same(pickle.loads(out.stdout), expected)


def test_views_stay_views_of_their_buffer():
    buffer = np.arange(24.0).reshape(2, 3, 4)
    state = {"buffer": buffer, "row": buffer[1], "column": buffer[..., 2], "flat": buffer.reshape(-1, 4),
             "reversed": buffer[::-1, :, ::-2], "fields": Layout(("a", 1), ("b", 3)).bind(buffer),
             "frozen": np.broadcast_to(buffer[0, 0], (5, 4))}
    twin = loads(dumps(state))
    assert not np.shares_memory(twin["buffer"], buffer)
    twin["buffer"][1, 2, 2] = -1.0
    assert twin["row"][2, 2] == twin["column"][1, 2] == twin["flat"][5, 2] == -1.0
    assert twin["fields"].b[1, 2, 1] == -1.0
    np.testing.assert_array_equal(twin["reversed"], twin["buffer"][::-1, :, ::-2])
    twin["buffer"][0, 0, 3] = 99.0
    assert twin["frozen"][4, 3] == 99.0 and not twin["frozen"].flags.writeable
    assert buffer[1, 2, 2] == 22.0  # the original is untouched
    copied = exact_copy(state)
    for key in ("row", "column", "flat", "reversed"):
        np.testing.assert_array_equal(copied[key], state[key])
        assert copied[key].strides == state[key].strides


def test_rendering_envs_copy_without_their_figures():
    env = mrenvs.parallel_env("target_enclosing", render_mode="rgb_array", max_cycles=HORIZON)
    env.reset(seed=0)
    frame = env.render()
    for twin in (copy.deepcopy(env), pickle.loads(pickle.dumps(env))):
        np.testing.assert_array_equal(twin.render(), frame)
