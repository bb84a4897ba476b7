"""The hyperparameter search's file, trial configuration, ranking and table parts (no Ray:
tests/test_ray.py runs a search end to end)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
import yaml

from agents.training import tuning

ROOT = Path(__file__).resolve().parents[1]
SPACE = {"learning_rate": {"loguniform": [1e-4, 1e-3]}, "net_width": {"choice": [64, 128]},
         "normalize": {"choice": [True, False]}, "gamma": {"choice": [0.95, 0.99]}}


def _spec(tmp_path: Path, **over) -> dict:
    path = tmp_path / "t.yaml"
    path.write_text(yaml.safe_dump({"task": "target_enclosing", "space": SPACE, "out": "rel/out", **over},
                                   sort_keys=False))
    return tuning.load_spec(path)


@pytest.mark.parametrize("task", ["target_enclosing", "leader_following", "manipulator_consensus",
                                  "delayed_sync", "dislodging"])
def test_every_tasks_search_file_is_accepted(task):
    spec = tuning.load_spec(ROOT / "sweeps" / f"tune_{task}.yaml")
    tuning.check_spec(spec)
    assert spec["task"] == task and spec["num_samples"] == 16 and spec["timesteps"] >= 1_000_000


def test_a_relative_out_is_the_callers(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert _spec(tmp_path)["out"] == str(tmp_path / "rel" / "out")


@pytest.mark.parametrize(("over", "words"), [
    ({"task": "nosuch"}, "task must be one of"),
    ({"space": {}}, "space must map"),
    ({"space": {"learning_rate": {"normal": [0, 1]}}}, "learning_rate must be one of"),
    ({"space": {"learning_rate": {"loguniform": [0, 1]}}}, "0 < LOW < HIGH"),
    ({"space": {"learning_rate": {"uniform": [1]}}}, "takes [LOW, HIGH]"),
    ({"budget": 3}, "unknown keys ['budget']"),
    ({"timesteps": 0}, "timesteps must be an integer >= 1"),
])
def test_a_bad_search_file_is_refused_naming_the_problem(tmp_path, over, words):
    with pytest.raises(ValueError, match=None) as info:
        _spec(tmp_path, **over)
    assert words in str(info.value)


def test_an_unknown_name_in_the_space_is_refused_before_any_trial(tmp_path):
    spec = _spec(tmp_path, space={"learning_rat": {"choice": [1e-3]}})
    with pytest.raises(ValueError, match="learning_rat is not a hyperparameter"):
        tuning.check_spec(spec)


def test_the_shorthands_set_the_width_and_both_normalisations(tmp_path):
    spec = _spec(tmp_path)
    cfg = tuning.trial_config(spec, {"learning_rate": 5e-4, "net_width": 128, "normalize": False,
                                     "gamma": 0.95, "env.dt": 0.02})
    assert cfg["algo_kwargs"]["learning_rate"] == 5e-4 and cfg["algo_kwargs"]["gamma"] == 0.95
    assert cfg["algo_kwargs"]["policy_kwargs"]["net_arch"] == [128, 128]
    assert cfg["algo_kwargs"]["policy_kwargs"]["log_std_init"] == -0.5  # the task's, kept
    assert cfg["normalize_obs"] is False and cfg["normalize_reward"] is False
    assert cfg["env"]["dt"] == 0.02 and cfg["timesteps"] == spec["timesteps"]


def _record(radius, early=None, spacing=1.0):
    n = len(radius)
    return {"metrics": {"radius_error_max": list(radius), "spacing_error_deg_max": [spacing] * n,
                        "control_effort": [1.0] * n, "min_distance": [0.5] * n},
            "ended_early": list(early or [False] * n)}


def test_a_trial_that_ends_early_ranks_below_one_that_runs_to_the_horizon():
    # the early-ended trial's own radius error is the smallest: failing must not pay
    records = {"a": _record([0.25, 0.25]), "b": _record([0.01, 0.01], early=[True, True]),
               "c": _record([0.2, 0.4], spacing=2.0), "d": _record([0.2, 0.4], spacing=1.0)}
    scores = tuning.scored_means("target_enclosing", records)
    assert scores["b"]["radius_error_max"] == pytest.approx(0.4)  # both imputed the worst
    assert tuning.ranking("target_enclosing", scores, list(records)) == ["a", "d", "c", "b"]


def test_the_sensitivity_sentences_and_the_chosen_section(tmp_path):
    spec = _spec(tmp_path)
    rng = np.random.default_rng(0)
    trials = []
    for k in range(6):
        lr = float(10 ** rng.uniform(-4, -3))
        trials.append({"trial": str(k), "params": {"learning_rate": lr, "net_width": [64, 128][k % 2],
                                                   "normalize": bool(k % 3), "gamma": 0.95}})
    # the score falls with the learning rate: a rank correlation of -1
    scores = {t["trial"]: {"radius_error_max": -t["params"]["learning_rate"]} for t in trials}
    lines = tuning.sensitivity(spec, trials, scores)
    assert len(lines) == 4 and "ρ = -1.00" in lines[0] and "over 6 trials" in lines[0]
    assert "at 64 (3 trials)" in lines[1] and "at 0.95 (6 trials)" in lines[3]
    text = tuning.chosen_section(spec, trials[0]["params"])
    section = tomllib.loads(text)["target_enclosing"]
    assert section["ppo"]["policy_kwargs"]["net_arch"] == [64, 64]
    assert section["ppo"]["learning_rate"] == pytest.approx(trials[0]["params"]["learning_rate"], rel=1e-3)
    assert section["normalize_obs"] is False and section["normalize_reward"] is False


def test_references_run_at_the_tasks_own_control_period():
    """manipulator_consensus trains from scratch at ten control periods per action, where its
    expert's sampled loop is refused as unstable: the references run at the task's own period."""
    from agents.training.tuning import references

    refs = references({"task": "manipulator_consensus", "env": {"max_cycles": 20},
                       "eval_seed": 1000, "eval_episodes": 1})
    assert set(refs) == {"expert", "zero"}


def test_a_restarted_trial_keeps_its_index_in_the_table():
    assert tuning.trial_index("run_trial_bdf03_00010_10_ent_coef=0.0010,net_width=256_2026-12-25_07-32-50") \
        == "00010"
    # Tune names a trial restarted on a resume with a new id and without the padded index
    assert tuning.trial_index("run_trial_3efda489_10_ent_coef=0.0010,net_width=256_2026-12-25_08-13-49") \
        == "00010"
    with pytest.raises(ValueError, match="not a Tune trial folder"):
        tuning.trial_index("driver_artifacts")
