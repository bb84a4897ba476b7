"""RLlib backend of train.py: multi-agent PPO through RLlib's PettingZoo wrapper.

    python train.py --backend rllib --task target_enclosing --timesteps 200000 --out runs/te_rllib
    python train.py --backend rllib --ray-address HEAD:6379 ...      # an existing Ray cluster
    python train.py --resume runs/te_rllib                            # continue from the checkpoint

Each task's parallel env is wrapped by ``ray.rllib.env.wrappers.pettingzoo_env.
ParallelPettingZooEnv``. Policies: one shared policy for every agent (default), or
``--rllib-policies group``: one policy per agent group (the name before ``_N``:
``pursuer``/``enemy``). Checkpoints are RLlib's (``checkpoints/rllib``), saved every
iteration that crosses ``--checkpoint-every`` and on Ctrl-C; evaluation uses the
benchmark's own code path (:func:`agents.evaluation.benchmark.evaluate`) with the RLlib module's
deterministic action. Needs the ``ray`` extra (``pip install 'mrenvs[ray]'``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

import mrenvs
from mrenvs.core.seeding import training_seed


def agent_group(agent: str) -> str:
    return agent.rsplit("_", 1)[0]


def env_name(task: str) -> str:
    return f"mrenvs-{task}"


def register(task: str) -> str:
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
    from ray.tune.registry import register_env

    def creator(env_config: dict[str, Any]):
        return ParallelPettingZooEnv(mrenvs.parallel_env(task, **env_config))

    register_env(env_name(task), creator)
    return env_name(task)


def ensure_ray(address: str | None = None, num_cpus: int | None = None) -> None:
    """Connect to ``address`` (an existing cluster) or start a local instance."""
    import ray

    if ray.is_initialized():
        return
    if address:
        ray.init(address=address, log_to_driver=False)
    else:
        ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)


def build_config(cfg: dict[str, Any]):
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    task = cfg["task"]
    agents = mrenvs.parallel_env(task, **cfg["env"]).possible_agents
    if cfg.get("rllib_policies", "shared") == "group":
        policies = sorted({agent_group(a) for a in agents})

        def mapping(agent_id, *args, **kwargs):
            return agent_group(agent_id)
    else:
        policies = ["shared"]

        def mapping(agent_id, *args, **kwargs):
            return "shared"
    kw = cfg["algo_kwargs"]
    return (
        PPOConfig()
        .environment(register(task), env_config=cfg["env"])
        .multi_agent(policies=set(policies), policy_mapping_fn=mapping)
        .rl_module(rl_module_spec=MultiRLModuleSpec(
            rl_module_specs={p: RLModuleSpec(model_config={"fcnet_hiddens": kw.get("net_arch", [64, 64])})
                             for p in policies}))
        .env_runners(num_env_runners=cfg.get("rllib_env_runners", 0))
        .training(lr=kw.get("learning_rate", 3e-4), gamma=kw.get("gamma", 0.99),
                  train_batch_size_per_learner=kw.get("train_batch_size", 2000),
                  minibatch_size=kw.get("minibatch_size", 500), num_epochs=kw.get("num_epochs", 5))
        # the envs' episodes from the run's training stream, not the benchmark's small seeds
        .debugging(seed=training_seed(cfg["seed"]))
    )


class RLlibBatchPolicy:
    """The RLlib modules' deterministic actions on batched observations ``(E, N, obs_dim)``."""

    def __init__(self, algo: Any, cfg: dict[str, Any], public: Any, num_envs: int) -> None:
        import torch

        self.torch = torch
        self.name = f"rllib-ppo-{cfg.get('rllib_policies', 'shared')}"
        group = cfg.get("rllib_policies", "shared") == "group"
        self.policy_of = [agent_group(a) if group else "shared" for a in public.agents]
        self.modules = {p: algo.get_module(p) for p in set(self.policy_of)}
        self.act_dim = public.act_high.shape[0]

    def act(self, obs: np.ndarray) -> np.ndarray:
        out = np.zeros(obs.shape[:2] + (self.act_dim,))
        with self.torch.no_grad():
            for pid, module in self.modules.items():
                cols = [j for j, p in enumerate(self.policy_of) if p == pid]
                rows = self.torch.as_tensor(obs[:, cols].reshape(-1, obs.shape[-1]), dtype=self.torch.float32)
                dist = module.forward_inference({"obs": rows})["action_dist_inputs"].numpy()
                out[:, cols] = dist[:, : self.act_dim].reshape(obs.shape[0], len(cols), self.act_dim)
        return np.clip(out, -1.0, 1.0)


def _sampled(result: dict[str, Any]) -> int:
    for key in ("num_env_steps_sampled_lifetime", "num_agent_steps_sampled_lifetime"):
        for scope in (result, result.get("env_runners", {})):
            if key in scope:
                value = scope[key]
                return int(sum(value.values()) if isinstance(value, dict) else value)
    raise KeyError("no sampled-steps counter in the RLlib result")


def evaluate_algo(algo: Any, cfg: dict[str, Any]) -> dict[str, float]:
    from ..evaluation.benchmark import evaluate, metric_values

    seeds = [cfg["eval_seed"] + k for k in range(cfg["eval_episodes"])]
    res = evaluate(cfg["task"], lambda public, n: RLlibBatchPolicy(algo, cfg, public, n), seeds,
                   config=cfg["env"])
    main_metrics = mrenvs.task_entry(cfg["task"]).main_metrics
    return {k: float(np.nanmean(metric_values(res, k))) for k in main_metrics}


def load_algo(run: str | Path):
    from ray.rllib.algorithms.algorithm import Algorithm

    return Algorithm.from_checkpoint(str(Path(run).resolve() / "checkpoints" / "rllib"))


def train_rllib(cfg: dict[str, Any], run: Path, resume: bool = False) -> Any:
    """Train (or continue) an RLlib run; returns the algorithm (still running)."""
    ensure_ray(cfg.get("ray_address"), cfg.get("ray_num_cpus"))
    ckpt = run.resolve() / "checkpoints" / "rllib"
    state_path = run / "rllib_state.json"
    if resume:
        register(cfg["task"])
        algo = load_algo(run)
        state = json.loads(state_path.read_text())
        steps, iterations = state["timesteps"], state["iterations"]
    else:
        run.mkdir(parents=True, exist_ok=True)
        (run / "config.json").write_text(json.dumps(cfg, indent=2))
        algo = build_config(cfg).build_algo()
        steps = iterations = 0
    next_ckpt = steps + cfg["checkpoint_every"]
    next_eval = steps + cfg["eval_every"]

    def save() -> None:
        nonlocal steps, iterations
        algo.save_to_path(str(ckpt))
        state_path.write_text(json.dumps({"timesteps": steps, "iterations": iterations}))

    try:
        while steps < cfg["timesteps"]:
            result = algo.train()
            steps = _sampled(result)
            iterations += 1
            if steps >= next_ckpt or steps >= cfg["timesteps"]:
                save()
                next_ckpt += cfg["checkpoint_every"]
            if steps >= next_eval:
                metrics = evaluate_algo(algo, cfg)
                print(f"step {steps}: " + ", ".join(f"{k} {v:.4g}" for k, v in metrics.items()),
                      flush=True)
                with open(run / "eval.csv", "a") as f:
                    f.write(json.dumps({"timesteps": steps, **metrics}) + "\n")
                next_eval += cfg["eval_every"]
    except KeyboardInterrupt:
        save()
        print(f"\ninterrupted at {steps} steps: saved {ckpt}; continue with: python train.py --resume {run}")
        return algo
    save()
    return algo
