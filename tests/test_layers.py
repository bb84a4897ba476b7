"""The layers: who may import whom, no import cycles, and how the faces find the experts.

``mrenvs`` is layered (core < robots | network | plotting < tasks < faces < versioned
modules < the tools that build a task by name < apps, the contracts of
``[tool.importlinter]`` in ``pyproject.toml``); only the apps (:mod:`mrenvs.apps`: the
grader and the viewer; the papers' reproduction is ``baselines.reproduce``) may import the
experts (:mod:`baselines`) or the learning code (:mod:`agents`, and of it only the policy
loaders :mod:`agents.policies`), and ``baselines`` never imports ``agents``. The ego faces
get their teammates' expert from :mod:`mrenvs.faces.policies` (the in-process registry
:mod:`baselines` fills on import, or the ``mrenvs.experts`` entry points), or from the
caller's ``teammates=``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import mrenvs
from mrenvs.faces import policies
from mrenvs.faces.gym_env import EgoEnv, EgoVectorEnv

grimp = pytest.importorskip("grimp")

ROOT = Path(__file__).resolve().parents[1]
ROOTS = ("mrenvs", "baselines", "agents")
APPS = ("mrenvs.apps",)
#: what of agents the apps may use: the policy loaders, nothing that evaluates, reports or trains
AGENTS_ABOVE_THE_LIBRARY = ("agents.evaluation", "agents.reporting", "agents.training")
RL_LIBRARIES = ("stable_baselines3", "torch", "ray", "supersuit", "tqdm")


@pytest.fixture(scope="module")
def graph():
    return grimp.build_graph(*ROOTS, cache_dir=None)


def _is_in(module: str, packages: tuple[str, ...]) -> bool:
    return any(module == p or module.startswith(p + ".") for p in packages)


def simulation_modules(graph) -> list[str]:
    """Every module of mrenvs but the root package's ``__init__`` and the apps."""
    return sorted(m for m in graph.modules
                  if m.startswith("mrenvs.") and not _is_in(m, APPS))


def test_the_import_contracts_are_kept():
    """``lint-imports`` (the contracts in pyproject.toml), as CI runs it."""
    pytest.importorskip("importlinter")
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    code = "import sys; from importlinter.cli import lint_imports_command as c; sys.exit(c())"
    out = subprocess.run([sys.executable, "-c", code, "--no-cache"], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-6000:] + out.stderr[-2000:]


def test_no_import_cycle_between_any_two_modules(graph):
    """No module reaches itself through imports, across all three packages (lazy imports
    inside functions count: a cycle is a cycle, whenever it closes)."""
    cycles = []
    for importer in sorted(graph.modules):
        for imported in sorted(graph.find_modules_directly_imported_by(importer)):
            if graph.chain_exists(importer=imported, imported=importer):
                back = graph.find_shortest_chain(importer=imported, imported=importer)
                cycles.append(" -> ".join((importer, *back)))
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def test_the_simulation_never_imports_experts_or_learning_code(graph):
    offenders = []
    for module in simulation_modules(graph):
        for target in ("baselines", "agents"):
            chains = graph.find_shortest_chains(importer=module, imported=target, as_packages=True)
            offenders += [" -> ".join(chain) for chain in sorted(chains)[:1]]
    assert not offenders, "\n".join(offenders)


def test_the_library_never_imports_evaluation_reporting_or_training(graph):
    """No module of mrenvs (the apps included) or baselines reaches the benchmark, the
    stress suite, the reports or the trainers: the viewer's learned policies come from
    :mod:`agents.policies`, its reference policies from :mod:`mrenvs.faces.policies`."""
    offenders = []
    for module in sorted(m for m in graph.modules if _is_in(m, ("mrenvs", "baselines"))):
        for target in AGENTS_ABOVE_THE_LIBRARY:
            chains = graph.find_shortest_chains(importer=module, imported=target, as_packages=True)
            offenders += [" -> ".join(chain) for chain in sorted(chains)[:1]]
    assert not offenders, "\n".join(offenders)


def test_agents_subpackages_are_layered(graph):
    """policies and argparsing < reporting < evaluation < training: no subpackage of agents
    imports one above it."""
    order = ["agents.policies", "agents.reporting", "agents.evaluation", "agents.training"]
    upward = [f"{low} -> {high}" for k, low in enumerate(order) for high in order[k + 1:]
              if graph.chain_exists(importer=low, imported=high, as_packages=True)]
    upward += [f"agents.argparsing -> {high}" for high in order
               if graph.chain_exists(importer="agents.argparsing", imported=high, as_packages=True)]
    assert not upward, upward


def test_baselines_never_imports_agents(graph):
    assert not graph.chain_exists(importer="baselines", imported="agents", as_packages=True)


def test_no_rl_library_below_the_faces():
    """The core, robots, network and tasks import no RL library; only ``mrenvs.sb3`` (the
    SB3 face), ``mrenvs.integrations`` (TorchRL, BenchMARL) and the apps above them may."""
    full = grimp.build_graph(*ROOTS, include_external_packages=True, cache_dir=None)
    offenders = [f"{m} -> {lib}" for m in simulation_modules(full)
                 if m != "mrenvs.sb3" and not _is_in(m, ("mrenvs.integrations",))
                 for lib in RL_LIBRARIES if lib in full.modules
                 and lib in full.find_modules_directly_imported_by(m)]
    assert not offenders, offenders


def test_importing_mrenvs_loads_no_expert_and_no_rl_library():
    """``import mrenvs`` and the team faces load neither baselines, agents nor an RL library;
    building an ego face loads the expert through its entry point and nothing more."""
    code = """
import sys
import gymnasium
import numpy as np
import mrenvs
env = mrenvs.parallel_env("target_enclosing")
env.reset(seed=0)
team = gymnasium.make("mrenvs/TargetEnclosing-v0", max_cycles=3)
team.reset(seed=0)
team.step(team.action_space.sample())
heavy = ("baselines", "agents", "stable_baselines3", "torch", "ray")
loaded = sorted(m for m in sys.modules if m.split(".")[0] in heavy)
assert not loaded, loaded
ego = gymnasium.make("mrenvs/TargetEnclosingEgo-v0", max_cycles=3)
ego.reset(seed=0)
ego.step(np.zeros(ego.action_space.shape, np.float32))
assert "baselines" in sys.modules
loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("agents", "stable_baselines3", "torch"))
assert not loaded, loaded
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0 and "ok" in out.stdout, out.stdout + out.stderr


def test_every_task_declares_its_expert_as_an_entry_point():
    """Every expert of ``baselines.EXPERTS`` is an entry point too; a task whose registry entry
    names its expert (``TaskEntry.expert``) is found by that name."""
    from baselines import EXPERTS

    eps = {ep.name: ep for ep in metadata.entry_points(group=policies.ENTRY_POINT_GROUP)}
    assert set(EXPERTS) <= set(eps), "run `pip install -e .` after editing the entry points"
    for task in EXPERTS:
        assert eps[task].load() is EXPERTS[task], task
        assert policies.expert_factory(task) is EXPERTS[task], task
    for task in mrenvs.TASKS:
        if task not in EXPERTS and mrenvs.task_entry(task).expert is not None:
            assert task in policies.registered_tasks(), task
            assert policies.expert_factory(task) is not None, task
    assert set(EXPERTS) <= set(policies.registered_tasks())


def test_a_task_without_an_expert_raises_naming_the_task():
    with pytest.raises(policies.NoExpertError, match="no expert for task 'no_such_task'"):
        policies.expert_factory("no_such_task")
    with pytest.raises(ValueError, match="teammates must be"):
        policies.make_teammates("greedy", None, np.arange(1, 3), 1)


class ZeroTeammates:
    """A batched policy that commands the mid-point of every action range."""

    def __init__(self, act_dim: int) -> None:
        self.act_dim = act_dim
        self.resets: list = []
        self.seen: list[tuple[int, ...]] = []

    def reset(self, env_ids=None) -> None:
        self.resets.append(env_ids)

    def act(self, obs: np.ndarray) -> np.ndarray:
        self.seen.append(obs.shape)
        return np.zeros(obs.shape[:2] + (self.act_dim,), np.float32)


def test_ego_face_runs_the_callers_teammates():
    task_cls = mrenvs.task_module("target_enclosing").Task
    probe = mrenvs.parallel_env("target_enclosing")
    act_dim = probe.action_space(probe.possible_agents[0]).shape[0]
    env = gymnasium.make("mrenvs/TargetEnclosingEgo-v0", max_cycles=5,
                         teammates=ZeroTeammates(act_dim)).unwrapped
    assert isinstance(env, EgoEnv)
    n = env.sim.task.n_agents
    env.reset(seed=0)
    env.step(np.ones(env.action_space.shape, np.float32))
    mates = env.teammates
    assert mates.resets == [None] and mates.seen == [(1, n - 1, env.observation_space.shape[0])]
    np.testing.assert_array_equal(env._action[0, 1:], 0.0)  # what the simulator was given
    np.testing.assert_array_equal(env._action[0, 0], 1.0)
    # a factory is called with the public information, the teammates' ids and the batch size
    calls = []

    def factory(public, agent_ids, num_envs):
        calls.append((public.task, tuple(agent_ids.tolist()), num_envs))
        return ZeroTeammates(act_dim)

    venv = EgoVectorEnv(task_cls, num_envs=3, teammates=factory, max_cycles=5)
    assert calls == [("target_enclosing", tuple(range(1, n)), 3)]
    venv.reset(seed=0)
    venv.step(np.zeros(venv.action_space.shape, np.float32))
    obs_dim = venv.single_observation_space.shape[0]
    assert venv.teammates.resets == [None] and venv.teammates.seen == [(3, n - 1, obs_dim)]


def test_default_teammates_are_the_registered_expert():
    from baselines import EXPERTS

    task_cls = mrenvs.task_module("leader_following").Task
    for face in (EgoEnv(task_cls, n_agents=3), EgoVectorEnv(task_cls, num_envs=2, n_agents=3)):
        assert type(face.teammates) is EXPERTS["leader_following"]


def test_registered_factory_takes_precedence(monkeypatch):
    monkeypatch.setitem(policies._FACTORIES, "target_enclosing",
                        lambda public, agent_ids=None, num_envs=1: ZeroTeammates(2))
    ego = EgoEnv(mrenvs.task_module("target_enclosing").Task, max_cycles=3)
    assert isinstance(ego.teammates, ZeroTeammates)
