"""train.py and the benchmark: checkpoints, resume, residual policies, determinism."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

import mrenvs  # noqa: E402
from agents.evaluation import benchmark  # noqa: E402
from agents.reporting import tables  # noqa: E402
from agents.training import train  # noqa: E402
from mrenvs.faces.infos import SUMMARY_KEY  # noqa: E402
from mrenvs.sb3 import BatchedVecEnv  # noqa: E402

FAST = ["--task", "target_enclosing", "--num-envs", "2", "--eval-every", "1000",
        "--checkpoint-every", "1000", "--eval-episodes", "2", "--env", "max_cycles=200"]


def test_short_ppo_run_saves_a_checkpoint_that_loads_and_evaluates(tmp_path):
    run = tmp_path / "ppo"
    train.main(FAST + ["--timesteps", "2400", "--out", str(run)])
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["task"] == "target_enclosing" and cfg["versions"]["numpy"] == np.__version__
    assert (run / "checkpoints" / "latest.zip").exists()
    assert json.loads((run / "checkpoints" / "best.json").read_text())["timesteps"] > 0
    assert (run / "eval.csv").read_text().count("\n") >= 3  # header + evaluations
    res = benchmark.evaluate("target_enclosing", f"ppo:{run}", seeds=[0, 1],
                             config={"scenario": "random", "max_cycles": 50})
    assert len(res.summaries) == 2 and np.isfinite(res.summaries[0]["radius_error_max"])


def test_interrupted_run_resumes_at_the_saved_step(tmp_path, monkeypatch, capsys):
    """Ctrl-C lets the update in flight finish and saves at that update boundary; a second
    Ctrl-C stops at once and keeps the newest checkpoint (the update in flight discarded)."""
    import os
    import signal

    from stable_baselines3 import PPO

    run = tmp_path / "interrupted"
    original = train.TrainingCallback._on_step
    signals = []

    def interrupt(self):
        if self.model.num_timesteps >= 1500 and len(signals) < want:
            signals.append(self.model.num_timesteps)
            os.kill(os.getpid(), signal.SIGINT)
        return original(self)

    monkeypatch.setattr(train.TrainingCallback, "_on_step", interrupt)
    want = 1
    # 768-row rollouts: several update boundaries before 4000
    fast = FAST + ["--hp", "n_steps=64", "--hp", "batch_size=256"]
    train.main(fast + ["--timesteps", "4000", "--out", str(run)])
    saved = sorted(int(p.stem.split("_")[1]) for p in (run / "checkpoints").glob("step_*.zip"))
    interrupted_at = saved[-1]
    assert 1500 <= interrupted_at < 4000 and interrupted_at % 768 == 0   # the boundary after the signal
    assert PPO.load(run / "checkpoints" / "latest.zip").num_timesteps == interrupted_at
    assert "SIGINT: saved" in capsys.readouterr().out

    train.main(["--resume", str(run), "--timesteps", "6000"])  # a new total, kept in config.json
    assert json.loads((run / "config.json").read_text())["timesteps"] == 6000
    final = PPO.load(run / "checkpoints" / "latest.zip")
    assert final.num_timesteps == 6144 and "training to 6144 timesteps from step" in capsys.readouterr().out

    second = tmp_path / "twice"
    signals.clear()
    want = 2  # the second signal lands in the same rollout: stop at once, save nothing more
    train.main(fast + ["--timesteps", "4000", "--checkpoint-seconds", "0", "--out", str(second)])
    assert "stopped at once" in capsys.readouterr().out
    ckpt = second / "checkpoints"  # no checkpoint was due before the signals: only step 0's is there
    assert PPO.load(ckpt / "latest.zip").num_timesteps == 0 and not list(ckpt.glob("step_*.zip"))


def test_residual_with_zero_correction_is_the_expert():
    seeds = [0, 1]
    config = {"scenario": "random", "max_cycles": 300}
    expert = benchmark.evaluate("target_enclosing", "expert", seeds, config=config)
    venv = BatchedVecEnv("target_enclosing", num_envs=2, mode="shared", residual=True, **config)
    venv.seed(0)
    # SB3 row seeds are seed + row; env e is reset with its first row's seed: give 0 and 1
    venv._seeds = [0] * 6 + [1] * 6
    venv.reset()
    summaries = {}
    while len(summaries) < 2:
        _, _, dones, infos = venv.step(np.zeros((12, 2), np.float32))
        for e in range(2):
            if dones[e * 6] and e not in summaries:
                summaries[e] = infos[e * 6][SUMMARY_KEY]
    for e in range(2):
        assert summaries[e] == expert.summaries[e]


@pytest.mark.slow  # ~14 s: two trainings; the exact-resume tests of test_train_faults check determinism too
def test_same_seed_same_benchmark_numbers(tmp_path):
    rows = []
    for k in range(2):
        results, _ = benchmark.run(["target_enclosing"], ["random", "expert"], episodes=2, seed=3,
                                   out=tmp_path / f"b{k}", plots=False)
        rows.append(benchmark.tabulate(results))
    strip = [[{k: v for k, v in r.items() if k != "wall_s"} for r in rs] for rs in rows]
    assert strip[0] == strip[1]
    assert (tmp_path / "b0" / "benchmark.md").read_text().count("| random |") == 1


def test_sac_team_mode_trains_and_saves(tmp_path):
    run = tmp_path / "sac"
    train.main(["--task", "target_enclosing", "--algo", "sac", "--mode", "team", "--num-envs", "2",
                "--timesteps", "600", "--eval-every", "600", "--checkpoint-every", "600",
                "--eval-episodes", "1", "--env", "max_cycles=100", "--hp", "learning_starts=100",
                "--out", str(run)])
    from stable_baselines3 import SAC

    assert SAC.load(run / "checkpoints" / "latest.zip").num_timesteps >= 600
    res = benchmark.evaluate("target_enclosing", f"sac:{run}", seeds=[0], config={"max_cycles": 20})
    assert np.isfinite(res.summaries[0]["radius_error_max"])


def test_behaviour_cloning_moves_the_policy_to_the_expert():
    import torch
    from stable_baselines3 import PPO

    from baselines import make_expert_core

    venv = BatchedVecEnv("target_enclosing", num_envs=2, mode="shared", scenario="random",
                         max_cycles=200)
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", n_steps=64, batch_size=64)
    # held-out expert rollout (other seeds) to measure the imitation error on
    held = BatchedVecEnv("target_enclosing", num_envs=2, mode="shared", scenario="random",
                         max_cycles=200)
    expert = make_expert_core(held.public, None, 2)
    obs = held.sim.reset(seed=[50, 51])
    xs, ys = [], []
    for _ in range(200):
        a = np.clip(expert.act(obs), -1, 1)
        xs.append(obs.reshape(12, -1))
        ys.append(a.reshape(12, 2))
        obs, *_ = held.sim.step(a)
    x_held, y_held = np.concatenate(xs), np.concatenate(ys)

    def mse():
        with torch.no_grad():
            pred = model.policy.get_distribution(torch.as_tensor(x_held)).distribution.mean.numpy()
        return float(np.mean((pred - y_held) ** 2))

    before = mse()
    train.behaviour_cloning(model, venv, episodes=2, epochs=5, seed=0)
    assert mse() < 0.5 * before


def test_residual_run_evaluates_through_the_benchmark(tmp_path):
    run = tmp_path / "res"
    train.main(FAST + ["--mode", "residual", "--timesteps", "1200", "--out", str(run)])
    res = benchmark.evaluate("target_enclosing", f"ppo:{run}", seeds=[0, 1],
                             config={"scenario": "random", "max_cycles": 30})
    expert = benchmark.evaluate("target_enclosing", "expert", seeds=[0, 1],
                                config={"scenario": "random", "max_cycles": 30})
    # a fresh residual policy stays close to the expert it corrects
    for a, b in zip(res.summaries, expert.summaries):
        assert abs(a["radius_error_max"] - b["radius_error_max"]) < 0.5


def test_normalized_run_saves_statistics_the_loaded_policy_applies(tmp_path):
    from stable_baselines3 import PPO

    from agents.policies.sb3_policy import ObsNormalizer, load_batch_policy
    from mrenvs.faces.parallel import public_info

    run = tmp_path / "norm"
    train.main(FAST + ["--timesteps", "1200", "--normalize-obs", "--out", str(run)])
    latest = run / "checkpoints" / "latest.zip"
    norm = ObsNormalizer.load(latest)
    assert norm is not None and ObsNormalizer.load(run / "checkpoints" / "best.zip") is not None
    assert np.all(norm.var > 0) and not np.allclose(norm.mean, 0)   # fitted, not the initial stats
    venv = BatchedVecEnv("target_enclosing", num_envs=1, mode="shared", scenario="random")
    policy = load_batch_policy(f"ppo:{latest}", public_info(venv.sim.task), 1)
    assert policy.obs_norm is not None
    obs = venv.sim.reset(seed=0)
    model = PPO.load(latest, device="cpu")
    expected, _ = model.predict(norm(obs.reshape(6, -1)), deterministic=True)
    assert np.allclose(policy.act(obs).reshape(6, -1), expected)
    # resuming continues from the saved statistics
    train.main(["--resume", str(run), "--timesteps", "2400"])
    assert PPO.load(latest).num_timesteps >= 2400 and ObsNormalizer.load(latest) is not None


def test_best_checkpoint_is_chosen_lexicographically(tmp_path):
    class Model:
        num_timesteps = 0

        def save(self, path):
            path.write_text(str(self.num_timesteps))

        def get_vec_normalize_env(self):
            return None

    model = Model()
    picked = []
    for step, (failure, cost) in enumerate([(1.0, 5.0), (0.0, 250.0), (0.0, 300.0), (0.0, 180.0),
                                            (np.nan, 1.0), (0.0, np.nan)]):
        model.num_timesteps = step
        picked.append(train.keep_best(model, tmp_path, {"failure": failure, "safety_cost": cost}))
    # a tie on the binary failure rate is broken by the safety cost; NaN never wins
    assert picked == [True, True, False, True, False, False]
    assert (tmp_path / "checkpoints" / "best.zip").read_text() == "3"


def test_tables_state_the_distance_to_the_expert(tmp_path):
    results, text = benchmark.run(["target_enclosing"], ["expert", "zero"], episodes=2, seed=0,
                                  out=tmp_path, plots=False)
    rows = tables.read_rows(tmp_path / "benchmark.csv")
    assert tables.render_markdown(rows) == text           # the csv carries the whole table
    mean = {r["policy"]: r["mean"] for r in rows if r["metric"] == "radius_error_max"}
    zero_line = next(line for line in text.splitlines() if line.startswith("| zero |"))
    assert "radius_error_max vs expert" in text
    assert f"{mean['zero'] / mean['expert']:.3g}x" in zero_line
    assert tables.versus_expert(0.25, 0.0) == "+0.25" and tables.versus_expert(np.nan, 1) == "n/a"


#: the benchmark's episode seeds (episode k: seed k; docs/RESULTS.md uses 20, here a margin) and
#: train.py's evaluation seeds (1000 + k)
BENCHMARK_SEEDS = [*range(100), *range(1000, 1004)]


def benchmark_starts(task: str, config: dict, seeds: list[int] = BENCHMARK_SEEDS) -> set[bytes]:
    """The global state at the start of every benchmark and evaluation episode of ``task``."""
    import mrenvs
    from mrenvs.core.sim import BatchedSim

    task_cls = mrenvs.task_module(task).Task
    sim = BatchedSim(task_cls, task_cls.Config.from_kwargs(**config), num_envs=len(seeds))
    sim.reset(seed=seeds, observe=False)
    return {row.tobytes() for row in sim.state()}


def training_starts(venv: BatchedVecEnv, episodes: int = 2) -> list[bytes]:
    """The global state at the start of the first ``episodes`` episodes of every training env
    (the later ones as the env's own generator continues, as an autoreset draws them)."""
    venv.reset()
    starts = [row.tobytes() for row in venv.sim.state()]
    for _ in range(episodes - 1):
        venv.sim.reset(observe=False)
        starts += [row.tobytes() for row in venv.sim.state()]
    return starts


@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_no_training_start_is_a_benchmark_start(task):
    """Training seeds 0-4, every env of train.py's batch (its default size), the first two
    episodes each, and behaviour cloning's expert episodes: none starts in a state a benchmark or
    evaluation episode starts in. SB3's own seeding (env e: seed + e x rows per env), which train.py
    replaces, starts the first episodes exactly on benchmark episodes: the comparison sees it."""
    from mrenvs.core.seeding import BEHAVIOUR_CLONING, training_seed

    for seed in range(5):
        cfg = train.build_config(train.parse_args(["--task", task, "--seed", str(seed)]))
        wanted = benchmark_starts(task, cfg["env"])
        assert len(wanted) == len(BENCHMARK_SEEDS)  # random starts: one per seed
        venv = train.make_vec_env(cfg)
        venv.seed(seed)  # what SB3 does with the model's seed
        sb3_own = training_starts(venv, episodes=1)
        assert set(sb3_own) & wanted, "SB3's seeding should replay benchmark starts"
        train.seed_training_envs(venv, seed)  # what train.py does next
        mine = training_starts(venv)
        venv.seed(training_seed(seed, BEHAVIOUR_CLONING))
        mine += training_starts(venv, episodes=1)
        assert len(set(mine)) == len(mine) == 3 * cfg["num_envs"]
        assert not set(mine) & wanted, (task, seed)


def test_a_training_run_seeds_its_envs_from_the_training_stream(tmp_path, monkeypatch):
    """train.py's envs are seeded after SB3 seeded them with the model's seed, before the first
    rollout; the model's own random state keeps the run's seed."""
    from mrenvs.core.seeding import TRAINING_SEED_LOW, training_seed

    seen = []
    real = BatchedVecEnv.reset

    def reset(self):
        seen.append(list(self._seeds))
        return real(self)

    monkeypatch.setattr(BatchedVecEnv, "reset", reset)
    run = tmp_path / "run"
    cfg = train.build_config(train.parse_args(FAST + ["--seed", "3", "--timesteps", "600", "--normalize-obs",
                                                      "--normalize-reward"]))
    model = train.train(cfg, run)
    first = seen[0]
    assert first[0] == training_seed(3) >= TRAINING_SEED_LOW
    assert first == [training_seed(3) + r for r in range(len(first))]
    assert model.seed == 3
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["normalize_obs"] and cfg["normalize_reward"]


def test_the_normalisation_flags_and_task_defaults():
    import tomllib

    hp = tomllib.loads(train.HYPERPARAMS.read_text())
    for task in ("leader_following", "target_enclosing"):  # on by default; the task's section may say off
        cfg = train.build_config(train.parse_args(["--task", task]))
        section = hp.get(task, {})
        assert (cfg["normalize_obs"], cfg["normalize_reward"]) == (
            section.get("normalize_obs", True), section.get("normalize_reward", True))
    assert hp["target_enclosing"]["normalize_obs"] is False  # its tuned setting
    args = ["--task", "target_enclosing"]
    cfg = train.build_config(train.parse_args(args + ["--normalize-obs", "--normalize-reward"]))
    assert (cfg["normalize_obs"], cfg["normalize_reward"]) == (True, True)
    cfg = train.build_config(train.parse_args(args + ["--no-normalize-obs", "--no-normalize-reward"]))
    assert (cfg["normalize_obs"], cfg["normalize_reward"]) == (False, False)
    venv = train.make_vec_env(cfg)
    assert train.normalized_env(venv, cfg) is venv
    cfg = train.build_config(train.parse_args(args + ["--no-normalize-obs", "--normalize-reward"]))
    wrapped = train.normalized_env(train.make_vec_env(cfg), cfg)
    assert (wrapped.norm_obs, wrapped.norm_reward, wrapped.gamma) == \
        (False, True, cfg["algo_kwargs"]["gamma"])
    with pytest.raises(SystemExit):
        train.parse_args(args + ["--backend", "rllib", "--normalize-obs"])


def test_every_rl_zoo3_id_trains_behind_vecnormalize():
    """The rl-zoo3 hyperparameters of every Gymnasium id, the residual ones included, normalise
    observations and rewards, as train.py does by default."""
    yaml = pytest.importorskip("yaml")
    from pathlib import Path

    import mrenvs.rl_zoo3 as conf

    folder = Path(conf.__file__).parent
    for name in ("ppo.yml", "sac.yml"):
        entries = yaml.safe_load((folder / name).read_text())
        ids = [k for k in entries if not k.startswith("_")]
        assert any("Residual" in k for k in ids)
        for key in ids:
            assert entries[key].get("normalize") == "dict(norm_obs=True, norm_reward=True)", (name, key)


def test_a_short_run_exported_to_the_zoo_reproduces_its_evaluation_exactly(tmp_path, monkeypatch):
    """``python -m agents.policies.zoo export`` of a short run (train.py's batch defaults and
    normalisation, a few envs): the zoo entry, reloaded by the benchmark, gives on the evaluation
    seeds exactly the metrics the run recorded for the checkpoint it exported."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    run, root = tmp_path / "te_s4", tmp_path / "zoo"
    train.main(["--task", "target_enclosing", "--num-envs", "4", "--env", "max_cycles=80", "--seed", "4",
                "--timesteps", str(2 * 64 * 4 * 6), "--eval-every", str(64 * 4 * 6), "--eval-episodes", "3",
                "--out", str(run)])
    env = {**os.environ, "MRENVS_ZOO": str(root),
           "PYTHONPATH": os.pathsep.join([str(Path(__file__).resolve().parents[1]),
                                          os.environ.get("PYTHONPATH", "")])}
    res = subprocess.run([sys.executable, "-m", "agents.policies.zoo", "export", str(run)],
                         capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    best = json.loads((run / "checkpoints" / "best.json").read_text())
    record = json.loads((root / "target_enclosing" / "ppo_shared" / "seed_4" / "config.json").read_text())
    assert record["zoo"]["checkpoint"] == "best.zip"
    assert record["zoo"]["checkpoint_step"] == best["timesteps"]
    cfg = train.read_run_config(run)
    monkeypatch.setenv("MRENVS_ZOO", str(root))
    seeds = [cfg["eval_seed"] + k for k in range(cfg["eval_episodes"])]
    result = benchmark.evaluate("target_enclosing", "zoo:target_enclosing/ppo_shared/seed_4", seeds,
                                config=cfg["env"])
    again = [float(np.nanmean(benchmark.metric_values(result, k))) for k in best["metrics"]]
    assert again == best["values"]


@pytest.mark.slow
@pytest.mark.marl
def test_the_training_throughput_benchmark_runs_tiny(capsys):
    """``python -m benchmarks.training_throughput --tiny``: every task's three rates (train.py end
    to end, SB3's bare learn, MAPPO), each over at least the agent-steps asked for."""
    pytest.importorskip("benchmarl")
    from benchmarks import training_throughput

    rows = training_throughput.main(["--tiny"])
    assert [r["task"] for r in rows] == list(mrenvs.TASKS)
    for r in rows:
        assert r["agent_steps"] >= 256 and r["mappo_agent_steps"] >= 128
        for key in ("train_py", "bare_learn", "mappo"):
            assert np.isfinite(r[key]) and r[key] > 0, (r["task"], key)
    out = capsys.readouterr().out
    assert ("| task | agent-steps | train.py (agent-steps/s) | its evaluations + checkpoints | "
            "bare learn |") in out
    assert all(f"| {task} |" in out for task in mrenvs.TASKS)
