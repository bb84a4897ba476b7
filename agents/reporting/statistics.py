"""Aggregate statistics over training seeds x benchmark episodes, the training seed as the unit.

A learned method is a matrix ``scores[run, episode]``: one row per independent training seed,
one column per seeded benchmark episode (the same initial conditions for every method). The
five seeds' policies play all the episodes, so the values of one row move together: a seed
that collapsed is bad on every episode. The statistics therefore treat the *seed* as the
independent unit:

- each seed is first reduced to its score, the mean over its episodes; the aggregates are
  over these per-seed scores: the **mean over seeds** (a collapsed seed counts as one
  ``1/n_seeds`` of the row) and the **IQM over seeds** (rliable's interquartile mean of the
  per-seed scores; with five seeds the mean of the middle three);
- intervals come from a **hierarchical bootstrap**: every resample draws the seeds with
  replacement, then, within each drawn seed, its episodes with replacement. The 95 % interval
  is the *expanded* percentile interval (Hesterberg, "What teachers should know about the
  bootstrap", 2015): the percentiles are taken at the levels ``Phi(-+ sqrt(n/(n-1)) t_{n-1,
  0.975})``, where ``n`` is the number of independent units, so that it covers at the
  nominal rate with as few as five seeds (the plain percentile interval of a mean of five
  units covers about 85 % of the time; ``tests/test_statistics.py`` measures both);
- the **probability of improvement** P(X better than Y) is, per seed of X, the fraction of
  (episode, seed of Y) pairs on which it is better (ties 1/2, the same episode for both),
  averaged over X's seeds (rliable's ``probability_of_improvement`` with the episodes as
  its tasks); its interval resamples X's seeds, Y's seeds and X's episodes within each of its
  drawn seeds, each episode compared with Y on the same episode;
- **performance profiles**: per seed the fraction of its episodes better than tau, averaged
  over seeds, with the same hierarchical bands.

A policy without training seeds (the expert, zero, random: deterministic given the episode)
is a single row; resampling its one seed changes nothing, so its interval resamples its
episodes, the episode being its unit (``n`` = the episodes).

An interval that contains 0.5 (a probability of improvement) or the reference's value (a
mean) does not tell the two apart: the tables mark such a cell "≈" (not distinguishable).

Before any statistic, each metric's episodes are scored by the rule the task declares for an
episode that ended early (:func:`mrenvs.core.metrics.failure_aware_scores`): the values here
are already failure-aware. The point estimates of the IQM and the probability of improvement
are rliable's (``rliable.metrics``); the resampling is written out here, vectorised in NumPy,
because ``rliable.library`` imports the ``arch`` package, whose releases allowed by rliable 1.2
do not import under pandas 3, and because rliable's bootstrap resamples runs within tasks,
not tasks within runs.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

import mrenvs
from mrenvs.core.metrics import Metric, failure_aware_scores

DEFAULT_REPS = 10000
LEVEL = 0.95
#: the cell mark of an interval that does not tell a method from the reference
NOT_DISTINGUISHABLE = "≈"


def metric_of(task: str, key: str) -> Metric:
    """The task's declared :class:`~mrenvs.core.metrics.Metric` of ``key``."""
    return mrenvs.task_entry(task).metric(key)


def lower_is_better(task: str, key: str) -> bool:
    """Whether a smaller value of ``key`` is better on ``task`` (the task's declaration)."""
    return metric_of(task, key).lower_is_better


def score_matrix(values: np.ndarray, allow_nan: bool = False) -> np.ndarray:
    """``values`` as a float matrix (runs, episodes); a 1-D array is one run.

    Raises ``ValueError`` for an empty matrix or, unless ``allow_nan`` (a metric reported
    conditional on success), one with non-finite values.
    """
    m = np.asarray(values, dtype=float)
    if m.ndim == 1:
        m = m[None, :]
    if m.ndim != 2 or m.size == 0:
        raise ValueError(f"scores must be a non-empty (runs, episodes) matrix, got shape {m.shape}")
    bad = ~np.isfinite(m) if not allow_nan else np.isinf(m)
    if bad.any():
        raise ValueError(f"scores have {int(bad.sum())} non-finite values")
    return m


def units(scores: np.ndarray) -> int:
    """The independent units of ``scores`` (runs, episodes): its seeds, or its episodes where it
    is a single run (a policy without training seeds)."""
    return scores.shape[0] if scores.shape[0] > 1 else scores.shape[1]


def levels(n: int) -> tuple[float, float]:
    """The percentile levels (in %) of the expanded 95 % percentile interval for ``n`` units."""
    if n < 2:
        return 100 * (1 - LEVEL) / 2, 100 * (1 + LEVEL) / 2
    from scipy.stats import norm, t

    z = np.sqrt(n / (n - 1)) * t.ppf((1 + LEVEL) / 2, n - 1)
    tail = 100 * float(norm.cdf(-z))
    return tail, 100 - tail


def per_seed(scores: np.ndarray) -> np.ndarray:
    """Each run's score: the mean over its episodes (over its finite ones: a conditional metric)."""
    m = np.asarray(scores, float)
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a seed with no finite episode: nan
            return np.nanmean(m, axis=-1)


def hierarchical_resamples(scores: np.ndarray, reps: int, rng: np.random.Generator) -> np.ndarray:
    """``reps`` hierarchical-bootstrap resamples of ``scores`` (runs, episodes): the runs drawn
    with replacement, then within each drawn run its episodes with replacement.
    Returns (reps, runs, episodes)."""
    runs, episodes = scores.shape
    seeds = rng.integers(0, runs, size=(reps, runs, 1))
    cols = rng.integers(0, episodes, size=(reps, runs, episodes))
    return scores[seeds, cols]


def _iqm_rows(seed_scores: np.ndarray) -> np.ndarray:
    """IQM over the last axis (scipy's trim_mean, as rliable uses)."""
    from scipy.stats import trim_mean

    return np.asarray(trim_mean(seed_scores, 0.25, axis=-1))


def iqm(scores: np.ndarray) -> float:
    """IQM over seeds of the per-seed scores (rliable's ``aggregate_iqm`` of the seeds' means)."""
    from rliable import metrics

    return float(metrics.aggregate_iqm(per_seed(score_matrix(scores))[:, None]))


def mean(scores: np.ndarray) -> float:
    """Mean over seeds of the per-seed scores (each seed's episode mean)."""
    return float(np.nanmean(per_seed(score_matrix(scores, allow_nan=True))))


def interval(stat: Callable[[np.ndarray], np.ndarray], scores: np.ndarray, reps: int = DEFAULT_REPS,
             seed: int = 0, allow_nan: bool = False) -> tuple[float, float]:
    """Expanded 95 % percentile interval of ``stat`` (per-seed scores (reps, runs) -> (reps,))
    over hierarchical-bootstrap resamples of ``scores``."""
    m = score_matrix(scores, allow_nan)
    values = stat(per_seed(hierarchical_resamples(m, reps, np.random.default_rng(seed))))
    lo, hi = levels(units(m))
    return float(np.nanpercentile(values, lo)), float(np.nanpercentile(values, hi))


@dataclass(frozen=True)
class Estimate:
    """A point estimate and its 95 % hierarchical-bootstrap interval."""

    value: float
    low: float
    high: float

    def cell(self, digits: int = 4) -> str:
        """``value [low, high]`` (just the value where the interval is a point)."""
        text = f"{self.value:.{digits}g}"
        if self.low != self.high:
            text += f" [{self.low:.{digits - 1}g}, {self.high:.{digits - 1}g}]"
        return text

    def contains(self, level: float) -> bool:
        """Whether ``level`` lies in the interval (the estimate does not tell it apart)."""
        return bool(self.low <= level <= self.high)


def iqm_estimate(scores: np.ndarray, reps: int = DEFAULT_REPS, seed: int = 0) -> Estimate:
    """IQM over seeds of ``scores`` (runs, episodes) with its interval."""
    return Estimate(iqm(scores), *interval(_iqm_rows, scores, reps, seed))


def mean_estimate(scores: np.ndarray, reps: int = DEFAULT_REPS, seed: int = 0) -> Estimate:
    """Mean over seeds of ``scores`` (runs, episodes) with its interval (nan-aware: a metric
    reported conditional on success)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return Estimate(mean(scores), *interval(lambda s: np.nanmean(s, axis=-1), scores, reps, seed,
                                                allow_nan=True))


def _better(a: np.ndarray, b: np.ndarray, lower: bool) -> np.ndarray:
    return ((a < b) if lower else (a > b)) + 0.5 * (a == b)


def per_seed_improvement(x: np.ndarray, y: np.ndarray, lower: bool) -> np.ndarray:
    """Per run of ``x`` (runs_x, episodes): the fraction of (episode, run of ``y``) pairs on the
    same episode where it is better (ties 1/2)."""
    mx, my = score_matrix(x), score_matrix(y)
    return _better(mx[:, None, :], my[None, :, :], lower).mean(axis=(1, 2))


def probability_of_improvement(x: np.ndarray, y: np.ndarray, lower: bool, reps: int = DEFAULT_REPS,
                               seed: int = 0) -> Estimate:
    """P(a seed of X beats a seed of Y on a random episode): module docs.

    ``x`` and ``y`` are (runs, episodes) matrices on the same episodes (columns); ``lower``:
    whether a smaller value is better. The point value is rliable's
    ``probability_of_improvement`` (on negated scores where lower is better).
    """
    from rliable import metrics

    mx, my = score_matrix(x), score_matrix(y)
    if mx.shape[1] != my.shape[1]:
        raise ValueError(f"probability of improvement needs the same episodes: {mx.shape[1]} columns "
                         f"vs {my.shape[1]}")
    sign = -1.0 if lower else 1.0
    value = float(metrics.probability_of_improvement(sign * mx, sign * my))
    rng = np.random.default_rng(seed)
    (nx, episodes), ny = mx.shape, my.shape[0]
    sx = rng.integers(0, nx, size=(reps, nx, 1))
    cols = rng.integers(0, episodes, size=(reps, nx, episodes))
    sy = rng.integers(0, ny, size=(reps, ny, 1, 1))
    rx = mx[sx, cols]                                   # (reps, nx, episodes)
    ry = my[sy, cols[:, None, :, :]]                    # (reps, ny, nx, episodes): the same episodes
    values = _better(rx[:, None], ry, lower).mean(axis=(1, 2, 3))
    lo, hi = levels(units(mx))
    return Estimate(value, float(np.percentile(values, lo)), float(np.percentile(values, hi)))


def performance_profile(scores: np.ndarray, taus: np.ndarray, lower: bool, reps: int = DEFAULT_REPS,
                        seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per seed the fraction of its episodes better than each ``tau`` (below it where
    ``lower`` is better, above it otherwise), averaged over seeds, with 95 % hierarchical
    bands: (profile, low, high)."""
    m = score_matrix(scores)
    taus = np.asarray(taus, float)
    samples = hierarchical_resamples(m, reps, np.random.default_rng(seed)).reshape(reps, -1)
    samples.sort(axis=1)
    flat = np.sort(m.ravel())
    side = "left" if lower else "right"  # count values < tau (lower) or <= tau (to count > tau)

    def frac(sorted_values: np.ndarray) -> np.ndarray:
        below = np.searchsorted(sorted_values, taus, side=side) / len(sorted_values)
        return below if lower else 1.0 - below

    profile = frac(flat)
    boot = np.stack([frac(row) for row in samples])
    lo, hi = levels(units(m))
    return profile, np.percentile(boot, lo, axis=0), np.percentile(boot, hi, axis=0)


def curve_band(curves: np.ndarray, reps: int = DEFAULT_REPS, seed: int = 0) -> tuple[np.ndarray, ...]:
    """Mean over runs of ``curves`` (runs, points) and its expanded 95 % bootstrap band over
    runs (a learning curve's seed-to-seed spread): (mean, low, high)."""
    c = np.asarray(curves, float)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, c.shape[0], size=(reps, c.shape[0]))
    boot = np.nanmean(c[idx], axis=1)
    lo, hi = levels(c.shape[0])
    return np.nanmean(c, axis=0), np.nanpercentile(boot, lo, axis=0), np.nanpercentile(boot, hi, axis=0)


def failure_scored(task: str, raw: Mapping[str, Mapping[str, np.ndarray]],
                   ended_early: Mapping[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
    """``raw[method][metric]`` (runs, episodes) scored by each metric's declared rule for an
    episode that ended early (``ended_early[method]``, the same shape), every method of the
    task being the comparison (:func:`mrenvs.core.metrics.failure_aware_scores`)."""
    keys = list(dict.fromkeys(k for per in raw.values() for k in per))
    out: dict[str, dict[str, np.ndarray]] = {m: {} for m in raw}
    for key in keys:
        have = {m: per[key] for m, per in raw.items() if key in per}
        scored = failure_aware_scores(metric_of(task, key), have, {m: ended_early[m] for m in have})
        for m, v in scored.items():
            out[m][key] = v
    return out


Scores = dict[str, dict[str, np.ndarray]]


def failure_scored_by_comparison(task: str, raw: Mapping[str, Mapping[str, np.ndarray]],
                                 ended_early: Mapping[str, np.ndarray]) -> dict[str, Scores]:
    """:func:`failure_scored` per comparison of ``task``'s methods
    (:func:`agents.reporting.lineup.comparison_groups`: the headline rows, then one per matched
    budget, each with the references), keyed by the comparison's budget label."""
    from .lineup import comparison_groups

    return {budget: failure_scored(task, {m: raw[m] for m in members}, {m: ended_early[m] for m in members})
            for budget, members in comparison_groups(raw).items()}


def merged_scores(by_comparison: Mapping[str, Scores]) -> Scores:
    """Every method's scores from :func:`failure_scored_by_comparison` in one mapping: each
    learned method from its own comparison, the references from the headline's (the first)."""
    out: dict[str, dict[str, np.ndarray]] = {}
    for scores in by_comparison.values():
        for method, per in scores.items():
            out.setdefault(method, dict(per))
    return out


def _joined(values: np.ndarray) -> str:
    return ";".join(repr(float(v)) for v in values)


def aggregate_rows(task: str, scores: Mapping[str, Mapping[str, np.ndarray]],
                   ended_early: Mapping[str, np.ndarray] | None = None, reference: str | None = "expert",
                   reps: int = DEFAULT_REPS, seed: int = 0) -> list[dict[str, object]]:
    """One row per (method, metric) of ``task``: runs, episodes, the episodes that ended early,
    the mean and IQM over seeds with their intervals, the probability of improvement over
    ``reference`` (nan for the reference itself, where it is missing, or for a metric reported
    conditional on success) and, for the per-seed view, each seed's episode mean and P.

    ``scores[method][metric]`` are failure-aware (runs, episodes) matrices
    (:func:`failure_scored`); ``ended_early[method]`` the flags they were scored with (counted
    only). A metric with non-finite values (no finite value in the whole comparison, or a
    conditional one for IQM and P) is counted (``finite``) but not aggregated (nan)."""
    nan = float("nan")
    rows = []
    for method, per_metric in scores.items():
        for key, values in per_metric.items():
            info = metric_of(task, key)
            m = np.asarray(values, float)
            m = m[None, :] if m.ndim == 1 else m
            early = np.zeros(m.shape, bool) if ended_early is None else np.asarray(ended_early[method], bool)
            row: dict[str, object] = {"task": task, "method": method, "metric": key, "runs": m.shape[0],
                                      "episodes": m.shape[1], "finite": int(np.isfinite(m).sum()),
                                      "ended_early": int(early.sum()), "on_failure": info.on_failure}
            finite = bool(np.all(np.isfinite(m)))
            any_finite = bool(np.any(np.isfinite(m)))
            e = mean_estimate(m, reps, seed) if any_finite else Estimate(nan, nan, nan)
            row.update({"mean": e.value, "mean_low": e.low, "mean_high": e.high})
            e = iqm_estimate(m, reps, seed) if finite else Estimate(nan, nan, nan)
            row.update({"iqm": e.value, "iqm_low": e.low, "iqm_high": e.high})
            ref = scores.get(reference, {}).get(key) if reference else None
            poi, seed_poi = Estimate(nan, nan, nan), np.full(m.shape[0], nan)
            if finite and method != reference and ref is not None and np.all(np.isfinite(ref)):
                poi = probability_of_improvement(m, ref, info.lower_is_better, reps, seed)
                seed_poi = per_seed_improvement(m, ref, info.lower_is_better)
            row.update({"poi": poi.value, "poi_low": poi.low, "poi_high": poi.high,
                        "seed_means": _joined(per_seed(m)), "seed_poi": _joined(seed_poi)})
            rows.append(row)
    return rows


FLOAT_KEYS = ("iqm", "iqm_low", "iqm_high", "mean", "mean_low", "mean_high", "poi", "poi_low", "poi_high")
INT_KEYS = ("runs", "episodes", "finite", "ended_early")


def parse_rows(rows: list[dict[str, str]]) -> list[dict[str, object]]:
    """:func:`aggregate_rows` read back from ``aggregate.csv`` (strings to numbers)."""
    out = []
    for r in rows:
        row: dict[str, object] = dict(r)
        for key in FLOAT_KEYS:
            row[key] = float(r[key])
        for key in INT_KEYS:
            row[key] = int(r[key])
        out.append(row)
    return out


def _seeds(text: object) -> list[float]:
    return [float(v) for v in str(text).split(";") if v]


def render_aggregate(rows: list[dict[str, object]], reference: str = "expert") -> str:
    """Markdown for one task's :func:`aggregate_rows`: the mean and IQM over seeds and the
    probability of improvement over ``reference`` (method rows, metric columns, each
    ``value [95 % CI]``, "≈" where the interval contains the reference's mean or 0.5), then the
    per-seed view (each seed's episode mean and its P over ``reference``)."""
    methods = list(dict.fromkeys(str(r["method"]) for r in rows))
    keys = list(dict.fromkeys(str(r["metric"]) for r in rows))
    at = {(r["method"], r["metric"]): r for r in rows}
    task = str(rows[0]["task"])

    def cell(r: dict[str, object], stat: str) -> str:
        value = float(r[stat])  # type: ignore[arg-type]
        if not np.isfinite(value):
            total = int(r["runs"]) * int(r["episodes"])  # type: ignore[call-overload]
            return "—" if stat == "poi" else f"n/a ({r['finite']}/{total} finite)"
        est = Estimate(value, float(r[f"{stat}_low"]), float(r[f"{stat}_high"]))  # type: ignore[arg-type]
        text = est.cell()
        ref = at.get((reference, r["metric"]))
        if r["method"] != reference and ref is not None:
            level = 0.5 if stat == "poi" else float(ref[stat])  # type: ignore[arg-type]
            if np.isfinite(level) and est.contains(level):
                text = f"{NOT_DISTINGUISHABLE} {text}"
        return text

    def arrow(key: str) -> str:
        info = metric_of(task, key)
        conditional = ", conditional on success" if info.on_failure == "conditional" else ""
        return f"{key} ({info.direction} is better{conditional})"

    def who(method: str) -> str:
        first = at[(method, keys[0])]
        early = int(first["ended_early"])  # type: ignore[call-overload]
        total = int(first["runs"]) * int(first["episodes"])  # type: ignore[call-overload]
        return (f"| {method} | {first['runs']} x {first['episodes']} | "
                + (f"{early}/{total}" if early else "0") + " | ")

    parts = []
    for stat, title in (("mean", f"Mean over seeds [95 % CI] ({NOT_DISTINGUISHABLE}: the interval contains "
                                 f"the {reference}'s mean)"),
                        ("iqm", f"IQM over seeds [95 % CI] ({NOT_DISTINGUISHABLE}: contains the "
                                f"{reference}'s)"),
                        ("poi", f"Probability of improvement over {reference} [95 % CI] "
                                f"({NOT_DISTINGUISHABLE}: the interval contains 0.5, not distinguishable)")):
        head = "| method | seeds x episodes | ended early | " + " | ".join(arrow(k) for k in keys) + " |"
        lines = [f"{title}:", "", head, "|---|---|---|" + "---|" * len(keys)]
        for method in methods:
            lines.append(who(method) + " | ".join(cell(at[(method, k)], stat) for k in keys) + " |")
        parts.append("\n".join(lines))
    seeded = [m for m in methods if int(at[(m, keys[0])]["runs"]) > 1]  # type: ignore[call-overload]
    if seeded:
        head = "| method | seed | " + " | ".join(keys) + " |"
        lines = [f"Per seed: each seed's episode mean (P over {reference} in brackets):", "", head,
                 "|---|---|" + "---|" * len(keys)]
        for method in seeded:
            means = {k: _seeds(at[(method, k)]["seed_means"]) for k in keys}
            pois = {k: _seeds(at[(method, k)]["seed_poi"]) for k in keys}
            for s in range(int(at[(method, keys[0])]["runs"])):  # type: ignore[call-overload]
                cells = []
                for k in keys:
                    text = f"{means[k][s]:.4g}"
                    if s < len(pois[k]) and np.isfinite(pois[k][s]):
                        text += f" ({pois[k][s]:.2f})"
                    cells.append(text)
                lines.append(f"| {method} | {s} | " + " | ".join(cells) + " |")
        parts.append("\n".join(lines))
    return "\n\n".join(parts) + "\n"
