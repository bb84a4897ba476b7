"""RLlib training and Ray Tune sweeps (the ``ray`` extra); skipped when Ray is not installed.

These start a local Ray instance limited to 2 CPUs; ``.ci/run`` runs them in a
separate step after installing the extra (they are marked ``ray``).
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.ray


def test_core_install_is_free_of_ray():
    code = "import sys, mrenvs, baselines; mrenvs.parallel_env('target_enclosing'); " \
           "print('ray' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
    from importlib.metadata import requires

    assert not any(r.startswith("ray") and "extra" not in r for r in requires("mrenvs"))


@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray")
    pytest.importorskip("ray.rllib")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_rllib_ppo_two_iterations_checkpoint_restore_evaluate(ray_local, tmp_path):
    from agents.evaluation.benchmark import evaluate
    from agents.training import train
    from agents.training.rllib_backend import RLlibBatchPolicy, load_algo

    run = tmp_path / "rllib"
    train.main(["--backend", "rllib", "--task", "target_enclosing", "--timesteps", "800",
                "--hp", "train_batch_size=400", "--hp", "minibatch_size=200", "--hp", "num_epochs=2",
                "--env", "max_cycles=100", "--eval-every", "800", "--checkpoint-every", "400",
                "--out", str(run)])
    state = json.loads((run / "rllib_state.json").read_text())
    assert state["timesteps"] >= 800 and state["iterations"] == 2
    assert "radius_error_max" in (run / "eval.csv").read_text()
    cfg = json.loads((run / "config.json").read_text())
    algo = load_algo(run)
    res = evaluate("target_enclosing", lambda public, n: RLlibBatchPolicy(algo, cfg, public, n),
                   seeds=[0, 1], config={"scenario": "random", "max_cycles": 50})
    algo.stop()
    assert len(res.summaries) == 2 and np.isfinite(res.summaries[0]["radius_error_max"])
    # resume continues from the saved step count to the new total
    train.main(["--resume", str(run), "--timesteps", "1200"])
    state = json.loads((run / "rllib_state.json").read_text())
    assert state["timesteps"] >= 1200 and state["iterations"] == 3


def test_sweep_rows_and_failed_trial(ray_local, tmp_path):
    import yaml

    from agents.training.sweep import load_sweep, run_sweep

    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump({
        "tasks": ["target_enclosing"], "seeds": [0, 1], "timesteps": 512, "num_envs": 1,
        "env": {"max_cycles": 64}, "eval_episodes": 1,
        "grid": {"learning_rate": [3e-4, 1e-3], "n_steps": [64]}, "out": str(tmp_path / "out"),
    }))
    rows = run_sweep(load_sweep(path))
    assert len(rows) == 4 and all(r["status"] == "ok" for r in rows)
    assert all(np.isfinite(r["radius_error_max"]) for r in rows)
    assert (tmp_path / "out" / "sweep.md").read_text().count("| target_enclosing |") == 4

    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({
        "tasks": ["target_enclosing"], "seeds": [0], "timesteps": 256, "num_envs": 1,
        "env": {"max_cycles": 64}, "eval_episodes": 1,
        "grid": {"env.dt": [0.05, -1.0], "n_steps": [64]}, "out": str(tmp_path / "bad"),
    }))
    rows = run_sweep(load_sweep(bad))
    status = {r["env.dt"]: r for r in rows}
    assert status[0.05]["status"] == "ok"
    assert status[-1.0]["status"] == "failed" and "dt must be" in status[-1.0]["error"]


def test_tuning_search_writes_its_table_and_resumes(ray_local, tmp_path):
    import tomllib

    import yaml

    from agents.training import tuning

    path = tmp_path / "tune.yaml"
    path.write_text(yaml.safe_dump({
        "task": "target_enclosing", "timesteps": 512, "num_envs": 1, "num_samples": 3,
        "env": {"max_cycles": 64}, "eval_episodes": 2, "num_cpus": 2, "out": str(tmp_path / "out"),
        "space": {"learning_rate": {"loguniform": [1e-4, 1e-3]}, "net_width": {"choice": [16, 32]}},
    }))
    spec = tuning.load_spec(path)
    tuning.run_search(spec)
    text = tuning.write_table(spec)
    trials, failed = tuning.load_trials(tmp_path / "out")
    assert len(trials) == 3 and not failed
    assert all(len(t["metrics"]["radius_error_max"]) == 2 for t in trials)
    assert text.count("| expert |") == 1 and text.count("| zero |") == 1
    assert [line.split(" | ")[0] for line in text.splitlines() if line[:3] in ("| 1", "| 2", "| 3")] \
        == ["| 1", "| 2", "| 3"]
    chosen = text.split("```toml\n")[1].split("```")[0]
    assert tomllib.loads(chosen)["target_enclosing"]["ppo"]["policy_kwargs"]["net_arch"][0] in (16, 32)
    # run again: the finished search is restored, not rerun
    tuning.run_search(spec)
    assert len(tuning.load_trials(tmp_path / "out")[0]) == 3
    md, table, records = tuning.publish(spec, tmp_path / "docs")
    assert md.read_text().startswith("## target_enclosing, ppo (shared)")
    assert "\n### How much each setting mattered" in md.read_text()
    assert len(json.loads(records.read_text())["trials"]) == 3 and table.read_text().startswith("rank,")
