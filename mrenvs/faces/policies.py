"""Where the faces find a task's expert without importing the expert package.

The simulation core never imports :mod:`baselines`: an expert package makes its
controllers known, and a face that needs one (the ego faces' teammates, the SB3 face's
ego and residual modes) asks for it by task name. Two ways to make an expert known:

* in-process: ``register_expert_factory("target_enclosing", factory)`` (:mod:`baselines`
  registers its experts this way when it is imported);
* declared: a task's registry entry names it, ``TaskEntry(expert="package.module:Class")``
  (``import mrenvs`` passes every entry's name to :func:`declare_expert`), imported the first
  time the task's expert is asked for;
* installed: an entry point in the group ``mrenvs.experts`` named after the task, e.g. in
  ``pyproject.toml``::

      [project.entry-points."mrenvs.experts"]
      target_enclosing = "baselines:TargetEnclosingExpert"

  loaded the first time the task's expert is asked for (so ``import mrenvs`` imports no
  expert code).

An expert factory is called as ``factory(public, agent_ids=None, num_envs=1, **options)``
(``public``: :class:`mrenvs.faces.parallel.PublicInfo`; ``agent_ids``: the agents it
commands, ``None`` for all) and returns a batched policy with ``reset(env_ids=None)``
and ``act(obs)``: observations ``(num_envs, n, obs_dim)`` to normalised actions
``(num_envs, n, act_dim)``; every expert class of :mod:`baselines` is one.

Policies by spec, as the benchmark, the stress suite and the viewer name them
(:func:`make_policy`): the reference policies are the library's own (``expert[:KEY=VALUE...]``,
the registered expert with options, e.g. ``expert:post_T=hold``; ``zero``, all-zero normalised
actions; ``random``, uniform ones in ``[-1, 1]``, seeded), and any other spec (a checkpoint
``ppo:RUN``, a zoo entry ``zoo:TASK/METHOD/seed_K``) goes to the loader an installed package
declares in the entry-point group ``mrenvs.policy_specs`` (the learning code's,
``agents.policies.specs:make_batch_policy``).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from importlib import metadata
from typing import Any

import numpy as np

#: the entry-point group an installed expert package declares its factories in
ENTRY_POINT_GROUP = "mrenvs.experts"
#: the entry-point group of the loaders of learned policies' specs
POLICY_SPEC_GROUP = "mrenvs.policy_specs"
#: the specs (or spec prefixes, for the expert's options) of the reference policies
REFERENCE_POLICIES = ("expert", "zero", "random")

ExpertFactory = Callable[..., Any]

_FACTORIES: dict[str, ExpertFactory] = {}
#: experts named by ``"package.module:attribute"``, imported when first asked for
_DECLARED: dict[str, str] = {}


class NoExpertError(LookupError):
    """No expert factory is registered or installed for a task."""


def register_expert_factory(task: str, factory: ExpertFactory) -> None:
    """Make ``factory`` the expert of ``task`` in this process (replaces an earlier one)."""
    if not callable(factory):
        raise TypeError(f"the expert factory of {task!r} must be callable, got {factory!r}")
    _FACTORIES[task] = factory


def declare_expert(task: str, path: str) -> None:
    """Name the expert of ``task`` as ``"package.module:attribute"``: nothing is imported until
    the task's expert is asked for (:func:`expert_factory`); a registered factory comes first."""
    module, sep, attribute = path.partition(":")
    if not (module and sep and attribute):
        raise ValueError(f"the expert of {task!r} must be named 'package.module:attribute', got {path!r}")
    _DECLARED[task] = path


def registered_tasks() -> list[str]:
    """Tasks with an expert factory: registered or declared in-process, or installed as entry
    points."""
    installed = {ep.name for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}
    return sorted(set(_FACTORIES) | set(_DECLARED) | installed)


def expert_factory(task: str) -> ExpertFactory:
    """The expert factory of ``task``: the in-process registry first, then the declared name,
    then the entry points.

    Raises :class:`NoExpertError` naming the task if none has one, ``ImportError`` naming the
    task if its declared expert cannot be imported.
    """
    factory = _FACTORIES.get(task)
    if factory is not None:
        return factory
    if task in _DECLARED:
        module, _, attribute = _DECLARED[task].partition(":")
        try:
            factory = getattr(importlib.import_module(module), attribute)
        except (ImportError, AttributeError) as exc:
            raise ImportError(f"the expert of task {task!r}, {_DECLARED[task]!r} (its TaskEntry.expert), "
                              f"cannot be loaded: {exc}") from exc
        register_expert_factory(task, factory)
        return factory
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP, name=task):
        factory = ep.load()  # importing the package may register it (and its siblings) too
        register_expert_factory(task, factory)
        return factory
    raise NoExpertError(
        f"no expert for task {task!r}: register one with "
        f"mrenvs.faces.policies.register_expert_factory({task!r}, factory), name it in the "
        "task's registry entry (TaskEntry(expert='package.module:Class')), declare an "
        f"entry point {task} in the group {ENTRY_POINT_GROUP!r} (installed with the "
        "expert package, e.g. pip install -e .), or pass your own teammates= policy")


def make_expert(public: Any, agent_ids: np.ndarray | None = None, num_envs: int = 1,
                **options: Any) -> Any:
    """The batched expert of ``public.task`` for the agents ``agent_ids`` (see the module docs)."""
    return expert_factory(public.task)(public, agent_ids=agent_ids, num_envs=num_envs, **options)


def make_teammates(teammates: Any, public: Any, agent_ids: np.ndarray, num_envs: int) -> Any:
    """The teammates' batched policy from a face's ``teammates=`` argument.

    ``"expert"``: the task's expert (:func:`expert_factory`); an object with ``act``: that
    policy itself; any other callable: a factory called as
    ``teammates(public, agent_ids=agent_ids, num_envs=num_envs)``.
    """
    if isinstance(teammates, str):
        if teammates != "expert":
            raise ValueError(f"teammates must be 'expert', a policy or a factory, got {teammates!r}")
        return make_expert(public, agent_ids=agent_ids, num_envs=num_envs)
    if hasattr(teammates, "act"):
        return teammates
    if callable(teammates):
        return teammates(public, agent_ids=agent_ids, num_envs=num_envs)
    raise TypeError(f"teammates must be 'expert', a policy with act() or a factory, got {teammates!r}")


__all__ = ["ENTRY_POINT_GROUP", "ExpertFactory", "NoExpertError", "declare_expert", "expert_factory",
           "make_expert", "make_teammates", "register_expert_factory", "registered_tasks"]


class ZeroBatch:
    """All-zero normalised actions: the plant left to itself."""

    def __init__(self, public: Any, num_envs: int) -> None:
        self.shape = (num_envs, len(public.agents), public.act_high.shape[0])

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros(self.shape)


class RandomBatch:
    """Uniform normalised actions in ``[-1, 1]`` from a seeded generator."""

    def __init__(self, public: Any, num_envs: int, seed: int = 0) -> None:
        self.shape = (num_envs, len(public.agents), public.act_high.shape[0])
        self.rng = np.random.default_rng(seed)

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, self.shape)


def is_reference(spec: str) -> bool:
    """Whether ``spec`` names a reference policy (``expert[:options]``, ``zero``, ``random``)."""
    return spec in REFERENCE_POLICIES or spec.startswith("expert:")


def reference_policy(spec: str, public: Any, num_envs: int, seed: int = 0) -> Any:
    """The batched reference policy ``spec`` for ``num_envs`` envs of ``public.task``;
    ``seed`` seeds ``random``. Raises ``ValueError`` naming a spec that is not one."""
    if spec == "zero":
        return ZeroBatch(public, num_envs)
    if spec == "random":
        return RandomBatch(public, num_envs, seed)
    if spec == "expert" or spec.startswith("expert:"):
        options = {}
        for item in spec.split(":")[1:]:
            key, eq, value = item.partition("=")
            if not eq or not key:
                raise ValueError(f"{spec!r}: expert options are expert:KEY=VALUE[:KEY=VALUE...]")
            options[key] = _literal(value)
        return make_expert(public, None, num_envs, **options)
    raise ValueError(f"{spec!r} is not a reference policy ({', '.join(REFERENCE_POLICIES)})")


def make_policy(spec: str, public: Any, num_envs: int = 1, seed: int = 0) -> Any:
    """The batched policy ``spec`` (see the module docs): a reference policy, else what the
    installed loader of the group ``mrenvs.policy_specs`` makes of it; ``ValueError`` when no
    loader is installed."""
    if is_reference(spec):
        return reference_policy(spec, public, num_envs, seed)
    loaders = sorted(metadata.entry_points(group=POLICY_SPEC_GROUP), key=lambda ep: ep.name)
    if not loaders:
        raise ValueError(f"policy {spec!r}: not a reference policy ({', '.join(REFERENCE_POLICIES)}), "
                         f"and no loader of learned policies is installed (entry-point group "
                         f"{POLICY_SPEC_GROUP!r}; pip install -e . declares agents' own)")
    return loaders[0].load()(spec, public, num_envs, seed)


def _literal(text: str) -> Any:
    """An option's value: an int, a float, a boolean, else the text."""
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)
