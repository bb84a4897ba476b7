"""Tutorial 4: collect multi-agent data with TorchRL from mrenvs' native batched env.

    pip install -e ".[marl]"                      # torchrl, tensordict (keeps the CPU torch)
    python examples/04_torchrl.py                 # 64 envs of target_enclosing, one 150 s episode each
    python examples/04_torchrl.py --quick         # 8 envs, 50-step episodes: the mechanics only

No glue: :class:`mrenvs.integrations.torchrl.MultiRobotEnv` is a TorchRL ``EnvBase`` of
``batch_size=[num_envs]``, so TorchRL's own modules and collector take it as it is:

1. The env: ``MultiRobotEnv("target_enclosing", num_envs=64, seed=0)``; its robots are the
   group ``"agents"`` (``env.group_map``), with ``("agents", "observation")``,
   ``("agents", "action")`` in ``[-1, 1]``, ``("agents", "reward")``, the task's per-step
   metrics under ``("agents", "info")`` and the global ``"state"`` for a centralised critic.
2. The policy: TorchRL's ``MultiAgentMLP``, one set of weights shared by the robots (MAPPO's
   actor, here untrained and deterministic).
3. The collector: TorchRL's synchronous ``Collector`` (``SyncDataCollector`` before 0.11)
   steps the whole batch at once and resets the envs whose episode ended; the episode
   summaries (the paper's metrics at the end of an episode) are on the env,
   ``env.last_summaries``, not in the tensordict.
4. The summary: the script collects batches until every env has ended an episode (at
   least ``--batches`` of them), then prints the episode summaries' metrics, the same
   ones ``agents.evaluation.benchmark`` reports, averaged over the envs.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from tensordict.nn import TensorDictModule
from torchrl.collectors import Collector
from torchrl.modules import MultiAgentMLP

from mrenvs.integrations.torchrl import MultiRobotEnv


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--steps", type=int, default=500, help="env steps per collected batch")
    p.add_argument("--batches", type=int, default=1,
                   help="batches at least; collection goes on until every env has ended an episode")
    p.add_argument("--max-cycles", type=int, default=None, help="episode length (default: the task's)")
    p.add_argument("--quick", action="store_true", help="8 envs, 50-step episodes, batches of 60 steps")
    args = p.parse_args(argv)
    if args.quick:
        args.num_envs, args.steps, args.batches, args.max_cycles = 8, 60, 2, 50
    config = {"scenario": "random", "n_agents": 6}
    if args.max_cycles:
        config["max_cycles"] = args.max_cycles

    env = MultiRobotEnv("target_enclosing", num_envs=args.num_envs, seed=0, **config)
    print(env)
    n_agents = len(env.group_map["agents"])
    obs_dim = env.observation_spec["agents", "observation"].shape[-1]
    act_dim = env.full_action_spec["agents", "action"].shape[-1]
    torch.manual_seed(0)
    actor = torch.nn.Sequential(
        MultiAgentMLP(obs_dim, act_dim, n_agents=n_agents, centralised=False, share_params=True,
                      depth=2, num_cells=64, activation_class=torch.nn.Tanh),
        torch.nn.Tanh())  # actions in [-1, 1]
    policy = TensorDictModule(actor, in_keys=[("agents", "observation")], out_keys=[("agents", "action")])

    frames = args.steps * args.num_envs
    collector = Collector(env, policy, frames_per_batch=frames, total_frames=-1)  # until we stop
    ended_total = 0
    for k, batch in enumerate(collector):
        radius = batch["next", "agents", "info", "radius_error"]     # (num_envs, steps, n_agents, 1)
        ended = int(batch["next", "done"].sum())
        ended_total += ended
        print(f"batch {k}: collected {batch.numel()} frames, mean |radius error| "
              f"{radius.abs().mean().item():.3f} m, {ended} episodes ended, "
              f"mean reward {batch['next', 'agents', 'reward'].mean().item():.4f}")
        if k + 1 >= args.batches and all(s is not None for s in env.last_summaries):
            break
    collector.shutdown()

    summaries = list(env.last_summaries)  # each env's last finished episode
    print(f"\n{ended_total} episodes ended; the last one of each of the {len(summaries)} envs, "
          "mean over the envs (the untrained actor: far from the expert):")
    for name in ("radius_error_max", "spacing_error_deg_max", "control_effort", "min_distance"):
        values = np.array([s[name] for s in summaries], dtype=float)
        print(f"  {name}: {values.mean():.4g} (min {values.min():.4g}, max {values.max():.4g})")
    return summaries


if __name__ == "__main__":
    main()
