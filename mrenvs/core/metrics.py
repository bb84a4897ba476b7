"""A task's metrics: what each measures, its unit, which way is better and how an episode that
ended early scores.

Each task declares its metrics once, beside its other registry data
(:class:`~mrenvs.core.registry.TaskEntry` ``metrics`` in ``mrenvs/<task>_v<N>.py``); the
benchmark's tables, bar charts and performance profiles, the stress suite and anything that
compares policies read the declaration from there.

An episode that ends early (a termination: the task's failure) must not score well just
because it stopped accumulating errors, costs or counts. Every metric says how such an
episode scores (:data:`ON_FAILURE`):

- ``"worst"``: worst-case imputation. The episode takes the worst value the metric has in
  the comparison it is part of (every episode of every policy compared on the task), so it
  ranks at or below every episode that ran to the horizon, whatever its own value. A
  non-finite value (a statistic over a window the episode never reached, a time to
  converge that never came) is imputed the same way;
- ``"conditional"``: the metric is reported conditional on success: early-ended episodes
  are left out (``nan``) and the success rate is shown beside it;
- ``"outcome"``: the metric *is* the failure outcome (a 0/1 failure flag): an early-ended
  episode scores the failed value, any other its own.

A fourth rule, holding the value reached at the end over the rest of the horizon, is not
offered: a final-state error frozen where a policy fails early is exactly how failing
could pay.

:func:`failure_aware_scores` applies the rules to a comparison; it is the one function that
tables, plots, the stress suite and a grader share.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Literal

import numpy as np

#: how an early-ended episode scores (module docs)
ON_FAILURE = ("worst", "conditional", "outcome")
#: which way is better
DIRECTIONS = ("lower", "higher")
#: what a metric's values are: a real number, a count of steps or events, a 0/1 outcome
KINDS = ("continuous", "count", "binary")


@dataclasses.dataclass(frozen=True)
class Metric:
    """One metric of a task's episode summary (``key``) or of its per-step metrics.

    ``label``: what it measures, in the paper's terms; ``unit``: the unit of its values (a
    mixed norm names its parts); ``direction``: ``"lower"`` or ``"higher"`` is better;
    ``kind``: one of :data:`KINDS`; ``on_failure``: one of :data:`ON_FAILURE`.
    """

    key: str
    label: str
    unit: str
    direction: Literal["lower", "higher"] = "lower"
    kind: Literal["continuous", "count", "binary"] = "continuous"
    on_failure: Literal["worst", "conditional", "outcome"] = "worst"

    def __post_init__(self) -> None:
        if not self.key or not self.unit.strip():
            raise ValueError(f"Metric {self.key!r}: key and unit must be non-empty")
        if self.direction not in DIRECTIONS:
            raise ValueError(f"Metric {self.key!r}: direction must be one of {DIRECTIONS}, "
                             f"got {self.direction!r}")
        if self.kind not in KINDS:
            raise ValueError(f"Metric {self.key!r}: kind must be one of {KINDS}, got {self.kind!r}")
        if self.on_failure not in ON_FAILURE:
            raise ValueError(f"Metric {self.key!r}: on_failure must be one of {ON_FAILURE}, "
                             f"got {self.on_failure!r}")
        if self.on_failure == "outcome" and self.kind != "binary":
            raise ValueError(f"Metric {self.key!r}: only a binary metric can be the failure outcome")

    @property
    def lower_is_better(self) -> bool:
        return self.direction == "lower"

    def worst(self, values: np.ndarray) -> float:
        """The worst finite value of ``values`` in this metric's direction (``nan`` if none)."""
        v = np.asarray(values, dtype=float)
        v = v[np.isfinite(v)]
        if len(v) == 0:
            return float("nan")
        return float(v.max() if self.lower_is_better else v.min())


def failure_aware_scores(metric: Metric, values: Mapping[str, np.ndarray],
                         ended_early: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Each policy's episode values of ``metric`` scored by its ``on_failure`` rule.

    ``values[policy]`` and ``ended_early[policy]`` are arrays of the same shape (any shape,
    e.g. runs x episodes): the raw summary values (``nan`` for a missing one) and whether
    each episode ended before the horizon. All policies in ``values`` form the comparison
    whose worst value ``"worst"`` imputes; the result has the same keys and shapes.
    """
    out: dict[str, np.ndarray] = {}
    raw = {p: np.asarray(v, dtype=float) for p, v in values.items()}
    early = {}
    for p, v in raw.items():
        if p not in ended_early:
            raise KeyError(f"failure_aware_scores: no ended_early flags for {p!r}")
        e = np.asarray(ended_early[p], dtype=bool)
        if e.shape != v.shape:
            raise ValueError(f"failure_aware_scores: {p!r} has values of shape {v.shape} and "
                             f"ended_early of shape {e.shape}")
        early[p] = e
    if metric.on_failure == "outcome":  # an early end is the failure the flag records
        failed = 1.0 if metric.lower_is_better else 0.0
        return {p: np.where(early[p], failed, v) for p, v in raw.items()}
    if metric.on_failure == "conditional":
        return {p: np.where(early[p], np.nan, v) for p, v in raw.items()}
    worst = metric.worst(np.concatenate([v.ravel() for v in raw.values()])) if raw else float("nan")
    for p, v in raw.items():
        out[p] = np.where(early[p] | ~np.isfinite(v), worst, v)
    return out


def metric_table(metrics: tuple[Metric, ...]) -> dict[str, Metric]:
    """``{key: metric}`` of ``metrics``; raises ``ValueError`` on a key declared twice."""
    table: dict[str, Metric] = {}
    for m in metrics:
        if not isinstance(m, Metric):
            raise TypeError(f"expected a Metric, got {m!r}")
        if m.key in table:
            raise ValueError(f"metric {m.key!r} declared twice")
        table[m.key] = m
    return table


__all__ = ["DIRECTIONS", "KINDS", "ON_FAILURE", "Metric", "failure_aware_scores", "metric_table"]
