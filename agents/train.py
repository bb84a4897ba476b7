"""Train PPO or SAC on an mrenvs task.

    python train.py --task target_enclosing --algo ppo --mode shared --timesteps 200000 \\
        --seed 0 --num-envs 8 --out runs/te_ppo
    python train.py --resume runs/te_ppo          # continue an interrupted run

Modes: ``shared`` (one policy for every agent, every (env, agent) pair a row),
``team`` (one agent commands the team), ``ego`` (the learner is the first agent, its
teammates run the expert), ``residual`` (shared rows; action = expert + bounded
learned correction). ``--bc-episodes K`` warm-starts the policy by behaviour cloning
from K expert episodes (not for ``residual``, whose zero correction already is the
expert). ``--normalize-obs`` trains behind SB3's ``VecNormalize`` (running observation
mean and variance; rewards stay the task's); the statistics are saved beside every
checkpoint and the loaded policy applies them.

``--backend rllib`` trains multi-agent PPO with RLlib instead (see
:mod:`agents.rllib_backend`); ``train.py sweep --config sweeps/NAME.yaml`` runs a Ray
Tune sweep (see :mod:`agents.sweep`; :mod:`agents.cli` dispatches ``train.py``'s
command line, so this module does not import the sweep, which imports it).

The run folder keeps ``config.json`` (the full configuration and package
versions), ``checkpoints/step_N.zip`` and ``checkpoints/latest.zip`` (Ctrl-C saves
one), ``eval.csv`` (the task's metrics on a fixed seed set at every evaluation) and,
when tensorboard is installed, ``tb/``. Defaults come from
``agents/hyperparams.toml``.
"""

from __future__ import annotations

import argparse
import csv
import json
import platform
import sys
import time
import tomllib
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

import mrenvs

from .policies import LearnedBatchPolicy, ObsNormalizer, algo_class
from .vec_env import BatchedVecEnv

MODES = ("shared", "team", "ego", "residual")
HYPERPARAMS = Path(__file__).with_name("hyperparams.toml")


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("mrenvs", "numpy", "scipy", "gymnasium", "pettingzoo", "torch", "stable_baselines3"):
        try:
            out[pkg] = metadata.version(pkg.replace("_", "-"))
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def build_config(args: argparse.Namespace) -> dict[str, Any]:
    """Merge hyperparams.toml (algorithm, residual, task sections) with the flags."""
    hp = tomllib.loads(HYPERPARAMS.read_text())
    task_hp = hp.get(args.task, {})
    algo_kw = dict(hp["rllib" if args.backend == "rllib" else args.algo])
    algo_kw.update(task_hp.get(args.algo, {}))
    residual = args.mode == "residual"
    scale = None
    if residual:
        algo_kw["policy_kwargs"] = dict(algo_kw.get("policy_kwargs", {}))
        if args.algo == "ppo":
            algo_kw["policy_kwargs"]["log_std_init"] = hp["residual"]["log_std_init"]
        scale = task_hp.get("residual_scale", hp["residual"]["residual_scale"])
    for kv in args.hp or []:
        key, _, value = kv.partition("=")
        algo_kw[key] = json.loads(value)
    env_cfg = dict(mrenvs.task_entry(args.task).benchmark_config)
    env_cfg.update(task_hp.get("env", {}))
    for kv in args.env or []:
        key, _, value = kv.partition("=")
        env_cfg[key] = json.loads(value) if value[:1] in "0123456789-[{tfn\"" else value
    return {
        "task": args.task, "algo": args.algo, "mode": args.mode, "residual": residual,
        "residual_scale": scale, "timesteps": args.timesteps, "seed": args.seed,
        "num_envs": args.num_envs or task_hp.get("num_envs", 8), "env": env_cfg,
        "algo_kwargs": algo_kw, "eval_every": args.eval_every, "eval_episodes": args.eval_episodes,
        "eval_seed": args.eval_seed, "checkpoint_every": args.checkpoint_every,
        "bc_episodes": args.bc_episodes, "bc_epochs": args.bc_epochs,
        "normalize_obs": bool(args.normalize_obs or task_hp.get("normalize_obs", False)),
        "command": " ".join(sys.argv), "versions": package_versions(),
        "backend": args.backend, "ray_address": args.ray_address, "ray_num_cpus": args.ray_num_cpus,
        "rllib_policies": args.rllib_policies, "rllib_env_runners": args.rllib_env_runners,
    }


def make_vec_env(cfg: dict[str, Any]) -> BatchedVecEnv:
    mode = "shared" if cfg["mode"] == "residual" else cfg["mode"]
    return BatchedVecEnv(cfg["task"], cfg["num_envs"], mode=mode, residual=cfg["residual"],
                         residual_scale=cfg["residual_scale"] or 0.3, **cfg["env"])


def policy_factory(model: Any, cfg: dict[str, Any]):
    mode = "shared" if cfg["mode"] == "residual" else cfg["mode"]
    norm = obs_normalizer(model)

    def make(public: Any, num_envs: int) -> LearnedBatchPolicy:
        return LearnedBatchPolicy(model, mode, public, num_envs,
                                  cfg["residual_scale"] if cfg["residual"] else None,
                                  name=f"{cfg['algo']}-{cfg['mode']}", trained_act_high=cfg.get("act_high"),
                                  obs_norm=norm)
    return make


def obs_normalizer(model: Any) -> ObsNormalizer | None:
    """A snapshot of the training env's observation statistics (None without ``VecNormalize``)."""
    vn = model.get_vec_normalize_env()
    return None if vn is None else ObsNormalizer.from_vec_normalize(vn)


def behaviour_cloning(model: Any, venv: BatchedVecEnv, episodes: int, epochs: int, seed: int) -> float:
    """Fit the policy's deterministic action to the expert's on ``episodes`` expert rollouts.

    Behind ``VecNormalize`` the observation statistics are first fitted to the expert's
    rollouts, so the cloned policy sees the inputs it will see in training.
    """
    import torch

    from baselines import make_expert_core

    expert = make_expert_core(venv.public, None, venv.n_envs)
    obs_rows, act_rows = [], []
    per_env = venv.n_agents if venv.mode == "shared" else 1
    venv.seed(seed)
    batch_obs = venv.sim.reset(seed=[venv._seeds[e * per_env] for e in range(venv.n_envs)])
    rounds = int(np.ceil(episodes / venv.n_envs))
    for _ in range(rounds):
        expert.reset()
        batch_obs = venv.sim.reset()
        for _ in range(venv.sim.max_cycles):
            a = np.clip(np.asarray(expert.act(batch_obs)), -1, 1)
            obs_rows.append(venv.rows_from_batch(batch_obs))
            act_rows.append(venv.rows_from_batch(a) if venv.mode != "ego" else a[:, 0])
            batch_obs, *_ = venv.sim.step(a)
    x_raw = np.concatenate(obs_rows)
    vn = model.get_vec_normalize_env()
    if vn is not None:
        vn.obs_rms.update(x_raw)
        x_raw = vn.normalize_obs(x_raw)
    x = torch.as_tensor(x_raw, dtype=torch.float32)
    y = torch.as_tensor(np.concatenate(act_rows).reshape(len(x), -1), dtype=torch.float32)
    policy = model.policy
    params = policy.actor.parameters() if hasattr(policy, "actor") and policy.actor is not None \
        else policy.parameters()
    opt = torch.optim.Adam(params, lr=1e-3)
    gen = torch.Generator().manual_seed(seed)
    loss = torch.tensor(np.nan)
    for _ in range(epochs):
        perm = torch.randperm(len(x), generator=gen)
        for k in range(0, len(x), 1024):
            idx = perm[k:k + 1024]
            if hasattr(policy, "actor") and policy.actor is not None:  # SAC
                pred = policy.actor(x[idx], deterministic=True)
            else:  # PPO: the Gaussian's mean
                pred = policy.get_distribution(x[idx]).distribution.mean
            loss = torch.mean((pred - y[idx]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
    return float(loss.detach())


class TrainingCallback(BaseCallback):
    """Progress bar, periodic evaluation on the fixed seed set, periodic checkpoints."""

    def __init__(self, run: Path, cfg: dict[str, Any]) -> None:
        super().__init__()
        self.run, self.cfg = run, cfg
        self.bar = None
        self.next_eval = self.next_ckpt = 0

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        start = self.model.num_timesteps
        self.bar = tqdm(total=self.cfg["timesteps"], initial=start, unit="step", dynamic_ncols=True,
                        disable=None)
        self.next_eval = start + self.cfg["eval_every"]
        self.next_ckpt = start + self.cfg["checkpoint_every"]

    def _on_step(self) -> bool:
        n = self.model.num_timesteps
        self.bar.update(n - self.bar.n)
        if n >= self.next_ckpt:
            save_checkpoint(self.model, self.run)
            self.next_ckpt += self.cfg["checkpoint_every"]
        if n >= self.next_eval:
            metrics = evaluate_model(self.model, self.cfg, self.run)
            best = keep_best(self.model, self.run, metrics)
            self.bar.set_postfix({k: f"{v:.3g}" for k, v in list(metrics.items())[:3]})
            self.bar.write(f"step {n}: " + ", ".join(f"{k} {v:.4g}" for k, v in metrics.items())
                           + (" (best so far)" if best else ""))
            for k, v in metrics.items():
                self.logger.record(f"eval/{k}", v)
            self.next_eval += self.cfg["eval_every"]
        return True

    def _on_training_end(self) -> None:
        self.bar.close()


def keep_best(model: Any, run: Path, metrics: dict[str, float]) -> bool:
    """Save ``checkpoints/best.zip`` when the main metrics improve (lower is better).

    Compared in the task's ``main_metrics`` order, lexicographically: a binary first
    metric (dislodging's failure rate) is tied by every surviving policy, and the next
    one (its safety cost) then decides. Not-a-number counts as worst. The evaluation
    seeds (``--eval-seed``, default 1000..) are disjoint from the benchmark's (0..), so
    this is model selection on a validation set.
    """
    values = [v if np.isfinite(v) else np.inf for v in metrics.values()]
    if not np.isfinite(values[0]):
        return False
    record = run / "checkpoints" / "best.json"
    if record.exists():
        saved = json.loads(record.read_text())
        best = saved.get("values", [saved["value"]])
        if values[:len(best)] >= best:
            return False
    record.parent.mkdir(parents=True, exist_ok=True)
    save_model(model, run / "checkpoints" / "best.zip")
    key = next(iter(metrics))
    record.write_text(json.dumps({"metric": key, "value": values[0], "metrics": list(metrics),
                                  "values": values, "timesteps": model.num_timesteps}))
    return True


def save_model(model: Any, path: Path) -> None:
    """The SB3 checkpoint and, behind ``VecNormalize``, its observation statistics."""
    model.save(path)
    norm = obs_normalizer(model)
    if norm is not None:
        norm.save(path)


def save_checkpoint(model: Any, run: Path) -> Path:
    ckpt = run / "checkpoints"
    ckpt.mkdir(parents=True, exist_ok=True)
    path = ckpt / f"step_{model.num_timesteps}.zip"
    save_model(model, path)
    save_model(model, ckpt / "latest.zip")
    if hasattr(model, "replay_buffer") and model.replay_buffer is not None:
        model.save_replay_buffer(ckpt / "replay_buffer.pkl")
    return path


def evaluate_model(model: Any, cfg: dict[str, Any], run: Path | None = None) -> dict[str, float]:
    """The task's main metrics (mean over the fixed evaluation seeds); appended to eval.csv."""
    from .benchmark import evaluate, metric_values

    seeds = [cfg["eval_seed"] + k for k in range(cfg["eval_episodes"])]
    res = evaluate(cfg["task"], policy_factory(model, cfg), seeds, config=cfg["env"])
    main_metrics = mrenvs.task_entry(cfg["task"]).main_metrics
    metrics = {k: float(np.nanmean(metric_values(res, k))) for k in main_metrics}
    if run is not None:
        path = run / "eval.csv"
        new = not path.exists()
        with open(path, "a", newline="") as f:
            w = csv.writer(f)
            if new:
                w.writerow(["timesteps", "unix_time", *metrics])
            w.writerow([model.num_timesteps, round(time.time(), 1), *metrics.values()])
    return metrics


def train(cfg: dict[str, Any], run: Path, resume: bool = False) -> Any:
    """Train (or continue) the run described by ``cfg`` in folder ``run``."""
    import torch

    torch.set_num_threads(1)
    venv = train_env = make_vec_env(cfg)
    if cfg.get("normalize_obs"):
        from stable_baselines3.common.vec_env import VecNormalize

        train_env = VecNormalize(venv, norm_obs=True, norm_reward=False)
        norm = ObsNormalizer.load(run / "checkpoints" / "latest.zip") if resume else None
        if norm is not None:
            train_env.obs_rms.mean, train_env.obs_rms.var = norm.mean.copy(), norm.var.copy()
            train_env.obs_rms.count = 1e6  # a resumed run continues from settled statistics
    algo = algo_class(cfg["algo"])
    tb = None
    try:
        import tensorboard  # noqa: F401

        tb = str(run / "tb")
    except ImportError:
        pass
    cfg["act_high"] = venv.public.act_high.tolist()  # the box the policy was trained in
    if resume:
        model = algo.load(run / "checkpoints" / "latest.zip", env=train_env, device="cpu",
                          tensorboard_log=tb)
        buf = run / "checkpoints" / "replay_buffer.pkl"
        if buf.exists() and hasattr(model, "load_replay_buffer"):
            model.load_replay_buffer(buf)
    else:
        run.mkdir(parents=True, exist_ok=True)
        (run / "config.json").write_text(json.dumps(cfg, indent=2))
        model = algo("MlpPolicy", train_env, seed=cfg["seed"], device="cpu", tensorboard_log=tb,
                     verbose=0, **cfg["algo_kwargs"])
        if cfg["bc_episodes"] and not cfg["residual"]:
            loss = behaviour_cloning(model, venv, cfg["bc_episodes"], cfg["bc_epochs"], cfg["seed"])
            print(f"behaviour cloning: final MSE {loss:.4g}")
    remaining = cfg["timesteps"] - model.num_timesteps
    try:
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=TrainingCallback(run, cfg),
                        reset_num_timesteps=not resume, tb_log_name="run")
    except KeyboardInterrupt:
        path = save_checkpoint(model, run)
        print(f"\ninterrupted: saved {path}; continue with: python train.py --resume {run}")
        return model
    save_checkpoint(model, run)
    return model


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="train.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--task", choices=mrenvs.TASKS)
    p.add_argument("--algo", choices=("ppo", "sac"), default="ppo")
    p.add_argument("--mode", choices=MODES, default="shared")
    p.add_argument("--timesteps", type=int, default=200_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--num-envs", type=int, default=None)
    p.add_argument("--out", default=None, help="run folder (default runs/TASK_ALGO_MODE_sSEED)")
    p.add_argument("--resume", default=None, help="continue the run in this folder")
    p.add_argument("--env", action="append", help="task configuration KEY=VALUE (repeatable)")
    p.add_argument("--hp", action="append", help="algorithm hyperparameter KEY=VALUE (repeatable)")
    p.add_argument("--eval-every", type=int, default=50_000)
    p.add_argument("--eval-episodes", type=int, default=4)
    p.add_argument("--eval-seed", type=int, default=1000)
    p.add_argument("--checkpoint-every", type=int, default=50_000)
    p.add_argument("--bc-episodes", type=int, default=0)
    p.add_argument("--bc-epochs", type=int, default=5)
    p.add_argument("--normalize-obs", action="store_true",
                   help="train behind VecNormalize (observation statistics saved with checkpoints)")
    p.add_argument("--backend", choices=("sb3", "rllib"), default="sb3")
    p.add_argument("--ray-address", default=None, help="rllib: an existing Ray cluster (HOST:PORT)")
    p.add_argument("--ray-num-cpus", type=int, default=None, help="rllib: CPUs of a local Ray instance")
    p.add_argument("--rllib-policies", choices=("shared", "group"), default="shared",
                   help="rllib: one shared policy, or one per agent group")
    p.add_argument("--rllib-env-runners", type=int, default=0)
    args = p.parse_args(argv)
    if args.backend == "rllib" and args.algo != "ppo":
        p.error("the rllib backend trains PPO")
    if args.backend == "rllib" and args.normalize_obs:
        p.error("--normalize-obs wraps the stable-baselines3 VecEnv (use RLlib's own connectors)")
    if args.backend == "rllib" and args.mode != "shared":
        p.error("the rllib backend trains multi-agent policies (--mode shared)")
    if args.resume is None and args.task is None:
        p.error("--task is required (or --resume RUN)")
    return args


def run_training(cfg: dict[str, Any], run: Path, resume: bool = False) -> Any:
    """Dispatch to the configured backend (stable-baselines3 or RLlib)."""
    if cfg.get("backend", "sb3") == "rllib":
        from .rllib_backend import train_rllib

        return train_rllib(cfg, run, resume)
    return train(cfg, run, resume)


def main(argv: list[str] | None = None) -> None:
    """Train (or ``--resume``) one run from the command line (sweeps: :mod:`agents.cli`)."""
    args = parse_args(sys.argv[1:] if argv is None else argv)
    if args.resume:
        run = Path(args.resume)
        cfg = json.loads((run / "config.json").read_text())
        if args.timesteps != 200_000:  # an explicit new total
            cfg["timesteps"] = args.timesteps
        run_training(cfg, run, resume=True)
    else:
        cfg = build_config(args)
        run = Path(args.out or f"runs/{args.task}_{args.algo}_{args.mode}_s{args.seed}")
        run_training(cfg, run)
    print(f"run folder: {run}")


if __name__ == "__main__":
    main()
