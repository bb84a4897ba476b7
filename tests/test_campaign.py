"""The long-run driver: when a run is extended, and one short job from start to zoo."""

from __future__ import annotations

import json

import pytest

from agents.training import campaign


def _curve(path, values, step=1000):
    lines = ["timesteps,unix_time,radius_error_max,spacing_error_deg_max"]
    lines += [f"{(k + 1) * step},0,{v},1.0" for k, v in enumerate(values)]
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize(("values", "extend"), [
    ([1.0, 0.8, 0.6, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5], False),  # flat over the last 20 %
    ([1.0, 0.9, 0.8, 0.7, 0.6, 0.55, 0.5, 0.5, 0.45, 0.40], True),  # 20 % better at the end
    ([1.0, 0.9, 0.8, 0.7, 0.6, 0.55, 0.5, 0.5, 0.49, 0.48], False),  # 4 %: within the 5 %
    ([1.0, 0.9, 0.8, 0.7, 0.6, 0.55, 0.5, 0.5, 0.7, 0.9], False),  # worse at the end
])
def test_a_run_is_extended_only_while_its_last_fifth_still_improves(tmp_path, values, extend):
    _curve(tmp_path / "eval.csv", values)
    assert campaign.still_improving(tmp_path / "eval.csv", "target_enclosing", 10_000) is extend


def test_no_curve_no_extension(tmp_path):
    assert not campaign.still_improving(tmp_path / "eval.csv", "target_enclosing", 10_000)


@pytest.mark.slow
def test_a_job_trains_exports_best_and_final_and_is_not_rerun(tmp_path, monkeypatch):
    zoo = tmp_path / "zoo"
    monkeypatch.setenv("MRENVS_ZOO", str(zoo))
    small = ("--num-envs", "2", "--hp", "n_steps=64", "--hp", "batch_size=128", "--eval-episodes", "1",
             "--env", "max_cycles=64")
    job = campaign.Job("target_enclosing", "ppo", "shared", 0, 3072, small)
    monkeypatch.setitem(campaign.PLANS, "headline", lambda tasks, seeds, budget: [job])
    campaign.main(["headline", "--tasks", "target_enclosing", "--seeds", "0", "--jobs", "1",
                   "--budget", "3072", "--out", str(tmp_path / "runs")])
    state = json.loads((tmp_path / "runs" / "headline.json").read_text())[job.name]
    assert state["status"] == "exported" and state["cpu_s"] > 0 and len(state["segments"]) >= 1
    for method in ("ppo_shared", "ppo_shared_final"):
        record = json.loads((zoo / "target_enclosing" / method / "seed_0" / "config.json").read_text())
        assert record["zoo"]["trained_timesteps"] >= 3072 and record["zoo"]["cpu_s"] == state["cpu_s"]
    final = json.loads((zoo / "target_enclosing" / "ppo_shared_final" / "seed_0" / "config.json").read_text())
    assert final["zoo"]["checkpoint"] == "latest.zip"
    # a second call finds the job exported and runs nothing
    before = (tmp_path / "runs" / f"{job.name}.log").read_text()
    campaign.main(["headline", "--tasks", "target_enclosing", "--seeds", "0", "--jobs", "1",
                   "--budget", "3072", "--out", str(tmp_path / "runs")])
    assert (tmp_path / "runs" / f"{job.name}.log").read_text() == before
