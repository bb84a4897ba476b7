"""MARL collection throughput: TorchRL's collector through three routes, in one run.

TorchRL's synchronous ``Collector`` (``SyncDataCollector``) runs the same small policy, a
parameter-shared MLP per agent group (MAPPO's actor, deterministic: a ``tanh`` of its
output), through

* ``native``: mrenvs' batched TorchRL env (:class:`mrenvs.integrations.torchrl.MultiRobotEnv`,
  ``batch_size=[num_envs]``, one batched step of the NumPy core per TorchRL step);
* ``wrapper``: TorchRL's ``PettingZooWrapper`` over ``mrenvs.parallel_env``
  (:func:`mrenvs.integrations.torchrl.make_env`), ``num_envs`` of them in a ``SerialEnv``,
  which is what BenchMARL builds for a PettingZoo task;
* ``vmas``: VMAS's own TorchRL env, ``VmasEnv("simple_spread")`` with as many agents and envs.

Frames are env-steps (one frame = one step of one env, all its agents), counted by the
collector; the first batch of each route is a warm-up and is not timed. The routes run
interleaved in rounds and the median is kept; the ratios are to the wrapper route and to VMAS
measured in the same run::

    python -m benchmarks.marl_collection [--task target_enclosing] [--num-envs 64] [--rounds 3]

Needs the ``marl`` extra (torchrl) and VMAS (the ``bench`` extra). Single-threaded torch
(``torch.set_num_threads(1)``) unless ``--threads`` says otherwise, as on the 2-core CI machine.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np


def shared_mlp_policy(env: Any, seed: int = 0):
    """One parameter-shared MLP per agent group (observation -> tanh action), as MAPPO's actor."""
    import torch
    from tensordict.nn import TensorDictModule, TensorDictSequential
    from torchrl.modules import MultiAgentMLP

    torch.manual_seed(seed)
    modules = []
    for group in env.full_action_spec.keys():  # the groups (a SerialEnv has no group_map)
        n_agents, act_dim = env.full_action_spec[group, "action"].shape[-2:]
        obs_dim = env.observation_spec[group, "observation"].shape[-1]
        net = torch.nn.Sequential(
            MultiAgentMLP(obs_dim, act_dim, n_agents=n_agents, centralised=False, share_params=True,
                          depth=2, num_cells=64, activation_class=torch.nn.Tanh),
            torch.nn.Tanh())
        modules.append(TensorDictModule(net, in_keys=[(group, "observation")], out_keys=[(group, "action")]))
    return TensorDictSequential(*modules)


def frames_per_second(make_env: Callable[[], Any], num_envs: int, steps: int, batches: int) -> float:
    """Frames/s of a collector over ``make_env()``: ``batches`` timed batches of ``steps`` env steps
    (``steps * num_envs`` frames each) after one untimed warm-up batch."""
    import torch
    from torchrl.collectors import Collector  # SyncDataCollector before torchrl 0.11

    env = make_env()
    policy = shared_mlp_policy(env)
    frames = steps * num_envs
    collector = Collector(env, policy, frames_per_batch=frames, total_frames=-1)
    with torch.no_grad():
        it = iter(collector)
        next(it)  # warm-up: the first reset, allocations
        start = time.perf_counter()
        counted = 0
        for _ in range(batches):
            counted += next(it).numel()
        elapsed = time.perf_counter() - start
    collector.shutdown()
    return counted / elapsed


def routes(task: str, num_envs: int, n_agents: int) -> dict[str, Callable[[], Any]]:
    """The three routes' env factories, at ``num_envs`` envs of ``n_agents`` agents."""
    from torchrl.envs import SerialEnv
    from torchrl.envs.libs.vmas import VmasEnv

    import mrenvs
    from mrenvs.integrations.torchrl import MultiRobotEnv, make_env

    config = dict(mrenvs.task_entry(task).benchmark_config)
    if "n_agents" in config:
        config["n_agents"] = n_agents

    def native():
        return MultiRobotEnv(task, num_envs=num_envs, seed=0, **config)

    def wrapper():
        return SerialEnv(num_envs, lambda: make_env(task, **config))

    def vmas():
        return VmasEnv("simple_spread", num_envs=num_envs, continuous_actions=True, max_steps=100,
                       seed=0, device="cpu", n_agents=n_agents)

    return {"native": native, "wrapper": wrapper, "vmas": vmas}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="target_enclosing")
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--n-agents", type=int, default=6,
                        help="agents of the task (where its configuration has n_agents) and of simple_spread")
    parser.add_argument("--steps", type=int, default=50, help="env steps per collected batch")
    parser.add_argument("--batches", type=int, default=4, help="timed batches per round")
    parser.add_argument("--wrapper-batches", type=int, default=1,
                        help="timed batches per round of the (slow) wrapper route")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds (median kept)")
    parser.add_argument("--threads", type=int, default=1, help="torch.set_num_threads")
    args = parser.parse_args()
    import torch

    torch.set_num_threads(args.threads)
    makers = routes(args.task, args.num_envs, args.n_agents)
    results: dict[str, list[float]] = {k: [] for k in makers}
    for _ in range(args.rounds):
        for key, make in makers.items():
            batches = args.wrapper_batches if key == "wrapper" else args.batches
            steps = max(1, args.steps // 5) if key == "wrapper" else args.steps
            results[key].append(frames_per_second(make, args.num_envs, steps, batches))
    rate = {k: float(np.median(v)) for k, v in results.items()}
    label = {"native": f"mrenvs native batched env ({args.task})",
             "wrapper": f"PettingZooWrapper x SerialEnv ({args.task})",
             "vmas": f"VmasEnv simple_spread (n_agents={args.n_agents})"}
    print(f"num_envs={args.num_envs}, torch threads={args.threads}, median of {args.rounds} rounds")
    print(f"{'route':48s} {'frames/s':>10s} {'x wrapper':>10s} {'x vmas':>8s}")
    for key in makers:
        print(f"{label[key]:48s} {rate[key]:10.0f} {rate[key] / rate['wrapper']:10.1f} "
              f"{rate[key] / rate['vmas']:8.2f}")


if __name__ == "__main__":
    main()
