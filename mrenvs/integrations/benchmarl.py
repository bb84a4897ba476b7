"""Every mrenvs task as a BenchMARL task, ``mrenvs/<task>``, on the native batched TorchRL env.

Importing this module registers the tasks with BenchMARL, so they are selected like its
built-in ones::

    import mrenvs.integrations.benchmarl  # registers mrenvs/<task> with BenchMARL
    from benchmarl.environments import task_config_registry
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.algorithms import MappoConfig
    from benchmarl.models.mlp import MlpConfig

    task = task_config_registry["mrenvs/target_enclosing"].get_from_yaml()
    Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(),
               model_config=MlpConfig.get_from_yaml(), critic_model_config=MlpConfig.get_from_yaml(),
               seed=0, config=ExperimentConfig.get_from_yaml()).run()

or :class:`MrenvsTask` directly (``MrenvsTask.TARGET_ENCLOSING.get_from_yaml()``). From the
command line, BenchMARL's Hydra entry point with this package's task files on its search path::

    python -m mrenvs.integrations.benchmarl algorithm=mappo task=mrenvs/target_enclosing

The task files (``conf/task/mrenvs/<task>.yaml``, package data) hold the keyword arguments of
the task's configuration: by default its benchmark configuration
(``mrenvs.task_entry(task).benchmark_config``), the episodes the project's benchmark and
training use, which is also what a task without a file here gets (:func:`default_task_config`,
in Python and on the command line alike); any keyword of ``mrenvs.parallel_env(task)`` may be
added (a bad one raises :class:`mrenvs.ConfigError` when the task is built). Those episodes last
thousands of steps, longer than one of BenchMARL's default collection batches (600 steps per env), whose mean
return is then ``nan``: runs at those batches add ``+task.max_cycles=500`` (the task pages'
cards). The task has continuous actions in
``[-1, 1]``, the global ``state`` for centralised critics (MAPPO's critic, MASAC's and
MADDPG's), its horizon as ``max_steps``, and its per-step metrics and constraint cost in
``(group, "info")``, which BenchMARL logs as ``collection/<group>/info/<metric>``.

The task's env transforms normalise the observations and the global state by running
statistics (:func:`mrenvs.integrations.torchrl.normalization_transforms`; ``reward_scale``
adds a constant factor on the rewards), and an experiment's envs start from the training seed
of its seed (:func:`mrenvs.core.seeding.training_seed`), apart from the benchmark's episodes.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

try:
    from benchmarl.environments import Task, TaskClass, task_config_registry
    from benchmarl.environments import tasks as benchmarl_environments
    from torchrl.data import Composite
    from torchrl.envs import EnvBase
except ImportError as exc:  # BenchMARL goes in without its dependencies, after the marl extra
    raise ImportError(f"mrenvs.integrations.benchmarl needs BenchMARL 1.5 over torchrl 0.11 (BenchMARL pins "
                      f"torchrl<0.12): pip install \"mrenvs[marl]\" && "
                      f"pip install --no-deps \"benchmarl>=1.5,<1.6\" (see the README): {exc}") from exc

from ..catalog import TASKS, task_module
from ..core.seeding import training_seed
from .torchrl import MultiRobotEnv, normalization_transforms

#: the environment name of the tasks in BenchMARL (``mrenvs/<task>``)
ENV_NAME = "mrenvs"
#: the folder with BenchMARL's configuration groups for mrenvs (``task/mrenvs/<task>.yaml``)
CONF_DIR = Path(__file__).resolve().parent / "conf"


def task_yaml(task: str) -> Path:
    """The BenchMARL task file of a task."""
    return CONF_DIR / "task" / ENV_NAME / f"{task}.yaml"


def read_task_yaml(path: str | Path) -> dict[str, Any]:
    """The configuration keywords of a task file (Hydra's ``defaults`` list aside)."""
    with open(path) as f:
        config = yaml.safe_load(f) or {}
    if not isinstance(config, dict):
        raise ValueError(f"{path}: a task file holds a mapping of configuration keywords, got {config!r}")
    config.pop("defaults", None)
    return config


def _native(env: EnvBase) -> MultiRobotEnv:
    """The mrenvs env under BenchMARL's transforms."""
    base = env
    while not isinstance(base, MultiRobotEnv) and hasattr(base, "base_env"):
        base = base.base_env
    if not isinstance(base, MultiRobotEnv):
        raise TypeError(f"expected an mrenvs MultiRobotEnv (possibly transformed), got {type(env).__name__}")
    return base


class MrenvsClass(TaskClass):
    """The BenchMARL task class of an mrenvs task (``name`` is the :class:`MrenvsTask` member's).

    Normalisation (:func:`mrenvs.integrations.torchrl.normalization_transforms`, BenchMARL's
    ``get_env_transforms``): ``normalize_observations`` (default on) puts a running observation
    normaliser in front of the actor and critic; ``reward_scale`` (default ``None``: none)
    multiplies the rewards by a constant. Both are attributes, set before the experiment is
    built. A trained actor acts on the statistics of its training env's normaliser
    (``agents.training.marl`` saves them with it).

    Seeding: an experiment with seed ``s`` builds its envs with the training seed of ``s``
    (:func:`mrenvs.core.seeding.training_seed`), so no training episode starts where a benchmark
    or evaluation episode (small seeds) does.
    """

    def __init__(self, name: str, config: dict[str, Any] | None) -> None:
        super().__init__(name, config)
        self.task = name.lower()
        self.normalize_observations = True
        self.reward_scale: float | None = None
        # a typo in a task file fails here, naming the key, not deep inside an experiment
        task_module(self.task).Task.Config.from_kwargs(**self.config)

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None,
                    device: Any) -> Callable[[], EnvBase]:
        if not continuous_actions:
            raise ValueError(f"mrenvs/{self.task} has continuous actions only")
        config = copy.deepcopy(self.config)
        env_seed = None if seed is None else training_seed(seed)
        return lambda: MultiRobotEnv(self.task, num_envs=num_envs, seed=env_seed, device=device, **config)

    def get_env_transforms(self, env: EnvBase) -> list[Any]:
        return normalization_transforms(self.group_map(env), observations=self.normalize_observations,
                                        reward_scale=self.reward_scale)

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return int(_native(env).sim.max_cycles)

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return _native(env).group_map

    def observation_spec(self, env: EnvBase) -> Composite:
        spec = env.full_observation_spec_unbatched.clone()
        for group in self.group_map(env):
            del spec[(group, "info")]
        del spec["state"]
        return spec

    def info_spec(self, env: EnvBase) -> Composite | None:
        spec = env.full_observation_spec_unbatched.clone()
        for group in self.group_map(env):
            del spec[(group, "observation")]
        del spec["state"]
        return spec

    def state_spec(self, env: EnvBase) -> Composite | None:
        return Composite({"state": env.full_observation_spec_unbatched["state"].clone()})

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    @staticmethod
    def env_name() -> str:
        return ENV_NAME


class _MrenvsTasks(Task):
    """The methods of :class:`MrenvsTask`, whose members are made from the catalogue."""

    @staticmethod
    def associated_class() -> type[MrenvsClass]:
        return MrenvsClass

    def get_from_yaml(self, path: str | None = None) -> MrenvsClass:
        """The task with the configuration of its task file (this package's, unless ``path``); a task
        without a file here runs its benchmark configuration (:func:`default_task_config`)."""
        name = self.name.lower()
        if path is None and not task_yaml(name).is_file():
            return self.get_task(config=default_task_config(name))
        return self.get_task(config=read_task_yaml(task_yaml(name) if path is None else path))


#: The mrenvs tasks in BenchMARL: one member per task of ``mrenvs.TASKS``, in its order
#: (``MrenvsTask.TARGET_ENCLOSING``, ...), made from the catalogue, so a new task is one too.
MrenvsTask = _MrenvsTasks("MrenvsTask", [(name.upper(), None) for name in TASKS], module=__name__,
                          qualname="MrenvsTask")


def default_task_config(task: str) -> dict[str, Any]:
    """The configuration of a task without a task file here: its benchmark configuration
    (``mrenvs.task_entry(task).benchmark_config``), what a shipped task file holds by default."""
    return dict(task_module(task).ENTRY.benchmark_config)


def register() -> None:
    """Make every task selectable as ``mrenvs/<task>`` (idempotent; done on import)."""
    missing = set(TASKS) - {member.name.lower() for member in MrenvsTask}
    if missing:  # pragma: no cover - guarded by tests/test_marl.py
        raise RuntimeError(f"MrenvsTask lacks the task(s) {sorted(missing)}")
    if MrenvsTask not in benchmarl_environments:
        benchmarl_environments.append(MrenvsTask)
    for member in MrenvsTask:
        task_config_registry[f"{ENV_NAME}/{member.name.lower()}"] = member
    from hydra.core.config_store import ConfigStore

    for name in TASKS:  # a task without a task file: its default, selected on the command line alike
        if not task_yaml(name).is_file():
            ConfigStore.instance().store(group=f"task/{ENV_NAME}", name=name, node=default_task_config(name))


register()


def main() -> None:
    """BenchMARL's Hydra entry point (``benchmarl/run.py``) with the mrenvs tasks registered and
    this package's ``conf/`` (whose ``config.yaml`` puts BenchMARL's own groups on the search
    path) as the primary configuration."""
    import hydra
    from benchmarl.hydra_config import load_experiment_from_hydra
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import DictConfig

    @hydra.main(version_base=None, config_path=str(CONF_DIR), config_name="config")
    def run(cfg: DictConfig) -> None:
        task_name = HydraConfig.get().runtime.choices.task
        load_experiment_from_hydra(cfg, task_name=task_name).run()

    run()


__all__ = ["CONF_DIR", "ENV_NAME", "MrenvsClass", "MrenvsTask", "default_task_config", "read_task_yaml",
           "register", "task_yaml"]

if __name__ == "__main__":
    main()
