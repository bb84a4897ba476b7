"""Train PPO, SAC or RecurrentPPO (sb3-contrib's LSTM policy) on an mrenvs task.

    python train.py --task target_enclosing --algo ppo --mode shared --timesteps 2000000 \\
        --seed 0 --out runs/te_ppo
    python train.py --resume runs/te_ppo          # continue an interrupted or killed run

Modes: ``shared`` (one policy for every agent, every (env, agent) pair a row),
``team`` (one agent commands the team), ``ego`` (the learner is the first agent, its
teammates run the expert), ``residual`` (shared rows; action = expert + bounded
learned correction). ``--bc-episodes K`` warm-starts the policy by behaviour cloning
from K expert episodes (not for ``residual``, whose zero correction already is the
expert; nor for ``--algo recurrent_ppo``, whose policy has memory). ``--algo recurrent_ppo``
trains one LSTM policy shared by every row, each row (robot) with its own hidden state,
reset at its episode's start. Runs train behind SB3's ``VecNormalize`` by default
(``--no-normalize-obs``, ``--no-normalize-reward`` or the task's ``normalize_obs`` /
``normalize_reward`` in ``agents/training/hyperparams.toml`` turn it off): the observation's running
mean and variance, saved beside every checkpoint (``.obs_norm.npz``, no pickle) and applied by
the loaded policy, and the reward divided by the running standard deviation of the discounted
return (training only). The training envs are seeded from the run's training stream
(:func:`mrenvs.core.seeding.training_seed`), so no training episode starts where a benchmark or
evaluation episode does.

``--backend rllib`` trains multi-agent PPO with RLlib instead (see
:mod:`agents.training.rllib_backend`); ``train.py sweep --config sweeps/NAME.yaml`` runs a Ray
Tune sweep (see :mod:`agents.training.sweep`; :mod:`agents.training.cli` dispatches ``train.py``'s
command line, so this module does not import the sweep, which imports it).

The run folder keeps ``config.json`` (the full configuration and package
versions), ``checkpoints/step_N.zip`` (every ``--checkpoint-every`` steps),
``checkpoints/latest.zip`` (also every ``--checkpoint-seconds`` of wall-clock, so a
kill loses at most that much), ``eval.csv`` (the task's metrics on a fixed seed set
at every evaluation) and, when tensorboard is installed, ``tb/``. Defaults come from
``agents/training/hyperparams.toml``: 256 batched envs, PPO rollouts of 64 steps per row and minibatches
of 4096 rows, so the fixed per-step Python cost is paid for thousands of rows. Every run ends by
printing its end-to-end rate (agent-steps per second of wall-clock, its evaluations and
checkpoints included; :func:`report_rate`).

Faults (see :mod:`agents.policies.checkpoints`): checkpoints are taken only between updates
and written atomically, each with the environments, normaliser statistics, random
states and schedule, so ``--resume`` continues exactly where the checkpoint was taken
(an interrupted run ends with the same parameters as an uninterrupted one with the
same seed). The first Ctrl-C (or SIGTERM) lets the update in flight finish, saves a
checkpoint and stops; a second stops at once and discards the update in flight (the
last checkpoint stays). ``--resume`` skips a damaged newest checkpoint with a warning
and uses the newest intact one; with none it refuses in one line (exit status 2), as
for every other bad flag value (:mod:`agents.argparsing`). A run folder holds no pickle
(JSON, ``.npz`` and SB3's zip, read without unpickling its entries), so resuming or
loading a run someone else wrote runs no code from it; ``--trust-pickles`` also reads
the pickled resume state and replay buffer of a run written by an older version. An
off-policy run's replay buffer is saved only with ``--save-replay-buffer``.
"""

from __future__ import annotations

import argparse
import csv
import inspect
import json
import math
import pickle
import platform
import shlex
import signal
import sys
import threading
import time
import tomllib
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

import mrenvs
from mrenvs.core.seeding import BEHAVIOUR_CLONING, training_seed
from mrenvs.sb3 import BatchedVecEnv

from ..argparsing import (
    Parser,
    UsageError,
    check_value_kind,
    fail,
    key_values,
    non_negative_float,
    non_negative_int,
    positive_int,
    program,
)
from ..policies.checkpoints import (
    LEGACY_UNTRUSTED,
    STATE_FORMAT,
    NoIntactCheckpoint,
    atomic_copy,
    atomic_path,
    newest_intact,
    remove_stale_temporaries,
    save_sb3_checkpoint,
    set_rng_state,
    training_state,
)
from ..policies.env_state import StateMismatch, capture, restore
from ..policies.sb3_load import TRUST_HINT, UnsafeCheckpoint, load_sb3
from ..policies.sb3_policy import POLICY_NAMES, LearnedBatchPolicy, ObsNormalizer, algo_class

MODES = ("shared", "team", "ego", "residual")
HYPERPARAMS = Path(__file__).with_name("hyperparams.toml")
DEFAULT_TIMESTEPS = 1_000_000
DEFAULT_CHECKPOINT_SECONDS = 60.0
#: timesteps between evaluations and between kept checkpoints: a few rollouts of the batched
#: default (256 envs x 64 steps x agents: 0.1-0.2M rows), so evaluating and saving stay a few
#: per cent of a run (the timed latest.zip saves every DEFAULT_CHECKPOINT_SECONDS in between)
DEFAULT_EVAL_EVERY = 1_000_000
DEFAULT_CHECKPOINT_EVERY = 2_000_000
#: SB3 runs normalise observations and rewards (VecNormalize) unless told otherwise: raw
#: observations mix seconds, metres and velocities up to ~1e4, and returns span orders of
#: magnitude between tasks (delayed_sync's per-step reward is ~-75 per arm), where SB3's one
#: combined loss under a 0.5 gradient-norm clip lets the value loss dominate
DEFAULT_NORMALIZATION = {"normalize_obs": True, "normalize_reward": True}
REPLAY_BUFFER = "replay_buffer.npz"
# constructor arguments train.py sets itself (--seed, the run folder, the CPU): not --hp keys
SET_BY_TRAIN = ("self", "policy", "env", "seed", "device", "tensorboard_log", "verbose")


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("mrenvs", "numpy", "scipy", "gymnasium", "pettingzoo", "torch", "stable_baselines3"):
        try:
            out[pkg] = metadata.version(pkg.replace("_", "-"))
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def _json_value(flag: str, key: str, value: str) -> Any:
    try:
        return json.loads(value)
    except json.JSONDecodeError:
        raise UsageError(f"{flag} {key}={value}: the value is not JSON (strings need quotes: "
                         f"{key}='\"{value}\"')") from None


def algo_hyperparameters(algo: str) -> set[str]:
    """The keyword arguments the SB3 algorithm's constructor takes (``--hp`` keys)."""
    params = inspect.signature(algo_class(algo).__init__).parameters
    return {k for k, p in params.items() if k not in SET_BY_TRAIN and not k.startswith("_")
            and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}


def check_hyperparameter_type(algo: str, key: str, value: Any) -> None:
    """Refuse an ``--hp`` value of the wrong kind for its default (SB3 checks few and would fail
    only at the first update, e.g. ``batch_size=1.5`` as a slice index)."""
    check_value_kind(key, inspect.signature(algo_class(algo).__init__).parameters[key].default, value)


def build_config(args: argparse.Namespace) -> dict[str, Any]:
    """Merge hyperparams.toml (algorithm, residual, task sections) with the flags.

    Raises :class:`UsageError` for a malformed ``--hp``/``--env`` item or an ``--hp``
    key the algorithm does not have (the task's configuration keys are checked when
    the environments are built, :func:`make_vec_env`).
    """
    hp = tomllib.loads(HYPERPARAMS.read_text())
    task_hp = hp.get(args.task, {})
    section = "rllib" if args.backend == "rllib" else args.algo
    algo_kw = dict(hp[section])
    if args.algo == "recurrent_ppo":  # a task's PPO exploration noise applies to it too
        noise = task_hp.get("ppo", {}).get("policy_kwargs", {}).get("log_std_init")
        if noise is not None:
            algo_kw["policy_kwargs"] = {**algo_kw.get("policy_kwargs", {}), "log_std_init": noise}
    algo_kw.update(task_hp.get(args.algo, {}))
    residual = args.mode == "residual"
    scale = None
    if residual:
        algo_kw["policy_kwargs"] = dict(algo_kw.get("policy_kwargs", {}))
        if args.algo in ("ppo", "recurrent_ppo"):
            algo_kw["policy_kwargs"]["log_std_init"] = hp["residual"]["log_std_init"]
        scale = task_hp.get("residual_scale", hp["residual"]["residual_scale"])
    known = set(hp["rllib"]) if args.backend == "rllib" else algo_hyperparameters(args.algo)
    for key, value in key_values("--hp", args.hp):
        if key not in known:
            raise UsageError(f"--hp {key}: not a hyperparameter of {section} "
                             f"(known: {', '.join(sorted(known))})")
        algo_kw[key] = _json_value("--hp", key, value)
        if args.backend == "sb3":
            check_hyperparameter_type(args.algo, key, algo_kw[key])
    env_cfg = dict(mrenvs.task_entry(args.task).benchmark_config)
    env_cfg.update(task_hp.get("env", {}))
    if not residual:  # a from-scratch policy may train in a smaller box or at a longer period
        env_cfg.update(task_hp.get("scratch_env", {}))
    for key, value in key_values("--env", args.env):
        env_cfg[key] = _json_value("--env", key, value) if value[:1] in "0123456789-[{tfn\"" else value
    return {
        "task": args.task, "algo": args.algo, "mode": args.mode, "residual": residual,
        "residual_scale": scale, "timesteps": args.timesteps or DEFAULT_TIMESTEPS, "seed": args.seed,
        "num_envs": args.num_envs or task_hp.get("num_envs", hp["batch"]["num_envs"]), "env": env_cfg,
        "algo_kwargs": algo_kw, "eval_every": args.eval_every, "eval_episodes": args.eval_episodes,
        "eval_seed": args.eval_seed, "checkpoint_every": args.checkpoint_every,
        "checkpoint_seconds": args.checkpoint_seconds,
        "bc_episodes": args.bc_episodes, "bc_epochs": args.bc_epochs,
        # SB3 trains behind VecNormalize unless the flag or the task's section turns it off;
        # the rllib backend normalises nothing (its runs say so)
        "normalize_obs": args.backend == "sb3" and _flag(args.normalize_obs, task_hp, "normalize_obs"),
        "normalize_reward": args.backend == "sb3" and _flag(args.normalize_reward, task_hp,
                                                            "normalize_reward"),
        "save_replay_buffer": bool(args.save_replay_buffer),
        "command": args.command_line, "versions": package_versions(),
        "backend": args.backend, "ray_address": args.ray_address, "ray_num_cpus": args.ray_num_cpus,
        "rllib_policies": args.rllib_policies, "rllib_env_runners": args.rllib_env_runners,
    }


def _flag(value: bool | None, task_hp: dict[str, Any], key: str) -> bool:
    """A ``--[no-]`` flag's value: as given, else the task section's ``key``, else
    ``DEFAULT_NORMALIZATION``."""
    if value is not None:
        return bool(value)
    return bool(task_hp.get(key, DEFAULT_NORMALIZATION[key]))


def make_vec_env(cfg: dict[str, Any]) -> BatchedVecEnv:
    """The training envs; a bad ``--env`` key or value raises :class:`UsageError` naming it."""
    from mrenvs.core.config import ConfigError

    mode = "shared" if cfg["mode"] == "residual" else cfg["mode"]
    try:
        return BatchedVecEnv(cfg["task"], cfg["num_envs"], mode=mode, residual=cfg["residual"],
                             residual_scale=cfg["residual_scale"] or 0.3, **cfg["env"])
    except (ConfigError, TypeError, ValueError) as exc:
        raise UsageError(f"--env: {exc}") from None


def normalized_env(venv: BatchedVecEnv, cfg: dict[str, Any]) -> Any:
    """``venv`` behind SB3's ``VecNormalize`` as ``cfg`` asks (``normalize_obs``: running
    observation mean and variance, saved with every checkpoint and applied by the loaded
    policy; ``normalize_reward``: rewards divided by the running standard deviation of the
    discounted return, at the algorithm's ``gamma``, for training only), else ``venv`` itself.

    The reward is only scaled, never shifted: a constant added to every step would change
    what ending an episode early is worth.
    """
    obs, reward = bool(cfg.get("normalize_obs")), bool(cfg.get("normalize_reward"))
    if not (obs or reward):
        return venv
    from stable_baselines3.common.vec_env import VecNormalize

    return VecNormalize(venv, norm_obs=obs, norm_reward=reward,
                        gamma=float(cfg["algo_kwargs"].get("gamma", 0.99)))


def policy_factory(model: Any, cfg: dict[str, Any]):
    mode = "shared" if cfg["mode"] == "residual" else cfg["mode"]
    norm = obs_normalizer(model)

    def make(public: Any, num_envs: int) -> LearnedBatchPolicy:
        return LearnedBatchPolicy(model, mode, public, num_envs,
                                  cfg["residual_scale"] if cfg["residual"] else None,
                                  name=f"{cfg['algo']}-{cfg['mode']}", trained_act_high=cfg.get("act_high"),
                                  obs_norm=norm)
    return make


def seed_training_envs(venv: BatchedVecEnv, seed: int) -> None:
    """Seed the training envs from the run's training stream (:func:`mrenvs.core.seeding.training_seed`).

    SB3 seeds its env with the model's seed (row ``r``: ``seed + r``), which would start the
    first training episodes exactly where the benchmark's episodes start (episode ``k``: seed
    ``k``); the model's own random state (torch, the action noise) keeps ``seed``.
    """
    venv.seed(training_seed(seed))


def obs_normalizer(model: Any) -> ObsNormalizer | None:
    """A snapshot of the training env's observation statistics (None without ``VecNormalize``)."""
    vn = model.get_vec_normalize_env()
    return None if vn is None or not vn.norm_obs else ObsNormalizer.from_vec_normalize(vn)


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
    # the expert's episodes come from the run's behaviour-cloning stream: no benchmark start
    venv.seed(training_seed(seed, BEHAVIOUR_CLONING))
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
    if vn is not None and vn.norm_obs:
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


class StopAtBoundary(Exception):
    """Raised by the callback at the update boundary after a stop request (checkpoint saved)."""

    def __init__(self, path: Path) -> None:
        super().__init__(str(path))
        self.path = path


class GracefulStop:
    """SIGINT/SIGTERM handling around ``learn``.

    The first signal only sets :attr:`requested`: the update in flight finishes and the
    callback saves a checkpoint at the next update boundary, where parameters, update
    counter, step counter and environments agree. A second signal raises
    ``KeyboardInterrupt`` at once: the update in flight is discarded and nothing is
    saved, so the newest checkpoint stays the consistent one. Handlers can only be set
    in the main thread; elsewhere (a Ray Tune trial) this does nothing.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.requested: str | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> GracefulStop:
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: Any) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()

    def _handle(self, signum: int, frame: Any) -> None:
        if self.requested is not None:
            raise KeyboardInterrupt
        self.requested = signal.Signals(signum).name
        print(f"\n{self.requested}: finishing the update in flight, then saving a checkpoint "
              "(send it again to stop at once without saving)", file=sys.stderr, flush=True)


class TrainingCallback(BaseCallback):
    """Progress bar, periodic evaluation on the fixed seed set, checkpoints between updates.

    Checkpoints are taken at rollout starts, i.e. right after an update: every
    ``checkpoint_every`` steps (``step_N.zip`` and ``latest.zip``) and, in between,
    every ``checkpoint_seconds`` of wall-clock (``latest.zip``). ``schedule`` is a
    resumed run's saved evaluation and checkpoint schedule.
    """

    def __init__(self, run: Path, cfg: dict[str, Any], venv: Any = None,
                 schedule: dict[str, Any] | None = None, stop: GracefulStop | None = None) -> None:
        super().__init__()
        self.run, self.cfg, self.venv, self.stop = run, cfg, venv, stop
        self.schedule = schedule
        self.bar = None
        self.next_eval = self.next_ckpt = 0
        self.start = 0
        self.last_save = time.monotonic()
        self.eval_s = self.save_s = 0.0  # wall-clock spent evaluating and saving checkpoints

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self.start = start = self.model.num_timesteps
        self.bar = tqdm(total=self.cfg["timesteps"], initial=start, unit="step", dynamic_ncols=True,
                        disable=None)
        if self.schedule:
            self.next_eval, self.next_ckpt = self.schedule["next_eval"], self.schedule["next_ckpt"]
        else:
            self.next_eval = start + self.cfg["eval_every"]
            self.next_ckpt = start + self.cfg["checkpoint_every"]
        self.last_save = time.monotonic()

    def _on_rollout_start(self) -> None:
        # an update boundary: the previous update is complete and the next rollout not begun
        n = self.model.num_timesteps
        saved = None
        if n > self.start:
            if n >= self.next_ckpt:
                while self.next_ckpt <= n:
                    self.next_ckpt += self.cfg["checkpoint_every"]
                saved = self.checkpoint(step=True)
            elif self.seconds and time.monotonic() - self.last_save >= self.seconds:
                saved = self.checkpoint(step=False)
        if self.stop is not None and self.stop.requested:
            raise StopAtBoundary(saved or self.checkpoint(step=True))

    @property
    def seconds(self) -> float:
        return float(self.cfg.get("checkpoint_seconds", DEFAULT_CHECKPOINT_SECONDS) or 0.0)

    def checkpoint(self, step: bool) -> Path:
        state = None
        if self.venv is not None:
            state = training_state(self.model, self.venv,
                                   {"next_eval": self.next_eval, "next_ckpt": self.next_ckpt})
        began = time.perf_counter()
        path = save_checkpoint(self.model, self.run, state, step=step,
                               replay_buffer=bool(self.cfg.get("save_replay_buffer")))
        self.last_save = time.monotonic()
        self.save_s += time.perf_counter() - began
        return path

    def _on_step(self) -> bool:
        n = self.model.num_timesteps
        self.bar.update(n - self.bar.n)
        if n >= self.next_eval:
            began = time.perf_counter()
            metrics = evaluate_model(self.model, self.cfg, self.run)
            best = keep_best(self.model, self.run, metrics)
            self.bar.set_postfix({k: f"{v:.3g}" for k, v in list(metrics.items())[:3]})
            self.bar.write(f"step {n}: " + ", ".join(f"{k} {v:.4g}" for k, v in metrics.items())
                           + (" (best so far)" if best else ""))
            for k, v in metrics.items():
                self.logger.record(f"eval/{k}", v)
            self.next_eval += self.cfg["eval_every"]
            self.eval_s += time.perf_counter() - began
        return True

    def _on_training_end(self) -> None:
        self.close()

    def close(self) -> None:
        if self.bar is not None:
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
    with atomic_path(record) as tmp:
        tmp.write_text(json.dumps({"metric": key, "value": values[0], "metrics": list(metrics),
                                   "values": values, "timesteps": model.num_timesteps}))
    return True


def save_model(model: Any, path: Path, state: dict[str, Any] | None = None) -> None:
    """The SB3 checkpoint (with the resume ``state``) and, behind ``VecNormalize``, its
    observation statistics; each file written atomically, the statistics first."""
    norm = obs_normalizer(model)
    if norm is not None:
        norm.save(path)
    save_sb3_checkpoint(model, path, state)


def save_checkpoint(model: Any, run: Path, state: dict[str, Any] | None = None, step: bool = True,
                    replay_buffer: bool = False) -> Path:
    """Save ``checkpoints/step_N.zip`` and ``latest.zip`` (``step=False``: only ``latest.zip``).

    With ``replay_buffer`` (``--save-replay-buffer``) an off-policy model's buffer goes first,
    as arrays tagged with its step count, so a resume can tell whether the buffer belongs to
    the checkpoint it loads.
    """
    ckpt = run / "checkpoints"
    ckpt.mkdir(parents=True, exist_ok=True)
    if replay_buffer and getattr(model, "replay_buffer", None) is not None:
        tree, arrays = capture(model.replay_buffer, prefix="rb")
        with atomic_path(ckpt / REPLAY_BUFFER) as tmp:
            np.savez(tmp, state=np.array(json.dumps({"num_timesteps": int(model.num_timesteps),
                                                     "replay_buffer": tree})), **arrays)
    latest = ckpt / "latest.zip"
    if not step:
        save_model(model, latest, state)
        return latest
    path = ckpt / f"step_{model.num_timesteps}.zip"
    save_model(model, path, state)
    norm = ObsNormalizer.path_for(path)
    if norm.exists():
        atomic_copy(norm, ObsNormalizer.path_for(latest))
    atomic_copy(path, latest)
    return path


def evaluate_model(model: Any, cfg: dict[str, Any], run: Path | None = None) -> dict[str, float]:
    """The task's main metrics (mean over the fixed evaluation seeds); appended to eval.csv."""
    from ..evaluation.benchmark import evaluate, metric_values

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


def rollout_rows(model: Any) -> tuple[int, str] | None:
    """Timesteps per rollout (training stops only at a rollout's end) and how they arise;
    None where a rollout is counted in episodes."""
    if hasattr(model, "n_steps"):  # on-policy: n_steps per row
        return model.n_steps * model.n_envs, f"n_steps {model.n_steps} x {model.n_envs} rows"
    freq = getattr(model, "train_freq", None)
    if freq is not None and getattr(freq.unit, "value", "step") == "step":
        return freq.frequency * model.n_envs, f"train_freq {freq.frequency} x {model.n_envs} rows"
    return None


def announce_timesteps(model: Any, total: int) -> int | None:
    """Print (before training) how many timesteps the run will really train; returns it."""
    start = model.num_timesteps
    rollout = rollout_rows(model)
    if rollout is None:
        print(f"training to at least {total} timesteps (rollouts counted in episodes)", flush=True)
        return None
    size, why = rollout
    actual = start + math.ceil((total - start) / size) * size
    note = "" if actual == total else f", --timesteps {total} rounded up to whole rollouts of {size} ({why})"
    since = f" from step {start}" if start else ""
    print(f"training to {actual} timesteps{since}{note}", flush=True)
    return actual


def build_model(cfg: dict[str, Any], train_env: Any, tb: str | None) -> Any:
    """A fresh SB3 model; a hyperparameter SB3 refuses raises :class:`UsageError`."""
    try:
        return algo_class(cfg["algo"])(POLICY_NAMES[cfg["algo"]], train_env, seed=cfg["seed"], device="cpu",
                                       tensorboard_log=tb, verbose=0, **cfg["algo_kwargs"])
    except (AssertionError, TypeError, ValueError, KeyError) as exc:
        raise UsageError(f"--hp: {cfg['algo']} refused its hyperparameters ({type(exc).__name__}: "
                         f"{exc})") from None


def _warn(message: str) -> None:
    print(f"{program('train.py')}: warning: {message}", file=sys.stderr, flush=True)


def resume_model(cfg: dict[str, Any], run: Path, tb: str | None,
                 trust_pickles: bool = False) -> tuple[Any, Any, dict | None]:
    """Load the newest intact checkpoint of ``run``: (model, unwrapped venv, schedule).

    A damaged checkpoint (or one that cannot be loaded safely) is skipped with a warning;
    with no intact one :class:`UsageError` is raised. A checkpoint with a resume state
    brings back the envs mid-episode, the normaliser and the random states, so the run
    continues exactly; an older one restarts the envs (with a warning). Nothing in the run
    folder is unpickled unless ``trust_pickles`` (``--trust-pickles``, for older runs).
    """
    algo = algo_class(cfg["algo"])
    folder = run / "checkpoints"
    if folder.is_dir():
        remove_stale_temporaries(folder)
    passed_over: dict[Path, str] = {}  # skipped checkpoint -> why
    exclude: set[Path] = set()
    while True:
        try:
            choice = newest_intact(folder, exclude, trust_pickles)
        except NoIntactCheckpoint as exc:
            unloadable = "".join(f"; {p.name} does not load ({r})" for p, r in passed_over.items()
                                 if p in exclude)
            raise UsageError(f"--resume {run}: {exc}{unloadable}; nothing to resume (start the run "
                             "again without --resume)") from None
        passed_over.update(choice.skipped)
        state = choice.state
        restored = False
        try:
            def load(env: Any, **kw: Any) -> Any:
                return load_sb3(algo, POLICY_NAMES[cfg["algo"]], choice.path, cfg, env=env,
                                trust_pickles=trust_pickles, device="cpu", tensorboard_log=tb, **kw)

            if isinstance(state, dict) and state.get("format") == STATE_FORMAT:
                venv, train_env, restored = restored_env(cfg, state)
                model = load(train_env, force_reset=not restored)
                if restored:
                    for key, value in (restore(None, state["last"], state["arrays"]) or {}).items():
                        setattr(model, key, value)
                set_rng_state(restore(None, state["rng"], state["arrays"]))
            elif isinstance(state, dict):  # an older version's pickled state (trusted run)
                restored = state["env"] is not None
                venv = train_env = pickle.loads(state["env"]) if restored else make_vec_env(cfg)
                if state["vec_normalize"] is not None:
                    train_env = pickle.loads(state["vec_normalize"])
                    train_env.set_venv(venv)
                model = load(train_env, force_reset=not restored)
                set_rng_state(state["rng"])  # after load: building the policy drew from torch's
            else:
                venv, train_env = legacy_env(cfg, run, choice.path)
                model = load(train_env)
        except UnsafeCheckpoint as exc:
            exclude.add(choice.path)
            passed_over[choice.path] = f"{exc}; {TRUST_HINT}"
            continue
        except Exception as exc:  # noqa: BLE001 - any failure to load makes this checkpoint unusable
            exclude.add(choice.path)
            passed_over[choice.path] = f"{type(exc).__name__}: {exc}"
            continue
        break
    for path, reason in passed_over.items():
        _warn(f"skipped {path} ({reason})")
    if passed_over or choice.path.name != "latest.zip":
        _warn(f"resuming from {choice.path} (step {choice.timesteps})")
    if state == LEGACY_UNTRUSTED:
        _warn(f"{choice.path} holds its resume state as a pickle (written by an older train.py), which "
              "is not loaded: the environments restart and the random state is not restored "
              f"({TRUST_HINT})")
    elif state is None:
        _warn(f"{choice.path} has no resume state (written by an older train.py): the environments "
              "restart and the random state is not restored")
    elif not restored:
        _warn(f"{choice.path} could not store the environments: they restart")
    load_replay_buffer(model, folder, choice.timesteps, cfg, trust_pickles)
    trim_eval_log(run, choice.timesteps)
    return model, venv, state["schedule"] if isinstance(state, dict) else None


def restored_env(cfg: dict[str, Any], state: dict[str, Any]) -> tuple[Any, Any, bool]:
    """Fresh training envs from ``cfg`` with a checkpoint's saved state written into them:
    (venv, the env the model trains on, whether the envs continue mid-episode)."""
    venv = make_vec_env(cfg)
    restored = False
    if state["env"] is not None:
        try:
            restore(venv, state["env"], state["arrays"])
            restored = True
        except StateMismatch as exc:
            _warn(f"the saved environments do not fit this version ({exc}): they restart")
            venv = make_vec_env(cfg)
    train_env = venv
    if state["vec_normalize"] is not None:
        from stable_baselines3.common.vec_env import VecNormalize

        # every attribute but the venv is restored: the statistics, the flags and the running
        # discounted returns a reward-normalised run needs to continue exactly
        train_env = VecNormalize(venv, norm_obs=True, norm_reward=False)
        restore(train_env, state["vec_normalize"], state["arrays"])
    return venv, train_env, restored


def legacy_env(cfg: dict[str, Any], run: Path, path: Path) -> tuple[Any, Any]:
    """The envs for a checkpoint without a resume state (fresh envs, saved statistics)."""
    venv = make_vec_env(cfg)
    train_env = normalized_env(venv, cfg)
    if train_env is not venv:
        norm = ObsNormalizer.load(path)
        if norm is not None:
            train_env.obs_rms.mean, train_env.obs_rms.var = norm.mean.copy(), norm.var.copy()
            train_env.obs_rms.count = 1e6  # a resumed run continues from settled statistics
    return venv, train_env


def load_replay_buffer(model: Any, folder: Path, timesteps: int, cfg: dict[str, Any],
                       trust_pickles: bool = False) -> None:
    """An off-policy model's buffer, if the run saves it (``--save-replay-buffer``) and it was
    saved at the step the checkpoint was. An older version's pickled buffer
    (``replay_buffer.pkl``) is read only with ``trust_pickles``."""
    if not hasattr(model, "replay_buffer"):
        return
    path, legacy = folder / REPLAY_BUFFER, folder / "replay_buffer.pkl"
    if cfg.get("save_replay_buffer") and path.exists():
        try:
            with np.load(path, allow_pickle=False) as f:
                meta = json.loads(str(f["state"]))
                arrays = {k: f[k] for k in f.files if k != "state"}
            if meta["num_timesteps"] != timesteps:
                _warn(f"{path} was saved at step {meta['num_timesteps']}, the checkpoint at {timesteps}: "
                      "starting with an empty replay buffer")
                return
            restore(model.replay_buffer, meta["replay_buffer"], arrays)
        except (OSError, ValueError, KeyError, TypeError) as exc:  # a damaged buffer costs its transitions
            _warn(f"{path} is unreadable ({type(exc).__name__}: {exc}): starting with an empty replay buffer")
        return
    if not legacy.exists():
        return
    if not trust_pickles:
        _warn(f"{legacy} is a pickle (written by an older train.py) and is not loaded: starting with "
              f"an empty replay buffer ({TRUST_HINT})")
        return
    try:
        saved = pickle.loads(legacy.read_bytes())
    except Exception as exc:  # noqa: BLE001 - a damaged buffer only costs its transitions
        _warn(f"{legacy} is unreadable ({type(exc).__name__}): starting with an empty replay buffer")
        return
    if not isinstance(saved, dict):  # an older train.py saved the bare buffer
        model.load_replay_buffer(legacy)
        return
    if saved["num_timesteps"] != timesteps:
        _warn(f"{legacy} was saved at step {saved['num_timesteps']}, the checkpoint at {timesteps}: "
              "starting with an empty replay buffer")
        return
    model.replay_buffer = saved["replay_buffer"]
    model.replay_buffer.device = model.device


def trim_eval_log(run: Path, timesteps: int) -> None:
    """Drop eval.csv rows after the resumed step (they will be evaluated again) and any
    line a kill cut short."""
    path = run / "eval.csv"
    if not path.exists():
        return
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        return
    width = len(rows[0])
    kept = [rows[0]] + [r for r in rows[1:] if len(r) == width and _int_or_none(r[0]) is not None
                        and _int_or_none(r[0]) <= timesteps]
    if len(kept) != len(rows):
        with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
            csv.writer(f).writerows(kept)


def _int_or_none(text: str) -> int | None:
    try:
        return int(text)
    except ValueError:
        return None


def tensorboard_dir(run: Path) -> str | None:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        return None
    return str(run / "tb")


def train(cfg: dict[str, Any], run: Path, resume: bool = False, trust_pickles: bool = False) -> Any:
    """Train (or continue) the run described by ``cfg`` in folder ``run``.

    A new run builds its envs and model first and creates ``run`` only when both
    accepted the configuration, so a bad value leaves nothing behind.
    """
    import torch

    torch.set_num_threads(1)
    started = time.perf_counter()
    tb = tensorboard_dir(run)
    schedule = None
    if resume:
        model, venv, schedule = resume_model(cfg, run, tb, trust_pickles)
        if json.loads((run / "config.json").read_text()).get("timesteps") != cfg["timesteps"]:
            write_config(run, cfg)  # the new total, for the next resume
    else:
        venv = make_vec_env(cfg)
        train_env = normalized_env(venv, cfg)
        cfg["act_high"] = venv.public.act_high.tolist()  # the box the policy was trained in
        model = build_model(cfg, train_env, tb)
        run.mkdir(parents=True, exist_ok=True)
        write_config(run, cfg)
        if cfg["bc_episodes"] and not cfg["residual"]:
            loss = behaviour_cloning(model, venv, cfg["bc_episodes"], cfg["bc_epochs"], cfg["seed"])
            print(f"behaviour cloning: final MSE {loss:.4g}")
        seed_training_envs(venv, cfg["seed"])
        # step 0 (after any warm start): a run killed before its first timed checkpoint resumes
        save_checkpoint(model, run, training_state(model, venv, {
            "next_eval": cfg["eval_every"], "next_ckpt": cfg["checkpoint_every"]}), step=False,
            replay_buffer=bool(cfg.get("save_replay_buffer")))
    remaining = cfg["timesteps"] - model.num_timesteps
    if remaining <= 0:
        print(f"nothing to train: the checkpoint is at step {model.num_timesteps} >= --timesteps "
              f"{cfg['timesteps']}")
        return model
    announce_timesteps(model, cfg["timesteps"])
    first = model.num_timesteps
    with GracefulStop() as stop:
        callback = TrainingCallback(run, cfg, venv, schedule, stop)
        try:
            model.learn(total_timesteps=remaining, callback=callback, reset_num_timesteps=not resume,
                        tb_log_name="run")
            callback.checkpoint(step=True)
        except StopAtBoundary as done:
            callback.close()
            report_rate(model, venv, first, started, callback)
            print(f"\n{stop.requested}: saved {done.path} at step {model.num_timesteps}; "
                  f"continue with: python train.py --resume {run}", flush=True)
            return model
        except KeyboardInterrupt:
            callback.close()
            print(f"\nstopped at once: the update in flight is discarded, the newest checkpoint in "
                  f"{run / 'checkpoints'} is kept; continue with: python train.py --resume {run}",
                  flush=True)
            return model
    report_rate(model, venv, first, started, callback)
    return model


def agent_steps(venv: BatchedVecEnv, timesteps: int) -> int:
    """Agent-steps in ``timesteps`` SB3 timesteps: a row is one agent's step, except in ``team``
    mode, where a row is one env's step of all its agents."""
    return timesteps * (venv.n_agents if venv.mode == "team" else 1)


def report_rate(model: Any, venv: BatchedVecEnv, first: int, started: float,
                callback: TrainingCallback | None = None) -> float:
    """Print (and return) the run's end-to-end rate: the agent-steps trained in this call per
    second of its wall-clock (building or loading, the step-0 checkpoint, evaluations and
    checkpoints included), with the time the evaluations and checkpoints took."""
    wall = time.perf_counter() - started
    steps = agent_steps(venv, model.num_timesteps - first)
    rate = steps / max(wall, 1e-9)
    extra = "" if callback is None else (f"; evaluations {callback.eval_s:.1f} s, "
                                         f"checkpoints {callback.save_s:.1f} s")
    print(f"trained {steps} agent-steps in {wall:.1f} s: {rate:.4g} agent-steps/s end-to-end{extra}",
          flush=True)
    return rate


def write_config(run: Path, cfg: dict[str, Any]) -> None:
    with atomic_path(run / "config.json") as tmp:
        tmp.write_text(json.dumps(cfg, indent=2))


def make_parser() -> Parser:
    """train.py's flags, each with its help and default."""
    p = Parser(prog=program("train.py"), description=__doc__.split("\n\n")[0])
    p.add_argument("--task", choices=mrenvs.TASKS, help="the task to train on (required unless --resume)")
    p.add_argument("--algo", choices=("ppo", "sac", "recurrent_ppo"), default="ppo",
                   help="stable-baselines3 algorithm (recurrent_ppo: sb3-contrib's RecurrentPPO, an LSTM "
                        "policy, parameter-shared over the rows like PPO)")
    p.add_argument("--mode", choices=MODES, default="shared",
                   help="what one SB3 row is: shared (every env-agent pair), team (one env), ego (the "
                        "first agent; teammates run the expert), residual (shared rows correcting the "
                        "expert)")
    p.add_argument("--timesteps", type=positive_int, default=None,
                   help=f"total timesteps, rounded up to whole rollouts (default: {DEFAULT_TIMESTEPS}; "
                        "with --resume the run's saved total, or this new one)")
    p.add_argument("--seed", type=non_negative_int, default=0, help="seed of the model and the envs")
    p.add_argument("--num-envs", type=positive_int, default=None,
                   help="batched envs (default: the task's num_envs in agents/training/hyperparams.toml, "
                        "else its [batch] num_envs, 256)")
    p.add_argument("--out", default=None, help="run folder (default: runs/TASK_ALGO_MODE_sSEED)")
    p.add_argument("--resume", default=None, metavar="RUN",
                   help="continue the run in folder RUN from its newest intact checkpoint "
                        "(only --timesteps may be given with it; default: start a new run)")
    p.add_argument("--env", action="append", metavar="KEY=VALUE",
                   help="task configuration (repeatable; default: the task's benchmark configuration "
                        "and agents/training/hyperparams.toml)")
    p.add_argument("--hp", action="append", metavar="KEY=VALUE",
                   help="algorithm hyperparameter, the value in JSON (repeatable; default: "
                        "agents/training/hyperparams.toml)")
    p.add_argument("--eval-every", type=positive_int, default=DEFAULT_EVAL_EVERY,
                   help="timesteps between evaluations on the evaluation seeds (eval.csv, best.zip)")
    p.add_argument("--eval-episodes", type=positive_int, default=4, help="episodes per evaluation")
    p.add_argument("--eval-seed", type=non_negative_int, default=1000,
                   help="evaluation episode k uses seed EVAL_SEED + k")
    p.add_argument("--checkpoint-every", type=positive_int, default=DEFAULT_CHECKPOINT_EVERY,
                   help="timesteps between kept checkpoints checkpoints/step_N.zip")
    p.add_argument("--checkpoint-seconds", type=non_negative_float, default=DEFAULT_CHECKPOINT_SECONDS,
                   help="wall-clock seconds between checkpoints/latest.zip saves in between (0: off)")
    p.add_argument("--bc-episodes", type=non_negative_int, default=0,
                   help="behaviour-cloning warm start from this many expert episodes (0: none)")
    p.add_argument("--bc-epochs", type=positive_int, default=5, help="behaviour-cloning epochs")
    p.add_argument("--normalize-obs", action=argparse.BooleanOptionalAction, default=None,
                   help="train behind VecNormalize's observation normalisation (statistics saved with "
                        "every checkpoint, applied by the loaded policy; default: on unless the task's "
                        "hyperparams.toml section sets normalize_obs = false)")
    p.add_argument("--normalize-reward", action=argparse.BooleanOptionalAction, default=None,
                   help="scale the training rewards by VecNormalize's running return statistics "
                        "(training only; default: on unless the task's hyperparams.toml section sets "
                        "normalize_reward = false)")
    p.add_argument("--save-replay-buffer", action="store_true",
                   help="sac: save the replay buffer with every checkpoint (as arrays), so that --resume "
                        "continues with it (default: off; a resumed run refills an empty buffer)")
    p.add_argument("--trust-pickles", action="store_true",
                   help="with --resume: also load the pickles of a run written by an older train.py "
                        "(its resume state and replay buffer; loading a pickle can run code: use only "
                        "for runs you trust)")
    p.add_argument("--backend", choices=("sb3", "rllib"), default="sb3", help="training library")
    p.add_argument("--ray-address", default=None, help="rllib: an existing Ray cluster (HOST:PORT; "
                   "default: a local Ray instance)")
    p.add_argument("--ray-num-cpus", type=positive_int, default=None,
                   help="rllib: CPUs of a local Ray instance (default: all)")
    p.add_argument("--rllib-policies", choices=("shared", "group"), default="shared",
                   help="rllib: one shared policy, or one per agent group")
    p.add_argument("--rllib-env-runners", type=non_negative_int, default=0,
                   help="rllib: env-runner processes (0: sample in the driver)")
    return p


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The flags of ``argv``; a bad flag or combination exits with one line (status 2)."""
    p = make_parser()
    args = p.parse_args(argv)
    # the command as a user retypes it in the checkout: a run folder names no path of the
    # machine that trained it
    args.command_line = shlex.join(["python", "train.py", *(sys.argv[1:] if argv is None else argv)])
    if args.algo == "recurrent_ppo" and args.bc_episodes:
        p.error("--bc-episodes clones a memoryless policy (not for --algo recurrent_ppo)")
    if args.backend == "rllib" and args.algo != "ppo":
        p.error("the rllib backend trains PPO")
    if args.backend == "rllib" and (args.normalize_obs or args.normalize_reward):
        p.error("--normalize-obs and --normalize-reward wrap the stable-baselines3 VecEnv "
                "(use RLlib's own connectors)")
    if args.backend == "rllib" and args.mode != "shared":
        p.error("the rllib backend trains multi-agent policies (--mode shared)")
    if args.trust_pickles and args.resume is None:
        p.error("--trust-pickles loads an older run's pickles: it goes with --resume RUN")
    if args.resume is None and args.task is None:
        p.error("--task is required (or --resume RUN)")
    if args.resume is not None:
        given = sorted("--" + a.dest.replace("_", "-") for a in p._actions
                       if a.dest not in ("help", "resume", "timesteps", "trust_pickles")
                       and getattr(args, a.dest, None) != a.default)
        if given:
            p.error(f"--resume continues a run with its saved configuration; {', '.join(given)} "
                    "cannot be changed (only --timesteps can)")
    return args


def run_training(cfg: dict[str, Any], run: Path, resume: bool = False, trust_pickles: bool = False) -> Any:
    """Dispatch to the configured backend (stable-baselines3 or RLlib)."""
    if cfg.get("backend", "sb3") == "rllib":
        from .rllib_backend import train_rllib

        return train_rllib(cfg, run, resume)
    return train(cfg, run, resume, trust_pickles)


def read_run_config(run: Path) -> dict[str, Any]:
    """A run folder's ``config.json``; :class:`UsageError` when the folder is not a run."""
    if not run.is_dir():
        raise UsageError(f"--resume {run}: no such run folder")
    path = run / "config.json"
    if not path.is_file():
        raise UsageError(f"--resume {run}: not a train.py run folder (no config.json)")
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:  # not UTF-8 or not JSON
        raise UsageError(f"--resume {run}: config.json is unreadable ({exc})") from None


def main(argv: list[str] | None = None) -> None:
    """Train (or ``--resume``) one run from the command line (sweeps: :mod:`agents.training.cli`).

    Bad flags, keys, values and paths end the program with one line on stderr and exit
    status 2, before anything is written.
    """
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        if args.resume:
            run = Path(args.resume)
            cfg = read_run_config(run)
            if args.timesteps is not None:  # a new total (saved once the resume has loaded)
                cfg["timesteps"] = args.timesteps
            if cfg.get("backend", "sb3") == "rllib" and not (run / "checkpoints" / "rllib").exists():
                raise UsageError(f"--resume {run}: no RLlib checkpoint in {run / 'checkpoints'}")
            run_training(cfg, run, resume=True, trust_pickles=args.trust_pickles)
        else:
            cfg = build_config(args)
            run = Path(args.out or f"runs/{args.task}_{args.algo}_{args.mode}_s{args.seed}")
            run_training(cfg, run)
    except UsageError as exc:
        fail(str(exc), program("train.py"))
    print(f"run folder: {run}")


if __name__ == "__main__":
    main()
