"""Golden trajectories: every task, several configurations, 600 steps, recorded once.

The recordings in ``tests/data/golden_<task>.npz`` were written before the task-layer
redesign; ``tests/test_golden.py`` replays the same cases and asserts the new code
reproduces them. Re-record only when a change is *meant* to move trajectories, and say
why in the commit:

    python -m tests.golden --write            # every task
    python -m tests.golden --write dislodging # one task

Every face draws a random start by default; the cases that mean the paper's start say so
(``scenario="paper"``, dislodging ``case="I"``, delayed_sync ``init_noise_deg=0``).

Each case runs one PettingZoo parallel env (several episodes: ``max_cycles`` is shorter
than the 600 steps, so resets and end-of-episode summaries are covered) under random or
expert actions; one case per task runs the native Gymnasium vector env (3 envs, random
actions) through its autoresets (staggered where episodes terminate early, as in
dislodging). Per step it keeps observations, rewards, done flags, the per-step metrics and
cost, and every episode summary (as JSON: summaries hold lists, strings and ``None``).
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

STEPS = 600
DATA = Path(__file__).parent / "data"

#: task -> (case name, env kwargs, policy), policy in {"expert", "random"}
CASES: dict[str, tuple[tuple[str, dict[str, Any], str], ...]] = {
    "target_enclosing": (
        ("paper_expert", {"scenario": "paper", "max_cycles": 250}, "expert"),
        ("random_expert", {"scenario": "random", "n_agents": 5, "max_cycles": 250}, "expert"),
        ("random_random", {"scenario": "random", "max_cycles": 250}, "random"),
    ),
    "leader_following": (
        ("paper_expert", {"scenario": "paper", "max_cycles": 250}, "expert"),
        ("random_expert", {"scenario": "random", "n_agents": 3, "sampling": "random",
                           "max_cycles": 250}, "expert"),
        ("random_random", {"scenario": "random", "n_agents": 3, "sampling": "random",
                           "max_cycles": 250}, "random"),
    ),
    "manipulator_consensus": (
        ("paper_expert", {"scenario": "paper", "max_cycles": 250}, "expert"),
        ("random_expert", {"scenario": "random", "max_cycles": 250}, "expert"),
        ("random_random", {"scenario": "random", "max_cycles": 250}, "random"),
    ),
    "delayed_sync": (
        ("paper_expert", {"init_noise_deg": 0.0, "max_cycles": 250}, "expert"),
        ("noisy_expert", {"n_agents": 2, "init_noise_deg": 15.0, "action_repeat": 10,
                          "max_cycles": 250}, "expert"),
        ("noisy_random", {"init_noise_deg": 5.0, "max_cycles": 250}, "random"),
    ),
    "dislodging": (
        ("paper_expert", {"case": "I", "max_cycles": 250}, "expert"),
        ("random_expert", {"example": 2, "case": "random", "max_cycles": 250}, "expert"),
        ("random_random", {"case": "random", "max_cycles": 250}, "random"),
        ("agent_enemy_random", {"case": "I", "enemy": "agent", "max_cycles": 250}, "random"),
    ),
}

#: task -> Gymnasium id and kwargs of the vector case (random actions, 3 envs)
VECTOR_CASES: dict[str, tuple[str, dict[str, Any]]] = {
    "target_enclosing": ("mrenvs/TargetEnclosing-v0", {"scenario": "random", "max_cycles": 170}),
    "leader_following": ("mrenvs/LeaderFollowing-v0", {"scenario": "random", "max_cycles": 170}),
    "manipulator_consensus": ("mrenvs/ManipulatorConsensus-v0",
                              {"scenario": "random", "max_cycles": 170}),
    "delayed_sync": ("mrenvs/DelayedSync-v0", {"init_noise_deg": 5.0, "max_cycles": 170}),
    "dislodging": ("mrenvs/Dislodging-v0", {"case": "random", "max_cycles": 170}),
}
VECTOR_ENVS = 3


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else repr(value)  # 'nan', 'inf' as strings
    if isinstance(value, (np.integer, np.bool_)):
        return value.item()
    return value


#: info keys that are not per-step metrics: the cost (stored as itself) and the summaries
NOT_METRICS = ("cost", "episode", "episode_summary", "privileged")


def _metric_rows(infos: dict[str, dict[str, Any]], agents: list[str]) -> dict[str, np.ndarray]:
    """Per-step metrics and cost of every agent, as ``{key: (n_agents,)}``.

    Metrics are stored as ``metrics/<name>`` whether the face reports them flat
    (``info[name]``) or nested (``info["metrics"][name]``, before the face conventions).
    """
    rows: dict[str, list[float]] = {}
    for a in agents:
        info = infos.get(a, {})
        nested = info.get("metrics", {})
        flat = {k: v for k, v in info.items() if k not in NOT_METRICS and k != "metrics"}
        values = {f"metrics/{k}": v for k, v in {**nested, **flat}.items()}
        if "cost" in info:
            values["cost"] = info["cost"]
        for k, v in values.items():
            rows.setdefault(k, []).append(float(v))
    return {k: np.asarray(v) for k, v in rows.items()}


def _summary(info: dict[str, Any]) -> Any:
    """The task's episode summary in an info (its key before and after the face conventions)."""
    return info.get("episode_summary", info.get("episode"))


def record_parallel(task: str, kwargs: dict[str, Any], policy: str, seed: int = 7) -> dict[str, Any]:
    """Run one parallel-env case for :data:`STEPS` steps; arrays per step and the summaries."""
    from baselines import make_expert

    # the recordings are of v0 (its reward included); later versions change only the reward
    env = importlib.import_module(f"mrenvs.{task}_v0").parallel_env(**kwargs)
    agents = list(env.possible_agents)
    act_rng = np.random.default_rng(seed + 1000)
    expert = make_expert(env) if policy == "expert" else None
    episode = 0
    obs, _ = env.reset(seed=seed)
    if expert is not None:
        expert.reset()
    out: dict[str, list[Any]] = {"obs": [], "reward": [], "terminated": [], "truncated": [],
                                 "action": []}
    metrics: dict[str, list[np.ndarray]] = {}
    summaries: list[Any] = []
    for _ in range(STEPS):
        if expert is not None:
            action = expert.act(obs)
        else:
            action = {a: act_rng.uniform(-1, 1, env.action_space(a).shape).astype(np.float32)
                      for a in env.agents}
        out["action"].append(np.stack([action[a] for a in agents]))
        obs, rew, term, trunc, infos = env.step(action)
        out["obs"].append(np.stack([obs[a] for a in agents]))
        out["reward"].append([rew[a] for a in agents])
        out["terminated"].append([term[a] for a in agents])
        out["truncated"].append([trunc[a] for a in agents])
        for k, v in _metric_rows(infos, agents).items():
            metrics.setdefault(k, []).append(v)
        if any(term.values()) or any(trunc.values()):
            summaries.append(_jsonable({a: _summary(infos[a]) for a in agents}))
            episode += 1
            obs, _ = env.reset(seed=seed + episode)
            if expert is not None:
                expert.reset()
    env.close()
    arrays = {k: np.asarray(v) for k, v in out.items()}
    arrays.update({k: np.asarray(v) for k, v in metrics.items()})
    return {"arrays": arrays, "summaries": summaries}


def record_vector(task: str, seed: int = 11) -> dict[str, Any]:
    """The native vector env under random actions, with staggered autoresets."""
    import gymnasium as gym

    import mrenvs  # noqa: F401  (registers the ids)

    gym_id, kwargs = VECTOR_CASES[task]
    env = gym.make_vec(gym_id, num_envs=VECTOR_ENVS, vectorization_mode="vector_entry_point",
                       **kwargs)
    act_rng = np.random.default_rng(seed + 1000)
    obs, _ = env.reset(seed=seed)
    out: dict[str, list[Any]] = {"obs": [], "reward": [], "terminated": [], "truncated": []}
    summaries: list[Any] = []
    for t in range(STEPS):
        action = act_rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, rew, term, trunc, infos = env.step(action)
        out["obs"].append(np.asarray(obs))
        out["reward"].append(np.asarray(rew))
        out["terminated"].append(np.asarray(term))
        out["truncated"].append(np.asarray(trunc))
        done = np.logical_or(term, trunc)
        if done.any():
            summaries.append({"step": t, "episode": _jsonable(_vector_summaries(infos, done))})
    env.close()
    return {"arrays": {k: np.asarray(v) for k, v in out.items()}, "summaries": summaries}


def _vector_summaries(infos: Any, done: np.ndarray) -> list[Any]:
    rows = []
    for i in np.flatnonzero(done):
        if isinstance(infos, dict):
            ep = _summary(infos)
            rows.append(None if ep is None else _pick(ep, i))
        else:
            rows.append(_summary(infos[i]))
    return rows


def _pick(ep: Any, i: int) -> Any:
    """Env ``i``'s entry of a vector info: a dict of per-env arrays (Gymnasium's layout,
    masks ``_key`` left out), or an object array of per-env dicts."""
    if isinstance(ep, dict):
        return {k: _pick(v, i) for k, v in ep.items() if not k.startswith("_")}
    item = ep[i]
    return item.item() if isinstance(item, np.generic) else item


def record_task(task: str) -> dict[str, np.ndarray]:
    """Every case of one task, flattened into one npz dictionary."""
    data: dict[str, np.ndarray] = {}
    for name, kwargs, policy in CASES[task]:
        rec = record_parallel(task, kwargs, policy)
        for k, v in rec["arrays"].items():
            data[f"{name}/{k}"] = v
        data[f"{name}/summaries"] = np.asarray(json.dumps(rec["summaries"]))
    rec = record_vector(task)
    for k, v in rec["arrays"].items():
        data[f"vector/{k}"] = v
    data["vector/summaries"] = np.asarray(json.dumps(rec["summaries"]))
    return data


def load(task: str) -> dict[str, np.ndarray]:
    """The committed trajectories of ``task``; a task without a case here (a new one, whose numbers
    are not settled yet) skips the test that asks."""
    if task not in CASES:
        import pytest

        pytest.skip(f"{task} has no golden case yet (tests/golden.py CASES)")
    with np.load(DATA / f"golden_{task}.npz") as f:
        return {k: f[k] for k in f.files}


def main() -> None:
    import mrenvs

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--write", action="store_true", help="write tests/data/golden_<task>.npz")
    p.add_argument("tasks", nargs="*", default=list(mrenvs.TASKS))
    args = p.parse_args()
    DATA.mkdir(exist_ok=True)
    for task in args.tasks:
        data = record_task(task)
        if args.write:
            np.savez_compressed(DATA / f"golden_{task}.npz", **data)
            print(f"{task}: {len(data)} arrays -> {DATA / f'golden_{task}.npz'} "
                  f"({(DATA / f'golden_{task}.npz').stat().st_size / 1e6:.2f} MB)")
        else:
            print(f"{task}: {len(data)} arrays (not written; --write to store)")


if __name__ == "__main__":
    main()
