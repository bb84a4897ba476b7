"""Reproducing the papers: run a task's expert, record what the figures need, draw them.

This is an application layer on top of :mod:`baselines` (like :mod:`mrenvs.apps.grade` and
:mod:`mrenvs.apps.play`): the simulation packages never import it. Every task has the same
two entry points::

    run = run_expert("target_enclosing", {"scenario": "paper"}, num_envs=1, record=True)
    run.summaries[0]["radius_error_max"], run.trace["t"], run.trace["pose"]
    paths = draw_paper_figures("target_enclosing", "out/figures")

and a module ``baselines.reproduce.<task>`` with the task's ``record(task, expert)`` (the
per-step arrays its figures and reproduction tests read) and its
``draw_paper_figures(out_dir, **config)``; optionally ``summary_extras(task, expert, env_ids)``,
one dict per env of ``env_ids`` that :func:`run_expert` adds to each summary when its episode
ends (what the expert itself knows of it, e.g. its own transmission counts). From the shell::

    python -m baselines.reproduce target_enclosing out/figures
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from baselines import make_expert_core
from mrenvs.core.episodes import run_episodes
from mrenvs.core.sim import BatchedSim
from mrenvs.faces.parallel import public_info

Recorder = Callable[[Any, Any], Mapping[str, Any]]


@dataclasses.dataclass
class ExpertRun:
    """One batch of expert episodes.

    ``summaries``: the episode summary of every env (at its end: termination or truncation);
    ``trace``: per recorded instant (the start, then every ``record_every`` steps), the
    task recorder's arrays stacked along a new first axis, plus ``t`` ``(T, E)``; empty when
    not recorded. ``sim`` and ``expert`` are left at the end of the run.
    """

    summaries: list[dict[str, Any]]
    trace: dict[str, np.ndarray]
    sim: BatchedSim
    expert: Any


def task_reproduction(task: str):
    """The module ``baselines.reproduce.<task>`` (``record``, ``draw_paper_figures``)."""
    import mrenvs

    if task not in mrenvs.TASKS:
        raise ValueError(f"unknown task {task!r}; tasks are {list(mrenvs.TASKS)}")
    return importlib.import_module(f"baselines.reproduce.{task}")


def run_expert(task: str, config: Mapping[str, Any] | None = None, *, num_envs: int = 1,
               seed: int = 0, expert_options: Mapping[str, Any] | None = None,
               record: bool = False, record_every: int = 1) -> ExpertRun:
    """Run the expert of ``task`` on ``num_envs`` envs of ``config`` until every env's episode ended.

    The expert reads only observations and the public parameters (as any policy does);
    the recorder reads the simulator, for diagnostics and figures. Env ``i`` is seeded
    with ``seed + i``.
    """
    import mrenvs

    if not isinstance(record_every, int) or record_every < 1:
        raise ValueError(f"record_every must be an integer >= 1, got {record_every!r}")
    task_cls = mrenvs.task_module(task).Task
    cfg = task_cls.Config.from_kwargs(**dict(config or {}))
    sim = BatchedSim(task_cls, cfg, num_envs=num_envs)
    expert = make_expert_core(public_info(sim.task), num_envs=num_envs, **dict(expert_options or {}))
    expert.reset()
    reproduction = task_reproduction(task)
    recorder: Recorder | None = reproduction.record if record else None
    extras = getattr(reproduction, "summary_extras", None)

    def add_extras(ids: np.ndarray, ended: list[dict[str, Any]]) -> None:
        for summary, extra in zip(ended, extras(sim.task, expert, ids)):
            summary.update(extra)

    batch = run_episodes(sim, expert, seed, record_every=record_every,
                         record=None if recorder is None else (lambda task: recorder(task, expert)),
                         on_end=None if extras is None else add_extras)
    return ExpertRun(summaries=batch.summaries, trace=batch.trace, sim=sim, expert=expert)


def draw_paper_figures(task: str, out_dir: str | Path, **config: Any) -> list[Path]:
    """Re-run the expert on the paper's scenario (``config`` overrides it) and write the
    paper's figures as PNG into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return list(task_reproduction(task).draw_paper_figures(out, **config))


__all__ = ["ExpertRun", "draw_paper_figures", "run_expert", "task_reproduction"]
