"""The multi-agent RL integrations: mrenvs' native batched TorchRL env and its BenchMARL tasks.

Every test here is marked ``marl``; they are skipped with a message where torchrl (the ``marl``
extra) or BenchMARL is missing. The quick ones run in the default suite; the BenchMARL training
iterations, its command line and the collection benchmark's toy run are also ``slow``, so
``pytest -m marl tests/test_marl.py`` (its own CI step) runs them all. What they hold the
integrations to:

* TorchRL's own ``check_env_specs`` passes on every task (and the adversarial dislodging
  configuration with its two groups);
* a rollout of the native batched env, across episode ends and autoresets, is row for row
  the single PettingZoo env of the same seed (``seed + row``): observations, rewards, done
  flags, metrics, state and the episode summaries;
* the PettingZoo-wrapper route (``make_env``) builds and rolls out past episode ends;
* every task is a BenchMARL task ``mrenvs/<task>`` with a YAML file, whose configuration is
  the task's benchmark configuration, selectable through Hydra like a built-in task; one MAPPO
  iteration with evaluation runs on every task, its metrics logged;
* ``examples/04_torchrl.py`` runs as a reader would run it, and ``benchmarks/marl_collection.py``
  runs its three routes (no figures are asserted).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mrenvs

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.marl

try:  # torchrl pulls torch; the marl extra installs it without replacing the CPU torch
    import torch
    from torchrl.envs.utils import check_env_specs

    from mrenvs.integrations.torchrl import MultiRobotEnv, default_group_map, make_env
except ImportError as exc:  # pragma: no cover - depends on the installed extras
    pytest.skip(f"torchrl is not installed (pip install -e '.[marl]', see the README): {exc}",
                allow_module_level=True)

#: every task, and the configuration with a second kind of agent
CONFIGS = [(name, {}) for name in mrenvs.TASKS] + [("dislodging", {"enemy": "agent"})]
IDS = [name + ("-" + "-".join(f"{k}={v}" for k, v in cfg.items()) if cfg else "") for name, cfg in CONFIGS]


def _benchmarl():
    try:
        import benchmarl  # noqa: F401

        from mrenvs.integrations import benchmarl as integration
    except ImportError as exc:
        pytest.skip(f"benchmarl does not import here (install it with `pip install --no-deps "
                    f"benchmarl`, see the README): {exc}")
    return integration


# ---- the native batched env --------------------------------------------------------------
@pytest.mark.parametrize(("name", "config"), CONFIGS, ids=IDS)
def test_check_env_specs(name, config):
    env = MultiRobotEnv(name, num_envs=3, seed=0, max_cycles=4, **config)
    check_env_specs(env)
    torch.manual_seed(0)  # the rollout's random actions come from torch's global generator
    rollout = env.rollout(10, break_when_any_done=False)  # crosses two autoresets
    assert rollout.batch_size == torch.Size([3, 10])
    done = rollout["next", "done"].squeeze(-1)
    truncated = rollout["next", "truncated"].squeeze(-1)
    # a random action may end an episode early (dislodging fails fast); none outlasts the horizon
    for row in range(3):
        ends = [-1, *done[row].nonzero().flatten().tolist(), 10]
        assert max(b - a for a, b in zip(ends, ends[1:])) <= 4
        assert all(bool(done[row, t]) for t in range(10) if truncated[row, t])
    for t in range(10):  # inside the bounds, with the spec's keys, dtypes and shapes
        assert env.full_observation_spec.is_in(rollout[:, t]["next"].select(*env.observation_keys))


def test_groups_follow_the_agent_kinds():
    assert MultiRobotEnv("target_enclosing", n_agents=3).group_map == {
        "agents": ["robot_0", "robot_1", "robot_2"]}
    adversarial = MultiRobotEnv("dislodging", enemy="agent")
    assert adversarial.group_map == {"agents": ["pursuer_0"], "enemy": ["enemy_0"]}
    assert default_group_map(["arm_0", "arm_1", "base"]) == {"agents": ["arm_0", "arm_1"], "base": ["base"]}
    # a group map of one's own: each robot in its own group, in any order
    env = MultiRobotEnv("target_enclosing", num_envs=2, n_agents=3, seed=1,
                        group_map={"odd": ["robot_1"], "even": ["robot_2", "robot_0"]})
    whole = MultiRobotEnv("target_enclosing", num_envs=2, n_agents=3, seed=1)
    a, b = env.reset(), whole.reset()  # the same seeded (random) start
    assert torch.equal(a["even", "observation"], b["agents", "observation"][:, [2, 0]])
    check_env_specs(env)


def test_bad_input_raises_naming_the_problem():
    with pytest.raises(ValueError, match="unknown task 'nope'"):
        MultiRobotEnv("nope")
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1"):
        MultiRobotEnv("target_enclosing", num_envs=0)
    with pytest.raises(mrenvs.ConfigError):
        MultiRobotEnv("target_enclosing", no_such_key=1)
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        MultiRobotEnv("target_enclosing", seed=-1)
    with pytest.raises(ValueError, match="robot_9"):
        MultiRobotEnv("target_enclosing", n_agents=3, group_map={"agents": ["robot_0", "robot_1", "robot_9"]})
    with pytest.raises(ValueError, match="'state'"):
        MultiRobotEnv("target_enclosing", n_agents=3, group_map={"state": ["robot_0", "robot_1", "robot_2"]})
    with pytest.raises(TypeError, match="group_map must be"):
        MultiRobotEnv("target_enclosing", group_map=["agents"])


def test_a_nan_action_is_refused_naming_its_row():
    """BenchMARL collects with whatever its actor outputs; a NaN action (a diverged actor) is
    refused by the env instead of entering the state."""
    env = MultiRobotEnv("target_enclosing", num_envs=2, n_agents=3, seed=0)
    td = env.reset()
    td = env.rand_action(td)
    td["agents", "action"][1, 0, 0] = float("nan")
    with pytest.raises(mrenvs.ActionError, match=r"NaN or inf at \(env, agent\) \[\(1, 0\)\]"):
        env.step(td)


def _numpy(td, key):
    return td.get(key).numpy()


@pytest.mark.parametrize(("name", "config"), CONFIGS, ids=IDS)
def test_rows_replay_the_single_env(name, config):
    """Row ``i`` of the batch is ``mrenvs.parallel_env`` reset with ``seed + i``, step for step,
    across episode ends: the batch's autoreset is the single env's ``reset()`` without a seed."""
    seed, num_envs, horizon, steps = 7, 3, 4, 10
    config = {**mrenvs.task_entry(name).benchmark_config, **config, "max_cycles": horizon}
    env = MultiRobotEnv(name, num_envs=num_envs, seed=seed, **config)
    groups = env.group_map
    rng = np.random.default_rng(3)
    # actions past the bounds too: both faces saturate them at [-1, 1]
    actions = rng.uniform(-1.3, 1.3, (steps, num_envs, env.n_agents, env.sim.task.act_high.shape[0]))
    actions = actions.astype(np.float32)
    index = {a: i for i, a in enumerate(env.agent_names)}
    td = env.reset()
    first = td.clone()
    records, summaries = [], []
    for t in range(steps):
        for group, members in groups.items():
            td[group, "action"] = torch.from_numpy(actions[t][:, [index[a] for a in members]])
        stepped, td = env.step_and_maybe_reset(td)
        records.append((stepped["next"].clone(), td.clone()))
        summaries.append(dict(env.episode_summaries))

    for row in range(num_envs):
        single = mrenvs.parallel_env(name, summary_in_infos=False, **config)
        obs, infos = single.reset(seed=seed + row)
        _check_row(first, row, groups, obs, infos, single.state())
        for t in range(steps):
            act = {a: actions[t][row, index[a]] for a in single.possible_agents}
            obs, rew, term, trunc, infos = single.step(act)
            nxt, after = records[t]
            _check_row(nxt, row, groups, obs, infos, single.state(), rew)
            done = any(term.values()) or any(trunc.values())
            assert bool(nxt["done"][row]) == done
            assert bool(nxt["terminated"][row]) == any(term.values())
            assert bool(nxt["truncated"][row]) == (all(trunc.values()) and not any(term.values()))
            assert (row in summaries[t]) == done
            if done:
                np.testing.assert_equal(summaries[t][row], single.last_summary)
                obs, infos = single.reset()
                _check_row(after, row, groups, obs, infos, single.state())
    assert env.last_summaries[0] is not None


def _check_row(td, row, groups, obs, infos, state, rewards=None):
    """The tensordict row ``row`` against the single env's dicts, per agent, bit for bit."""
    np.testing.assert_array_equal(td["state"][row].numpy(), state)
    for group, members in groups.items():
        for j, agent in enumerate(members):
            np.testing.assert_array_equal(td[group, "observation"][row, j].numpy(), obs[agent])
            if rewards is not None:
                assert td[group, "reward"][row, j, 0].item() == np.float32(rewards[agent])
            info = td[group, "info"]
            assert set(info.keys()) == set(infos[agent])
            for key, value in infos[agent].items():
                assert info[key][row, j, 0].item() == np.float32(value), (agent, key)


def test_seeding_replays_and_unseeded_rows_differ():
    def rollout(env):
        return env.rollout(6, lambda td: env.full_action_spec.zero().update(td.select()),
                           break_when_any_done=False)

    kw = {"scenario": "random", "n_agents": 3, "max_cycles": 4}
    a = rollout(MultiRobotEnv("target_enclosing", num_envs=2, seed=5, **kw))
    b_env = MultiRobotEnv("target_enclosing", num_envs=2, **kw)
    b_env.set_seed(5)
    b = rollout(b_env)
    assert torch.equal(a["next", "agents", "observation"], b["next", "agents", "observation"])
    fresh = MultiRobotEnv("target_enclosing", num_envs=2, **kw).reset()
    assert not torch.equal(fresh["agents", "observation"][0], fresh["agents", "observation"][1])
    assert not torch.equal(fresh["agents", "observation"][0], a[0]["agents", "observation"][0])


def test_partial_reset_restarts_only_the_masked_rows():
    env = MultiRobotEnv("target_enclosing", num_envs=3, seed=2, n_agents=3, scenario="random")
    td = env.reset()
    td = env.rand_step(td)["next"]
    td["_reset"] = torch.tensor([[False], [True], [False]])
    before = td["agents", "observation"].clone()
    after = env.reset(td)
    assert torch.equal(after["agents", "observation"][[0, 2]], before[[0, 2]])
    assert not torch.equal(after["agents", "observation"][1], before[1])
    assert env.sim.steps.tolist() == [1, 0, 1]
    after["_reset"] = torch.zeros((3, 1), dtype=torch.bool)
    assert torch.equal(env.reset(after)["agents", "observation"], after["agents", "observation"])
    assert env.sim.steps.tolist() == [1, 0, 1]


def test_the_pettingzoo_wrapper_route():
    env = make_env("leader_following", max_cycles=3)
    check_env_specs(env)
    rollout = env.rollout(7, break_when_any_done=False)
    assert int(rollout["next", "done"].reshape(7, -1).any(-1).sum()) == 2
    assert env._env.last_summary is not None


def test_importing_mrenvs_leaves_the_integrations_and_torch_unloaded():
    code = ("import sys, mrenvs; mrenvs.parallel_env('target_enclosing').reset(seed=0); "
            "bad = [m for m in sys.modules if m.startswith('mrenvs.integrations') "
            "or m.split('.')[0] in ('torch', 'torchrl', 'tensordict', 'benchmarl')]; "
            "assert not bad, bad; print('ok')")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "ok" in out.stdout, out.stdout + out.stderr


def test_example_04_torchrl(tmp_path):
    path = str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "04_torchrl.py"), "--quick"],
                          cwd=tmp_path, env=dict(os.environ, PYTHONPATH=path),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "collected" in proc.stdout and "radius_error" in proc.stdout


# ---- BenchMARL -------------------------------------------------------------------------
def test_every_task_is_a_benchmarl_task_with_its_benchmark_configuration():
    integration = _benchmarl()
    from benchmarl.environments import task_config_registry

    assert {m.name.lower() for m in integration.MrenvsTask} == set(mrenvs.TASKS)
    for name in mrenvs.TASKS:
        member = task_config_registry[f"mrenvs/{name}"]
        assert member is integration.MrenvsTask[name.upper()]
        task = member.get_from_yaml()  # the shipped task file, or (none shipped) its default
        assert task.config == dict(mrenvs.task_entry(name).benchmark_config), name
        if integration.task_yaml(name).is_file():
            assert integration.read_task_yaml(integration.task_yaml(name)) == task.config, name
        assert task.supports_continuous_actions() and not task.supports_discrete_actions()


def test_the_benchmarl_task_reads_its_specs_from_the_native_env():
    integration = _benchmarl()
    from torchrl.envs import TransformedEnv

    task = integration.MrenvsTask.DISLODGING.get_task({"enemy": "agent", "max_cycles": 7})
    env = TransformedEnv(task.get_env_fun(num_envs=2, continuous_actions=True, seed=0, device="cpu")())
    assert task.max_steps(env) == 7
    assert task.group_map(env) == {"agents": ["pursuer_0"], "enemy": ["enemy_0"]}
    observations = {("agents", "observation"), ("enemy", "observation")}
    assert set(task.observation_spec(env).keys(True, True)) == observations
    info = task.info_spec(env)
    assert set(info["agents", "info"].keys()) == set(env.base_env.metric_names)
    assert task.state_spec(env)["state"].shape == env.base_env.sim.state().shape[1:]
    assert set(task.action_spec(env).keys(True, True)) == {("agents", "action"), ("enemy", "action")}
    assert task.action_mask_spec(env) is None
    with pytest.raises(ValueError, match="continuous actions only"):
        task.get_env_fun(num_envs=2, continuous_actions=False, seed=0, device="cpu")
    with pytest.raises(mrenvs.ConfigError):
        integration.MrenvsTask.TARGET_ENCLOSING.get_task({"no_such_key": 1})


def test_hydra_selects_the_task_like_a_builtin_one():
    integration = _benchmarl()
    from benchmarl.hydra_config import load_task_config_from_hydra
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(version_base=None, config_dir=str(integration.CONF_DIR)):
        cfg = compose(config_name="config",
                      overrides=["algorithm=mappo", "task=mrenvs/target_enclosing", "task.n_agents=3"])
    assert cfg.algorithm.share_param_critic is not None and "max_n_frames" in cfg.experiment
    with pytest.warns(UserWarning, match="TaskConfig python dataclass not found"):
        task = load_task_config_from_hydra(cfg.task, "mrenvs/target_enclosing")
    assert isinstance(task, integration.MrenvsClass) and task.config == {"scenario": "random", "n_agents": 3}


def _one_iteration_config(save_folder):
    from benchmarl.experiment import ExperimentConfig

    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_iters, cfg.max_n_frames = 1, None
    cfg.on_policy_collected_frames_per_batch, cfg.on_policy_n_envs_per_worker = 80, 4
    cfg.on_policy_n_minibatch_iters, cfg.on_policy_minibatch_size = 1, 40
    cfg.evaluation_interval, cfg.evaluation_episodes = 80, 2  # evaluate after the iteration
    cfg.loggers, cfg.create_json, cfg.render, cfg.checkpoint_interval = ["csv"], True, False, 0
    cfg.save_folder = str(save_folder)
    return cfg


@pytest.mark.slow
@pytest.mark.parametrize(("name", "config"), CONFIGS, ids=IDS)
def test_one_mappo_iteration_with_evaluation(name, config, tmp_path):
    """One MAPPO iteration (collection, training, evaluation) on the native batched env; the
    collection logs the task's metrics, the evaluation its returns."""
    integration = _benchmarl()
    import json

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment
    from benchmarl.models.mlp import MlpConfig

    task = integration.MrenvsTask[name.upper()].get_from_yaml()
    task.config.update(config, max_cycles=10)
    mlp = MlpConfig.get_from_yaml()
    experiment = Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(), model_config=mlp,
                            critic_model_config=mlp, seed=0, config=_one_iteration_config(tmp_path))
    experiment.run()
    assert experiment.total_frames == 80
    folder = Path(experiment.folder_name)
    scalars = {p.stem for p in folder.rglob("scalars/*.csv")}
    metrics = experiment.test_env.base_env.metric_names
    for group in experiment.group_map:
        assert {f"collection_{group}_info_{m}" for m in metrics} <= scalars
        assert f"eval_{group}_reward_episode_reward_mean" in scalars
    (result,) = folder.glob("*.json")
    runs = json.loads(result.read_text())["mrenvs"][name]["mappo"]["seed_0"]
    assert np.isfinite(runs["absolute_metrics"]["return"]).all()


@pytest.mark.slow
def test_the_collection_benchmark_runs_its_three_routes():
    """``benchmarks/marl_collection.py`` at toy sizes: the mechanics, not the figures."""
    pytest.importorskip("vmas")
    path = str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")
    toy = ["--num-envs", "2", "--steps", "10", "--batches", "1", "--rounds", "1"]
    proc = subprocess.run([sys.executable, "-m", "benchmarks.marl_collection", *toy], cwd=ROOT,
                          env=dict(os.environ, PYTHONPATH=path), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = [line for line in proc.stdout.splitlines() if "frames/s" not in line and line[:1].isalpha()]
    assert [r.split()[0] for r in rows[1:]] == ["mrenvs", "PettingZooWrapper", "VmasEnv"]
    assert all(float(r.split()[-3]) > 0 for r in rows[1:])


@pytest.mark.slow
def test_the_hydra_command_line_runs_a_task(tmp_path):
    """``python -m mrenvs.integrations.benchmarl algorithm=mappo task=mrenvs/<task>``, BenchMARL's
    own entry point, at one toy iteration."""
    _benchmarl()
    path = str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")
    overrides = ["algorithm=mappo", "task=mrenvs/leader_following", "+task.max_cycles=10",
                 "experiment.max_n_iters=1", "experiment.max_n_frames=null",
                 "experiment.on_policy_collected_frames_per_batch=40",
                 "experiment.on_policy_n_envs_per_worker=4",
                 "experiment.on_policy_minibatch_size=20", "experiment.on_policy_n_minibatch_iters=1",
                 "experiment.evaluation_interval=40", "experiment.evaluation_episodes=2",
                 "experiment.loggers=[csv]", f"experiment.save_folder={tmp_path}",
                 "experiment.checkpoint_interval=0", f"hydra.run.dir={tmp_path / 'hydra'}"]
    proc = subprocess.run([sys.executable, "-m", "mrenvs.integrations.benchmarl", *overrides], cwd=tmp_path,
                          env=dict(os.environ, PYTHONPATH=path), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert list(tmp_path.rglob("eval_agents_reward_episode_reward_mean.csv"))


# ---- normalisation and seeding of the learning path ---------------------------------------

#: the benchmark's episode seeds (with a margin) and the training-time evaluation seeds
BENCHMARK_SEEDS = [*range(100), *range(1000, 1004)]


def _starts(env: MultiRobotEnv, td=None) -> list[bytes]:
    return [row.tobytes() for row in env.sim.state()]


@pytest.mark.parametrize("name", mrenvs.TASKS)
def test_no_benchmarl_training_start_is_a_benchmark_start(name):
    """A BenchMARL experiment with seed 0-4 builds its envs (60 on-policy, agents.training.marl's batch,
    which covers the 20 off-policy ones) through the task's ``get_env_fun``: no first or second
    episode of any of them starts in a state a benchmark or evaluation episode starts in, nor do
    agents.training.marl's reward-probe episodes. The unmapped seed (row i: seed + i) would."""
    from agents.training import marl
    from mrenvs.core.seeding import REWARD_PROBE, training_seed

    integration = _benchmarl()
    task = integration.MrenvsTask[name.upper()].get_from_yaml()
    bench = MultiRobotEnv(name, num_envs=len(BENCHMARK_SEEDS), **task.config)
    bench.sim.reset(seed=BENCHMARK_SEEDS, observe=False)
    wanted = set(_starts(bench))
    assert len(wanted) == len(BENCHMARK_SEEDS)
    for seed in range(5):
        env = task.get_env_fun(num_envs=60, continuous_actions=True, seed=seed, device="cpu")()
        env.reset()
        mine = _starts(env)
        env.sim.reset(observe=False)  # the next episode of every row, its generator continued
        mine += _starts(env)
        probe = MultiRobotEnv(name, num_envs=marl.PROBE_ENVS, seed=training_seed(seed, REWARD_PROBE),
                              **task.config)
        probe.reset()
        mine += _starts(probe)
        assert len(set(mine)) == len(mine) and not set(mine) & wanted, (name, seed)
        unmapped = MultiRobotEnv(name, num_envs=60, seed=seed, **task.config)
        unmapped.reset()
        assert set(_starts(unmapped)) & wanted


def test_the_normalised_env_centres_and_scales_every_task():
    """``normalized``: the running statistics bring every task's observations and state to
    O(1) (the raw ones reach ~1e3-1e4), with no NaN even for constant values (whose float32
    variance rounds below zero); the reward scale multiplies, never shifts; bad scales are refused."""
    from mrenvs.integrations.torchrl import normalized, observation_norm

    def policy(td):  # the same actions in both rollouts
        shape = td["agents", "observation"].shape[:-1] + (act_dim,)
        return td.set(("agents", "action"), torch.full(shape, 0.3))

    for name in mrenvs.TASKS:
        raw_env = MultiRobotEnv(name, num_envs=4, seed=0)
        act_dim = raw_env.full_action_spec["agents", "action"].shape[-1]
        raw = raw_env.rollout(25, policy, break_when_any_done=False)
        env = normalized(MultiRobotEnv(name, num_envs=4, seed=0), reward_scale=0.5)
        td = env.rollout(25, policy, break_when_any_done=False)
        obs = td["next", "agents", "observation"]
        assert torch.isfinite(obs).all() and torch.isfinite(td["next", "state"]).all(), name
        assert obs[:, -1].abs().max() < 50, name
        np.testing.assert_allclose(td["next", "agents", "reward"].numpy(),
                                   0.5 * raw["next", "agents", "reward"].numpy(), rtol=1e-6)
        loc, scale = observation_norm(env).loc_scale()[("agents", "observation")]
        assert loc.shape == scale.shape == (raw_env.n_agents, raw_env.sim.task.obs_low.shape[0])
        assert np.all(scale > 0) and np.all(np.isfinite(loc))
        # the last step's observation is exactly (raw - loc) / scale with the statistics after it
        last = raw["next", "agents", "observation"][:, -1]
        np.testing.assert_array_equal(((last - torch.as_tensor(loc)) / torch.as_tensor(scale)).numpy(),
                                      obs[:, -1].numpy())
    from mrenvs.integrations.torchrl import normalization_transforms

    for bad in (0.0, -1.0, float("nan"), True, "1"):
        with pytest.raises(ValueError, match="reward_scale"):
            normalization_transforms({"agents": ["a"]}, reward_scale=bad)


def test_the_pages_benchmarl_override_fits_its_default_batches():
    """The task pages' BenchMARL row: BenchMARL's default batch collects ``BENCHMARL_BATCH_STEPS``
    steps per env (on- and off-policy), and the horizon the pages give ends inside it."""
    _benchmarl()
    from benchmarl.experiment import ExperimentConfig

    from docs.gen_tables import BENCHMARL_BATCH_STEPS, BENCHMARL_MAX_CYCLES

    cfg = ExperimentConfig.get_from_yaml()
    for on_policy in (True, False):
        assert cfg.collected_frames_per_batch(on_policy) // cfg.n_envs_per_worker(on_policy) \
            == BENCHMARL_BATCH_STEPS
    assert BENCHMARL_MAX_CYCLES <= BENCHMARL_BATCH_STEPS


@pytest.mark.slow  # one MAPPO iteration at BenchMARL's default batch of 6000 frames
@pytest.mark.parametrize("name", ["target_enclosing", "dislodging"])
def test_a_default_batch_run_with_the_pages_horizon_has_finite_returns(name, tmp_path):
    """At BenchMARL's default batch (6000 frames over 10 envs) with the pages' horizon
    (``+task.max_cycles``), every env ends episodes inside the batch: the collection's mean
    return (BenchMARL's progress line, ``mean return = nan`` with the task file's 3000-step
    episodes) is finite."""
    integration = _benchmarl()
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    from docs.gen_tables import BENCHMARL_MAX_CYCLES

    cfg = ExperimentConfig.get_from_yaml()  # the default batch: 6000 frames, 10 envs
    cfg.max_n_iters, cfg.max_n_frames = 1, None
    cfg.on_policy_n_minibatch_iters = 1  # the training's length is not what is tested
    cfg.evaluation, cfg.render, cfg.loggers, cfg.checkpoint_interval = False, False, [], 0
    cfg.create_json, cfg.save_folder = False, str(tmp_path)
    task = integration.MrenvsTask[name.upper()].get_from_yaml()
    task.config.update(max_cycles=BENCHMARL_MAX_CYCLES)
    mlp = MlpConfig.get_from_yaml()
    experiment = Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(), model_config=mlp,
                            critic_model_config=mlp, seed=0, config=cfg)
    experiment.run()
    assert experiment.total_frames == 6000
    assert np.isfinite(float(experiment.mean_return))
