"""agents.reporting.statistics: the training seed is the unit, and the intervals cover at their nominal rate.

Synthetic seed x episode data with a strong seed-to-seed spread (each seed's policy is good or
bad on every episode): the hierarchical bootstrap's 95 % interval covers the true mean over
seeds in at least 90 % of 200 draws; the earlier scheme, which took the episodes as the strata
and redrew the seeds within each episode, covers it far less often.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

import mrenvs
from agents.evaluation.benchmark import Result, evaluate, failure_method_scores, metric_values, tabulate
from agents.reporting import statistics as st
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
    np.testing.assert_array_equal(failure_aware_scores(flag, {"a": np.array([0.0, 0.0])},
                                                       {"a": np.array([True, False])})["a"], [1.0, 0.0])
    with pytest.raises(ValueError, match="on_failure"):
        Metric("x", "x", "m", on_failure="hold")
    with pytest.raises(ValueError, match="shape"):
        failure_aware_scores(cost, {"a": np.zeros(2)}, {"a": np.zeros(3, bool)})


# ---- no policy wins a metric by failing ------------------------------------------------
ROOT = Path(__file__).resolve().parent.parent


def committed_expert(task: str, seeds: list[int]) -> Result:
    """The expert's committed episodes of ``task`` (docs/results/<task>/episodes.csv) as a
    result: the expert runs every benchmark episode to its horizon."""
    if not (ROOT / "docs" / "results" / task / "episodes.csv").is_file():
        pytest.skip(f"{task} has no committed benchmark episodes (docs/results/{task}/)")
    with open(ROOT / "docs" / "results" / task / "episodes.csv", newline="") as f:
        rows = {int(r["episode_seed"]): r for r in csv.DictReader(f) if r["policy"] == "expert"}
    keys = mrenvs.task_entry(task).main_metrics
    summaries = [{k: float(rows[s][k]) for k in keys} for s in seeds]
    return Result(task, "expert", summaries, np.zeros(0), np.zeros(0), 0.0, seeds=seeds,
                  ended_early=[False] * len(seeds))


def quitter(task: str, seeds: list[int]) -> Result:
    """A policy that fails at the first step with the best raw value on every metric (no error,
    no cost, no count accumulated yet; an unbounded margin kept), or none at all."""
    entry = mrenvs.task_entry(task)
    best = {k: (0.0 if entry.metric(k).lower_is_better else 1e9) for k in entry.main_metrics}
    summaries = [{k: (None if i % 3 == 2 else v) for k, v in best.items()} for i in range(len(seeds))]
    return Result(task, "quitter", summaries, np.zeros(0), np.zeros(0), 0.0, seeds=seeds,
                  ended_early=[True] * len(seeds))


def assert_no_metric_won_by_failing(results: list[Result], expert: str = "expert") -> None:
    """Neither in the table (mean and P(improvement)), nor in the bar chart (the table's
    means), nor in the performance profile does a policy whose episodes all ended early beat
    the expert on any metric."""
    task = results[0].task
    entry = mrenvs.task_entry(task)
    rows = tabulate(results)
    scores = failure_method_scores(results, task)
    for r in results:
        if r.policy == expert or not r.early().all():
            continue
        for key in entry.main_metrics:
            lower = entry.metric(key).lower_is_better
            mine = next(x for x in rows if x["policy"] == r.policy and x["metric"] == key)["mean"]
            theirs = next(x for x in rows if x["policy"] == expert and x["metric"] == key)["mean"]
            assert (mine >= theirs) if lower else (mine <= theirs), (task, r.policy, key, mine, theirs)
            x, y = scores[r.policy][key], scores[expert][key]
            assert st.per_seed_improvement(x, y, lower).max() <= 0.5, (task, r.policy, key)
            taus = np.unique(np.concatenate([x.ravel(), y.ravel()]))
            taus = np.concatenate([taus - 1e-9, taus + 1e-9])
            prof_x, *_ = st.performance_profile(x, taus, lower, reps=50)
            prof_y, *_ = st.performance_profile(y, taus, lower, reps=50)
            assert np.all(prof_x <= prof_y + 1e-12), (task, r.policy, key)


@pytest.mark.parametrize("task", mrenvs.TASKS)
def test_a_policy_that_fails_at_step_1_beats_the_expert_on_no_metric(task):
    seeds = list(range(6))
    assert_no_metric_won_by_failing([committed_expert(task, seeds), quitter(task, seeds)])


def test_on_dislodging_zero_and_random_beat_the_expert_on_no_metric():
    """Zero torque and random torques lose the enemy within a second; they spend less effort,
    send fewer messages and leave the band for fewer steps than the expert, which plays the
    whole horizon, and they still win nothing."""
    seeds = list(range(20))
    results = [committed_expert("dislodging", seeds), evaluate("dislodging", "zero", seeds),
               evaluate("dislodging", "random", seeds)]
    assert all(r.early().all() for r in results[1:])
    raw_effort = metric_values(results[1], "effort")
    assert raw_effort.max() < metric_values(results[0], "effort").min()  # the raw values would win
    assert_no_metric_won_by_failing(results)


def test_the_answer_names_a_last_checkpoint_and_a_matched_budget_by_the_methods_label():
    from agents.reporting.answer import _label

    assert _label("zoo:target_enclosing/ppo_residual") == "residual PPO (SB3)"
    assert _label("zoo:target_enclosing/ppo_residual_final") == "residual PPO (SB3), last checkpoint"
    assert _label("sac_shared_2M") == "SAC, shared (SB3), 2M agent-steps"
    assert _label("mappo_shared_500k_final") == "MAPPO (BenchMARL), 500k agent-steps, last checkpoint"


def _scripted(task: str, policy: str, seeds: list[int], value: float, early: bool) -> Result:
    """A policy whose every episode has ``value`` on every main metric, ended early or not."""
    keys = mrenvs.task_entry(task).main_metrics
    return Result(task, policy, [{k: value for k in keys} for _ in seeds], np.zeros(0), np.zeros(0), 0.0,
                  seeds=seeds, ended_early=[early] * len(seeds))


def test_a_matched_budget_is_its_own_comparison(tmp_path):
    """A method trained at a matched budget (``..._2M``) is scored and aggregated beside the
    references only: its failures, scored at the worst value of *its* comparison, move no
    headline row, and its rows go to matched.csv (with their budget), not aggregate.csv."""
    from agents.evaluation.benchmark import scored_values, write_aggregate
    from agents.reporting.lineup import comparison_groups, matched_budget
    from agents.reporting.results_doc import matched_budgets

    assert matched_budget("zoo:t/sac_shared_2M_final") == "2M"
    assert matched_budget("zoo:t/ppo_residual") == matched_budget("expert:post_T=hold") == ""
    assert comparison_groups(["expert", "zoo:t/ppo_shared", "zoo:t/sac_shared_2M", "zero"]) == {
        "": ["expert", "zoo:t/ppo_shared", "zero"], "2M": ["expert", "zoo:t/sac_shared_2M", "zero"]}

    task, seeds = "target_enclosing", list(range(4))
    headline = [_scripted(task, "expert", seeds, 1.0, False), _scripted(task, "zero", seeds, 2.0, False)]
    headline += [_scripted(task, f"zoo:{task}/ppo_shared/seed_{k}", seeds, 0.5, k == 0) for k in range(2)]
    # a matched-budget method that fails everywhere, and whose (huge) values would set the worst value
    matched = [_scripted(task, f"zoo:{task}/sac_shared_2M/seed_{k}", seeds, 1e6, True) for k in range(2)]
    alone = scored_values(headline)
    both = scored_values(headline + matched)
    for r in headline:
        for k, v in alone[(task, r.policy)].items():
            np.testing.assert_array_equal(both[(task, r.policy)][k], v)
    write_aggregate(headline, tmp_path / "alone")
    write_aggregate(headline + matched, tmp_path / "both")
    alone_table, both_table = ((tmp_path / d / "aggregate.csv").read_text() for d in ("alone", "both"))
    assert alone_table == both_table
    assert not (tmp_path / "alone" / "matched.csv").exists()
    groups = matched_budgets(tmp_path / "both")
    assert list(groups) == ["2M"]
    assert {str(r["method"]) for r in groups["2M"]} == {"expert", "zero", f"zoo:{task}/sac_shared_2M"}
    sac = [r for r in groups["2M"] if r["method"] == f"zoo:{task}/sac_shared_2M"]
    assert all(r["ended_early"] == 8 and r["runs"] == 2 for r in sac)
