"""The episode runner (mrenvs.core.episodes), the one horizon and time step, the task contract.

The runner's results are compared exactly with a plain reference loop, the one the benchmark,
the stress suite, the grader and the reproductions each had before they shared the runner:
step the whole batch, take each env's ``summary(e)`` at the step its episode ends.
"""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import mrenvs
from agents.evaluation.benchmark import evaluate
from baselines import make_expert_core
from mrenvs.core.config import TaskConfig
from mrenvs.core.episodes import run_episodes
from mrenvs.core.sim import BatchedSim
from mrenvs.core.task import Task, TaskContractError
from mrenvs.faces.parallel import public_info

ROOT = Path(__file__).resolve().parents[1]
#: short episodes of every task (a random start where the task has one)
SHORT = {"target_enclosing": {"scenario": "random", "n_agents": 4, "episode_time": 5.0},
         "leader_following": {"scenario": "random", "n_agents": 3, "sampling": "random", "episode_time": 5.0},
         "manipulator_consensus": {"scenario": "random", "episode_time": 0.3},
         "delayed_sync": {"episode_time": 0.5, "init_noise_deg": 5.0, "metric_window": 0.2},
         "dislodging": {"case": "random", "episode_time": 5.0}}
#: the short episodes of a task not listed above
DEFAULT_SHORT = {"max_cycles": 40}
SEEDS = [3, 4, 5]


def _sim(task: str, num_envs: int, **config) -> BatchedSim:
    task_cls = mrenvs.task_module(task).Task
    cfg = task_cls.Config.from_kwargs(**{**SHORT.get(task, DEFAULT_SHORT), **config})
    return BatchedSim(task_cls, cfg, num_envs)


def _reference(sim: BatchedSim, policy, seeds):
    """The loop every consumer had: summaries per env, whether it terminated, its length."""
    obs = sim.reset(seed=seeds)
    n = sim.num_envs
    summaries, early, lengths, step = [None] * n, [False] * n, [0] * n, 0
    with np.errstate(all="ignore"):
        while any(s is None for s in summaries):
            obs, _, term, trunc = sim.step(np.asarray(policy.act(obs), dtype=np.float64))
            step += 1
            for e in np.flatnonzero(term.any(axis=1) | trunc.all(axis=1)):
                if summaries[e] is None:
                    summaries[e], early[e], lengths[e] = sim.task.summary(int(e)), bool(term[e].any()), step
    return summaries, early, lengths


class _Zero:
    def __init__(self, sim):
        self.shape = (sim.num_envs, sim.task.n_agents, sim.task.act_high.shape[0])

    def act(self, obs):
        return np.zeros(self.shape)


def _same(a, b):
    assert type(a) is type(b), (a, b)
    if isinstance(a, dict):
        assert list(a) == list(b)
        for k in a:
            _same(a[k], b[k])
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _same(x, y)
    else:
        assert a == b or (a != a and b != b), (a, b)


@pytest.mark.parametrize("task", mrenvs.TASKS)
@pytest.mark.parametrize("policy", ["expert", "zero"])
def test_runner_equals_the_reference_loop(task, policy):
    """Every task, the expert and the zero policy on 3 seeds: the same summaries, early ends and
    lengths, to the bit (dislodging's zero policy ends its episodes early, at different steps)."""
    results = []
    for _ in range(2):
        sim = _sim(task, len(SEEDS))
        pol = make_expert_core(public_info(sim.task), None, len(SEEDS)) if policy == "expert" else _Zero(sim)
        results.append((sim, pol))
    want = _reference(*results[0], SEEDS)
    got = run_episodes(*results[1], SEEDS)
    _same(got.summaries, want[0])
    assert got.ended_early.tolist() == want[1] and got.lengths.tolist() == want[2]
    if policy == "expert":
        assert got.lengths.tolist() == [results[1][0].max_cycles] * len(SEEDS)


def test_some_episodes_end_early_and_the_batch_runs_on():
    sim = _sim("dislodging", 3)
    got = run_episodes(sim, _Zero(sim), SEEDS)
    assert got.ended_early.all() and (got.lengths < sim.max_cycles).all()
    assert len(set(got.lengths.tolist())) > 1  # they end at different steps, each summary at its own


@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_benchmark_evaluate_is_the_runner(task):
    """The benchmark's ``evaluate`` (the expert, 3 seeds) reports the reference loop's
    summaries and early ends, and episode 0's main error at its start and every step before
    its last."""
    result = evaluate(task, "expert", SEEDS, config=SHORT.get(task, DEFAULT_SHORT))
    sim = _sim(task, len(SEEDS))
    want = _reference(sim, make_expert_core(public_info(sim.task), None, len(SEEDS)), SEEDS)
    _same(result.summaries, want[0])
    assert result.ended_early == want[1]
    assert len(result.series) == len(result.times) == want[2][0]
    assert result.times[0] == 0.0 and np.all(np.diff(result.times) > 0)


def test_trace_records_the_start_every_k_steps_and_the_end():
    sim = _sim("target_enclosing", 2, max_cycles=10)
    got = run_episodes(sim, _Zero(sim), 0, record_every=4,
                       record=lambda task: {"error": task.metrics()["radius_error"]})
    assert got.trace["t"].shape == (4, 2)  # steps 0, 4, 8 and the last, 10
    np.testing.assert_allclose(got.trace["t"][:, 0], np.array([0, 4, 8, 10]) * sim.task.step_dt)
    assert got.trace["error"].shape == (4, 2, 4)


def test_on_end_sees_the_summaries_at_their_step():
    sim = _sim("dislodging", 3)
    seen = {}

    def on_end(ids, summaries):
        for i, s in zip(ids.tolist(), summaries):
            seen[i] = float(sim.task.t[i])
            s["seen_at"] = seen[i]

    got = run_episodes(sim, _Zero(sim), SEEDS, on_end=on_end)
    assert [s["seen_at"] for s in got.summaries] == [seen[i] for i in range(3)]
    np.testing.assert_allclose([seen[i] for i in range(3)], got.lengths * sim.task.step_dt)


def test_runner_bad_input():
    sim = _sim("target_enclosing", 1)
    with pytest.raises(ValueError, match="record_every"):
        run_episodes(sim, _Zero(sim), 0, record_every=0)
    with pytest.raises(TypeError, match="policy must have act"):
        run_episodes(sim, object(), 0)


# ---- no second episode loop -------------------------------------------------------------
def _steps_a_sim(node: ast.AST) -> bool:
    """A call ``<...>sim.step(...)`` or ``<...>sim.advance(...)`` inside ``node``."""
    for call in ast.walk(node):
        if isinstance(call, ast.Call) and isinstance(call.func, ast.Attribute) \
                and call.func.attr in ("step", "advance"):
            owner = call.func.value
            name = owner.attr if isinstance(owner, ast.Attribute) else getattr(owner, "id", "")
            if name.endswith("sim"):
                return True
    return False


def test_no_episode_loop_outside_the_runner():
    """No module of the library, the experts, the agents, the examples or the benchmarks steps
    a ``BatchedSim`` in a ``while`` loop (until every env is done): that is the runner's job."""
    runner = ROOT / "mrenvs" / "core" / "episodes.py"
    files = [p for d in ("mrenvs", "baselines", "agents", "examples", "benchmarks", "docs")
             for p in (ROOT / d).rglob("*.py")] + [ROOT / "train.py"]
    offenders = []
    for path in files:
        if path == runner:
            continue
        tree = ast.parse(path.read_text(), str(path))
        offenders += [f"{path.relative_to(ROOT)}:{n.lineno}" for n in ast.walk(tree)
                      if isinstance(n, ast.While) and _steps_a_sim(n)]
    assert not offenders, f"episode loops outside mrenvs.core.episodes: {offenders}"
    assert _steps_a_sim(ast.parse(runner.read_text()))  # the scan does find the runner's


# ---- the horizon and the time step: one route ----------------------------------------------
@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_one_horizon_everywhere(task):
    task_cls = mrenvs.task_module(task).Task
    cfg = task_cls.Config.from_kwargs()
    env = mrenvs.parallel_env(task)
    steps = task_cls.horizon_steps_for(cfg)
    assert env.sim.task.horizon_steps == env.sim.max_cycles == env.max_cycles == steps
    assert env.sim.task.horizon == steps * env.sim.task.step_dt
    gid = next(iter(mrenvs.task_entry(task).gym_ids))
    assert gymnasium.make(gid).spec.max_episode_steps == steps


def test_a_config_dependent_default_reaches_every_reader():
    """dislodging's Example 2 lasts 50 s by default: the class method, the instance, the
    simulator and the wheel-radius disturbance's table agree."""
    task_cls = mrenvs.task_module("dislodging").Task
    cfg = task_cls.Config.from_kwargs(example=2, wheel_radius_disturbance=True)
    sim = BatchedSim(task_cls, cfg, 1)
    assert task_cls.horizon_steps_for(cfg) == sim.max_cycles == round(50.0 / cfg.step_dt)
    assert "default_episode_time" not in vars(sim.task)  # no instance override of the class value
    assert sim.task.horizon == pytest.approx(50.0)


def test_setting_max_cycles_goes_through_the_configuration():
    """The parallel face's ``max_cycles`` setter rebuilds the simulator from the configuration,
    so the task's own horizon (delayed_sync's metric window) follows it; the env must be reset."""
    env = mrenvs.parallel_env("delayed_sync", episode_time=2.0, metric_window=1.0)
    env.reset(seed=0)
    env.max_cycles = 50
    assert env.task_config.max_cycles == 50 and env.sim.max_cycles == 50
    assert env.sim.task.horizon == pytest.approx(50 * env.sim.task.step_dt)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step({a: np.zeros(3, np.float32) for a in env.possible_agents})
    env.reset(seed=0)
    for _ in range(50):
        _, _, term, trunc, infos = env.step({a: np.zeros(3, np.float32) for a in env.possible_agents})
    assert all(trunc.values()) and infos["arm_0"]["episode_summary"]["window"][1] == pytest.approx(
        50 * env.sim.task.step_dt)


@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_experts_get_the_time_step_one_way(task):
    """``public.step_dt`` (one env step, the time between observations) is always given, and no
    task's ``params`` carry a second time step."""
    env = mrenvs.parallel_env(task, action_repeat=2)
    public = env.public
    assert public.step_dt == 2 * public.dt == env.sim.task.step_dt
    names = {f.name for f in dataclasses.fields(public.params)}
    assert not names & {"dt", "step_dt", "action_repeat", "control_dt"}, names


# ---- the task contract ------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class _Config(TaskConfig):
    pass


class _Incomplete(Task):
    """A task whose ``__init__`` forgets its observation layout and state."""

    name = "incomplete"
    Config = _Config
    default_episode_time = 1.0

    def __init__(self, config, num_envs):
        super().__init__(config, num_envs)
        self.agents = ["a"]
        self.obs_low = self.obs_high = np.zeros(1, np.float32)
        self.act_low, self.act_high = -np.ones(1), np.ones(1)
        self.state_low = self.state_high = np.zeros(1, np.float32)
        self.params = None

    def reset(self, env_ids, rngs):
        pass

    def derivative(self, t, x):
        return x

    def observe(self):
        return np.zeros((self.num_envs, 1, 1))

    def reward(self):
        return np.zeros((self.num_envs, 1))

    def metrics(self):
        return {}

    def global_state(self):
        return np.zeros((self.num_envs, 1))

    def summary(self, env_id):
        return {}


def test_the_contract_names_missing_attributes():
    with pytest.raises(TaskContractError, match=r"__init__ must set obs_layout, x\b"):
        _Incomplete(_Config(), 1)
    with pytest.raises(TaskContractError, match="obs_layout, x"):
        BatchedSim(_Incomplete, _Config(), 2)

    class Bare(Task):  # no class attributes at all
        def reset(self, env_ids, rngs): ...
        def derivative(self, t, x): ...
        def observe(self): ...
        def reward(self): ...
        def metrics(self): ...
        def global_state(self): ...
        def summary(self, env_id): ...

    with pytest.raises(TaskContractError, match="class attribute.*name, Config, default_episode_time"):
        Bare(_Config(), 1)


def test_the_contract_requires_a_summary_route():
    with pytest.raises(TaskContractError, match="summary"):
        class NoSummary(Task):  # noqa: F841
            pass


def test_every_registered_task_meets_the_contract():
    for task in [*mrenvs.TASKS]:
        BatchedSim(mrenvs.task_module(task).Task, mrenvs.task_module(task).Task.Config.from_kwargs(), 1)
