"""The simulator's channels: sensing and network effects reach every task through its declarations.

- the observation channel works on every task's ``obs_layout`` with no task code: the new
  effect ``delay_jitter`` (one module, ``mrenvs/network/effects/delay_jitter.py``) serves every
  task at once; each jittered observation is one the sensors really took in the last
  ``d_max + 1`` steps, the plant is untouched, and the draws are fixed by the seed;
- the message channel runs loss (and delay) on the messages each task declares: every task with
  messages loses them through it, seeded; the one without messages refuses the key by name;
- with every channel off (``None``, or settings that change nothing) the golden trajectories
  hold at their tolerance;
- bad settings raise :class:`~mrenvs.ConfigError` naming the key.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import golden  # tests/ is on sys.path (rootdir conftest)
import numpy as np
import pytest
from test_golden import _close, _same_json

import mrenvs
import mrenvs.stress as stress
from mrenvs import ConfigError
from mrenvs.core.channels import effect_classes
from mrenvs.core.sim import BatchedSim

STEPS = 30
#: the tasks that exchange messages (target enclosing's robots only measure)
MESSAGE_TASKS = ("leader_following", "manipulator_consensus", "delayed_sync", "dislodging")
#: an observation field of each task, for the per-field effects (another task: its first field)
FIELDS = {"target_enclosing": "e", "leader_following": "X", "manipulator_consensus": "q",
          "delayed_sync": "q", "dislodging": "v"}


def field(task: str) -> str:
    if task in FIELDS:
        return FIELDS[task]
    return mrenvs.parallel_env(task).public.obs_layout.names[0]


def open_loop(task: str, seed: int = 0, num_envs: int = 2, steps: int = STEPS, **kwargs):
    """The same seeded random actions, whatever the channels: observations ``(T + 1, E, N, D)``,
    global states ``(T, E, S)``, the simulator and, per step, what ``probe(sim)`` returns."""
    cls = mrenvs.task_module(task).Task
    cfg = cls.Config.from_kwargs(**{**stress.nominal_config(task), **kwargs, "max_cycles": 10**6})
    sim = BatchedSim(cls, cfg, num_envs)
    obs = [sim.reset(seed=seed)]
    rng = np.random.default_rng(1234)
    states = []
    for _ in range(steps):
        obs.append(sim.step(rng.uniform(-1, 1, (num_envs,) + sim.last_action.shape[1:]))[0])
        states.append(sim.state())
    return np.stack(obs), np.stack(states), sim


def jitter_ages(task: str, seed: int, d_max: int = 3) -> np.ndarray:
    """The delays ``delay_jitter`` drew, step by step ``(T, E, N)``."""
    cls = mrenvs.task_module(task).Task
    cfg = cls.Config.from_kwargs(**{**stress.nominal_config(task), "obs_channel": {"delay_jitter": d_max},
                                    "max_cycles": 10**6})
    sim = BatchedSim(cls, cfg, 2)
    sim.reset(seed=seed)
    (effect,) = sim.obs_channel.effects
    rng = np.random.default_rng(1234)
    ages = []
    for _ in range(STEPS):
        sim.step(rng.uniform(-1, 1, sim.last_action.shape))
        ages.append(effect.age.copy())
    return np.stack(ages)


# ---- the new effect, on every task at once ------------------------------------------------
@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_delay_jitter_reads_a_recent_true_observation_and_leaves_the_plant_alone(task):
    d_max = 3
    nominal, states0, _ = open_loop(task)
    jittered, states1, sim = open_loop(task, obs_channel={"delay_jitter": d_max})
    assert np.array_equal(states0, states1, equal_nan=True)  # sensing only: the plant is the same
    assert not np.array_equal(jittered, nominal, equal_nan=True)
    assert np.array_equal(jittered[0], nominal[0], equal_nan=True)  # the start is read undelayed
    late = 0
    for k in range(1, len(nominal)):
        window = nominal[max(0, k - d_max):k + 1]  # what the sensors took in the last d_max + 1 steps
        match = (window == jittered[k][None]) | (np.isnan(window) & np.isnan(jittered[k][None]))
        assert match.all(-1).any(0).all(), f"{task}: step {k} reads no recent observation"
        late += int((~(jittered[k] == nominal[k]).all(-1)).sum())
    assert late > 0


@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_delay_jitter_is_seeded(task):
    a, b, c = jitter_ages(task, 5), jitter_ages(task, 5), jitter_ages(task, 6)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert set(np.unique(a)) == {0, 1, 2, 3}  # uniform over 0 .. d_max


@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_a_batch_row_under_jitter_and_noise_is_the_single_env_of_its_seed(task):
    channel = {"delay_jitter": 2, "noise": {field(task): 0.01}}
    batch, _, _ = open_loop(task, seed=7, num_envs=3, steps=12, obs_channel=channel)
    for i in range(3):
        cls = mrenvs.task_module(task).Task
        cfg = cls.Config.from_kwargs(**{**stress.nominal_config(task), "obs_channel": channel,
                                        "max_cycles": 10**6})
        single = BatchedSim(cls, cfg, 1)
        got = [single.reset(seed=7 + i)]
        rng = np.random.default_rng(1234)
        for _ in range(12):
            a = rng.uniform(-1, 1, (3,) + single.last_action.shape[1:])
            got.append(single.step(a[i:i + 1])[0])
        assert np.array_equal(np.stack(got)[:, 0], batch[:, i], equal_nan=True)


def test_the_new_effect_is_one_module_and_no_task_names_it():
    root = Path(mrenvs.__file__).parent
    assert effect_classes("observation")["delay_jitter"].__module__ == "mrenvs.network.effects.delay_jitter"
    for path in (root / "tasks").rglob("*.py"):
        text = path.read_text()
        assert "delay_jitter" not in text, path.name


@pytest.mark.parametrize("task", MESSAGE_TASKS)
def test_a_copy_mid_episode_continues_the_channels_exactly(task):
    """A deep copy carries the channels' generators, histories and held messages."""
    _, _, sim = open_loop(task, seed=1, steps=10, obs_channel={"delay_jitter": 2, "dropout": 0.3},
                          message_loss={"p": 0.2, "burst_start": 0.1})
    twin = copy.deepcopy(sim)
    rng = np.random.default_rng(9)
    for _ in range(10):
        a = rng.uniform(-1, 1, sim.last_action.shape)
        assert np.array_equal(sim.step(a)[0], twin.step(a)[0], equal_nan=True)
    assert np.array_equal(sim.task.messages.lost, twin.task.messages.lost)


# ---- the other observation effects do what they say -----------------------------------------
def test_delay_bias_quantize_and_dropout_on_the_observation():
    task, field = "delayed_sync", "q"
    nominal, _, sim = open_loop(task)
    cols = sim.task.obs_layout.slice(field)
    delayed, _, _ = open_loop(task, obs_channel={"delay": 2})
    assert np.array_equal(delayed[2:], nominal[:-2]) and np.array_equal(delayed[1], nominal[0])
    biased, _, _ = open_loop(task, obs_channel={"bias": {field: 0.25}})
    diff = biased.astype(float) - nominal.astype(float)
    assert np.allclose(diff[..., cols], 0.25, atol=1e-6) and np.all(diff[..., cols.stop:] == 0)
    coarse, _, _ = open_loop(task, obs_channel={"quantize": {field: 0.1}})
    q = coarse[..., cols].astype(float) / 0.1
    assert np.allclose(q, np.round(q), atol=1e-4) and np.abs(coarse - nominal)[..., cols].max() <= 0.05 + 1e-6
    frozen, _, _ = open_loop(task, obs_channel={"dropout": 1.0})
    assert np.array_equal(frozen, np.broadcast_to(nominal[:1], nominal.shape))  # only the start arrives
    half, _, _ = open_loop(task, obs_channel={"dropout": 0.5})
    kept = (half[1:] == nominal[1:]).all(-1)
    assert 0.3 < kept.mean() < 0.7


# ---- message loss on every task through the channel -----------------------------------------
def lost_history(task: str, seed: int, p: float = 0.3):
    _, _, sim = open_loop(task, seed=seed, message_loss=p)
    return sim.task.messages


@pytest.mark.parametrize("task", MESSAGE_TASKS)
def test_message_loss_runs_on_every_declared_edge_and_is_seeded(task):
    everything = lost_history(task, 0, 1.0)
    assert everything.sent.sum() > 0 and np.array_equal(everything.lost, everything.sent)
    a, b, c = lost_history(task, 3), lost_history(task, 3), lost_history(task, 4)
    assert np.array_equal(a.lost, b.lost) and np.array_equal(a.sent, b.sent)  # seeded
    if a.value is not None:  # what the receivers hold, too
        assert np.array_equal(a.value, b.value, equal_nan=True)
    assert 0 < a.lost.sum() < a.sent.sum()
    assert not np.array_equal(a.lost, c.lost)  # another seed, other losses
    per_agent = a.lost_by_agent()
    if a.receivers is None:  # every agent reads the env's total
        total = a.lost.sum(-1, dtype=float)[:, None]
        assert np.array_equal(per_agent, np.repeat(total, per_agent.shape[1], 1))
    else:
        assert per_agent.sum() == a.lost.sum()


@pytest.mark.parametrize("task", MESSAGE_TASKS)
def test_lost_messages_change_the_observation_and_reach_metrics_and_summaries(task):
    steps = 300 if task == "delayed_sync" else STEPS  # its ring delays messages by about 0.1 s
    nominal, _, _ = open_loop(task, seed=2, steps=steps)
    lossy, _, sim = open_loop(task, seed=2, steps=steps, message_loss=0.5)
    assert not np.array_equal(nominal, lossy, equal_nan=True)
    assert np.array_equal(sim.task.metrics()["messages_lost"], sim.task.messages.lost_by_agent())
    summaries = sim.task.summaries(np.arange(2))
    assert [s["messages_lost"] for s in summaries] == sim.task.messages.lost.sum(-1).tolist()
    assert all(type(s["messages_sent"]) is int for s in summaries)


def test_message_delay_delivers_the_neighbours_states_late():
    """The arms' own motion is open loop, so the neighbours' states a follower reads under a
    delay of 3 slots are the nominal ones of 3 steps before (the first 3: the reset's)."""
    task = "manipulator_consensus"
    nominal, states0, sim = open_loop(task)
    late, states1, _ = open_loop(task, message_channel={"delay": 3})
    assert np.array_equal(states0, states1)
    nbr = sim.task.obs_layout.slice("neighbours")
    assert np.array_equal(late[4:, ..., nbr], nominal[1:-3, ..., nbr])
    first = late[1:4, ..., nbr]
    assert np.array_equal(first, np.broadcast_to(nominal[:1, ..., nbr], first.shape))
    assert "messages_lost" not in sim.task.metrics()  # a delay drops nothing: no loss counts


def test_a_task_without_messages_and_a_channel_of_instants_refuse_by_name():
    with pytest.raises(ConfigError, match="message_loss.*declares no messages"):
        mrenvs.parallel_env("target_enclosing", message_loss=0.1)
    with pytest.raises(ConfigError, match=r"message_channel\['delay'\].*arrival instants"):
        mrenvs.parallel_env("leader_following", message_channel={"delay": 2})


# ---- channels off: the golden trajectories ----------------------------------------------------
#: settings that switch nothing on: every effect configured at its "off" value
OFF = {"obs_noise": None, "message_loss": None, "message_channel": {"delay": 0},
       "obs_channel": {"delay": 0, "delay_jitter": 0, "dropout": 0.0}}


@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_channels_off_reproduce_the_golden_trajectories(task):
    if task not in golden.CASES:
        pytest.skip(f"{task} has no golden trajectory yet (tests/golden.py)")
    name, kwargs, policy = golden.CASES[task][0]
    off = {**OFF, "obs_channel": {**OFF["obs_channel"], "noise": {field(task): 0.0},
                                  "bias": {field(task): 0.0}}}
    expected = golden.load(task)
    got = golden.record_parallel(task, {**kwargs, **off}, policy)
    for key, value in got["arrays"].items():
        assert _close(value, expected[f"{name}/{key}"]), f"{task}: {name}/{key}"
    want = json.loads(str(expected[f"{name}/summaries"]))
    assert _same_json(json.loads(json.dumps(got["summaries"])), want)


# ---- bad settings ---------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, key", [
    ({"obs_channel": "noise"}, "obs_channel"),
    ({"obs_channel": {"blur": 1}}, "obs_channel: unknown effect"),
    ({"obs_channel": {"delay": -1}}, r"obs_channel\['delay'\]"),
    ({"obs_channel": {"delay": 1.5}}, r"obs_channel\['delay'\]"),
    ({"obs_channel": {"delay_jitter": True}}, r"obs_channel\['delay_jitter'\]"),
    ({"obs_channel": {"delay_jitter": 10**6}}, r"obs_channel\['delay_jitter'\]"),
    ({"obs_channel": {"dropout": 1.5}}, r"obs_channel\['dropout'\]"),
    ({"obs_channel": {"quantize": {"q": 0.0}}}, r"obs_channel\['quantize'\]"),
    ({"obs_channel": {"bias": {"q": "1"}}}, r"obs_channel\['bias'\]"),
    ({"obs_channel": {"noise": {"q": -0.1}}}, r"obs_channel\['noise'\]"),
    ({"obs_channel": {"noise": {"range": 0.1}}}, r"obs_channel\['noise'\]: unknown observation field"),
    ({"obs_channel": {"bias": {"q": (1.0, 2.0)}}}, r"obs_channel\['bias'\]\['q'\]: one offset"),
    ({"obs_channel": {"noise": {"q": 0.1}}, "obs_noise": {"q": 0.1}}, "obs_noise and obs_channel"),
    ({"message_channel": {"loss": 2.0}}, r"message_channel\['loss'\]"),
    ({"message_channel": {"delay": -2}}, r"message_channel\['delay'\]"),
    ({"message_channel": [0.1]}, "message_channel must be None or a mapping"),
    ({"message_channel": {"loss": 0.1}, "message_loss": 0.1}, "message_loss and message_channel"),
])
def test_bad_channel_settings_name_their_key(kwargs, key):
    with pytest.raises(ConfigError, match=key):
        mrenvs.parallel_env("delayed_sync", **kwargs)
