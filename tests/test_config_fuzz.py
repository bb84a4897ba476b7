"""Configurations and actions that cannot produce garbage (issue 18, points 2 and 5).

Property-based, with hypothesis, over every task's configuration keys: an accepted configuration
runs 100 random steps with finite observations, rewards, metrics and summaries; a refused one
raises :class:`~mrenvs.ConfigError` naming the key and its allowed range. Over actions: a finite
action of any magnitude steps (it saturates at the bounds) with finite outputs, a non-finite one
raises :class:`~mrenvs.ActionError`. The probes are those of ``tests/config_fuzz.py``, which
runs thousands of them.
"""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys

import numpy as np
import pytest
from config_fuzz import config_keys, probe_config
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mrenvs
from mrenvs import ActionError, ConfigError

FUZZ = settings(max_examples=12, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])

#: keys whose cost grows with their value (RK4 steps, agents): drawn from small values and a few
#: huge ones (refused), so 100 steps stay cheap; their bounds have their own test below
COSTLY = {"action_repeat": (0, 4), "substeps": (0, 4), "n_agents": (0, 9), "max_cycles": (0, 150)}

SPECIAL = [0, 0.0, -0.0, -1, 1, 1e-300, 5e-324, 1e308, -1e308, float("inf"), float("-inf"), float("nan"),
           10**30, 2**63, True, False, None, "1.0", "", "inf"]


def numbers(default):
    """Hostile values for a key whose default is ``default``."""
    if isinstance(default, (tuple, list)):
        inner = default[0] if default and not isinstance(default[0], (tuple, list)) else 1.0
        return st.one_of(st.tuples(*[numbers(v if not isinstance(v, (tuple, list)) else 1.0)
                                     for v in default]),
                         numbers(inner), st.just(tuple(default) + tuple(default[:1])))
    if isinstance(default, str):
        return st.sampled_from([default, "", "bogus", None, 1])
    if isinstance(default, bool):
        return st.sampled_from([True, False, np.bool_(False), 0, 1, "True", None])
    scale = float(default) if isinstance(default, (int, float)) else 1.0
    return st.one_of(
        st.sampled_from(SPECIAL),
        st.floats(allow_nan=True, allow_infinity=True),
        st.floats(-3.0, 3.0).map(lambda f: f * (scale or 1.0)),
        st.integers(-(10**12), 10**12),
        st.floats(-3.0, 3.0, width=32).map(lambda f: np.float32(f * (scale or 1.0))),
        st.integers(-5, 20).map(np.int64),
        st.floats(-320, 308).map(lambda e: scale * 10.0 ** e),
    )


def values_for(name):
    keys = config_keys(name)

    def value(key):
        if key in COSTLY:
            lo, hi = COSTLY[key]
            return st.one_of(st.integers(lo, hi), st.integers(lo, hi).map(np.int64),
                             st.sampled_from([10**9, 10**20, 2.0, "3", True, None]))
        return numbers(keys[key])

    return st.sampled_from(sorted(keys)).flatmap(lambda k: st.tuples(st.just(k), value(k)))


@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_configs_are_refused_by_name_or_run_finite(name):
    @FUZZ
    @given(first=values_for(name), second=st.none() | values_for(name))
    def check(first, second):
        changes = dict([first] + ([second] if second is not None else []))
        outcome, detail = probe_config(name, changes, steps=100)
        assert outcome in ("finite", "refused"), detail

    check()


def _numeric_keys(name):
    cfg = mrenvs.task_module(name).Task.Config()
    return {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)
            if isinstance(getattr(cfg, f.name), (int, float)) and not isinstance(getattr(cfg, f.name), bool)}


@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_numpy_numbers_are_numbers_and_bools_and_strings_are_not(name):
    Config = mrenvs.task_module(name).Task.Config
    for key, default in _numeric_keys(name).items():
        kinds = (np.int64,) if isinstance(default, int) else (np.float64, np.float32)
        for kind in kinds:
            cfg = Config.from_kwargs(**{key: kind(default)})
            assert getattr(cfg, key) == default and type(getattr(cfg, key)) is type(default), key
        for bad in (True, False, str(default)):
            with pytest.raises(ConfigError, match=re.escape(key)):
                Config.from_kwargs(**{key: bad})
    assert Config.from_kwargs(dt=np.float32(0.002)).dt == 0.002  # the number written (2 ms: every task)


@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_refusals_name_the_key_and_the_allowed_range(name):
    for key, value in (("dt", 1e-300), ("dt", 1e308), ("episode_time", 1e308), ("substeps", 10**9),
                       ("action_repeat", 10**9), ("max_cycles", 10**12)):
        with pytest.raises(ConfigError, match=rf"{key} must be .* in [\[(].*[\])]( or None)?, got"):
            mrenvs.parallel_env(name, **{key: value})
    with pytest.raises(ConfigError, match="env steps per episode"):
        mrenvs.parallel_env(name, episode_time=1e9, dt=1e-5)
    with pytest.raises(ConfigError, match="RK4 steps per env step"):
        mrenvs.parallel_env(name, action_repeat=10, substeps=10)
    for key in _numeric_keys(name):
        if key in COSTLY or key in ("dt", "episode_time"):
            continue
        with pytest.raises(ConfigError, match=re.escape(key)):
            mrenvs.parallel_env(name, **{key: 1e308})


def test_the_issues_garbage_configs_are_refused():
    for name, changes in (("target_enclosing", {"v_max": 1e308}), ("target_enclosing", {"radius": 1e308}),
                          ("leader_following", {"u_max": 1e308}), ("delayed_sync", {"radius": 1e308}),
                          ("target_enclosing", {"spacing_weight": 1e308}),
                          ("target_enclosing", {"spacing_weight": "1.0"}),
                          ("target_enclosing", {"effort_weight": True}),
                          ("delayed_sync", {"dt": 1e-300}), ("dislodging", {"episode_time": 1e308})):
        with pytest.raises(ConfigError, match=re.escape(next(iter(changes)))):
            mrenvs.parallel_env(name, **changes)


@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_actions_of_any_magnitude_step_finite_and_non_finite_ones_are_refused(name):
    env = mrenvs.parallel_env(name, max_cycles=40)
    env.reset(seed=0)
    agent = env.agents[0]
    shape = env.action_space(agent).shape
    number = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e308, -1e308]))
    action = st.lists(number, min_size=shape[0], max_size=shape[0])

    @settings(max_examples=25, deadline=None, derandomize=True)
    @given(values=action, dtype=st.sampled_from([np.float32, np.float64]))
    def check(values, dtype):
        if not env.agents:
            env.reset()
        with np.errstate(over="ignore"):
            sent = np.asarray(values).astype(dtype)
        actions = {a: np.zeros(shape, np.float32) for a in env.agents}
        actions[agent] = sent
        if not np.isfinite(sent).all():
            with pytest.raises(ActionError, match="NaN or inf"):
                env.step(actions)
            return
        obs, rewards, _, _, infos = env.step(actions)
        assert all(np.isfinite(o).all() for o in obs.values())
        assert np.isfinite(list(rewards.values())).all()
        assert all(np.isfinite(v) for info in infos.values() for k, v in info.items()
                   if isinstance(v, float))

    check()


def test_a_failed_make_vec_prints_nothing_on_collection():
    code = ("import gc, gymnasium, mrenvs\n"
            "try:\n"
            "    gymnasium.make_vec('mrenvs/TargetEnclosing-v0', num_envs=2, "
            "vectorization_mode='vector_entry_point', radius=-1)\n"
            "except mrenvs.ConfigError as exc:\n"
            "    print('refused:', exc)\n"
            "gc.collect()\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "refused: radius must be" in out.stdout
    assert "Exception ignored" not in out.stderr, out.stderr
