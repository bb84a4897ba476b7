"""Tutorial 3: train PPO on a task for a short budget and read the benchmark table.

    python examples/03_train_ppo.py                    # target_enclosing, 50k steps (minutes on CPU)
    python examples/03_train_ppo.py --timesteps 200000 --mode residual
    python examples/03_train_ppo.py --quick            # a few thousand steps: the mechanics only

Step by step:

1. ``agents.training.train.main`` (the same as ``python train.py ...``) trains stable-baselines3 PPO
   over the batched simulator. In ``shared`` mode one policy drives every robot and
   every (env, robot) pair is a row of the batch; ``residual`` learns a bounded
   correction on top of the expert (its zero correction *is* the expert). The run
   folder keeps ``config.json``, ``checkpoints/`` (``latest.zip``, ``best.zip`` on the
   evaluation seeds 1000..) and ``eval.csv`` (the task's main metrics at every
   evaluation).
2. ``agents.evaluation.benchmark.evaluate`` runs the learned policy (spec ``ppo:RUN``), the expert
   and the zero policy on the same seeded episodes (seeds 0.., disjoint from the
   evaluation seeds) and the table reports the mean and a 95 % bootstrap CI of each
   main metric. Lower is better for errors and effort; ``min_distance`` should not be
   small (collisions).

How to read it: at these budgets PPO is far from the expert on target_enclosing;
the table says by how much, on the paper's own metrics.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import mrenvs
from agents.evaluation.benchmark import evaluate, tabulate, write_tables
from agents.training import train


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", default="target_enclosing", choices=mrenvs.TASKS)
    p.add_argument("--mode", default="shared", choices=train.MODES)
    p.add_argument("--timesteps", type=int, default=50_000)
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--max-cycles", type=int, default=None,
                   help="episode length in steps for training and evaluation (default: the task's)")
    p.add_argument("--episodes", type=int, default=3, help="benchmark episodes per policy")
    p.add_argument("--out", default="runs/tutorial_ppo", help="run folder")
    p.add_argument("--quick", action="store_true",
                   help="3000 steps, 2 envs, 100-step episodes, 2 benchmark episodes")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    if args.quick:
        args.timesteps, args.num_envs, args.max_cycles, args.episodes = 3000, 2, 100, 2
    run = Path(args.out)

    every = max(1000, args.timesteps // 4)
    flags = ["--task", args.task, "--algo", "ppo", "--mode", args.mode,
             "--timesteps", str(args.timesteps), "--num-envs", str(args.num_envs),
             "--seed", str(args.seed), "--eval-every", str(every), "--checkpoint-every", str(every),
             "--eval-episodes", "2", "--out", str(run)]
    if args.max_cycles:
        flags += ["--env", f"max_cycles={args.max_cycles}"]
    print("python train.py " + " ".join(flags))
    train.main(flags)

    with open(run / "eval.csv") as f:
        evals = list(csv.DictReader(f))
    print(f"\n{len(evals)} evaluations on the evaluation seeds (eval.csv):")
    for row in evals:
        print("  " + ", ".join(f"{k} {float(v):.4g}" for k, v in row.items() if k != "unix_time"))

    config = dict(mrenvs.task_entry(args.task).benchmark_config)
    if args.max_cycles:
        config["max_cycles"] = args.max_cycles
    seeds = list(range(args.episodes))
    results = [evaluate(args.task, spec, seeds, config=config)
               for spec in ("expert", f"ppo:{run}", "zero")]
    rows = tabulate(results)
    print("\nbenchmark on seeds", seeds)
    print(write_tables(rows, run / "benchmark"))
    return rows


if __name__ == "__main__":
    main()
