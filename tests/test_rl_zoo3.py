"""rl-zoo3 trains and replays every mrenvs Gymnasium id as it is (issue 24, point 3).

The hyperparameter files shipped in :mod:`mrenvs.rl_zoo3` cover every registered id (checked
in the default run). The ``zoo`` tests run rl-zoo3's own command lines on every id, PPO
through the module form of ``--conf-file`` and SAC through the file path form::

    python -m rl_zoo3.train --algo ppo --env <id> --gym-packages mrenvs --conf-file mrenvs.rl_zoo3.ppo -n 5000
    python -m rl_zoo3.enjoy --algo ppo --env <id> --gym-packages mrenvs -f logs --no-render

They need the ``zoo`` extra and run in their own CI step (``pytest -m zoo tests/test_rl_zoo3.py``);
without rl_zoo3 they skip, saying so.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import mrenvs
from mrenvs.rl_zoo3 import ALGOS, conf_file, load

ROOT = Path(__file__).resolve().parents[1]
GYM_IDS = [g for n in mrenvs.TASKS for g in mrenvs.task_entry(n).gym_ids]
# every registered id, the earlier versions' included (they stay registered for reproducibility)
ALL_IDS = [g for e in mrenvs.catalog.version_entries() for g in e.gym_ids]
NEEDS_ZOO = pytest.mark.skipif(importlib.util.find_spec("rl_zoo3") is None,
                               reason="rl_zoo3 is not installed (pip install -e \".[zoo]\")")


@pytest.mark.parametrize("algo", ALGOS)
def test_every_id_has_hyperparameters(algo):
    pytest.importorskip("yaml")
    table = load(algo)
    assert set(table) == set(ALL_IDS), set(table) ^ set(ALL_IDS)
    assert Path(conf_file(algo)).is_file()
    for gym_id, hp in table.items():
        assert hp["policy"] == "MlpPolicy" and hp["n_timesteps"] > 0, gym_id
        if algo == "ppo":  # rl-zoo3 hands these to SB3's PPO, which needs whole minibatches
            assert (hp["n_steps"] * hp["n_envs"]) % hp["batch_size"] == 0, gym_id
    with pytest.raises(ValueError, match="no rl-zoo3 hyperparameters for algo 'dqn'"):
        conf_file("dqn")


def test_the_module_form_is_the_file():
    pytest.importorskip("yaml")
    from mrenvs.rl_zoo3 import ppo, sac

    assert ppo.hyperparams == load("ppo") and sac.hyperparams == load("sac")
    out = subprocess.run([sys.executable, "-m", "mrenvs.rl_zoo3", "sac"], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0 and Path(out.stdout.strip()) == Path(conf_file("sac"))


def _zoo(tool: str, args: list[str], cwd: Path) -> str:
    """Run ``python -m rl_zoo3.<tool> ARGS`` in ``cwd``; return its output, failing with it."""
    env = dict(os.environ, OMP_NUM_THREADS="1",
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, "-m", f"rl_zoo3.{tool}", *args, "--num-threads", "1"],
                         cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    text = out.stdout + out.stderr
    assert out.returncode == 0, text[-6000:]
    return text


def _episodes(text: str) -> list[int]:
    return [int(n) for n in re.findall(r"^Episode Length (\d+)", text, flags=re.M)]


@pytest.mark.zoo
@NEEDS_ZOO
@pytest.mark.parametrize("gym_id", GYM_IDS)
def test_ppo_train_and_enjoy(gym_id, tmp_path):
    common = ["--algo", "ppo", "--env", gym_id, "--gym-packages", "mrenvs"]
    _zoo("train", [*common, "--conf-file", "mrenvs.rl_zoo3.ppo", "-n", "5000", "-f", "logs",
                   "--seed", "0"], tmp_path)
    run = tmp_path / "logs" / "ppo" / f"{gym_id.replace('/', '-')}_1"
    assert (run / f"{gym_id.replace('/', '-')}.zip").is_file(), sorted(p.name for p in run.parent.iterdir())
    # replay with short episodes, so that several end (the id's default horizon is thousands of steps)
    text = _zoo("enjoy", [*common, "-f", "logs", "-n", "120", "--no-render", "--env-kwargs",
                          "max_cycles:50"], tmp_path)
    lengths = _episodes(text)
    assert lengths and all(0 < n <= 50 for n in lengths), text[-3000:]


@pytest.mark.zoo
@NEEDS_ZOO
def test_sac_train_and_enjoy_with_the_file_path(tmp_path):
    gym_id = "mrenvs/LeaderFollowingResidual-v0"
    common = ["--algo", "sac", "--env", gym_id, "--gym-packages", "mrenvs"]
    _zoo("train", [*common, "--conf-file", conf_file("sac"), "-n", "400", "-f", "logs",
                   "--hyperparams", "learning_starts:100", "--env-kwargs", "max_cycles:100"], tmp_path)
    # the replay takes the training's env_kwargs (rl-zoo3 saves them with the model)
    text = _zoo("enjoy", [*common, "-f", "logs", "-n", "100", "--no-render"], tmp_path)
    assert _episodes(text) == [100], text[-3000:]
