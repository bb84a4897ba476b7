"""The single-agent variants (issue 24): ego ids for every task with teammates or an opponent,
residual ids for every task (:mod:`mrenvs.faces.residual`), single and native vector.

Every ego and residual id passes Gymnasium's and SB3's checkers, its native vector rows are
the single envs' bit for bit (infos included), its spec has ``max_episode_steps`` and two
seeds give two starts. Per task: a residual id under zero corrections *is* the expert
(``mrenvs.parallel_env`` + the registered expert, same seed and configuration: the same
episode summary, value for value, and the expert's actions in the observation), and an ego
id whose learner plays the expert gives the team expert's summary.
"""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from vector_infos import assert_same_infos

import mrenvs
from mrenvs.core.registry import parse_face
from mrenvs.faces.infos import (
    SUMMARY_KEY,
    nan_as_none,  # the native face keeps a None that _add_info makes NaN
)
from mrenvs.faces.residual import DEFAULT_RESIDUAL_SCALE

SHORT = 40  # env steps of the comparison episodes


def _faces():
    """``(gym_id, task, face, default kwargs)`` of every ego and residual id."""
    for name in mrenvs.TASKS:
        for gym_id, face in mrenvs.task_entry(name).gym_ids.items():
            kind, kwargs, _ = parse_face(face)
            if kind != "team":
                yield gym_id, name, kind, kwargs


FACES = list(_faces())
IDS = [f[0] for f in FACES]
RESIDUAL = [f for f in FACES if "residual" in f[2]]
EGO = [f for f in FACES if f[2] == "ego"]


def _parallel_expert_run(name: str, kwargs: dict, seed: int):
    """The registered expert on ``mrenvs.parallel_env``: its actions per step and the summary."""
    from baselines import make_expert

    env = mrenvs.parallel_env(name, **kwargs)
    expert = make_expert(env)
    obs, _ = env.reset(seed=seed)
    expert.reset()
    actions = []
    while env.agents:
        act = expert.act(obs)
        actions.append(np.stack([act[a] for a in env.possible_agents]))
        obs, _, _, _, infos = env.step(act)
    return actions, infos[env.possible_agents[0]][SUMMARY_KEY]


def _run(env, seed: int, policy):
    obs, _ = env.reset(seed=seed)
    seen = [obs]
    while True:
        obs, _, term, trunc, info = env.step(policy(obs))
        seen.append(obs)
        if term or trunc:
            return seen, info[SUMMARY_KEY]


def _same_summary(a: dict, b: dict) -> bool:
    return list(a) == list(b) and all(repr(a[k]) == repr(b[k]) for k in a)


def test_every_task_has_ego_and_residual_ids():
    """Every task with an expert has residual ids (the action corrects the expert's), and ego ids
    where it has teammates; a task without an expert has neither residual face."""
    from mrenvs.faces.policies import registered_tasks

    kinds = {name: {kind for _, n, kind, _ in FACES if n == name} for name in mrenvs.TASKS}
    for name, have in kinds.items():
        if name not in registered_tasks():
            assert not have & {"residual", "ego_residual"}, name
            continue
        assert "residual" in have, name
        if max(mrenvs.parallel_env(name, **kw).max_num_agents
               for gid, n, _, kw in FACES if n == name) >= 2:
            assert "ego" in have and "ego_residual" in have, name
    # dislodging: both sides of the adversarial game
    learners = {gid: gymnasium.make(gid).unwrapped.learner for gid, n, kind, _ in FACES
                if n == "dislodging" and kind == "ego"}
    agents = gymnasium.make("mrenvs/DislodgingEgo-v0").unwrapped.possible_agents
    assert sorted(agents[k] for k in learners.values()) == ["enemy_0", "pursuer_0"]


@pytest.mark.parametrize("gym_id", IDS)
def test_checkers_spec_and_seeded_starts(gym_id):
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gymnasium.make(gym_id).unwrapped)
        sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
        sb3_checker.check_env(gymnasium.make(gym_id).unwrapped, warn=True)
    env = gymnasium.make(gym_id)  # the spec's limit is the configured horizon
    assert env.spec.max_episode_steps and env.unwrapped.sim.max_cycles == env.spec.max_episode_steps
    a, _ = env.reset(seed=1)
    b, _ = env.reset(seed=2)
    again, _ = env.reset(seed=1)
    assert not np.array_equal(a, b)
    np.testing.assert_array_equal(a, again)


@pytest.mark.parametrize("gym_id", IDS)
def test_native_vector_rows_are_single_envs(gym_id):
    kwargs = {"max_cycles": 5}
    native = gymnasium.make_vec(gym_id, num_envs=3, vectorization_mode="vector_entry_point", **kwargs)
    sync = gymnasium.make_vec(gym_id, num_envs=3, vectorization_mode="sync", **kwargs)
    assert native.single_observation_space == sync.single_observation_space
    assert native.single_action_space == sync.single_action_space
    (o1, i1), (o2, i2) = native.reset(seed=3), sync.reset(seed=3)
    np.testing.assert_array_equal(o1, o2)
    assert_same_infos(i1, i2)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(13):  # two episode ends and their autoresets
        a = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
        r1, r2 = native.step(a), sync.step(a)
        for x, y in zip(r1[:4], r2[:4]):
            np.testing.assert_array_equal(x, y)
        assert_same_infos(r1[4], r2[4])
        assert native.observation_space.contains(r1[0])
        ends += int((r1[2] | r1[3]).sum())
    assert ends >= 6
    native.close()
    sync.close()


@pytest.mark.parametrize("face", RESIDUAL, ids=[f[0] for f in RESIDUAL])
def test_residual_zero_correction_is_the_expert(face):
    gym_id, name, kind, kwargs = face
    config = {**kwargs, "max_cycles": SHORT}
    want_actions, want = _parallel_expert_run(name, config, seed=5)
    env = gymnasium.make(gym_id, max_cycles=SHORT)
    zero = np.zeros(env.action_space.shape, np.float32)
    seen, got = _run(env, 5, lambda obs: zero)
    assert _same_summary(got, want), (got, want)
    # the observation ends with the expert's proposal for that step (the learner's own, ego)
    act_dim = want_actions[0].shape[-1]
    learner = getattr(env.unwrapped, "learner", None)
    for obs, expert in zip(seen, want_actions):
        proposal = expert if learner is None else expert[[learner]]
        np.testing.assert_array_equal(obs[-proposal.size:], np.clip(proposal, -1, 1).reshape(-1))
    assert seen[0].shape == env.observation_space.shape and act_dim == env.action_space.shape[0] // (
        1 if learner is not None else len(env.unwrapped.possible_agents))
    # a correction changes what is applied: the run is no longer the expert's
    _, other = _run(gymnasium.make(gym_id, max_cycles=SHORT), 5, lambda obs: zero + 1)
    assert not _same_summary(other, want)
    # the native vector form under zero corrections: every row is the expert's run of its seed
    venv = gymnasium.make_vec(gym_id, num_envs=2, max_cycles=SHORT)
    venv.reset(seed=5)
    while True:
        _, _, term, trunc, info = venv.step(np.zeros(venv.action_space.shape, np.float32))
        if (term | trunc).all():
            break
        assert not (term | trunc).any()  # one horizon for both rows (no failure in SHORT steps)
    # what SyncVectorEnv makes of the two expert runs' summaries (seeds 5 and 6)
    merged = _Merger(2)._add_info({}, {SUMMARY_KEY: want}, 0)
    merged = _Merger(2)._add_info(merged, {SUMMARY_KEY: _parallel_expert_run(name, config, 6)[1]}, 1)
    assert_same_infos(info[SUMMARY_KEY], nan_as_none(merged[SUMMARY_KEY]))


class _Merger(gymnasium.vector.VectorEnv):
    """Gymnasium's own merge of per-env infos (``VectorEnv._add_info``)."""

    def __init__(self, num_envs: int) -> None:
        self.num_envs = num_envs


@pytest.mark.parametrize("face", EGO, ids=[f[0] for f in EGO])
def test_ego_learner_playing_the_expert_is_the_team_expert(face):
    from baselines import make_expert

    gym_id, name, _, kwargs = face
    _, want = _parallel_expert_run(name, {**kwargs, "max_cycles": SHORT}, seed=6)
    env = gymnasium.make(gym_id, max_cycles=SHORT)
    learner = make_expert(env)
    learner.reset()
    _, got = _run(env, 6, learner.act)
    assert _same_summary(got, want), (got, want)
    # and not trivially: a zero learner gives another episode
    zero = np.zeros(env.action_space.shape, np.float32)
    _, other = _run(gymnasium.make(gym_id, max_cycles=SHORT), 6, lambda obs: zero)
    assert not _same_summary(other, want)
    # the native vector form: the expert on every row's learner, rows the team expert's runs
    venv = gymnasium.make_vec(gym_id, num_envs=2, max_cycles=SHORT)
    learners = make_expert(venv)
    obs, _ = venv.reset(seed=6)
    learners.reset()
    while True:
        obs, _, term, trunc, info = venv.step(learners.act(obs))
        if (term | trunc).any():
            break
    merged = _Merger(2)._add_info({}, {SUMMARY_KEY: want}, 0)
    merged = _Merger(2)._add_info(merged, {SUMMARY_KEY: _parallel_expert_run(
        name, {**kwargs, "max_cycles": SHORT}, seed=7)[1]}, 1)
    assert_same_infos(info[SUMMARY_KEY], nan_as_none(merged[SUMMARY_KEY]))


def test_residual_scale_bounds_the_correction():
    env = gymnasium.make("mrenvs/TargetEnclosingResidual-v0", max_cycles=SHORT).unwrapped
    assert env.residual_scale == DEFAULT_RESIDUAL_SCALE == 0.3
    applied = []
    step = env.sim.step
    env.sim.step = lambda a: (applied.append(np.array(a)), step(a))[1]
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(5):
        proposal = env._proposal.copy()
        correction = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, *_ = env.step(correction)
        a = applied[-1]
        want = np.clip(proposal + 0.3 * correction.astype(np.float64).reshape(proposal.shape), -1, 1)
        np.testing.assert_array_equal(a, want)
        assert np.all(np.abs(a - proposal) <= 0.3 + 1e-12) and np.all(np.abs(a) <= 1)
    small = gymnasium.make("mrenvs/TargetEnclosingResidual-v0", residual_scale=0.05).unwrapped
    assert small.residual_scale == 0.05
    for bad in (0, -0.1, float("nan"), float("inf"), "0.3", True):
        with pytest.raises(ValueError, match="residual_scale"):
            gymnasium.make("mrenvs/TargetEnclosingResidual-v0", residual_scale=bad)
        with pytest.raises(ValueError, match="residual_scale"):
            gymnasium.make_vec("mrenvs/LeaderFollowingEgoResidual-v0", num_envs=2, residual_scale=bad)


def test_learner_keyword_picks_the_agent():
    calls = []

    def teammates(public, agent_ids, num_envs):
        calls.append(tuple(agent_ids.tolist()))
        return _Hold(len(agent_ids))

    by_index = gymnasium.make("mrenvs/ManipulatorConsensusEgo-v0", learner=2, teammates=teammates)
    by_name = gymnasium.make("mrenvs/ManipulatorConsensusEgo-v0", learner="arm_2").unwrapped
    assert by_index.unwrapped.learner == by_name.learner == 2 and calls == [(0, 1, 3)]
    o1, _ = by_index.reset(seed=0)
    o2, _ = by_name.reset(seed=0)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(o1, by_name.sim.observe()[0, 2])
    # the learner's command reaches its arm, the teammates' theirs
    by_index.step(np.full(2, 0.5, np.float32))
    np.testing.assert_array_equal(by_index.unwrapped._action[0, 2], 0.5)
    np.testing.assert_array_equal(by_index.unwrapped._action[0, [0, 1, 3]], 0.0)
    venv = gymnasium.make_vec("mrenvs/ManipulatorConsensusEgo-v0", num_envs=2, learner="arm_2",
                              teammates=teammates)
    assert venv.learner == 2 and calls[-1] == (0, 1, 3)
    obs, _ = venv.reset(seed=0)
    np.testing.assert_array_equal(obs, venv.sim.observe()[:, 2])
    for bad in (4, -1, 1.0, True, "arm_8"):
        with pytest.raises(ValueError, match="learner"):
            gymnasium.make("mrenvs/ManipulatorConsensusEgo-v0", learner=bad)
        with pytest.raises(ValueError, match="learner"):
            gymnasium.make_vec("mrenvs/DelayedSyncEgoResidual-v0", num_envs=2, learner=bad)


class _Hold:
    """Teammates that command zero."""

    def __init__(self, n: int) -> None:
        self.n = n

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros(obs.shape[:2] + (2,), np.float32)


def test_make_expert_refuses_a_residual_face():
    from baselines import make_expert

    with pytest.raises(TypeError, match="residual face"):
        make_expert(gymnasium.make("mrenvs/DislodgingResidual-v0"))


def test_a_face_spec_is_checked():
    from mrenvs.core.registry import TaskEntry

    task = mrenvs.task_module("dislodging").Task
    with pytest.raises(ValueError, match="unknown face 'solo'"):
        TaskEntry(task=task, gym_ids={"mrenvs/X-v0": "solo"})
    with pytest.raises(ValueError, match="only an ego face"):
        TaskEntry(task=task, gym_ids={"mrenvs/X-v0": "residual:enemy_0"})
