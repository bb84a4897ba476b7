"""Robust aggregate statistics over training seeds x benchmark episodes (rliable's measures).

Following "Deep RL at the Edge of the Statistical Precipice" (Agarwal et al., 2021), a
learned method is scored by a matrix ``scores[run, episode]``: one row per independent
training seed, one column per seeded benchmark episode (the same initial condition for
every method, so the episodes are the strata). A policy without training seeds (the
expert, zero, random) is one row. Per metric this module gives

- the interquartile mean (IQM: the mean of the middle 50 % of all run-episode values) and
  the mean, each with a 95 % stratified-bootstrap percentile interval: every resample
  draws the episodes with replacement and, within each drawn episode, the runs with
  replacement (so both the seed-to-seed and the episode-to-episode variation widen it);
- the probability of improvement P(X better than Y) over a reference (the expert): per
  episode the Mann-Whitney statistic over all run pairs (ties count 1/2), averaged over
  episodes, with the same bootstrap interval;
- performance profiles: the fraction of run-episode values with the metric below each
  threshold tau (for a lower-is-better metric), with bootstrap bands.

The point estimates are rliable's own (``rliable.metrics``). The bootstrap is written out
here, vectorised in NumPy, because ``rliable.library`` imports the ``arch`` package,
whose releases allowed by rliable 1.2 (arch < 8) do not import under pandas 3; the
resampling scheme is rliable's ``StratifiedIndependentBootstrap`` with
``task_bootstrap=True``. The tests check the point estimates against rliable.

Metric direction: the task registry's ``main_metrics`` are errors and costs (lower is
better) except the safety margins in :data:`HIGHER_IS_BETTER`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

# main metrics where a larger value is better (a distance kept between robots)
HIGHER_IS_BETTER = frozenset({"min_distance"})
DEFAULT_REPS = 2000
LEVEL = 0.95


def lower_is_better(metric: str) -> bool:
    """Whether a smaller value of ``metric`` is better (see :data:`HIGHER_IS_BETTER`)."""
    return metric not in HIGHER_IS_BETTER


def score_matrix(values: np.ndarray) -> np.ndarray:
    """``values`` as a float matrix (runs, episodes); a 1-D array is one run.

    Raises ``ValueError`` for an empty matrix or one with non-finite values (rliable's
    measures are undefined there; the caller reports such a metric as not aggregated).
    """
    m = np.asarray(values, dtype=float)
    if m.ndim == 1:
        m = m[None, :]
    if m.ndim != 2 or m.size == 0:
        raise ValueError(f"scores must be a non-empty (runs, episodes) matrix, got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError(f"scores have {int(np.sum(~np.isfinite(m)))} non-finite values")
    return m


def iqm(scores: np.ndarray) -> float:
    """Interquartile mean of all run-episode values (rliable's ``aggregate_iqm``)."""
    from rliable import metrics

    return float(metrics.aggregate_iqm(score_matrix(scores)))


def mean(scores: np.ndarray) -> float:
    """Mean of all run-episode values."""
    return float(np.mean(score_matrix(scores)))


def _iqm_rows(samples: np.ndarray) -> np.ndarray:
    """IQM of each resample (``samples``: (reps, n)); scipy's trim_mean, as rliable uses."""
    from scipy.stats import trim_mean

    return trim_mean(samples, 0.25, axis=1)


def stratified_resamples(scores: np.ndarray, reps: int, rng: np.random.Generator) -> np.ndarray:
    """``reps`` stratified-bootstrap resamples of ``scores`` (runs, episodes): episodes drawn
    with replacement, and within each drawn episode the runs drawn with replacement.
    Returns (reps, runs, episodes)."""
    runs, episodes = scores.shape
    cols = rng.integers(0, episodes, size=(reps, 1, episodes))
    rows = rng.integers(0, runs, size=(reps, runs, episodes))
    return scores[rows, cols]


def interval(stat: Callable[[np.ndarray], np.ndarray], scores: np.ndarray, reps: int = DEFAULT_REPS,
             seed: int = 0) -> tuple[float, float]:
    """95 % percentile interval of ``stat`` (resamples (reps, n) -> (reps,)) over stratified
    bootstrap resamples of ``scores``."""
    m = score_matrix(scores)
    samples = stratified_resamples(m, reps, np.random.default_rng(seed)).reshape(reps, -1)
    values = stat(samples)
    tail = 100 * (1 - LEVEL) / 2
    return float(np.percentile(values, tail)), float(np.percentile(values, 100 - tail))


@dataclass(frozen=True)
class Estimate:
    """A point estimate and its 95 % stratified-bootstrap interval."""

    value: float
    low: float
    high: float

    def cell(self, digits: int = 4) -> str:
        """``value [low, high]`` (just the value where the interval is a point)."""
        text = f"{self.value:.{digits}g}"
        if self.low != self.high:
            text += f" [{self.low:.{digits - 1}g}, {self.high:.{digits - 1}g}]"
        return text


def iqm_estimate(scores: np.ndarray, reps: int = DEFAULT_REPS, seed: int = 0) -> Estimate:
    """IQM of ``scores`` (runs, episodes) with its stratified-bootstrap interval."""
    return Estimate(iqm(scores), *interval(_iqm_rows, scores, reps, seed))


def mean_estimate(scores: np.ndarray, reps: int = DEFAULT_REPS, seed: int = 0) -> Estimate:
    """Mean of ``scores`` (runs, episodes) with its stratified-bootstrap interval."""
    return Estimate(mean(scores), *interval(lambda s: s.mean(axis=1), scores, reps, seed))


def _improvement(x: np.ndarray, y: np.ndarray, lower: bool) -> np.ndarray:
    """P(X better than Y) per leading index: ``x`` (..., runs_x, episodes), ``y`` (...,
    runs_y, episodes); per episode over all run pairs (ties 1/2), averaged over episodes."""
    a, b = x[..., :, None, :], y[..., None, :, :]
    better = (a < b) if lower else (a > b)
    return (better + 0.5 * (a == b)).mean(axis=(-3, -2)).mean(axis=-1)


def probability_of_improvement(x: np.ndarray, y: np.ndarray, metric: str, reps: int = DEFAULT_REPS,
                               seed: int = 0) -> Estimate:
    """P(a run of X beats a run of Y on a random episode) for ``metric``'s direction.

    ``x`` and ``y`` are (runs, episodes) matrices on the same episodes (columns). The point
    value is rliable's ``probability_of_improvement`` (on negated scores where lower is
    better); the interval resamples the episodes jointly and each method's runs within
    each episode independently.
    """
    from rliable import metrics

    mx, my = score_matrix(x), score_matrix(y)
    if mx.shape[1] != my.shape[1]:
        raise ValueError(f"probability of improvement needs the same episodes: {mx.shape[1]} columns "
                         f"vs {my.shape[1]}")
    lower = lower_is_better(metric)
    sign = -1.0 if lower else 1.0
    value = float(metrics.probability_of_improvement(sign * mx, sign * my))
    rng = np.random.default_rng(seed)
    episodes = mx.shape[1]
    cols = rng.integers(0, episodes, size=(reps, 1, episodes))
    rx = mx[rng.integers(0, mx.shape[0], size=(reps, mx.shape[0], episodes)), cols]
    ry = my[rng.integers(0, my.shape[0], size=(reps, my.shape[0], episodes)), cols]
    values = _improvement(rx, ry, lower)
    tail = 100 * (1 - LEVEL) / 2
    return Estimate(value, float(np.percentile(values, tail)), float(np.percentile(values, 100 - tail)))


def performance_profile(scores: np.ndarray, taus: np.ndarray, metric: str, reps: int = DEFAULT_REPS,
                        seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fraction of run-episode values better than each ``tau`` (below it where lower is
    better, above it otherwise), with 95 % stratified-bootstrap bands: (profile, low, high)."""
    m = score_matrix(scores)
    taus = np.asarray(taus, float)

    def frac(values: np.ndarray) -> np.ndarray:
        better = values[..., None] < taus if lower_is_better(metric) else values[..., None] > taus
        return better.mean(axis=-2)

    profile = frac(m.reshape(-1))
    samples = stratified_resamples(m, reps, np.random.default_rng(seed)).reshape(reps, -1)
    boot = frac(samples)
    tail = 100 * (1 - LEVEL) / 2
    return profile, np.percentile(boot, tail, axis=0), np.percentile(boot, 100 - tail, axis=0)


def curve_band(curves: np.ndarray, reps: int = DEFAULT_REPS, seed: int = 0) -> tuple[np.ndarray, ...]:
    """Mean over runs of ``curves`` (runs, points) and its 95 % bootstrap band over runs
    (a learning curve's seed-to-seed spread): (mean, low, high)."""
    c = np.asarray(curves, float)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, c.shape[0], size=(reps, c.shape[0]))
    boot = np.nanmean(c[idx], axis=1)
    tail = 100 * (1 - LEVEL) / 2
    return np.nanmean(c, axis=0), np.nanpercentile(boot, tail, axis=0), np.nanpercentile(boot, 100 - tail,
                                                                                          axis=0)


def aggregate_rows(task: str, scores: dict[str, dict[str, np.ndarray]], reference: str | None = "expert",
                   reps: int = DEFAULT_REPS, seed: int = 0) -> list[dict[str, object]]:
    """One row per (method, metric) of ``task``: runs, episodes, IQM and mean with their
    intervals, and the probability of improvement over ``reference`` (nan for the reference
    itself, or where it is missing). ``scores[method][metric]`` is a (runs, episodes) matrix;
    a metric with non-finite values is counted (``finite``) but not aggregated (nan)."""
    nan = float("nan")
    rows = []
    for method, per_metric in scores.items():
        for metric, values in per_metric.items():
            m = np.asarray(values, float)
            m = m[None, :] if m.ndim == 1 else m
            row: dict[str, object] = {"task": task, "method": method, "metric": metric, "runs": m.shape[0],
                                      "episodes": m.shape[1], "finite": int(np.isfinite(m).sum())}
            ok = bool(np.all(np.isfinite(m)))
            for name, est in (("iqm", iqm_estimate), ("mean", mean_estimate)):
                e = est(m, reps, seed) if ok else Estimate(nan, nan, nan)
                row.update({name: e.value, f"{name}_low": e.low, f"{name}_high": e.high})
            ref = scores.get(reference, {}).get(metric) if reference else None
            poi = Estimate(nan, nan, nan)
            if ok and method != reference and ref is not None and np.all(np.isfinite(ref)):
                poi = probability_of_improvement(m, ref, metric, reps, seed)
            row.update({"poi": poi.value, "poi_low": poi.low, "poi_high": poi.high})
            rows.append(row)
    return rows


def render_aggregate(rows: list[dict[str, object]], reference: str = "expert") -> str:
    """Markdown for one task's :func:`aggregate_rows`: IQM, mean and probability of
    improvement tables (method rows, metric columns), each ``value [95 % CI]``."""
    methods = list(dict.fromkeys(str(r["method"]) for r in rows))
    metrics = list(dict.fromkeys(str(r["metric"]) for r in rows))
    at = {(r["method"], r["metric"]): r for r in rows}

    def cell(r: dict[str, object], key: str) -> str:
        value = float(r[key])  # type: ignore[arg-type]
        if not np.isfinite(value):
            total = int(r["runs"]) * int(r["episodes"])  # type: ignore[call-overload]
            return "—" if key == "poi" else f"n/a ({r['finite']}/{total} finite)"
        return Estimate(value, float(r[f"{key}_low"]), float(r[f"{key}_high"])).cell()  # type: ignore[arg-type]

    def arrow(metric: str) -> str:
        return f"{metric} ({'lower' if lower_is_better(metric) else 'higher'} is better)"

    parts = []
    for key, title in (("iqm", "Interquartile mean [95 % CI]"), ("mean", "Mean [95 % CI]"),
                       ("poi", f"Probability of improvement over {reference} [95 % CI]")):
        head = "| method | runs x episodes | " + " | ".join(arrow(m) for m in metrics) + " |"
        lines = [f"{title}:", "", head, "|---|---|" + "---|" * len(metrics)]
        for method in methods:
            first = at[(method, metrics[0])]
            lines.append(f"| {method} | {first['runs']} x {first['episodes']} | "
                         + " | ".join(cell(at[(method, m)], key) for m in metrics) + " |")
        parts.append("\n".join(lines))
    return "\n\n".join(parts) + "\n"
