"""The long-run driver: when a run is extended, and one short job from start to zoo."""

from __future__ import annotations

import json
import os
import sys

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


def test_the_matched_plan_puts_every_method_at_one_budget_never_extended():
    jobs = campaign.matched_jobs(["dislodging"], [0, 1], 2_000_000)
    assert {(j.algo, j.mode) for j in jobs} == set(campaign.MATCHED_METHODS)
    assert len(jobs) == 2 * len(campaign.MATCHED_METHODS)
    assert all(j.budget == 2_000_000 and not j.extend and j.label == "_2M" for j in jobs)
    assert {j.name for j in jobs} >= {"dislodging_ppo_shared_2M_s0", "dislodging_mappo_shared_2M_s1"}
    assert [campaign.budget_label(b) for b in (2_000_000, 500_000, 7200)] == ["_2M", "_500k", "_7200"]


def test_a_marl_job_trains_through_agents_training_marl_by_agent_steps(tmp_path):
    job = campaign.Job("target_enclosing", "mappo", "shared", 3, 2_000_000, extend=False, label="_2M")
    cmd = campaign.train_command(job, tmp_path / job.name, job.budget)
    assert cmd[1:4] == ["-m", "agents.training.marl", "train"] and "--resume" not in cmd
    assert cmd[cmd.index("--agent-steps") + 1] == "2000000" and cmd[cmd.index("--seed") + 1] == "3"
    sb3 = campaign.train_command(campaign.Job("target_enclosing", "sac", "shared", 0, 10), tmp_path / "x", 10)
    assert sb3[1].endswith("train.py") and sb3[sb3.index("--algo") + 1] == "sac"


def test_a_running_process_reports_its_cpu_and_the_state_keeps_it(tmp_path, monkeypatch):
    """While a job's process runs, its CPU-seconds so far reach the state, so a campaign that
    is killed outright keeps its accounting up to the last refresh."""
    monkeypatch.setattr(campaign, "POLL_S", 0.2)
    seen = []
    burn = [sys.executable, "-c",
            "import time\nt = time.process_time()\nwhile time.process_time() - t < 1.5: pass"]
    code, started, cpu = campaign.run_process(burn, tmp_path / "log", lambda now, c: seen.append((now, c)))
    assert code == 0 and seen, "no refresh while the process ran"
    assert all(started <= now for now, _ in seen)
    assert 0 < seen[-1][1] <= cpu and cpu >= 1.4  # the refreshes count up to what wait4 reports


def test_a_killed_campaigns_unfinished_segment_is_added_on_the_next_start(tmp_path):
    job = campaign.Job("target_enclosing", "ppo", "shared", 0, 3072)
    plan = campaign.Campaign("headline", [job], tmp_path)
    plan.update(job, segments=[[100.0, 200.0]], cpu_s=90.0, running=[300.0, 450.0, 140.0])
    again = campaign.Campaign("headline", [job], tmp_path)  # as a restarted campaign reads it
    again.fold_running(job)
    rec = json.loads((tmp_path / "headline.json").read_text())[job.name]
    assert rec["segments"] == [[100.0, 200.0], [300.0, 450.0]] and rec["cpu_s"] == 230.0
    assert rec["running"] is None and rec["status"] == "pending"


def test_a_run_that_stopped_short_of_its_budget_stays_pending_and_is_not_exported(tmp_path, monkeypatch):
    """A SIGTERM makes train.py save a checkpoint and exit cleanly; the campaign keeps the
    segment and continues the run on its next start instead of exporting it."""
    job = campaign.Job("target_enclosing", "ppo", "shared", 0, 3072)
    calls = []

    def fake_run(cmd, log, progress=None, children=None):
        calls.append(cmd)
        return 0, 1000.0, 12.5

    monkeypatch.setattr(campaign, "run_process", fake_run)
    monkeypatch.setattr(campaign, "trained_steps", lambda run: 1024)
    plan = campaign.Campaign("headline", [job], tmp_path)
    plan.run_job(job)
    rec = json.loads((tmp_path / "headline.json").read_text())[job.name]
    assert rec["status"] == "pending" and rec["cpu_s"] == 12.5 and len(rec["segments"]) == 1
    assert len(calls) == 1 and not any("agents.policies.zoo" in c for c in calls[0])


def test_sigterm_stops_the_campaign_cleanly_keeping_the_accounting(tmp_path, monkeypatch):
    """SIGTERM to the campaign reaches its running training, records that process's segment
    and CPU, leaves the job pending and starts no other job."""
    import signal
    import threading
    import time

    jobs = [campaign.Job("target_enclosing", "ppo", "shared", s, 3072) for s in (0, 1)]
    sleeper = [sys.executable, "-c", "import time\nt = time.process_time()\nwhile True:\n"
               "    if time.process_time() - t < 0.3: pass\n    else: time.sleep(0.05)"]
    monkeypatch.setattr(campaign, "train_command", lambda job, run, total: sleeper)
    plan = campaign.Campaign("headline", jobs, tmp_path)
    timer = threading.Timer(1.5, os.kill, (os.getpid(), signal.SIGTERM))
    timer.start()
    t = time.time()
    plan.run(1)
    assert time.time() - t < 10
    state = json.loads((tmp_path / "headline.json").read_text())
    first = state[jobs[0].name]
    assert first["status"] == "pending" and len(first["segments"]) == 1 and first["cpu_s"] > 0.2
    assert jobs[1].name not in state or not state[jobs[1].name]["segments"]
    assert signal.getsignal(signal.SIGTERM) is not plan.stop  # the handler is given back
