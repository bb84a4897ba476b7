"""A task's registry entry: how the project around the simulation uses a task.

The :class:`~mrenvs.core.task.Task` subclass holds the simulation hooks only. Everything
else a task contributes (its Gymnasium ids, the configurations the shared checker tests
run, the benchmark's episodes and the metrics it tabulates) lives in one
:class:`TaskEntry`, declared as ``ENTRY`` in the task's versioned module
(``mrenvs/<task>_v<N>.py``) and found with :func:`mrenvs.task_entry`.
"""

from __future__ import annotations

import dataclasses
import re
from typing import Any

from .metrics import Metric, metric_table
from .task import Task

#: a Gymnasium id's face: ``"team"`` (one agent acts for the whole team), ``"ego"`` (one
#: robot learns, its teammates run the registered expert), their residual forms
#: ``"residual"`` and ``"ego_residual"`` (the action corrects the expert's,
#: :mod:`mrenvs.faces.residual`), or ``(face, default_kwargs)``; an ego face names a learner
#: other than the first agent as ``"ego:<agent>"`` (e.g. ``"ego:enemy_0"``)
GymFace = str | tuple[str, dict[str, Any]]

#: ``TaskEntry.expert``: ``"package.module:attribute"``
EXPERT_PATH = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*$")

#: the faces a Gymnasium id can have
FACES = ("team", "ego", "residual", "ego_residual")


def parse_face(face: GymFace) -> tuple[str, dict[str, Any], str | None]:
    """``(face name, default kwargs, learner agent or None)`` of a :data:`GymFace`."""
    spec, kwargs = (face, {}) if isinstance(face, str) else face
    name, _, learner = spec.partition(":")
    if name not in FACES:
        raise ValueError(f"unknown face {name!r} (faces: {', '.join(map(repr, FACES))})")
    if learner and not name.startswith("ego"):
        raise ValueError(f"face {spec!r}: only an ego face names its learner")
    return name, dict(kwargs), learner or None


@dataclasses.dataclass(frozen=True)
class TaskEntry:
    """Registry entry of one task (see the module docs).

    ``test_configs``: keyword sets for ``parallel_env`` that the shared checker tests run;
    ``benchmark_config``: the configuration of the benchmark's (and training's) episodes;
    ``main_metrics``: episode-summary keys the benchmark tabulates;
    ``main_series``: the per-step metric whose max over agents is plotted over time;
    ``metrics``: the :class:`~mrenvs.core.metrics.Metric` declaration (label, unit, direction,
    kind, how an early-ended episode scores) of every main metric, of the main series and of
    any other key the project compares policies on (the stress suite's score); read them with
    :meth:`metric`;
    ``expert``: where the task's expert is, ``"package.module:Class"`` (``None``: the task has
    none, or :mod:`baselines` registers it by name). A string, never an import: the simulation
    layers stay below the experts; ``import mrenvs`` hands it to the expert registry
    (:func:`mrenvs.faces.policies.declare_expert`), which imports it when the expert is asked for.
    """

    task: type[Task]
    gym_ids: dict[str, GymFace] = dataclasses.field(default_factory=dict)
    test_configs: tuple[dict[str, Any], ...] = ({},)
    benchmark_config: dict[str, Any] = dataclasses.field(default_factory=dict)
    main_metrics: tuple[str, ...] = ()
    main_series: str = ""
    metrics: tuple[Metric, ...] = ()
    expert: str | None = None

    def __post_init__(self) -> None:
        if self.expert is not None and not EXPERT_PATH.match(str(self.expert)):
            raise ValueError(f"TaskEntry.expert must be 'package.module:Class', got {self.expert!r}")
        if not (isinstance(self.task, type) and issubclass(self.task, Task)):
            raise TypeError(f"TaskEntry.task must be a Task subclass, got {self.task!r}")
        for gym_id, face in self.gym_ids.items():
            try:
                parse_face(face)
            except ValueError as err:
                raise ValueError(f"{gym_id}: {err}") from None
        for cfg in (*self.test_configs, self.benchmark_config):
            self.task.Config.from_kwargs(**cfg)  # a typo fails at import, not in a benchmark
        table = metric_table(self.metrics)
        if self.metrics:  # a declared table covers what the benchmark shows
            missing = [k for k in (*self.main_metrics, self.main_series) if k and k not in table]
            if missing:
                raise ValueError(f"{self.task.name}: no Metric declared for {', '.join(missing)}")

    def metric(self, key: str) -> Metric:
        """The declared :class:`~mrenvs.core.metrics.Metric` of ``key``; a key the task does not
        declare gets a lower-is-better continuous metric imputed its worst on an early end, with
        a unit saying it is not declared."""
        for m in self.metrics:
            if m.key == key:
                return m
        return Metric(key, key, "unit not declared")

    @property
    def name(self) -> str:
        return self.task.name
