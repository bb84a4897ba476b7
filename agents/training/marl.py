"""Train BenchMARL's MAPPO, IPPO or MASAC on an mrenvs task, for the zoo and the benchmark.

    python -m agents.training.marl train --task target_enclosing --algo mappo --seed 0 --minutes 10 \\
        --out runs/target_enclosing_mappo_shared_s0
    python -m agents.policies.zoo export runs/target_enclosing_mappo_shared_s0  # -> zoo/<task>/mappo_shared/
    python -m agents.evaluation.benchmark --tasks target_enclosing \\
        --policies expert,zoo:target_enclosing/mappo_shared

A run is a BenchMARL ``Experiment`` (its own ``MappoConfig`` / ``IppoConfig`` / ``MasacConfig``,
``MlpConfig`` and ``ExperimentConfig``, each from its YAML, then overridden) on the task's
native batched TorchRL env (:mod:`mrenvs.integrations.benchmarl`, the task file's
configuration: the benchmark's). It stops after ``--minutes`` of wall-clock (default 10, the
budget of the MARL rows; the last iteration is not started when the longest iteration so far
and an evaluation would not fit) or ``--frames`` frames, whichever comes first; SIGINT or
SIGTERM stop it the same way at the next iteration's end. A run whose actor weights turn NaN
or inf (an update diverged; BenchMARL's MAPPO does this at times, its issue #144) stops at that
iteration's end: ``stopped_by`` "diverged" and ``diverged_at_frames`` in ``latest.json``, the
best actor from before kept. Torch runs with one thread.

Normalisation (on by default; ``--no-normalize-obs``, ``--no-normalize-reward``): the task's
BenchMARL transforms (:func:`mrenvs.integrations.torchrl.normalization_transforms`) normalise the
agents' observations and the critic's ``state`` by running mean and variance
(:class:`~mrenvs.integrations.torchrl.RunningObservationNorm`, per agent and value, every frame
weighing the same as in SB3's ``VecNormalize``), and multiply the rewards by one factor, 1 / the
standard deviation of the discounted return measured on random-action probe episodes before
training (:func:`probe_reward_scale`; a factor, never a shift, so ending an episode early is worth
what it was). The actor's observation statistics at each evaluation are saved beside it
(``best.obs_norm.npz``, ``latest.obs_norm.npz``: plain arrays) and travel with it into the zoo.

Seeds: the experiment's seed ``s`` seeds torch as BenchMARL does; the envs start from
:func:`mrenvs.core.seeding.training_seed` of ``s`` (``config.json``'s ``env_seed``), so no
training episode starts where a benchmark or evaluation episode does.

Evaluation is the project's, not BenchMARL's: every ``--eval-every`` frames (and once at the
end) the actor is rebuilt as the benchmark's batched policy (:mod:`agents.policies.marl_policy`) and
run on train.py's evaluation seeds (1000-1003, the training configuration), the task's main
metrics appended to ``eval.csv`` (train.py's columns: ``timesteps, unix_time, <metrics>``);
the best actor so far (main metrics compared in order, as train.py's ``best.zip``) is kept.

Counts: a BenchMARL frame is one step of one env, all its agents together; ``timesteps``
(``eval.csv``, ``config.json``'s ``timesteps`` and the zoo's steps) are agent-steps, frames x
agents, the unit in which train.py's shared PPO counts its rows, so both sit on one axis.

The run folder::

    config.json              the configuration (task, algorithm and experiment settings, command)
    eval.csv                 the evaluation curve
    checkpoints/best.pt      the best actor's weights (agents.policies.marl_policy's nn.Sequential state dict)
    checkpoints/best.obs_norm.npz  the observation statistics it acts behind (loc, scale per agent)
    checkpoints/best.json    its step and metrics
    checkpoints/latest.pt    the actor at the end; latest.json: frames, wall-clock, why it stopped
    benchmarl/               BenchMARL's experiment folder (its csv logs of collection and training)

Settings for the 10-minute CPU budget (BenchMARL's defaults are tuned for GPUs and hours;
measured on the 2-core reference machine, target_enclosing, one torch thread):

* on-policy (MAPPO, IPPO): BenchMARL's own batch settings at train.py's batch (256 envs, 64
  steps each): ``on_policy_n_envs_per_worker`` 10 -> 256 and ``on_policy_collected_frames_per_batch``
  6000 -> 16,384, so each step's fixed cost (TorchRL's collector, the tensordict bookkeeping) is
  paid for 256 envs (the batched env collected 6,954 frames/s at 60 envs against 1,963 at 10);
  ``on_policy_n_minibatch_iters`` (passes over each batch) 45 -> 10 and ``on_policy_minibatch_size``
  400 -> 2048 frames: BenchMARL's 45 passes of 15 minibatches made 675 optimizer steps per
  6000-frame batch, 34 s of training per 1.2 s of collection (163 frames/s); 10 passes of 8
  minibatches keep the optimizer's share small, and 10 passes are within the 5-15 of the MAPPO
  paper (Yu et al. 2022, "The Surprising Effectiveness of PPO in Cooperative Multi-Agent
  Games", NeurIPS); ``python -m benchmarks.training_throughput`` measures the rate;
* off-policy ``off_policy_n_envs_per_worker`` 10 -> 20;
* ``lr`` 5e-5 -> 3e-4, train.py's PPO and SAC rate (chosen, not compared with 5e-5: a 10-minute
  run has only ~190 iterations of 60 optimizer steps);
* MLP ``num_cells`` [256, 256] -> [64, 64] (actor and critic), the size of the SB3 rows' networks:
  on one thread the 256-wide layers halve the frames/s (687 vs 1,533 in a two-iteration probe);
* off-policy (MASAC): 1000 frames per batch, 100 optimizer steps of 256 per batch (BenchMARL:
  6000 frames, 1000 steps of 128, 1M-frame memory), a 300k-frame memory: ~250 frames/s, the
  optimizer steps taking 90 % of the time (not tuned for learning yet).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import signal
import sys
import threading
import time
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

import mrenvs
from mrenvs.core.seeding import REWARD_PROBE, training_seed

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
from ..policies.checkpoints import atomic_path
from ..policies.marl_policy import MarlObsNorm, actor_state_dict, model_record, policy_from_state

try:  # the training needs BenchMARL; without it the module still imports (its CLI then says so)
    from benchmarl.experiment.callback import Callback as _Callback
except ImportError:  # pragma: no cover - depends on the installed extras
    _Callback = object

ALGOS = ("mappo", "ippo", "masac")
ON_POLICY = ("mappo", "ippo")
#: train.py's evaluation seeds and episodes (its --eval-seed and --eval-episodes defaults)
EVAL_SEED, EVAL_EPISODES = 1000, 4
DEFAULT_MINUTES = 10.0
#: frames between evaluations: ten 16,384-frame on-policy iterations; MASAC (~250 frames/s):
#: fifteen 1000-frame iterations, ~15 in 10 minutes
DEFAULT_EVAL_EVERY = {"mappo": 163_840, "ippo": 163_840, "masac": 15_000}
#: BenchMARL ExperimentConfig overrides for the 10-minute CPU budget (module docs: why)
ON_POLICY_SETTINGS = {"on_policy_collected_frames_per_batch": 16_384, "on_policy_n_envs_per_worker": 256,
                      "on_policy_n_minibatch_iters": 10, "on_policy_minibatch_size": 2048, "lr": 3e-4}
OFF_POLICY_SETTINGS = {"off_policy_collected_frames_per_batch": 1000, "off_policy_n_envs_per_worker": 20,
                       "off_policy_n_optimizer_steps": 100, "off_policy_train_batch_size": 256,
                       "off_policy_memory_size": 300_000, "lr": 3e-4}
MODEL_SETTINGS = {"num_cells": [64, 64]}
#: ExperimentConfig settings every run has: CPU, no BenchMARL evaluation, checkpoints or
#: rendering, and only the csv logger (it writes inside the run folder; wandb would go online)
FIXED_SETTINGS = {"sampling_device": "cpu", "train_device": "cpu", "buffer_device": "cpu",
                  "share_policy_params": True, "evaluation": False, "render": False,
                  "loggers": ["csv"], "create_json": False, "checkpoint_interval": 0,
                  "checkpoint_at_end": False, "restore_file": None, "max_n_iters": None}
#: fields --hp leaves alone: those above, the ones agents.training.marl sets per run, classes (not JSON), and
#: BenchMARL's own evaluation, checkpointing and wandb (all off here)
NOT_SETTABLE = frozenset(FIXED_SETTINGS) | {
    "max_n_frames", "save_folder", "activation_class", "layer_class", "norm_class", "norm_kwargs",
    "activation_kwargs", "evaluation_interval", "evaluation_static", "evaluation_deterministic_actions",
    "evaluation_episodes", "project_name", "wandb_extra_kwargs", "keep_checkpoints_num",
    "exclude_buffer_from_checkpoint", "restore_map_location"}
_NO_CAP = 10**12  # BenchMARL's frame limit when only the wall-clock stops a run
#: the reward-scale probe (probe_reward_scale): 200 steps of 16 envs, 1.6-2.6 s per task measured
PROBE_STEPS, PROBE_ENVS = 200, 16


class _BudgetSpent(KeyboardInterrupt):
    """Ends ``Experiment.run`` between iterations. BenchMARL closes the experiment (collector,
    loggers) on any exception and re-raises it; a ``KeyboardInterrupt`` is the one it reports
    as "closed gracefully" rather than "failed", which a budget stop is."""


def package_versions() -> dict[str, str]:
    """The versions of the packages a run depends on (config.json's ``versions``)."""
    out = {"python": sys.version.split()[0]}
    for pkg in ("mrenvs", "numpy", "torch", "torchrl", "tensordict", "benchmarl"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def _benchmarl() -> Any:
    try:
        from mrenvs.integrations import benchmarl as integration
    except ImportError as exc:
        raise UsageError(f"agents.training.marl needs BenchMARL and the marl extra: {exc}") from None
    return integration


def _algorithm_config_class(algo: str) -> Any:
    from benchmarl.algorithms import IppoConfig, MappoConfig, MasacConfig

    return {"mappo": MappoConfig, "ippo": IppoConfig, "masac": MasacConfig}[algo]


def _key_values(flag: str, items: list[str] | None) -> list[tuple[str, Any]]:
    """``KEY=VALUE`` items, the value JSON where it parses (numbers, lists, true/false/null), else
    the string."""
    out = []
    for key, value in key_values(flag, items):
        try:
            out.append((key, json.loads(value)))
        except json.JSONDecodeError:
            out.append((key, value))
    return out


def _fields(config: Any) -> dict[str, Any]:
    return {f.name: getattr(config, f.name) for f in dataclasses.fields(config)}


def _jsonable(value: Any) -> Any:
    if isinstance(value, type):
        return value.__name__
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    return value


def build_configs(args: argparse.Namespace) -> tuple[dict[str, Any], Any, Any, Any, Any]:
    """The run's record (``config.json``) and BenchMARL's task, algorithm, model and experiment
    configurations: each from its YAML, then this module's settings, then ``--env`` / ``--hp``.

    Raises :class:`UsageError` for an unknown ``--hp`` key or a bad ``--env`` key or value.
    """
    integration = _benchmarl()
    from benchmarl.experiment import ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    from mrenvs.core.config import ConfigError

    env_cfg = integration.read_task_yaml(integration.task_yaml(args.task))
    env_cfg.update(_key_values("--env", args.env))
    try:
        task = integration.MrenvsTask[args.task.upper()].get_task(config=dict(env_cfg))
    except (ConfigError, TypeError, ValueError) as exc:
        raise UsageError(f"--env: {exc}") from None
    algorithm = _algorithm_config_class(args.algo).get_from_yaml()
    experiment = ExperimentConfig.get_from_yaml()
    model = MlpConfig.get_from_yaml()
    on_policy = args.algo in ON_POLICY
    budget = ON_POLICY_SETTINGS if on_policy else OFF_POLICY_SETTINGS
    for key, value in {**budget, **FIXED_SETTINGS}.items():
        setattr(experiment, key, value)
    for key, value in MODEL_SETTINGS.items():
        setattr(model, key, value)
    targets = {"algorithm": algorithm, "experiment": experiment, "model": model}
    for key, value in _key_values("--hp", args.hp):
        owners = [name for name, c in targets.items() if key in _fields(c)]
        if not owners or key in NOT_SETTABLE:
            known = sorted(k for c in targets.values() for k in _fields(c) if k not in NOT_SETTABLE)
            raise UsageError(f"--hp {key}: not a setting of {args.algo}, the experiment or the MLP "
                             f"(or fixed by agents.training.marl); known: {', '.join(known)}")
        check_value_kind(key, getattr(targets[owners[0]], key), value)
        setattr(targets[owners[0]], key, value)
    task.normalize_observations = bool(args.normalize_obs)
    if args.normalize_reward:
        task.reward_scale = probe_reward_scale(args.task, env_cfg, args.seed, float(experiment.gamma))
    frames_per_batch = experiment.collected_frames_per_batch(on_policy)
    probe = task.get_env_fun(num_envs=1, continuous_actions=True, seed=0, device="cpu")()
    if set(probe.group_map) != {"agents"}:
        raise UsageError(f"--env: agents.training.marl trains one group of agents, this configuration has "
                         f"{sorted(probe.group_map)}")
    n_agents = probe.n_agents
    frames = args.frames
    if getattr(args, "agent_steps", None) is not None:  # each frame is n_agents agent-steps
        frames = -(-args.agent_steps // n_agents)
    cap = frames if frames is not None else _NO_CAP
    experiment.max_n_frames = -(-cap // frames_per_batch) * frames_per_batch  # whole iterations
    experiment.evaluation_episodes = EVAL_EPISODES  # BenchMARL's idle test env: keep it small
    record_model = model_record(model)
    cfg = {
        "task": args.task, "algo": args.algo, "mode": "shared", "residual": False, "residual_scale": None,
        "backend": "benchmarl", "seed": args.seed, "minutes": args.minutes, "frames": frames,
        "timesteps": None if frames is None else experiment.max_n_frames * n_agents,
        "timesteps_unit": "agent-steps (frames x n_agents, as train.py's shared rows)",
        "n_agents": n_agents, "num_envs": experiment.n_envs_per_worker(on_policy),
        "frames_per_batch": frames_per_batch, "env": env_cfg, "act_high": probe.sim.task.act_high.tolist(),
        "algo_kwargs": _jsonable(_fields(algorithm)), "model": record_model,
        "experiment": _jsonable({k: v for k, v in _fields(experiment).items() if k != "save_folder"}),
        "eval_every": args.eval_every or DEFAULT_EVAL_EVERY[args.algo], "eval_episodes": EVAL_EPISODES,
        "eval_seed": EVAL_SEED,
        "env_seed": training_seed(args.seed),
        "normalization": {
            "observations": task.normalize_observations, "reward_scale": task.reward_scale,
            "how": "observations and state: running mean and variance per agent and value "
                   "(mrenvs.integrations.torchrl.RunningObservationNorm), saved with each actor; rewards: "
                   "multiplied by reward_scale, 1 / the standard deviation of the discounted return "
                   f"over {PROBE_STEPS} steps of {PROBE_ENVS} envs under uniform random actions"},
        "command": " ".join(["python -m agents.training.marl", *sys.argv[1:]]) if args.command_line is None
        else args.command_line, "versions": package_versions(),
    }
    return cfg, task, algorithm, model, experiment


class _Stop:
    """SIGINT/SIGTERM -> stop at the next iteration's end (the main thread only)."""

    def __init__(self) -> None:
        self.requested: str | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> _Stop:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: Any) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def _handle(self, signum: int, frame: Any) -> None:
        if self.requested is not None:
            raise KeyboardInterrupt
        self.requested = signal.Signals(signum).name
        print(f"\n{self.requested}: stopping after this iteration (send it again to stop at once)",
              file=sys.stderr, flush=True)


def probe_reward_scale(task: str, config: dict[str, Any], seed: int, gamma: float,
                       steps: int | None = None, num_envs: int | None = None) -> float | None:
    """The factor that brings the task's returns to unit scale: 1 / the standard deviation of the
    discounted return ``G <- gamma * G + r`` (reset at each episode's end; the statistic SB3's
    ``VecNormalize`` divides rewards by) over ``steps`` steps of ``num_envs`` envs under uniform
    random actions, every agent's return counted, the episodes from the run's probe stream
    (:data:`mrenvs.core.seeding.REWARD_PROBE`). ``None`` where that deviation is 0 or not finite.
    """
    import torch

    from mrenvs.integrations.torchrl import AGENTS_GROUP, MultiRobotEnv

    steps, num_envs = steps or PROBE_STEPS, num_envs or PROBE_ENVS
    probe_seed = training_seed(seed, REWARD_PROBE)
    env = MultiRobotEnv(task, num_envs=num_envs, seed=probe_seed, **config)
    gen = torch.Generator().manual_seed(probe_seed)
    shape = env.full_action_spec[AGENTS_GROUP, "action"].shape
    td = env.reset()
    ret = torch.zeros(shape[:-1], dtype=torch.float64)
    returns = []
    for _ in range(steps):
        td[AGENTS_GROUP, "action"] = torch.rand(shape, generator=gen) * 2 - 1
        td, after = env.step_and_maybe_reset(td)
        ret = gamma * ret + td["next", AGENTS_GROUP, "reward"][..., 0].double()
        returns.append(ret.clone())
        ret[td["next", "done"][:, 0]] = 0.0
        td = after
    std = float(torch.stack(returns).std())
    return 1.0 / std if np.isfinite(std) and std > 0 else None


def observation_statistics(experiment: Any) -> MarlObsNorm | None:
    """The current observation statistics of the experiment's collection env (what the actor's
    next observations are normalised with); None where it normalises nothing."""
    from mrenvs.integrations.torchrl import AGENTS_GROUP, observation_norm

    collector = getattr(experiment, "collector", None)
    env = getattr(collector, "env", None) or getattr(experiment, "rollout_env", None)
    norm = observation_norm(env)
    if norm is None:
        return None
    loc, scale = norm.loc_scale()[(AGENTS_GROUP, "observation")]
    return MarlObsNorm(loc, scale)


def evaluate_actor(state: dict[str, Any], cfg: dict[str, Any], obs_norm: MarlObsNorm | None = None
                   ) -> dict[str, float]:
    """The task's main metrics (mean over the evaluation seeds) of the actor ``state`` behind the
    observation statistics ``obs_norm``, run by the benchmark's own evaluation as the policy the
    zoo would load."""
    from ..evaluation.benchmark import evaluate, metric_values

    seeds = [cfg["eval_seed"] + k for k in range(cfg["eval_episodes"])]
    res = evaluate(cfg["task"], lambda public, n: policy_from_state(state, cfg, public, n, "marl", obs_norm),
                   seeds, config=cfg["env"])
    return {k: float(np.nanmean(metric_values(res, k))) for k in mrenvs.task_entry(cfg["task"]).main_metrics}


def _save_actor(state: dict[str, Any], path: Path, record: dict[str, Any],
                obs_norm: MarlObsNorm | None = None) -> None:
    import torch

    path.parent.mkdir(parents=True, exist_ok=True)
    if obs_norm is not None:  # the statistics first: a kill leaves no actor without its own
        obs_norm.save(path)
    with atomic_path(path) as tmp:
        torch.save(state, tmp)
    with atomic_path(path.with_suffix(".json")) as tmp:
        tmp.write_text(json.dumps(record, indent=2))


def actor_is_finite(state: dict[str, Any]) -> bool:
    """Whether every weight of the actor ``state`` (a state dict of tensors) is finite."""
    import torch

    return all(bool(torch.isfinite(v).all()) for v in state.values())


def _better(values: list[float], best: list[float] | None) -> bool:
    """train.py's rule for best.zip: lower is better, the main metrics compared in order, NaN worst."""
    return np.isfinite(values[0]) and (best is None or values < best)


class _Control(_Callback):
    """Evaluates, keeps the best actor and stops the experiment between iterations (a BenchMARL
    callback; module-level, as BenchMARL pickles its callbacks into the experiment folder)."""

    def __init__(self, run: Path, cfg: dict[str, Any], started: float, stop: _Stop) -> None:
        super().__init__()
        self.run, self.cfg, self.started, self.stop = run, cfg, started, stop
        self.next_eval = cfg["eval_every"]
        self.best: list[float] | None = None
        self.longest_iteration = self.last_eval_s = 0.0
        self.mark = started
        self.stopped_by: str | None = None
        self.evaluated_at = -1
        self.diverged_at: int | None = None
        #: the collection env's observation statistics at the last iteration's end (the
        #: collector, and its env, are gone once the experiment closes)
        self.obs_norm: MarlObsNorm | None = None

    def __getstate__(self) -> dict[str, Any]:
        # the experiment and the signal handlers are the process's, not the record's
        return {k: v for k, v in self.__dict__.items() if k not in ("experiment", "stop")}

    def evaluate(self, frames: int) -> None:
        """Evaluate the current actor, append to eval.csv, keep it when it is the best so far."""
        cfg, run = self.cfg, self.run
        t0 = time.perf_counter()
        state = actor_state_dict(self.experiment)
        obs_norm = self.obs_norm
        metrics = evaluate_actor(state, cfg, obs_norm)
        self.last_eval_s = time.perf_counter() - t0
        self.evaluated_at = frames
        steps = frames * cfg["n_agents"]
        path = run / "eval.csv"
        new = not path.exists()
        with open(path, "a", newline="") as f:
            w = csv.writer(f)
            if new:
                w.writerow(["timesteps", "unix_time", *metrics])
            w.writerow([steps, round(time.time(), 1), *metrics.values()])
        values = [v if np.isfinite(v) else np.inf for v in metrics.values()]
        best = _better(values, self.best)
        if best:
            self.best = values
            _save_actor(state, run / "checkpoints" / "best.pt",
                        {"metric": next(iter(metrics)), "value": values[0], "metrics": list(metrics),
                         "values": values, "timesteps": steps, "frames": frames}, obs_norm)
        print(f"frames {frames} ({time.time() - self.started:.0f} s, evaluated in {self.last_eval_s:.1f} s): "
              + ", ".join(f"{k} {v:.4g}" for k, v in metrics.items()) + (" (best so far)" if best else ""),
              flush=True)

    def on_train_end(self, training_td: Any, group: str) -> None:
        if group != list(self.experiment.train_group_map)[-1]:
            return  # the iteration's training is complete only after the last group
        cfg = self.cfg
        self.longest_iteration = max(self.longest_iteration, time.time() - self.mark)
        frames = int(self.experiment.total_frames)
        self.obs_norm = observation_statistics(self.experiment)
        if cfg["normalization"]["observations"] and self.obs_norm is None:
            raise RuntimeError("the collection env has no observation normaliser, though the run normalises")
        if not actor_is_finite(actor_state_dict(self.experiment)):
            # the update made the actor's weights NaN or inf: every later iteration would collect
            # with NaN actions (which the env refuses) and learn nothing, so the run ends here,
            # its best checkpoint (from before) kept
            self.stopped_by, self.diverged_at = "diverged", frames
            print(f"frames {frames}: the actor's weights are not finite (the update diverged); "
                  "stopping, the best checkpoint kept", flush=True)
            raise _BudgetSpent
        if frames >= self.next_eval:
            self.evaluate(frames)
            while self.next_eval <= frames:
                self.next_eval += cfg["eval_every"]
        # the next iteration and a closing evaluation must fit in the budget
        spent = time.time() - self.started
        if cfg["frames"] is not None and frames >= cfg["frames"]:
            self.stopped_by = "frames"
        elif spent + self.longest_iteration + self.last_eval_s > 60.0 * cfg["minutes"]:
            self.stopped_by = "minutes"
        elif self.stop.requested:
            self.stopped_by = self.stop.requested
        if self.stopped_by is not None:
            if self.evaluated_at != frames:
                self.evaluate(frames)
            if self.stopped_by != "frames":  # at the frame limit BenchMARL's loop ends by itself
                raise _BudgetSpent
        self.mark = time.time()


def train(cfg: dict[str, Any], task: Any, algorithm: Any, model: Any, experiment_config: Any,
          run: Path) -> dict[str, Any]:
    """Run the experiment in ``run`` (created here); returns ``checkpoints/latest.json``'s record."""
    import torch
    from benchmarl.experiment import Experiment

    torch.set_num_threads(1)
    started = time.time()
    run.mkdir(parents=True, exist_ok=True)
    (run / "benchmarl").mkdir(exist_ok=True)
    experiment_config.save_folder = str((run / "benchmarl").resolve())
    with atomic_path(run / "config.json") as tmp:
        tmp.write_text(json.dumps(cfg, indent=2))
    with _Stop() as stop:
        control = _Control(run, cfg, started, stop)
        experiment = Experiment(task=task, algorithm_config=algorithm, model_config=model,
                                critic_model_config=model, seed=cfg["seed"], config=experiment_config,
                                callbacks=[control])
        try:
            experiment.run()
        except _BudgetSpent:
            pass
    ended = time.time()
    frames = int(experiment.total_frames)
    record = {"frames": frames, "timesteps": frames * cfg["n_agents"],
              "iterations": experiment.n_iters_performed,
              "stopped_by": control.stopped_by or "frames", "diverged_at_frames": control.diverged_at,
              "started_unix": round(started, 1),
              "ended_unix": round(ended, 1), "wall_s": round(ended - started, 1),
              "frames_per_s": round(frames / max(ended - started, 1e-9), 1)}
    _save_actor(actor_state_dict(experiment), run / "checkpoints" / "latest.pt", record, control.obs_norm)
    print(f"{frames} frames ({record['timesteps']} agent-steps) in {record['wall_s']:.0f} s, "
          f"{record['frames_per_s']:.0f} frames/s ({record['frames_per_s'] * cfg['n_agents']:.4g} "
          f"agent-steps/s end-to-end), stopped by {record['stopped_by']}", flush=True)
    return record


def make_parser() -> Parser:
    """``python -m agents.training.marl train``'s flags, each with its help and default."""
    p = Parser(prog=program("python -m agents.training.marl"), description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)  # one-line errors too
    t = sub.add_parser("train", help="train one BenchMARL run")
    t.add_argument("--task", required=True, choices=mrenvs.TASKS, help="the task (required)")
    t.add_argument("--algo", required=True, choices=ALGOS, help="BenchMARL algorithm (required)")
    t.add_argument("--seed", type=non_negative_int, default=0,
                   help="the experiment's seed (BenchMARL's and the envs')")
    t.add_argument("--minutes", type=non_negative_float, default=DEFAULT_MINUTES,
                   help="wall-clock budget in minutes, setup and evaluations included")
    t.add_argument("--frames", type=positive_int, default=None,
                   help="frame budget (env steps of the batch; rounded up to whole iterations; "
                        "default: none, the wall-clock stops the run)")
    t.add_argument("--agent-steps", type=positive_int, default=None,
                   help="budget in agent-steps, as train.py's --timesteps counts them: frames x the "
                        "task's agents (instead of --frames)")
    t.add_argument("--eval-every", type=positive_int, default=None,
                   help="frames between evaluations on the evaluation seeds 1000-1003 (eval.csv, best.pt; "
                        f"default: {', '.join(f'{a} {n:,}' for a, n in DEFAULT_EVAL_EVERY.items())})")
    t.add_argument("--out", required=True, help="run folder (required)")
    t.add_argument("--env", action="append", metavar="KEY=VALUE",
                   help="task configuration (repeatable; default: the task's BenchMARL task file, its "
                        "benchmark configuration)")
    t.add_argument("--hp", action="append", metavar="KEY=VALUE",
                   help="a field of the algorithm's, the ExperimentConfig's or the MlpConfig's BenchMARL "
                        "configuration, the value in JSON (repeatable; default: agents.training.marl's "
                        "settings)")
    t.add_argument("--normalize-obs", action=argparse.BooleanOptionalAction, default=True,
                   help="normalise the observations and the critic's state by running statistics "
                        "(saved with every actor, applied by the loaded policy; default: on)")
    t.add_argument("--normalize-reward", action=argparse.BooleanOptionalAction, default=True,
                   help="scale the rewards to unit return scale, measured on random-action probe "
                        "episodes before training (default: on)")
    t.set_defaults(command_line=None)
    return p


def main(argv: list[str] | None = None) -> None:
    """``train`` one run from the command line; a bad flag, key or value ends it with one line on
    stderr and exit status 2 before anything is written."""
    p = make_parser()
    args = p.parse_args(argv)
    if argv is not None:
        args.command_line = " ".join(["python -m agents.training.marl", *argv])
    if args.minutes <= 0:
        p.error("--minutes must be > 0")
    if args.frames is not None and args.agent_steps is not None:
        p.error("--frames and --agent-steps set the same budget: give one")
    run = Path(args.out)
    if run.exists() and (run / "config.json").exists():
        p.error(f"--out {run}: holds a run already (remove it first)")
    try:
        cfg, task, algorithm, model, experiment = build_configs(args)
    except UsageError as exc:
        fail(str(exc), p.prog)
    train(cfg, task, algorithm, model, experiment, run)
    print(f"run folder: {run}")


if __name__ == "__main__":
    main()
