"""Training rates of every task: train.py end to end, SB3's bare ``learn`` and the MAPPO path.

    OMP_NUM_THREADS=1 python -m benchmarks.training_throughput [--tasks all] [--timesteps 1000000]
        [--marl-frames 163840] [--num-envs N] [--no-marl] [--tiny]

For each task, three rates in agent-steps per second of wall-clock, torch on one thread:

* ``train.py``: shared PPO at train.py's defaults (``agents/training/hyperparams.toml``: 256 envs,
  n_steps 64, minibatches of 4096 rows), the whole :func:`agents.training.train.train` call timed: building
  the envs and the model, the step-0 checkpoint, the evaluations on the evaluation seeds and the
  kept checkpoints at train.py's intervals (a run shorter than one interval evaluates and keeps
  a checkpoint once, at its end) and the timed ``latest.zip`` saves; the seconds its evaluations
  and checkpoints took are printed beside it;
* ``bare learn``: SB3's ``PPO.learn`` alone on the same envs, normaliser and hyperparameters,
  timed from the call to its return (no callback, no evaluation, no checkpoint);
* ``MAPPO``: ``python -m agents.training.marl train --algo mappo`` at its defaults, the whole run timed
  (the reward-scale probe, BenchMARL's set-up, its evaluations; frames x agents = agent-steps).

A tiny PPO model is trained once before the first task, so that no task's timing includes the
one-time imports. The last columns are train.py's share of the bare rate and the seconds one
10M-agent-step seed would take at train.py's rate. Each task trains in the configuration of its
from-scratch rows (``benchmarks/results.sh``): delayed_sync and manipulator_consensus at a 10 ms
control period (``action_repeat=10``), manipulator_consensus in a 500 N m box, dislodging in a
400 N m channel box.

``--tiny`` (a few envs, short rollouts and episodes, a few hundred agent-steps) checks that every
path runs; its rates mean nothing.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import re
import tempfile
import time
from pathlib import Path
from typing import Any

import mrenvs

#: the from-scratch rows' task configuration (benchmarks/results.sh's EXTRA_SCRATCH)
TRAINING_ENV = {"manipulator_consensus": ["torque_limit=500", "action_repeat=10"],
                "delayed_sync": ["action_repeat=10"], "dislodging": ["channel_bound=400"]}
TINY_PPO = ["--num-envs", "2", "--hp", "n_steps=16", "--hp", "batch_size=64", "--hp", "n_epochs=1",
            "--eval-episodes", "1", "--env", "max_cycles=20"]
_TINY_ARGS = argparse.Namespace(tiny=True, num_envs=None)
TINY_MARL = ["--hp", "on_policy_collected_frames_per_batch=64", "--hp", "on_policy_n_envs_per_worker=4",
             "--hp", "on_policy_minibatch_size=32", "--hp", "on_policy_n_minibatch_iters=1",
             "--env", "max_cycles=20"]


def train_flags(task: str, timesteps: int, args: argparse.Namespace) -> list[str]:
    """train.py's flags for one measured run of shared PPO on ``task``."""
    from agents.training import train

    flags = ["--task", task, "--algo", "ppo", "--mode", "shared", "--timesteps", str(timesteps),
             "--seed", "0", "--eval-every", str(min(train.DEFAULT_EVAL_EVERY, timesteps)),
             "--checkpoint-every", str(min(train.DEFAULT_CHECKPOINT_EVERY, timesteps))]
    for item in TRAINING_ENV.get(task, []):
        flags += ["--env", item]
    if args.tiny:
        flags += TINY_PPO
    elif args.num_envs:
        flags += ["--num-envs", str(args.num_envs)]
    return flags


def end_to_end_rate(task: str, args: argparse.Namespace, folder: Path) -> tuple[float, int, str]:
    """train.py's whole run: (agent-steps/s, agent-steps, the seconds its evaluations and
    checkpoints took, from its log)."""
    from agents.training import train

    cfg = train.build_config(train.parse_args(train_flags(task, args.timesteps, args)))
    log = io.StringIO()
    began = time.perf_counter()
    with contextlib.redirect_stdout(log), contextlib.redirect_stderr(io.StringIO()):
        model = train.train(cfg, folder / f"{task}_ppo")
    wall = time.perf_counter() - began
    found = re.search(r"evaluations ([\d.]+) s, checkpoints ([\d.]+) s", log.getvalue())
    spent = f"{found[1]} + {found[2]} s" if found else "?"
    return model.num_timesteps / wall, model.num_timesteps, spent


def warm_up() -> None:
    """Build and train one tiny PPO model, so that the first task's timings do not include the
    one-time imports (torch's optimizer pulls in torch._dynamo: seconds)."""
    from agents.training import train

    cfg = train.build_config(train.parse_args(train_flags("target_enclosing", 32, _TINY_ARGS)))
    model = train.build_model(cfg, train.make_vec_env(cfg), None)
    model.learn(total_timesteps=32)


def bare_learn_rate(task: str, args: argparse.Namespace) -> tuple[float, int]:
    """SB3's ``learn`` alone at the same configuration: (agent-steps/s, agent-steps)."""
    import torch

    from agents.training import train

    torch.set_num_threads(1)
    cfg = train.build_config(train.parse_args(train_flags(task, args.timesteps, args)))
    venv = train.make_vec_env(cfg)
    model = train.build_model(cfg, train.normalized_env(venv, cfg), None)
    train.seed_training_envs(venv, cfg["seed"])
    began = time.perf_counter()
    model.learn(total_timesteps=cfg["timesteps"])
    wall = time.perf_counter() - began
    return model.num_timesteps / wall, model.num_timesteps


def mappo_rate(task: str, args: argparse.Namespace, folder: Path) -> tuple[float, int]:
    """``agents.training.marl``'s MAPPO run end to end: (agent-steps/s, agent-steps)."""
    from agents.training import marl

    flags = ["train", "--task", task, "--algo", "mappo", "--seed", "0", "--frames", str(args.marl_frames),
             "--eval-every", str(max(args.marl_frames // 2, 1)), "--out", str(folder / f"{task}_mappo")]
    for item in TRAINING_ENV.get(task, []):
        flags += ["--env", item]
    if args.tiny:
        flags += TINY_MARL
    parsed = marl.make_parser().parse_args(flags)
    parsed.command_line = "python -m agents.training.marl " + " ".join(flags)
    began = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        cfg, task_cfg, algorithm, model, experiment = marl.build_configs(parsed)
        record = marl.train(cfg, task_cfg, algorithm, model, experiment, folder / f"{task}_mappo")
    wall = time.perf_counter() - began
    return record["timesteps"] / wall, record["timesteps"]


def measure(task: str, args: argparse.Namespace) -> dict[str, Any]:
    """The three rates of one task (MAPPO None with ``--no-marl``)."""
    with tempfile.TemporaryDirectory(prefix="training_throughput_") as tmp:
        folder = Path(tmp)
        e2e, steps, spent = end_to_end_rate(task, args, folder)
        bare, _ = bare_learn_rate(task, args)
        mappo = None if args.no_marl else mappo_rate(task, args, folder)
    return {"task": task, "train_py": e2e, "bare_learn": bare, "agent_steps": steps, "eval_ckpt_s": spent,
            "mappo": None if mappo is None else mappo[0],
            "mappo_agent_steps": None if mappo is None else mappo[1]}


def table(rows: list[dict[str, Any]]) -> str:
    """The rates as a Markdown table."""
    head = ("| task | agent-steps | train.py (agent-steps/s) | its evaluations + checkpoints | bare learn | "
            "train.py / bare | 10M agent-steps at train.py's rate | MAPPO (agent-steps/s) |")
    lines = [head, "|" + "---|" * 8]
    for r in rows:
        mappo = "not run" if r["mappo"] is None else f"{r['mappo']:.3g} ({r['mappo_agent_steps']:,})"
        lines.append(f"| {r['task']} | {r['agent_steps']:,} | {r['train_py']:.3g} | {r['eval_ckpt_s']} | "
                     f"{r['bare_learn']:.3g} | "
                     f"{r['train_py'] / r['bare_learn']:.0%} | {1e7 / r['train_py']:.0f} s | {mappo} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    p = argparse.ArgumentParser(prog="python -m benchmarks.training_throughput",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--tasks", default="all", help="comma-separated tasks (default: all)")
    p.add_argument("--timesteps", type=int, default=1_000_000,
                   help="agent-steps of each shared PPO measurement (rounded up to whole rollouts)")
    p.add_argument("--marl-frames", type=int, default=163_840,
                   help="frames of each MAPPO measurement (one frame: one env step of all its agents)")
    p.add_argument("--num-envs", type=int, default=None, help="batched envs (default: train.py's)")
    p.add_argument("--no-marl", action="store_true", help="skip the MAPPO path")
    p.add_argument("--tiny", action="store_true",
                   help="a few hundred agent-steps on a few envs: checks that every path runs")
    args = p.parse_args(argv)
    tasks = list(mrenvs.TASKS) if args.tasks == "all" else args.tasks.split(",")
    unknown = sorted(set(tasks) - set(mrenvs.TASKS))
    if unknown:
        p.error(f"--tasks: unknown {', '.join(unknown)} (known: {', '.join(mrenvs.TASKS)})")
    if args.tiny:
        args.timesteps, args.marl_frames = 256, 128
    warm_up()
    rows = []
    for task in tasks:
        rows.append(measure(task, args))
        print(f"{task}: done", flush=True)
    print(table(rows), flush=True)
    return rows


if __name__ == "__main__":
    main()
