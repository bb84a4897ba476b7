"""agents.statistics: the training seed is the unit, and the intervals cover at their nominal rate.

Synthetic seed x episode data with a strong seed-to-seed spread (each seed's policy is good or
bad on every episode): the hierarchical bootstrap's 95 % interval covers the true mean over
seeds in at least 90 % of 200 draws; the earlier scheme, which took the episodes as the strata
and redrew the seeds within each episode, covers it far less often.
"""

from __future__ import annotations

import numpy as np
import pytest

from agents import statistics as st
from mrenvs.core.metrics import Metric, failure_aware_scores

pytest.importorskip("rliable")

SEEDS, EPISODES, DRAWS, REPS = 5, 20, 200, 2000
TRUE_MEAN, SEED_SD, EPISODE_SD = 1.0, 1.0, 0.3


def synthetic(rng: np.random.Generator, draws: int = DRAWS) -> np.ndarray:
    """(draws, seeds, episodes): each seed's own level plus episode noise."""
    level = TRUE_MEAN + SEED_SD * rng.standard_normal((draws, SEEDS, 1))
    return level + EPISODE_SD * rng.standard_normal((draws, SEEDS, EPISODES))


def episodes_as_strata(scores: np.ndarray, reps: int, rng: np.random.Generator) -> tuple[float, float]:
    """The earlier scheme (rliable's stratified bootstrap with the episodes as its tasks): the
    episodes drawn with replacement and, within each drawn episode, the seeds independently."""
    runs, episodes = scores.shape
    cols = rng.integers(0, episodes, size=(reps, 1, episodes))
    rows = rng.integers(0, runs, size=(reps, runs, episodes))
    means = scores[rows, cols].reshape(reps, -1).mean(axis=1)
    return float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def coverage(interval) -> float:
    data = synthetic(np.random.default_rng(2026))
    hits = [lo <= TRUE_MEAN <= hi for lo, hi in (interval(d, k) for k, d in enumerate(data))]
    return float(np.mean(hits))


def test_seed_level_interval_covers_the_truth_and_the_episode_level_one_does_not():
    seed_level = coverage(lambda d, k: st.interval(lambda s: s.mean(axis=-1), d, REPS, seed=k))
    episode_level = coverage(lambda d, k: episodes_as_strata(d, 1000, np.random.default_rng(k)))
    assert seed_level >= 0.90, seed_level
    # measured 0.345 (the seed-level one 0.925): the correlation within a seed ignored
    assert episode_level < 0.75, episode_level


def test_a_collapsed_seed_counts_as_one_seed():
    """Four good seeds and one collapsed: the mean over seeds moves by a fifth of the collapse,
    and the collapsed seed's episodes are never trimmed as if they were outliers of a pool."""
    good = np.full((4, 20), 1.0)
    scores = np.vstack([good, np.full((1, 20), 11.0)])
    assert st.mean(scores) == pytest.approx(3.0)
    np.testing.assert_allclose(st.per_seed(scores), [1, 1, 1, 1, 11])
    est = st.mean_estimate(scores, reps=2000)
    assert est.low <= 1.0 + 1e-12 and est.high >= 7.0  # seeds redrawn: up to four collapsed of five


def test_point_estimates_match_rliable_and_the_direction_follows_the_metric():
    metrics = pytest.importorskip("rliable.metrics")
    rng = np.random.default_rng(0)
    x = rng.normal(1.0, 0.3, size=(5, 20))
    y = rng.normal(2.0, 0.3, size=(1, 20))
    assert st.iqm(x) == pytest.approx(float(metrics.aggregate_iqm(x.mean(axis=1)[:, None])))
    poi = st.probability_of_improvement(x, y, lower=True, reps=2000)
    assert poi.value == pytest.approx(float(metrics.probability_of_improvement(-x, -y)))
    assert poi.value > 0.95 and poi.low <= poi.value <= poi.high
    np.testing.assert_allclose(st.per_seed_improvement(x, y, True).mean(), poi.value)
    assert st.probability_of_improvement(x, y, lower=False, reps=500).value < 0.05
    assert st.probability_of_improvement(x, x, lower=True, reps=500).value == pytest.approx(0.5)
    with pytest.raises(ValueError, match="same episodes"):
        st.probability_of_improvement(x, y[:, :10], True)
    with pytest.raises(ValueError, match="non-finite"):
        st.iqm(np.array([[1.0, np.nan]]))


def test_improvement_interval_is_seed_level():
    """Five seeds that beat the reference on 80, 55, 95, 30, 95 % of the episodes: the interval
    reflects five units, so it contains 0.5 (not distinguishable), though 100 seed-episode
    pairs would put it well above."""
    rng = np.random.default_rng(3)
    wins = np.array([16, 11, 19, 6, 19])
    x = np.ones((5, 20))
    for s, w in enumerate(wins):
        x[s, rng.permutation(20)[:w]] = 0.0  # lower is better: 0 beats the reference's 0.5
    y = np.full((1, 20), 0.5)
    poi = st.probability_of_improvement(x, y, lower=True)
    assert poi.value == pytest.approx(wins.mean() / 20)
    assert poi.contains(0.5)
    np.testing.assert_allclose(st.per_seed_improvement(x, y, True), wins / 20)


def test_hierarchical_resamples_keep_each_seed_whole():
    """Every resampled row is one seed's episodes (drawn with replacement)."""
    scores = np.arange(12.0).reshape(3, 4)  # every value names its cell
    res = st.hierarchical_resamples(scores, 50, np.random.default_rng(1))
    assert res.shape == (50, 3, 4)
    for rep in res:
        for row in rep:
            assert len({int(v) // 4 for v in row}) == 1


def test_performance_profile_is_a_monotone_fraction():
    scores = np.array([[0.1, 0.2, 0.4], [0.3, 0.5, 0.8]])
    taus = np.array([0.05, 0.25, 0.45, 1.0])
    prof, lo, hi = st.performance_profile(scores, taus, lower=True, reps=500)
    np.testing.assert_allclose(prof, [0.0, 2 / 6, 4 / 6, 1.0])
    assert np.all(np.diff(prof) >= 0) and np.all(lo <= prof + 1e-12) and np.all(prof <= hi + 1e-12)
    above, *_ = st.performance_profile(scores, taus, lower=False, reps=500)
    np.testing.assert_allclose(above, 1.0 - prof)


def test_failure_rules():
    cost = Metric("cost", "a cost", "J", kind="count")
    values = {"expert": np.array([5.0, 7.0]), "quitter": np.array([0.0, np.nan])}
    early = {"expert": np.array([False, False]), "quitter": np.array([True, True])}
    scored = failure_aware_scores(cost, values, early)
    np.testing.assert_array_equal(scored["quitter"], [7.0, 7.0])  # the comparison's worst
    np.testing.assert_array_equal(scored["expert"], [5.0, 7.0])
    margin = Metric("gap", "a distance kept", "m", direction="higher")
    scored = failure_aware_scores(margin, {"a": np.array([2.0, 3.0]), "b": np.array([9.0, 1.5])},
                                  {"a": np.array([False, False]), "b": np.array([True, False])})
    np.testing.assert_array_equal(scored["b"], [1.5, 1.5])
    cond = Metric("rms", "an RMS", "m", on_failure="conditional")
    scored = failure_aware_scores(cond, {"a": np.array([1.0, 2.0])}, {"a": np.array([True, False])})
    assert np.isnan(scored["a"][0]) and scored["a"][1] == 2.0
    flag = Metric("failure", "failed", "fraction", kind="binary", on_failure="outcome")
    np.testing.assert_array_equal(failure_aware_scores(flag, {"a": np.array([1.0, 0.0])},
                                                       {"a": np.array([True, False])})["a"], [1.0, 0.0])
    with pytest.raises(ValueError, match="on_failure"):
        Metric("x", "x", "m", on_failure="hold")
    with pytest.raises(ValueError, match="shape"):
        failure_aware_scores(cost, {"a": np.zeros(2)}, {"a": np.zeros(3, bool)})
