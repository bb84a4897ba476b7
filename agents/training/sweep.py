"""Ray Tune sweeps over tasks, seeds and hyperparameters, for either training backend.

    python train.py sweep --config sweeps/NAME.yaml [--ray-address HEAD:6379]

The YAML file (see ``sweeps/example.yaml``)::

    backend: sb3              # or rllib
    algo: ppo
    mode: shared
    tasks: [target_enclosing]
    seeds: [0, 1]
    timesteps: 1000000       # default: 1M, ten rollouts of the batched default
    num_envs: 256             # default: train.py's batched default
    env: {max_cycles: 300}    # task configuration shared by every trial
    grid:                     # every combination is a trial
      learning_rate: [3.0e-4, 1.0e-3]
      env.dt: [0.05]          # "env.KEY" varies the task configuration
    eval_episodes: 4
    cpus_per_trial: 1
    out: runs/sweeps/NAME

Each trial trains with ``train.py``'s own code, then evaluates on the fixed seed set
with the benchmark's code. The results are collected into the benchmark's table
format (``sweep.md`` and ``sweep.csv`` under ``out``): one row per trial, with its
status; a trial that raised is listed as ``failed`` with its error, not dropped.
Tune's scheduler does the work (no scheduler of our own); on a cluster the trials
spread over its nodes.
"""

from __future__ import annotations

import csv
import itertools
import traceback
from pathlib import Path
from typing import Any

import numpy as np

import mrenvs

from ..argparsing import Parser, program

DEFAULTS: dict[str, Any] = {
    "backend": "sb3", "algo": "ppo", "mode": "shared", "seeds": [0], "timesteps": 1_000_000,
    "num_envs": 256, "env": {}, "grid": {}, "eval_episodes": 4, "eval_seed": 1000,
    "cpus_per_trial": 1, "out": "runs/sweep",
}


def read_mapping(path: Path, kind: str) -> dict[str, Any]:
    """The YAML mapping in ``path`` (a ``kind`` file: sweep, tuning); ``ValueError`` naming the
    file for a missing file, invalid YAML or anything but a mapping."""
    import yaml

    if not path.is_file():
        raise ValueError(f"{path}: no such {kind} file")
    try:
        loaded = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not valid YAML ({' '.join(str(exc).split())})") from None
    if not isinstance(loaded, dict):
        raise ValueError(f"{path}: expected a mapping of {kind} keys, got {type(loaded).__name__}")
    return loaded


def load_sweep(path: str | Path) -> dict[str, Any]:
    """The sweep file merged over :data:`DEFAULTS`; ``ValueError`` naming the file and the
    problem for a missing or unparsable file, an unknown key or an unknown task."""
    path = Path(path)
    spec = {**DEFAULTS, **read_mapping(path, "sweep")}
    unknown = sorted(set(spec) - set(DEFAULTS) - {"tasks", "ray_address", "num_cpus"})
    if unknown:
        raise ValueError(f"{path}: unknown sweep keys {unknown} (known: {sorted(DEFAULTS) + ['tasks']})")
    if not spec.get("tasks") or not isinstance(spec["tasks"], list):
        raise ValueError(f"{path}: 'tasks' must list at least one task")
    for task in spec["tasks"]:
        if task not in mrenvs.TASKS:
            raise ValueError(f"{path}: tasks: unknown task {task!r}; tasks are {list(mrenvs.TASKS)}")
    return spec


def check_sweep(spec: dict[str, Any], path: str | Path = "sweep") -> None:
    """Refuse, before any trial starts, what would make every trial fail: a bad top-level
    value, a grid key that is neither a hyperparameter nor ``env.KEY`` of the tasks'
    configuration, a shared ``env`` the tasks refuse. A grid *value* a trial refuses is
    that trial's failure (listed as ``failed``), as :func:`run_sweep` documents."""
    import dataclasses
    import tomllib

    from .train import HYPERPARAMS, MODES, UsageError, algo_hyperparameters, make_vec_env

    def need(ok: bool, message: str) -> None:
        if not ok:
            raise ValueError(f"{path}: {message}")

    def is_int(v: Any) -> bool:
        return isinstance(v, int) and not isinstance(v, bool)

    need(spec["backend"] in ("sb3", "rllib"), f"backend must be sb3 or rllib, got {spec['backend']!r}")
    need(spec["algo"] in ("ppo", "sac"), f"algo must be ppo or sac, got {spec['algo']!r}")
    need(spec["mode"] in MODES, f"mode must be one of {MODES}, got {spec['mode']!r}")
    for key in ("timesteps", "num_envs", "eval_episodes"):
        need(is_int(spec[key]) and spec[key] >= 1, f"{key} must be an integer >= 1, got {spec[key]!r}")
    need(is_int(spec["eval_seed"]) and spec["eval_seed"] >= 0,
         f"eval_seed must be an integer >= 0, got {spec['eval_seed']!r}")
    need(isinstance(spec["cpus_per_trial"], (int, float)) and not isinstance(spec["cpus_per_trial"], bool)
         and spec["cpus_per_trial"] > 0, f"cpus_per_trial must be > 0, got {spec['cpus_per_trial']!r}")
    seeds = spec["seeds"]
    need(isinstance(seeds, list) and seeds and all(is_int(s) and s >= 0 for s in seeds),
         f"seeds must be a list of integers >= 0, got {spec['seeds']!r}")
    need(isinstance(spec["env"], dict), f"env must be a mapping, got {spec['env']!r}")
    need(isinstance(spec["grid"], dict), f"grid must be a mapping, got {spec['grid']!r}")
    if spec["backend"] == "rllib":
        known = set(tomllib.loads(HYPERPARAMS.read_text())["rllib"])
    else:
        known = algo_hyperparameters(spec["algo"])
    for key, values in spec["grid"].items():
        need(isinstance(values, list) and values, f"grid: {key} must list at least one value")
        if key.startswith("env."):
            for task in spec["tasks"]:
                fields = {f.name for f in dataclasses.fields(mrenvs.task_module(task).Task.Config)}
                need(key[4:] in fields, f"grid: {key}: {task} has no configuration key {key[4:]!r}")
        else:
            need(key in known, f"grid: {key} is not a hyperparameter of {spec['algo']} "
                               f"(known: {', '.join(sorted(known))}; task keys are env.KEY)")
    if spec["backend"] == "sb3":
        for task in spec["tasks"]:
            first = {"task": task, "seed": spec["seeds"][0]}
            try:
                make_vec_env(trial_config(spec, first))
            except UsageError as exc:
                raise ValueError(f"{path}: env: {task}: {str(exc).removeprefix('--env: ')}") from None


def trial_grid(spec: dict[str, Any]) -> list[dict[str, Any]]:
    """Every (task, seed, grid point) as one trial's parameters."""
    keys = sorted(spec["grid"])
    trials = []
    for task, seed in itertools.product(spec["tasks"], spec["seeds"]):
        for values in itertools.product(*(spec["grid"][k] for k in keys)):
            trials.append({"task": task, "seed": seed, **dict(zip(keys, values))})
    return trials


def trial_config(spec: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
    """The full train.py configuration of one trial."""
    from .train import build_config, parse_args

    argv = ["--task", params["task"], "--algo", spec["algo"], "--mode", spec["mode"],
            "--timesteps", str(spec["timesteps"]), "--seed", str(params["seed"]),
            "--num-envs", str(spec["num_envs"]), "--backend", spec["backend"],
            "--eval-episodes", str(spec["eval_episodes"]), "--eval-seed", str(spec["eval_seed"]),
            "--eval-every", str(10 * spec["timesteps"]), "--checkpoint-every", str(spec["timesteps"])]
    cfg = build_config(parse_args(argv))
    cfg["env"].update(spec["env"])
    for key, value in params.items():
        if key.startswith("env."):
            cfg["env"][key[4:]] = value
        elif key not in ("task", "seed"):
            cfg["algo_kwargs"][key] = value
    if spec["backend"] == "rllib":
        cfg["ray_address"] = "auto"  # the trial runs inside the sweep's Ray instance
    return cfg


def run_trial(config: dict[str, Any]) -> dict[str, float]:
    """Tune's function trainable: train, evaluate, report the task's main metrics."""
    from ray import tune

    spec, params = config["spec"], config["params"]
    cfg = trial_config(spec, params)
    run = Path(spec["out"]).resolve() / "trials" / "_".join(f"{k}={v}" for k, v in params.items())
    if cfg["backend"] == "rllib":
        from .rllib_backend import evaluate_algo, train_rllib

        algo = train_rllib(cfg, run)
        metrics = evaluate_algo(algo, cfg)
        algo.stop()
    else:
        from .train import evaluate_model, train

        metrics = evaluate_model(train(cfg, run), cfg)
    tune.report(metrics)
    return metrics


def run_sweep(spec: dict[str, Any], ray_address: str | None = None) -> list[dict[str, Any]]:
    import ray
    from ray import tune

    if not ray.is_initialized():
        if ray_address or spec.get("ray_address"):
            ray.init(address=ray_address or spec["ray_address"], log_to_driver=False)
        else:
            ray.init(num_cpus=spec.get("num_cpus"), include_dashboard=False, log_to_driver=False)
    trials = trial_grid(spec)
    out = Path(spec["out"]).resolve()
    tuner = tune.Tuner(
        tune.with_resources(run_trial, {"cpu": spec["cpus_per_trial"]}),
        param_space={"spec": spec, "params": tune.grid_search(trials)},
        run_config=tune.RunConfig(name="sweep", storage_path=str(out / "tune"),
                                  failure_config=tune.FailureConfig(max_failures=0), verbose=0),
    )
    grid = tuner.fit()
    rows = []
    for result in grid:
        params = result.config["params"]
        row: dict[str, Any] = {**params, "status": "ok", "error": ""}
        if result.error is not None:
            row["status"] = "failed"
            err = result.error
            row["error"] = "".join(traceback.format_exception_only(type(err), err)).strip()[-300:]
        else:
            for key in mrenvs.task_entry(params["task"]).main_metrics:
                row[key] = result.metrics.get(key, np.nan)
        rows.append(row)
    write_tables(rows, out)
    return rows


def write_tables(rows: list[dict[str, Any]], out: Path) -> str:
    out.mkdir(parents=True, exist_ok=True)
    fields = list(dict.fromkeys(k for r in rows for k in r))
    with open(out / "sweep.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    lines = ["| " + " | ".join(fields) + " |", "|" + "---|" * len(fields)]
    for r in rows:
        cells = []
        for k in fields:
            v = r.get(k, "")
            cells.append(f"{v:.4g}" if isinstance(v, float) else str(v).replace("|", "/"))
        lines.append("| " + " | ".join(cells) + " |")
    text = "\n".join(lines)
    (out / "sweep.md").write_text("# Sweep\n\n" + text + "\n")
    return text


def make_parser() -> Parser:
    """The sweep's flags, each with its help and default."""
    p = Parser(prog=program("train.py") + " sweep", description=__doc__.split("\n\n")[0])
    p.add_argument("--config", required=True, help="sweep YAML file (see sweeps/example.yaml)")
    p.add_argument("--ray-address", default=None,
                   help="an existing Ray cluster (HOST:PORT; default: the file's ray_address, else a "
                        "local Ray instance)")
    return p


def main(argv: list[str] | None = None) -> None:
    """Run a sweep from the command line; a bad file, key or value ends it with one line on
    stderr and exit status 2 before Ray starts or anything is written."""
    from ..argparsing import fail

    p = make_parser()
    args = p.parse_args(argv)
    try:
        spec = load_sweep(args.config)
        check_sweep(spec, args.config)
    except ValueError as exc:
        fail(str(exc), p.prog)
    rows = run_sweep(spec, args.ray_address)
    print(write_tables(rows, Path(spec["out"]).resolve()))
    failed = [r for r in rows if r["status"] == "failed"]
    print(f"{len(rows)} trials, {len(failed)} failed; tables in {Path(spec['out']).resolve()}")


if __name__ == "__main__":
    main()
