"""The faces follow Gymnasium, PettingZoo and SB3 conventions through episodes that end.

Every task and Gymnasium id, with short episodes (``max_cycles``) so that standard loops
and wrappers cross several episode ends: SuperSuit + SB3 PPO, Gymnasium's and SB3's
episode-statistics wrappers (which own the ``"episode"`` key), native vector infos against
``SyncVectorEnv``'s, ``max_episode_steps``, seeded default starts, flat per-step infos and
TorchRL's PettingZoo wrapper (skipped without torchrl). Formats: :mod:`mrenvs.faces.infos`.
"""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from vector_infos import assert_same_infos

import mrenvs
from mrenvs.faces.infos import SUMMARY_KEY

GYM_IDS = [g for n in mrenvs.TASKS for g in mrenvs.task_entry(n).gym_ids]
SHORT = 8  # env steps per episode: several episode ends in a few dozen steps


def _task_cls(gym_id):
    return next(mrenvs.task_module(n).Task for n in mrenvs.TASKS if gym_id in mrenvs.task_entry(n).gym_ids)


def _default_kwargs(gym_id):
    face = next(mrenvs.task_entry(n).gym_ids[gym_id] for n in mrenvs.TASKS
                if gym_id in mrenvs.task_entry(n).gym_ids)
    return {} if isinstance(face, str) else face[1]


# ---- PettingZoo ------------------------------------------------------------------
@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_pettingzoo_infos_are_flat_floats_with_fixed_keys(name):
    env = mrenvs.parallel_env(name, max_cycles=SHORT)
    _, infos = env.reset(seed=0)
    keys = {a: set(info) for a, info in infos.items()}
    task = env.sim.task
    expected = set(task.metrics()) | ({"cost"} if task.cost() is not None else set())
    rng = np.random.default_rng(0)
    for t in range(SHORT):
        assert all(keys[a] == expected for a in env.possible_agents)
        for info in infos.values():
            assert all(type(v) is float for v in info.values())
        assert not any(SUMMARY_KEY in info for info in infos.values())
        actions = {a: rng.uniform(-1, 1, env.action_space(a).shape).astype(np.float32) for a in env.agents}
        _, _, term, trunc, infos = env.step(actions)
        end = {a: info.pop(SUMMARY_KEY, None) for a, info in infos.items()}
        if t < SHORT - 1:
            assert all(s is None for s in end.values())
    assert all(term[a] or trunc[a] for a in env.possible_agents)
    assert all(isinstance(s, dict) and s for s in end.values())  # the summary, at the end only
    assert all(set(info) == expected for info in infos.values())


@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_aec_infos_carry_the_summary_at_the_end(name):
    env = mrenvs.aec_env(name, max_cycles=3)
    env.reset(seed=0)
    seen = []
    for agent in env.agent_iter():
        obs, rew, term, trunc, info = env.last()
        seen.append(SUMMARY_KEY in info)
        assert SUMMARY_KEY in info or not (term or trunc)
        assert all(isinstance(v, float) for k, v in info.items() if k != SUMMARY_KEY)
        env.step(None if term or trunc else env.action_space(agent).sample())
    assert any(seen)


def test_delayed_sync_privileged_info_is_opt_in():
    _, infos = mrenvs.parallel_env("delayed_sync").reset(seed=0)
    assert not any("privileged" in info for info in infos.values())
    _, infos = mrenvs.parallel_env("delayed_sync", privileged_info=True).reset(seed=0)
    assert infos["arm_0"]["privileged"]["theta"].ndim == 1
    with pytest.raises(mrenvs.ConfigError, match="privileged_info"):
        mrenvs.parallel_env("delayed_sync", privileged_info="yes")


@pytest.mark.filterwarnings("ignore:The `render_mode` attribute is not defined")  # SuperSuit's
@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_supersuit_sb3_ppo_learns_through_episode_ends(name):
    ss = pytest.importorskip("supersuit")
    sb3 = pytest.importorskip("stable_baselines3")
    # SuperSuit resets unseeded: the paper's start, so that no random draw ends an episode
    # early (dislodging's may) and every episode lasts SHORT steps
    env = mrenvs.parallel_env(name, max_cycles=SHORT, **PAPER_START.get(name, {}))
    venv = ss.pettingzoo_env_to_vec_env_v1(env)
    venv = ss.concat_vec_envs_v1(venv, 1, num_cpus=0, base_class="stable_baselines3")
    # SB3's episode records (info["episode"] = r, l, t): the task's summary is elsewhere
    venv = sb3.common.vec_env.VecMonitor(venv)
    # no seed=: SB3 would call ConcatVecEnv.seed, which SuperSuit does not define
    sb3.common.utils.set_random_seed(0)
    model = sb3.PPO("MlpPolicy", venv, n_steps=16, batch_size=16, n_epochs=1, device="cpu",
                    policy_kwargs={"net_arch": [8]})
    model.learn(total_timesteps=4 * SHORT * venv.num_envs)
    assert len(model.ep_info_buffer) >= 3  # several episode ends recorded by SB3
    assert all(ep["l"] == SHORT for ep in model.ep_info_buffer)
    venv.close()


# ---- Gymnasium single env ------------------------------------------------------------
def _run_to_end(env, seed=0):
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(10 * SHORT):
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        if term or trunc:
            return info
    raise AssertionError("the episode did not end")


@pytest.mark.parametrize("gym_id", GYM_IDS)
def test_record_episode_statistics_and_monitor_keep_the_summary(gym_id):
    from gymnasium.wrappers import RecordEpisodeStatistics

    info = _run_to_end(RecordEpisodeStatistics(gymnasium.make(gym_id, max_cycles=SHORT)))
    assert set(info["episode"]) == {"r", "l", "t"} and info["episode"]["l"] == SHORT
    assert isinstance(info[SUMMARY_KEY], dict) and info[SUMMARY_KEY]
    monitor = pytest.importorskip("stable_baselines3.common.monitor")
    info = _run_to_end(monitor.Monitor(gymnasium.make(gym_id, max_cycles=SHORT)))
    assert {"r", "l", "t"} <= set(info["episode"]) and info["episode"]["l"] == SHORT
    assert isinstance(info[SUMMARY_KEY], dict) and info[SUMMARY_KEY]


@pytest.mark.parametrize("gym_id", GYM_IDS)
def test_gymnasium_infos_are_flat_numeric_with_fixed_keys(gym_id):
    env = gymnasium.make(gym_id, max_cycles=SHORT)
    ego = "Ego" in gym_id
    _, info = env.reset(seed=0)
    keys = set(info)
    n = len(env.unwrapped.possible_agents)
    for _ in range(SHORT):
        for value in info.values():
            assert type(value) is float if ego else (value.dtype == np.float64 and value.shape == (n,))
        _, _, term, trunc, info = env.step(env.action_space.sample())
        summary = info.pop(SUMMARY_KEY, None)
        assert set(info) == keys and (summary is not None) == (term or trunc)
    assert summary is not None


@pytest.mark.parametrize("gym_id", GYM_IDS)
def test_max_episode_steps_follows_the_configured_horizon(gym_id):
    assert gymnasium.spec(gym_id).max_episode_steps is None  # no limit of the id's own
    task_cls = _task_cls(gym_id)
    cfg = task_cls.Config.from_kwargs(**_default_kwargs(gym_id))
    env = gymnasium.make(gym_id)
    assert env.spec.max_episode_steps == task_cls.horizon_steps_for(cfg)
    assert env.unwrapped.sim.max_cycles == env.spec.max_episode_steps
    short = gymnasium.make(gym_id, max_cycles=SHORT)
    assert short.spec.max_episode_steps == SHORT
    info = _run_to_end(short)  # ends by itself, with its summary, at the limit's step
    assert SUMMARY_KEY in info


def _steps_to_end(env, num_envs=None):
    """Steps until the first episode end (every row of a vector env), and that end's info."""
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, np.float32)
    steps = 0
    while True:
        _, _, term, trunc, info = env.step(zero)
        steps += 1
        if np.all(np.logical_or(term, trunc)):
            return steps, info


def test_a_longer_horizon_through_the_settings_ends_with_its_summary_in_every_face():
    """``max_cycles`` (or ``episode_time``) beyond the default horizon: the single env, a
    ``SyncVectorEnv`` of them and the native vector env all end at the configured step, with
    the summary there (nothing cuts the episode at the default horizon)."""
    gym_id = "mrenvs/LeaderFollowing-v0"
    default = gymnasium.make(gym_id).spec.max_episode_steps
    longer = default + 5
    env = gymnasium.make(gym_id, max_cycles=longer)
    assert env.spec.max_episode_steps == longer
    steps, info = _steps_to_end(env)
    assert steps == longer and SUMMARY_KEY in info
    task_cls = _task_cls(gym_id)
    episode_time = (longer + 0.2) * task_cls.Config().step_dt  # the horizon through episode_time
    steps, info = _steps_to_end(gymnasium.make(gym_id, episode_time=episode_time))
    assert steps == longer and SUMMARY_KEY in info
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for mode in ("sync", "vector_entry_point"):
            venv = gymnasium.make_vec(gym_id, num_envs=2, vectorization_mode=mode, max_cycles=longer)
            steps, info = _steps_to_end(venv)
            assert steps == longer, mode
            assert info["_" + SUMMARY_KEY].all(), mode


@pytest.mark.parametrize("max_episode_steps", [4, 6, 9, -1])
def test_an_explicit_max_episode_steps_is_gymnasiums_time_limit_in_every_face(max_episode_steps):
    """``max_episode_steps`` given to ``gymnasium.make_vec`` is Gymnasium's ``TimeLimit`` over the
    configured horizon (6 steps): shorter, it truncates there without the summary in the sync
    and the native vector env alike, transition for transition (the native env warns); at
    least the horizon, or -1, the episode ends at its horizon with its summary."""
    gym_id = "mrenvs/TargetEnclosing-v0"  # no early terminations: every end is a horizon's
    kwargs = {"max_cycles": 6, "max_episode_steps": max_episode_steps}
    sync = gymnasium.make_vec(gym_id, num_envs=3, vectorization_mode="sync", **kwargs)
    cuts = 0 < max_episode_steps < 6
    with pytest.warns(UserWarning, match="max_episode_steps") if cuts else warnings.catch_warnings():
        if not cuts:
            warnings.simplefilter("error")
        native = gymnasium.make_vec(gym_id, num_envs=3, vectorization_mode="vector_entry_point", **kwargs)
    o1, i1 = native.reset(seed=3)
    o2, i2 = sync.reset(seed=3)
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(0)
    summaries = 0
    for _ in range(20):
        a = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
        r1, r2 = native.step(a), sync.step(a)
        for x, y in zip(r1[:4], r2[:4]):
            np.testing.assert_array_equal(x, y)
        assert_same_infos(r1[4], r2[4])
        summaries += int(r1[4].get("_" + SUMMARY_KEY, np.zeros(3, bool)).sum())
    assert (summaries == 0) == cuts


@pytest.mark.parametrize("gym_id", GYM_IDS)
def test_default_reset_draws_a_seeded_start(gym_id):
    env = gymnasium.make(gym_id)
    a1, _ = env.reset(seed=1)
    b1, _ = env.reset(seed=2)
    a2, _ = env.reset(seed=1)
    assert not np.array_equal(a1, b1)
    np.testing.assert_array_equal(a1, a2)
    state = env.unwrapped.sim.state()[0]
    env.reset(seed=2)
    assert not np.array_equal(state, env.unwrapped.sim.state()[0])


# ---- Gymnasium vector envs ---------------------------------------------------------
def _assert_same_info(a, b, where=""):
    from mrenvs.faces.infos import SUMMARY_KEY, nan_as_none

    if "/" not in where and isinstance(b.get(SUMMARY_KEY), dict):  # the sync merge's NaN for a None
        b = {**b, SUMMARY_KEY: nan_as_none(dict(b[SUMMARY_KEY]))}
    assert list(a) == list(b), where
    for key in a:
        x, y = a[key], b[key]
        if isinstance(x, dict):
            _assert_same_info(x, y, f"{where}/{key}")
            continue
        assert type(x) is type(y) and x.dtype == y.dtype and x.shape == y.shape, f"{where}/{key}"
        if x.dtype == object:
            assert all(_same(u, v) for u, v in zip(x, y)), f"{where}/{key}"
        else:
            np.testing.assert_array_equal(x, y, err_msg=f"{where}/{key}")


def _same(u, v):
    if isinstance(u, float) and isinstance(v, float):
        return u == v or (u != u and v != v)
    if isinstance(u, (list, tuple)):
        return type(u) is type(v) and len(u) == len(v) and all(_same(p, q) for p, q in zip(u, v))
    return type(u) is type(v) and bool(np.all(np.asarray(u == v)) or u is v)


@pytest.mark.parametrize("gym_id", GYM_IDS)
def test_native_vector_infos_are_sync_vector_infos(gym_id):
    # bit for bit: same keys, order, dtypes, shapes and values, summaries included
    kwargs = {"max_cycles": 5}
    native = gymnasium.make_vec(gym_id, num_envs=3, vectorization_mode="vector_entry_point", **kwargs)
    sync = gymnasium.make_vec(gym_id, num_envs=3, vectorization_mode="sync", **kwargs)
    (_, i1), (_, i2) = native.reset(seed=3), sync.reset(seed=3)
    _assert_same_info(i1, i2, "reset")
    rng = np.random.default_rng(0)
    ends = 0
    for t in range(13):  # two episode ends and their autoresets
        a = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
        r1, r2 = native.step(a), sync.step(a)
        _assert_same_info(r1[4], r2[4], f"step {t}")
        ends += SUMMARY_KEY in r1[4]
        if SUMMARY_KEY in r1[4]:
            np.testing.assert_array_equal(r1[4]["_" + SUMMARY_KEY], r1[2] | r1[3])
    assert ends >= 2
    native.close()
    sync.close()


@pytest.mark.parametrize("gym_id", GYM_IDS)
def test_vector_record_episode_statistics(gym_id):
    from gymnasium.wrappers.vector import RecordEpisodeStatistics

    venv = RecordEpisodeStatistics(gymnasium.make_vec(gym_id, num_envs=2, max_cycles=SHORT))
    venv.reset(seed=0)
    for t in range(1, SHORT + 1):  # a failure (termination) may end an episode early
        _, _, term, trunc, info = venv.step(venv.action_space.sample())
        done = term | trunc
        if done.any():
            np.testing.assert_array_equal(info["_episode"], done)
            np.testing.assert_array_equal(info["_" + SUMMARY_KEY], done)
            np.testing.assert_array_equal(info["episode"]["l"][done], t)
            assert "r" in info["episode"] and "t" in info["episode"]
            return
    raise AssertionError("no episode ended")


# ---- TorchRL -----------------------------------------------------------------------
@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_torchrl_pettingzoo_wrapper(name):
    try:
        from torchrl.envs import PettingZooWrapper
        from torchrl.envs.utils import check_env_specs
    except ImportError:
        pytest.skip("torchrl is not installed (it would replace this environment's torch)")
    # TorchRL builds its info specs from the reset infos: flat floats with fixed keys
    env = PettingZooWrapper(mrenvs.parallel_env(name), use_mask=False)
    check_env_specs(env)
    env.rollout(5)
    # past episode ends: the summary (a key that appears only at the end) stays out of the
    # infos and on the env, where the rollout's user reads it
    short = mrenvs.parallel_env(name, max_cycles=3, summary_in_infos=False)
    wrapped = PettingZooWrapper(short, use_mask=False)
    rollout = wrapped.rollout(10, break_when_any_done=False)
    assert rollout.batch_size[0] == 10
    assert sum(bool(d) for d in rollout["next", "done"].reshape(10, -1).any(-1)) >= 2
    assert short.last_summary is not None and set(short.last_summary) == set(short.sim.task.summary(0))


@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_summary_in_infos_false_keeps_the_summary_on_the_env(name):
    env = mrenvs.parallel_env(name, max_cycles=2, summary_in_infos=False)
    env.reset(seed=0)
    infos = {}
    while env.agents:
        _, _, _, _, infos = env.step({a: env.action_space(a).sample() * 0 for a in env.agents})
    assert all(SUMMARY_KEY not in info for info in infos.values())
    twin = mrenvs.parallel_env(name, max_cycles=2)
    twin.reset(seed=0)
    while twin.agents:
        _, _, _, _, twin_infos = twin.step({a: np.zeros(twin.action_space(a).shape) for a in twin.agents})
    assert env.last_summary.keys() == twin_infos[twin.possible_agents[0]][SUMMARY_KEY].keys()
    with pytest.raises(TypeError, match="summary_in_infos"):
        mrenvs.parallel_env(name, summary_in_infos="no")


# ---- the batched merge of finished envs' infos equals Gymnasium's _add_info -------------

_leaf = st.one_of(st.integers(-5, 5), st.floats(-1e3, 1e3), st.booleans(), st.none(),
                  st.text(max_size=3), st.lists(st.floats(-1, 1), max_size=3))
# keys a, b hold leaves and c, d dicts in every env (as a task's summaries do)
_infos = st.fixed_dictionaries({}, optional={
    "a": _leaf, "b": _leaf,
    "c": st.dictionaries(st.sampled_from(["x", "y"]), _leaf, max_size=2),
    "d": st.dictionaries(st.sampled_from(["x", "y"]), _leaf, max_size=2)})


class _Merger(gymnasium.vector.VectorEnv):
    def __init__(self, num_envs: int) -> None:
        self.num_envs = num_envs


@settings(max_examples=150, deadline=None)
@given(st.lists(_infos, min_size=1, max_size=4), st.integers(0, 2))
def test_add_vector_infos_equals_gymnasiums_add_info(env_infos, offset):
    from mrenvs.faces.infos import add_vector_infos

    num_envs = len(env_infos) + offset + 1
    ids = [k + offset for k in range(len(env_infos))]
    merger = _Merger(num_envs)
    start = {"m": np.ones((num_envs, 2)), "_m": np.ones(num_envs, dtype=bool)}
    want = {k: v.copy() for k, v in start.items()}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # NumPy's casts of floats into int arrays
        try:
            for i, info in zip(ids, env_infos):
                want = merger._add_info(want, info, i)
        except (TypeError, ValueError):  # e.g. None into an int column: so must ours fail
            with pytest.raises((TypeError, ValueError)):
                add_vector_infos({k: v.copy() for k, v in start.items()}, env_infos, ids, num_envs)
            return
        got = add_vector_infos({k: v.copy() for k, v in start.items()}, env_infos, ids, num_envs)
    assert_same_infos(got, want)


# ---- summaries given as columns: per-env dicts and the vector merge from one table --------

def _column(kind: str, n: int):
    floats = st.floats(-1e3, 1e3) | st.just(float("nan"))
    if kind == "float":
        return st.lists(floats, min_size=n, max_size=n).map(lambda v: np.array(v, dtype=np.float64))
    if kind == "int":
        return st.lists(st.integers(-5, 5), min_size=n, max_size=n).map(lambda v: np.array(v, dtype=np.int64))
    if kind == "bool":
        return st.lists(st.booleans(), min_size=n, max_size=n).map(np.array)
    if kind == "str":
        return st.lists(st.sampled_from(["none", "collision"]), min_size=n, max_size=n).map(np.array)
    return st.one_of(st.none(), st.floats(-1, 1), st.integers(0, 3), st.booleans(), st.text(max_size=2))


@st.composite
def _column_tables(draw):
    n = draw(st.integers(1, 5))
    kinds = draw(st.lists(st.sampled_from(["float", "int", "bool", "str", "setting"]), min_size=1,
                          max_size=7))
    return n, {f"c{k}_{kind}": draw(_column(kind, n)) for k, kind in enumerate(kinds)}


@settings(max_examples=150, deadline=None)
@given(_column_tables(), st.integers(0, 2))
def test_summary_columns_merge_equals_add_info_of_their_dicts(table, offset):
    from mrenvs.core.columns import add_summary_columns, summaries_from_columns

    n, columns = table
    num_envs = n + offset + 1
    ids = [k + offset for k in range(n)]
    summaries = summaries_from_columns(columns, n)
    assert all(list(s) == list(columns) for s in summaries)
    for s in summaries:  # Python values, NaN read as None
        assert all(v is None or type(v) in (float, int, bool, str) for v in s.values())
        assert not any(isinstance(v, float) and v != v for v in s.values())
    merger = _Merger(num_envs)
    want = {"m": np.ones(num_envs)}
    for i, summary in zip(ids, summaries):
        want = merger._add_info(want, {SUMMARY_KEY: summary}, i)
    got = add_summary_columns({"m": np.ones(num_envs)}, SUMMARY_KEY, columns, ids, num_envs)
    assert_same_infos(got, want)
    # the vector faces skip nan_as_none on the merged columns: it must have nothing to change
    from mrenvs.faces.infos import nan_as_none

    inner = got[SUMMARY_KEY]
    after = nan_as_none(dict(inner))
    assert list(after) == list(inner)
    assert all(after[k] is inner[k] for k in inner)


def test_dislodging_vector_summaries_are_its_columns():
    """The task that gives columns: native vector infos over many ends equal the sync env's."""
    kwargs = dict(num_envs=6, max_cycles=30)
    native = gymnasium.make_vec("mrenvs/Dislodging-v0", vectorization_mode="vector_entry_point", **kwargs)
    sync = gymnasium.make_vec("mrenvs/Dislodging-v0", vectorization_mode="sync", **kwargs)
    native.reset(seed=3)
    sync.reset(seed=3)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(70):
        action = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
        *_, terminated, truncated, info_native = native.step(action)
        *_, _, _, info_sync = sync.step(action)
        assert_same_infos(info_native, info_sync)
        ends += int((terminated | truncated).sum())
    assert ends >= 6


# ---- random starts in every face, the paper's one keyword away --------------------
#: the keyword that selects each task's paper start (every face draws a random one by default)
PAPER_START = {"target_enclosing": {"scenario": "paper"}, "leader_following": {"scenario": "paper"},
               "manipulator_consensus": {"scenario": "paper"}, "delayed_sync": {"init_noise_deg": 0.0},
               "dislodging": {"case": "I"}}


def _parallel_start(name, seed, **config):
    obs, _ = mrenvs.parallel_env(name, **config).reset(seed=seed)
    return np.stack(list(obs.values()))


def _aec_start(name, seed, **config):
    env = mrenvs.aec_env(name, **config)
    env.reset(seed=seed)
    return np.stack([env.observe(a) for a in env.possible_agents])


def _sb3_start(name, seed, **config):
    pytest.importorskip("stable_baselines3")
    venv = mrenvs.make_vec(name, num_envs=2, mode="shared", **config)
    venv.seed(seed)
    return venv.reset()


def _shared_policy_start(name, seed, **config):
    pytest.importorskip("stable_baselines3")
    from mrenvs.sb3 import SharedPolicyVecEnv

    venv = SharedPolicyVecEnv(name, num_envs=2, **config)
    venv.seed(seed)
    return venv.reset()


def _native_vector_start(name, seed, **config):
    gym_id = next(iter(mrenvs.task_entry(name).gym_ids))
    obs, _ = gymnasium.make_vec(gym_id, num_envs=2, vectorization_mode="vector_entry_point",
                                **config).reset(seed=seed)
    return obs


def _gymnasium_start(name, seed, **config):
    gym_id = next(iter(mrenvs.task_entry(name).gym_ids))
    return gymnasium.make(gym_id, **config).reset(seed=seed)[0]


def _torchrl_start(name, seed, **config):
    pytest.importorskip("torchrl")
    from mrenvs.integrations.torchrl import MultiRobotEnv

    td = MultiRobotEnv(name, num_envs=2, seed=seed, **config).reset()
    keys = [k for k in td.keys(True, True) if isinstance(k, tuple) and k[-1] == "observation"]
    return np.concatenate([td[k].numpy().reshape(2, -1) for k in sorted(keys)], axis=1)


FACES = {"parallel": _parallel_start, "aec": _aec_start, "sb3": _sb3_start,
         "shared_policy": _shared_policy_start, "native_vector": _native_vector_start,
         "gymnasium": _gymnasium_start, "torchrl": _torchrl_start}


@pytest.mark.parametrize("face", FACES)
@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_every_face_draws_its_start_from_the_seed(name, face):
    start = FACES[face]
    a, b, again = start(name, 0), start(name, 1), start(name, 0)
    assert not np.array_equal(a, b), f"{face}: seeds 0 and 1 start {name} alike"
    np.testing.assert_array_equal(a, again)
    if name in PAPER_START:  # the paper's start (a task that has one): the same whatever the seed
        paper = PAPER_START[name]
        np.testing.assert_array_equal(start(name, 0, **paper), start(name, 1, **paper))


def test_the_batch_rows_of_the_readme_sb3_snippet_differ():
    """``SharedPolicyVecEnv("target_enclosing", num_envs=16)`` trains on 16 different episodes."""
    pytest.importorskip("stable_baselines3")
    from mrenvs.sb3 import SharedPolicyVecEnv

    venv = SharedPolicyVecEnv("target_enclosing", num_envs=16, max_cycles=60)
    venv.seed(0)
    obs = venv.reset().reshape(16, -1, venv.observation_space.shape[0])
    for _ in range(50):
        obs, *_ = venv.step(np.zeros((venv.num_envs, *venv.action_space.shape), np.float32))
    rows = obs.reshape(16, -1)
    assert len({r.tobytes() for r in rows}) == 16


@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_pettingzoo_spaces_dicts_equal_the_space_methods(name):
    for env in (mrenvs.parallel_env(name), mrenvs.aec_env(name).unwrapped):
        assert list(env.observation_spaces) == list(env.action_spaces) == env.possible_agents
        for agent in env.possible_agents:
            assert env.observation_spaces[agent] == env.observation_space(agent)
            assert env.action_spaces[agent] == env.action_space(agent)


def test_module_prefixed_ids_work_in_a_fresh_interpreter():
    """Command-line clients (CleanRL's ``--env-id``) pass ``mrenvs:mrenvs/<Id>``: Gymnasium
    imports ``mrenvs`` (registering the ids) before it looks the id up."""
    import subprocess
    import sys

    # CleanRL's ppo_continuous_action.py (Gymnasium 1.x): its make_env's wrappers over
    # gym.make(args.env_id), in a same-step SyncVectorEnv
    code = """
import sys
import gymnasium as gym
import numpy as np
assert "mrenvs" not in sys.modules
env = gym.make("mrenvs:mrenvs/TargetEnclosing-v0")

def make_env(env_id, gamma=0.99):
    def thunk():
        env = gym.make(env_id)
        env = gym.wrappers.FlattenObservation(env)
        env = gym.wrappers.RecordEpisodeStatistics(env)
        env = gym.wrappers.ClipAction(env)
        env = gym.wrappers.NormalizeObservation(env)
        env = gym.wrappers.TransformObservation(env, lambda obs: np.clip(obs, -10, 10), env.observation_space)
        env = gym.wrappers.NormalizeReward(env, gamma=gamma)
        env = gym.wrappers.TransformReward(env, lambda reward: np.clip(reward, -10, 10))
        return env
    return thunk

envs = gym.vector.SyncVectorEnv([make_env("mrenvs:mrenvs/TargetEnclosingEgo-v0") for _ in range(2)],
                                autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
obs, _ = envs.reset(seed=1)
for _ in range(5):
    obs, reward, terminations, truncations, infos = envs.step(envs.action_space.sample())
assert np.isfinite(obs).all() and np.isfinite(reward).all()
print(env.spec.id, env.spec.max_episode_steps)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["mrenvs/TargetEnclosing-v0", "3000"]


@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_skrl_multi_agent_pettingzoo_wrapper(name):
    """skrl's multi-agent wrapper reads the ``observation_spaces`` / ``action_spaces`` dicts
    (and ``state_space``); it constructs, resets and steps every task."""
    pytest.importorskip("skrl")
    torch = pytest.importorskip("torch")
    from skrl.envs.wrappers.torch import wrap_env

    env = wrap_env(mrenvs.parallel_env(name, max_cycles=3), wrapper="pettingzoo")
    assert env.possible_agents == mrenvs.parallel_env(name).possible_agents
    obs, _ = env.reset()
    for _ in range(3):
        actions = {a: torch.zeros((1, *env.action_spaces[a].shape)) for a in env.possible_agents}
        obs, rewards, terms, truncs, _ = env.step(actions)
    assert set(obs) == set(env.possible_agents)
    assert all(bool(truncs[a].all()) for a in env.possible_agents)
